"""Batched task logic shared by the single env and the native vector env.

One :class:`BatchCore` holds N independent episodes (each with its own random generator), so
that the single env (N = 1) and the vector env (N envs) run the same code and agree step for
step.  Physics comes from :mod:`trailer_env.physics.sim` (nonlinear) or the exact zero-order-hold
discretisation of :func:`trailer_env.physics.linear.lane_model` (linear).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np

from trailer_env.envs import _noise, _reset, _reset_kernels, kernels
from trailer_env.envs import episode as v1draw
from trailer_env.envs._batch import pack_constants
from trailer_env.envs.config import InputTypeError, TrailerEnvConfig
from trailer_env.envs.layout import (
    HISTORY,
    LIN_STATE,
    N_LIN,
    N_NL,
    N_R,
    NL_STATE,
    STEP_INFO,
    TERMINATION_NAMES,
    V1_STEP_INFO,
    C,
    Lin,
    Nl,
    R,
    Termination,
    action_index,
    obs_bounds,
    obs_offsets,
)
from trailer_env.envs.options import (
    BRAKE_AXLES,
    brake_option,
    check_options,
    gust_option,
    opt_ey0,
    opt_float,
    opt_scalar,
    override,
    record_options,
    road_option,
    v0_road,
)
from trailer_env.physics import jackknife as jk
from trailer_env.physics import steady
from trailer_env.physics import truck as trk
from trailer_env.physics._jitable import HAVE_NUMBA
from trailer_env.physics.brakes import lag_factor
from trailer_env.physics.linear import discretize, lane_model
from trailer_env.physics.nonlinear import PIdx, PlantConfig, plant_vector
from trailer_env.physics.params import VehicleParams
from trailer_env.physics.payload import Payload, max_payload, trailer_with_payload
from trailer_env.physics.presets import get_preset
from trailer_env.physics.tyres import tyre_model

ROAD_MARGIN = 150.0  #: [m] road beyond the longest episode (preview and braking)
LOCK_WINDOW = 30  #: steps (3 s) before an event in which a locked axle group labels it
_EVENT_NAMES = {int(e): name for e, name in jk.EVENT_NAMES.items()}  #: by integer code
#: v0's ``brake`` record of an episode without braking (the shape of one with: start [s],
#: duration [s], axle, demand)
V0_NO_BRAKE = (math.inf, 0.0, "none", 0.0)


@dataclass
class EpisodeDraw:
    """The random quantities of one episode (drawn by :meth:`BatchCore.draw`, then overridden
    by the reset options)."""

    speed: float
    mass: float
    length: float
    front: float
    params: VehicleParams
    mu: float
    road_seed: int
    ey0: float
    epsi0: float
    psi0: float
    gust_on: bool
    gust: tuple[float, float, float]
    brake_on: bool
    brake: tuple[float, float, str, float]


_UNBUILT = object()  #: BatchCore._noise_gens before its first batch draw
_T = TypeVar("_T")


class Records(Generic[_T]):
    """Per-env records (``BatchCore.episode``, ``BatchCore.params``) indexed like a list; the
    compiled reset's are built from its record rows when first read (:meth:`defer`)."""

    __slots__ = ("_items", "_make", "_lazy")

    def __init__(self, items: list[_T], make: Any) -> None:
        self._items = items
        self._make = make  #: ``make(i)``: env i's record from its record row
        self._lazy: set[int] = set()

    def __getitem__(self, i: int) -> _T:
        if i in self._lazy:
            self._lazy.discard(i)
            self._items[i] = self._make(i)
        return self._items[i]

    def __setitem__(self, i: int, value: _T) -> None:
        self._items[i] = value
        self._lazy.discard(i)

    def all_deferred(self, idx: list[int]) -> bool:
        """Are the records of all envs ``idx`` still to be built from their record rows?"""
        return self._lazy.issuperset(idx)

    def defer(self, idx: list[int]) -> None:
        """The records of envs ``idx`` are to be built from their record rows when read."""
        self._lazy.update(idx)

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Any:
        return (self[i] for i in range(len(self._items)))


class BatchCore:
    """N episodes of the lane-keeping task, advanced together.

    Each model's state has its own array with named columns: :attr:`lin` (N, :class:`Lin`) on
    the linear model, :attr:`nl` (N, :class:`Nl`) on the nonlinear one (the other is (N, 0));
    :attr:`z` is the active one.  All arrays the compiled step uses are in :attr:`arrays`.
    ``threaded``: the step kernel's threading (:func:`trailer_env.envs.kernels.batch_kernel`).
    """

    def __init__(
        self, cfg: TrailerEnvConfig, num_envs: int, max_steps: int | None = None, threaded: bool | None = None
    ):
        self.cfg = cfg
        self.n = int(num_envs)
        self.max_steps = max_steps
        self.truck = trk.TRUCKS.get(cfg.preset)  #: the v1 vehicle (None: a thesis preset)
        self.full = trk.nominal(self.truck) if self.truck is not None else get_preset(cfg.preset)
        self.linear = cfg.model == "linear"
        self.v1 = cfg.draws == "stratified"
        self.n_act = len(action_index(cfg))
        n_in = 4 if cfg.actuation == "brakes" or cfg.brake_model == "pneumatic" else 3
        self.tyre = int(tyre_model(cfg.tyre if not self.linear else "linear"))
        self.plant_cfg = PlantConfig(
            tyre=cfg.tyre,
            steer_max=max(cfg.steer_cmd_max, 0.01),
            steer_rate_max=cfg.steer_rate_max,
            steer_tau=cfg.steer_tau,
            load_dependent_stiffness=cfg.load_dependent_stiffness,
            fz_ref=self.full.axle_loads,
        )
        if self.truck is not None:  # stiffness from the truck's tyre law at each episode's loads
            self.plant_cfg = self.plant_cfg.replace(load_dependent_stiffness=False, fz_ref=None)
        horizon = (max_steps or 300) * cfg.dt
        length = cfg.speed_range[1] * horizon + ROAD_MARGIN + cfg.speed_range[1] * max(cfg.preview_times)
        self.n_grid = int(math.ceil(length / cfg.road_ds)) + 2
        n = self.n
        self.lin = np.zeros((n, N_LIN if self.linear else 0))
        self.nl = np.zeros((n, 0 if self.linear else N_NL))
        self.z = self.lin if self.linear else self.nl  #: the active model's state array
        self.obs_lo, self.obs_hi = obs_bounds(cfg)
        self.lo64, self.hi64 = self.obs_lo.astype(np.float64), self.obs_hi.astype(np.float64)
        #: each env's episode record (``info["episode_draw"]``) and vehicle
        self.episode: Records[dict[str, Any]] = Records([{} for _ in range(n)], self._record)
        self.params: Records[VehicleParams | None] = Records([None] * n, self._vehicle)
        self.l_eff = self.full.e + self.full.h + self.full.d - self.full.b  # psi_ss = -l_eff kappa
        self.l_rear = self.full.d + self.full.e + self.full.h
        #: per-env episode quantities as arrays (vector-env infos); NaN where not applicable
        self.episode_arrays = {
            k: np.full(n, np.nan) for k in ("speed", "mu", "payload_mass", "trailer_mass", "trailer_e")
        }
        self.cls = np.zeros(n, dtype=np.int64)
        #: the sensor noise the kernel reads: drawn in place before each step and reset (noisy
        #: configurations), else zeros for good
        self._noise_buf = np.zeros((n, 2))
        self._noise_scale = np.array([cfg.articulation_noise, cfg.articulation_rate_noise])
        self._noise_rows = list(self._noise_buf)  #: row views, drawn into in place
        self.arrays = kernels.Arrays(
            lin=self.lin,
            nl=self.nl,
            act=np.zeros((n, self.n_act)),
            prev_a=np.zeros((n, self.n_act)),
            prev_art=np.zeros(n),
            t=np.zeros(n, dtype=np.int64),
            ay=np.zeros(n),
            ax=np.zeros(n),
            gust=np.zeros((n, 3)),
            brake=np.zeros((n, 4)),
            drv=np.zeros((n, 5)),
            brk=np.zeros((n, 4)),
            bias=np.full(n, cfg.articulation_bias),
            psi_q=np.zeros(n),
            P=np.zeros((n, len(PIdx))),
            K=np.zeros((n, self.n_grid)),
            Ad=np.zeros((n, 7, 7)),
            Bd=np.zeros((n, 7, n_in)),
            Arow=np.zeros((n, 7)),
            Brow=np.zeros((n, n_in)),
            speed0=np.zeros(n),
            hist=np.zeros((n, HISTORY, 4)),
            hist_len=np.zeros(n, dtype=np.int64),
            noise=self._noise_buf,
            c=self._constants(),
            prev_t=np.asarray(cfg.preview_times, dtype=np.float64),
            at=obs_offsets(cfg),
            lo=self.lo64,
            hi=self.hi64,
            obs=np.zeros((n, self.obs_lo.size), dtype=np.float32),
            res=np.zeros((n, N_R)),
        )
        a = self.arrays
        self.K, self.P, self.speed0, self.t, self.ay = a.K, a.P, a.speed0, a.t, a.ay
        self.gust, self.brake, self.hist, self.hist_len = a.gust, a.brake, a.hist, a.hist_len
        self.last_obs, self.res, self.consts = a.obs, a.res, a.c
        self.use_numba = cfg.backend == "numba" or (cfg.backend == "auto" and HAVE_NUMBA)
        self._noisy = cfg.articulation_noise > 0 or cfg.articulation_rate_noise > 0
        self._no_skip = np.zeros(n, dtype=np.bool_)
        self._rngs: tuple[np.random.Generator, ...] = ()
        #: the compiled reset's view of :attr:`rngs` (a numba typed list), built on first use
        self._typed_rngs: Any = _UNBUILT
        self.rngs = tuple(np.random.default_rng() for _ in range(n))
        self._kern = kernels.batch_kernel(n, self.use_numba, threaded)
        #: the compiled v1 reset (:mod:`trailer_env.envs._reset_kernels`): nonlinear v1 with numba;
        #: ``_compiled_reset = False`` makes every reset take the Python path (the tests' oracle)
        self._compiled_reset = self.v1 and not self.linear and self.truck is not None and HAVE_NUMBA
        if self._compiled_reset:
            self._rec = np.zeros((n, _reset.N_REC))
            self._seeds = np.zeros(n, dtype=np.int64)
            self._bad_load = np.zeros(n, dtype=np.bool_)
            self._kc = _reset.constants(self)
            self._probs = tuple(
                np.asarray(x, dtype=np.float64)
                for x in (cfg.load_class_probs, cfg.mu_class_probs, cfg.mu_classes)
            )
            self._u_max = cfg.speed_range[1] / cfg.sway_speed_factor_range[0]
            self._crit_speeds = np.linspace(0.5, self._u_max, 320)  #: linear.critical_speed's grid
            #: the finish of a batch's resets on numba's threads: as the step kernel
            self._threaded_reset = (n >= kernels.PARALLEL_MIN_BATCH) if threaded is None else bool(threaded)
        self._args = tuple(self.arrays)  #: the kernel's arguments (a plain tuple unpacks fastest)
        self._act = a.act
        #: (info key, result slot) of the step infos (v1 keys only with a v1 feature on)
        self._step_info = tuple(STEP_INFO.items()) + (tuple(V1_STEP_INFO.items()) if cfg.v1_features else ())
        #: (info name, state column, or -1 for the constant speed) of the active model
        self._state_cols = (
            tuple((k, v) for k, v in LIN_STATE.items() if k != "s") + (("u", -1), ("s", int(Lin.S)))
            if self.linear
            else tuple(NL_STATE.items())
        )

    def _constants(self) -> np.ndarray:
        """The packed task constants (:class:`~trailer_env.envs.layout.C`)."""
        cfg, full = self.cfg, self.full
        own = {
            C.STEER_MAX: self.plant_cfg.steer_max,
            C.L_EFF: self.l_eff,
            C.D: full.d,
            C.L_T: full.e + full.h,
            C.L_REAR: self.l_rear,
            C.BIAS: cfg.articulation_bias,
            C.LINEAR: 1.0 if self.linear else 0.0,
            C.TYRE: self.tyre,
            C.ACTUATION: 1.0 if cfg.actuation == "brakes" else 0.0,
            C.PNEUMATIC: 1.0 if cfg.brake_model == "pneumatic" else 0.0,
            C.OBS_BRAKES: 1.0 if cfg.observe_brakes else 0.0,
            C.LANE_WORSE: 1.0 if cfg.lane_reward == "worse" else 0.0,
            C.ART_STEADY: 1.0 if cfg.articulation_reference == "steady" else 0.0,
            C.W_PROGRESS: cfg.w_progress,
            C.BRAKE_ALPHA: lag_factor(cfg.dt, cfg.brake_tau),
            C.TRACK: full.track_width,
        }
        return pack_constants(C, cfg, own)

    # ------------------------------------------------------------------------------ reset
    def reset_one(self, i: int, options: dict[str, Any] | None = None) -> None:
        """Draw a new episode for env ``i`` from ``self.rngs[i]`` and set its initial state.

        Stages: :meth:`draw` (the random stream), :func:`~trailer_env.envs.options.override` (reset
        options and their checks), :func:`~trailer_env.envs.options.v0_road`, :meth:`_init_state`,
        the episode record, the first observation.
        The published numbers of v0 depend on the exact draws from ``self.rngs[i]``, in this
        order (every draw is made whatever the options, so options never shift the stream):

        1. speed: ``uniform(speed_range)``;
        2. payload, repeated (at most 100 times) while the cg is less than
           ``min_cg_ahead_of_axle`` ahead of the trailer axle: mass fraction
           ``uniform(payload_fraction_range)``, length fraction
           ``uniform(payload_length_fraction_range)``, front position ``random()``;
        3. friction: ``uniform(mu_range)`` (drawn on the linear model too);
        4. road seed: ``integers(2**63 - 1)`` (the road is drawn from its own generator);
        5. ``ey0``, ``epsi0``, ``psi0``: ``uniform`` of their ranges, in this order;
        6. gust: on with ``random() < gust_probability``, then start ``uniform(event_window)``,
           duration ``uniform(gust_duration_range)``, force ``(2 random() - 1) gust_force_max``;
        7. braking, nonlinear model only (no draw at all on the linear model): on with
           ``random() < brake_probability``;
        8. brake axle: ``random() < brake_trailer_share`` (trailer, else drive), start
           ``uniform(event_window)``, duration ``uniform(brake_duration_range)``, demand
           ``uniform(brake_demand_range)``;
        9. sensor noise of the first observation, if noisy: articulation, then articulation
           rate, one ``standard_normal()`` each.

        ``uniform(lo, hi)`` is ``lo + (hi - lo) * random()``, bit for bit ``rng.uniform``.
        """
        opts = check_options(options, self.linear)
        if self.v1:
            gens = self._compiled_gens() if not opts and self._compiled_reset else None
            if gens is not None:
                self._reset_compiled(np.array([i], dtype=np.int64), gens)
                return
            self._reset_v1(i, opts)
            self._draw_noise(i)
            self.arrays.prev_art[i] = kernels.observe(self.arrays, i, self.use_numba)
            return
        if "payload_cg" in opts:
            raise InputTypeError(
                f"option payload_cg={opts['payload_cg']!r} needs draws='stratified' (the v1 ids); "
                "v0 takes payload_front, payload_length and payload_mass"
            )
        d = override(self, self.draw(self.rngs[i]), opts)
        self.K[i] = v0_road(self, d, opts)
        self.params[i] = d.params
        self._init_state(i, d)
        self.episode[i] = {
            "speed": d.speed,
            "mu": d.mu if not self.linear else math.inf,  # linear tyres: no friction limit
            "payload_mass": d.mass,
            "payload_front": d.front,
            "payload_length": d.length,
            "trailer_mass": d.params.m2,
            "trailer_e": d.params.e,
            "trailer_h": d.params.h,
            "trailer_I2": d.params.I2,
            "gust": tuple(self.gust[i].tolist()) if d.gust_on else v1draw.NO_EVENT,
            "brake": d.brake if d.brake_on else V0_NO_BRAKE,
        }
        for key, arr in self.episode_arrays.items():
            val = self.episode[i][key]
            arr[i] = np.nan if val is None else val
        self._draw_noise(i)
        self.arrays.prev_art[i] = kernels.observe(self.arrays, i, self.use_numba)

    def reset_many(self, idx: np.ndarray) -> None:
        """:meth:`reset_one` without options for the envs ``idx`` (int64, ascending): the
        compiled v1 reset of :mod:`trailer_env.envs._reset_kernels` where it applies (same bits, same
        generator states), else one :meth:`reset_one` each."""
        gens = self._compiled_gens() if self._compiled_reset else None
        if gens is None:
            for i in idx.tolist():
                self.reset_one(i)
        else:
            self._reset_compiled(idx, gens)

    def _reset_compiled(self, idx: np.ndarray, gens: Any) -> None:
        """The compiled v1 reset of envs ``idx`` (:mod:`trailer_env.envs._reset_kernels`)."""
        assert self.truck is not None
        rec, probs = self._rec, self._probs
        if _reset_kernels.draws(
            gens, idx, self._kc, probs[0], probs[1], probs[2], rec, self._seeds, self._noise_buf
        ):
            for i in idx[rec[idx, _reset.Rec.INVALID] != 0.0].tolist():
                trk.loaded_vehicle(self.truck, _reset.payload(self, i))  # raises the check's error
            raise AssertionError("a load the compiled check rejects passed loaded_vehicle")
        threaded = self._threaded_reset and idx.size > 1
        args = (self._kc, rec, self._seeds, self._crit_speeds, self._bad_load, _OBSERVED, *self._args)
        status = _reset_kernels.finish(threaded, idx, *args)
        bad_load = status >= 1000
        if status % 1000:  # rear loads whose critical-speed search needs the Python path
            left = idx[rec[idx, _reset.Rec.CRIT_GIVEN] < 0.0]
            for i in left.tolist():
                cs = v1draw.critical_speed(self._vehicle(i), u_max=self._u_max)
                rec[i, _reset.Rec.CRIT] = np.nan if cs.speed is None else cs.speed
                rec[i, _reset.Rec.MODE] = _reset.MODES.index(cs.mode)
                rec[i, _reset.Rec.CRIT_GIVEN] = 1.0
            bad_load = _reset_kernels.finish(False, left, *args) >= 1000 or bad_load
        if bad_load:
            for i in np.nonzero(self._bad_load)[0].tolist():
                self._bad_load[i] = False
                plant_vector(self._vehicle(i), self.plant_cfg, float(rec[i, _reset.Rec.MU]))  # raises
            raise AssertionError("a vehicle the compiled check rejects passed plant_vector")
        ids = idx.tolist()
        self.episode.defer(ids)
        self.params.defer(ids)
        arrays = self.episode_arrays
        if len(ids) > 8:
            for key, col in _reset.EPISODE_ARRAYS.items():
                arrays[key][idx] = rec[idx, col]
        else:  # a few resets: element by element costs less than fancy indexing
            for i in ids:
                row = rec[i]
                for key, col in _reset.EPISODE_ARRAYS.items():
                    arrays[key][i] = row[col]

    def _compiled_gens(self) -> Any:
        """The generators as the compiled reset takes them (a numba typed list), or ``None``
        where it does not apply (a generator that is not a ``numpy.random.Generator``, or a
        numba whose primitives differ from numpy's here: :func:`trailer_env.envs._reset_kernels.agrees`)."""
        gens = self._typed_rngs
        if gens is _UNBUILT:
            gens = None
            if all(type(g) is np.random.Generator for g in self._rngs) and _reset_kernels.agrees():
                gens = _noise.typed_list(self._rngs)
            self._typed_rngs = gens
        return gens

    def record_columns(self, idx: list[int]) -> dict[str, Any] | None:
        """The episode records of envs ``idx`` key by key (:func:`trailer_env.envs._reset.columns`)
        when all of them are still to be built from the compiled reset's rows, else ``None``."""
        if not self.episode.all_deferred(idx):
            return None
        return _reset.columns(self, np.asarray(idx, dtype=np.int64))

    def _record(self, i: int) -> dict[str, Any]:
        return _reset.record(self, i)

    def _vehicle(self, i: int) -> VehicleParams:
        return _reset.vehicle(self, i)

    def draw(self, rng: np.random.Generator) -> EpisodeDraw:
        """Every random quantity of an episode, in the order of :meth:`reset_one` (steps 1-8)."""
        cfg, full = self.cfg, self.full
        L = full.trailer_length
        rand = rng.random

        def uniform(lo_hi: tuple[float, float]) -> float:
            # the draw of rng.uniform(lo, hi), bit for bit (lo + (hi - lo) * next_double), cheaper
            return lo_hi[0] + (lo_hi[1] - lo_hi[0]) * rand()

        speed = uniform(cfg.speed_range)
        mmax = max_payload(full)
        for _ in range(100):  # loads that would put the cg too near the axle are redrawn
            mass = uniform(cfg.payload_fraction_range) * mmax
            length = uniform(cfg.payload_length_fraction_range) * L
            front = rand() * (L - length)
            p = trailer_with_payload(full, Payload(mass, front, length))
            if p.h >= cfg.min_cg_ahead_of_axle:
                break
        mu = uniform(cfg.mu_range)
        road_seed = int(rng.integers(2**63 - 1))
        ey0, epsi0, psi0 = uniform(cfg.ey0_range), uniform(cfg.epsi0_range), uniform(cfg.psi0_range)
        gust_on = rand() < cfg.gust_probability
        gust = (
            uniform(cfg.event_window),
            uniform(cfg.gust_duration_range),
            (-1.0 + 2.0 * rand()) * cfg.gust_force_max,
        )
        brake_on = (not self.linear) and rand() < cfg.brake_probability
        brake_axle = "trailer" if rand() < cfg.brake_trailer_share else "drive"
        brake = (
            uniform(cfg.event_window),
            uniform(cfg.brake_duration_range),
            brake_axle,
            uniform(cfg.brake_demand_range),
        )
        return EpisodeDraw(
            speed, mass, length, front, p, mu, road_seed, ey0, epsi0, psi0, gust_on, gust, brake_on, brake
        )

    def _horizon(self) -> float:
        """[s] the episode's length (its time limit, the registered 300 steps by default):
        events must start before it."""
        return (self.max_steps or 300) * self.cfg.dt

    def _init_state(self, i: int, d: EpisodeDraw) -> None:
        """Env ``i``'s model (plant vector, ZOH matrices), disturbances and initial state."""
        a = self.arrays
        a.gust[i] = d.gust if d.gust_on else (0.0, 1.0, 0.0)
        b = d.brake
        a.brake[i] = (b[0], b[1], BRAKE_AXLES[b[2]], b[3]) if d.brake_on else (0, 0, 0, 0)
        self._init_plant(i, d.params, d.speed, d.mu, d.ey0, d.epsi0, d.psi0)

    def _init_plant(
        self, i: int, p: VehicleParams, speed: float, mu: float, ey0: float, epsi0: float, psi0: float
    ) -> None:
        """Env ``i``'s plant (vector, ZOH matrices) for vehicle ``p``, and its initial state."""
        cfg, a = self.cfg, self.arrays
        self.z[i] = 0.0
        if self.linear:
            A, B = lane_model(p, speed, cfg.steer_tau, yaw_moment=a.Bd.shape[2] > 3)
            a.Ad[i], a.Bd[i] = discretize(A, B, cfg.dt)
            a.Arow[i], a.Brow[i] = A[Lin.V1], B[Lin.V1]
            self.lin[i, [Lin.EY, Lin.EPSI, Lin.PSI]] = (ey0, epsi0, psi0)
            a.P[i] = plant_vector(p, self.plant_cfg.replace(tyre="linear"), mu)
        else:
            a.P[i] = plant_vector(p, self.plant_cfg, mu)
            z = self.nl[i]
            z[Nl.Y], z[Nl.THETA1], z[Nl.PSI], z[Nl.U] = ey0, epsi0, psi0, speed
            z[Nl.EY], z[Nl.EPSI] = ey0, epsi0
        a.speed0[i] = speed
        a.t[i] = 0
        a.prev_a[i] = 0.0
        a.ay[i] = 0.0
        a.ax[i] = 0.0
        a.brk[i] = 0.0
        res = a.res[i]  # the first observation reads no result of an earlier episode
        for slot in _OBSERVED_SLOTS:
            res[slot] = 0.0
        a.hist_len[i] = 0

    # ------------------------------------------------------------------------------ v1 reset
    def _reset_v1(self, i: int, opts: dict[str, Any]) -> None:
        """Draw env ``i``'s v1 episode (:func:`trailer_env.envs.episode.draw_episode`), apply the
        reset options and set the arrays."""
        cfg, a = self.cfg, self.arrays
        assert self.truck is not None
        horizon = (self.max_steps or 300) * cfg.dt
        d = v1draw.draw_episode(self.rngs[i], cfg, self.truck, self.n_grid * cfg.road_ds, horizon)
        info = d.info()
        speed = opt_scalar(opts, "speed", d.speed)
        mu = opt_scalar(opts, "mu", d.mu)
        vehicle, load = d.vehicle, d.payload
        if opts and any(k in opts for k in ("payload_mass", "payload_cg", "payload_length", "payload_front")):
            if "payload_front" in opts:
                raise InputTypeError(
                    f"option payload_front={opts['payload_front']!r} is v0's; draws='stratified' "
                    "(the v1 ids) takes payload_cg (m behind the kingpin), payload_length and payload_mass"
                )
            load = trk.Payload(
                opt_float(opts, "payload_mass", load.mass, 0.0, self.truck.trailer.max_payload, "kg"),
                opt_float(opts, "payload_cg", load.cg, -5.0, 30.0, "m"),
                opt_float(opts, "payload_length", load.length, 1e-3, self.truck.trailer.deck_length, "m"),
            )
            vehicle = trk.loaded_vehicle(self.truck, load)
            info.update(
                payload_mass=load.mass, payload_cg=load.cg, payload_length=load.length,
                trailer_mass=vehicle.m2, trailer_e=vehicle.e, trailer_h=vehicle.h, trailer_I2=vehicle.I2,
            )  # fmt: skip
        road = d.road
        if opts and ("road" in opts or "curvature" in opts or "kappa_max" in opts):
            road = road_option(self, opts, d.road_seed, speed, mu)
        ey0 = opt_ey0(opts, d.ey0, cfg.lane_limit)
        epsi0 = opt_scalar(opts, "epsi0", d.epsi0)
        psi0 = opt_scalar(opts, "psi0", d.psi0)
        horizon = self._horizon()
        gust = gust_option(opts["gust"], horizon) if "gust" in opts else d.gust
        brake = d.brake
        drv = (0.0, 0.0, 0.0, 0.0, 0.0) if brake is None else (brake.start, brake.duration, *brake.pressure)
        if "brake" in opts:
            drv = brake_option(opts["brake"], horizon)
            scripted = None if drv[1] == 0.0 else v1draw.BrakeEvent(drv[0], drv[1], drv[2:], None, False)
            info.update(v1draw.brake_info(scripted))
            if scripted is not None:  # a scripted panic application: the group beyond lock-up
                locked = [g for g, x in zip(v1draw.AXLE_GROUPS, drv[2:], strict=True) if x >= 1.0]
                info.update(lock_axle=locked[0] if locked else v1draw.NONE, brake_in_bend=False)
        info.update(speed=speed, mu=mu, gust=v1draw.NO_EVENT if gust is None else gust)
        if opts:
            record_options(self, info, d, opts, vehicle, speed, mu, road[: self.n_grid], gust)
        self.K[i] = road[: self.n_grid]
        self.params[i] = vehicle
        a.gust[i] = gust if gust is not None else (0.0, 1.0, 0.0)
        a.brake[i] = 0.0
        a.drv[i] = drv
        a.bias[i] = d.articulation_bias
        a.psi_q[i] = steady_articulation_coefficient(
            vehicle, self.l_eff, d.reference_articulation if vehicle is d.vehicle else None
        )
        self._init_plant(i, vehicle, speed, mu, ey0, epsi0, psi0)
        self.episode[i] = info
        for key, arr in self.episode_arrays.items():
            val = info[key]
            arr[i] = np.nan if val is None else val

    # ------------------------------------------------------------------------------ copies
    def __getstate__(self) -> dict[str, Any]:
        """What a copy or a pickle keeps: everything but the row views of the noise array and
        the compiled views of the generators (rebuilt by :meth:`__setstate__`).  A deep copy
        of a list of views holds independent arrays: the copy drew its noise into those while
        its kernel read the noise array, all zeros."""
        state = self.__dict__.copy()
        for key in ("_noise_rows", "_noise_gens", "_typed_rngs"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._noise_rows = list(self._noise_buf)
        self._typed_rngs = _UNBUILT
        self._noise_gens: Any = _UNBUILT if self.n > 1 and self._noisy else None

    # ------------------------------------------------------------------------------ helpers
    def _draw_noise(self, i: int) -> None:
        """Env ``i``'s sensor noise (articulation, articulation rate) of its next observation,
        drawn from its generator into the kernel's noise array (nothing when noise-free)."""
        if self._noisy:
            row = self._noise_rows[i]
            self.rngs[i].standard_normal(out=row)
            row *= self._noise_scale

    @property
    def rngs(self) -> tuple[np.random.Generator, ...]:
        """Each env's random generator: its episode draws and its sensor noise.  A tuple, so
        that replacing a generator means assigning a new sequence (which the compiled noise
        draw of a batch then picks up)."""
        return self._rngs

    @rngs.setter
    def rngs(self, value: Any) -> None:
        rngs = tuple(value)
        if len(rngs) != self.n:
            raise ValueError(f"{len(rngs)} generators for {self.n} envs")
        old = self._rngs
        if len(old) != len(rngs) or any(a is not b for a, b in zip(old, rngs, strict=True)):
            self._typed_rngs = _UNBUILT  # other generators: the typed list is built again
        self._rngs = rngs
        #: the compiled noise draw's view of the generators, built on the first batch draw
        #: (None: the Python loop; single envs and noise-free configurations never build it)
        self._noise_gens = _UNBUILT if self.n > 1 and self._noisy else None

    def _draw_noise_all(self, skip: np.ndarray | None) -> None:
        """:meth:`_draw_noise` of every env in env order; envs in ``skip`` draw nothing (zeros).

        Batches draw in one compiled call (:mod:`trailer_env.envs._noise`, numpy's draws bit
        for bit), else one ``standard_normal`` call per env."""
        gens = self._noise_gens
        if gens is _UNBUILT:
            gens = self._noise_gens = _noise.generators(self._rngs)
        if gens is not None:
            _noise.fill(gens, self._no_skip if skip is None else skip, self._noise_buf)
            self._noise_buf *= self._noise_scale
            return
        rows = self._noise_rows
        if skip is None:
            for rng, row in zip(self.rngs, rows, strict=True):
                rng.standard_normal(out=row)
        else:
            for i, (rng, row) in enumerate(zip(self.rngs, rows, strict=True)):
                if skip[i]:
                    row[:] = 0.0
                else:
                    rng.standard_normal(out=row)
        self._noise_buf *= self._noise_scale

    def true_state(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """Named true state of envs ``idx`` (road frame and bodies); fresh arrays."""
        return self.true_state_of(self.z[idx], self.speed0[idx])

    def true_state_of(self, z: np.ndarray, speed0: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Named columns of rows ``z`` of the active model's state array (views into ``z``);
        ``speed0`` (default: all envs') is the linear model's speed."""
        out = {name: z[:, col] for name, col in self._state_cols if col >= 0}
        if self.linear:
            out["u"] = (self.speed0 if speed0 is None else speed0).copy()
        return out

    # ------------------------------------------------------------------------------ step
    def _run(self, skip: np.ndarray | None = None) -> None:
        if self._noisy:
            self._draw_noise_all(skip)
        self._kern(*self._args)

    def step(self, actions: np.ndarray, skip: np.ndarray | None = None):
        """Advance every env one control step (:func:`trailer_env.envs.kernels.step_row`).

        ``skip``: envs about to be reset instead (their result is discarded and their random
        generators are not drawn from). Returns ``obs, reward, terminated`` (arrays over the batch).
        """
        self._act[:] = actions
        self._run(skip)
        res = self.res
        reason = res[:, R.TERMINATION].astype(np.int64)
        terminated = reason > 0
        if skip is not None:
            terminated &= ~skip
        self.cls[:] = 0
        for i in np.nonzero(terminated)[0]:
            self.cls[i] = self._end_class(int(i), int(reason[i]))
        return self.last_obs, res[:, R.REWARD], terminated

    def step_one(self, action: float | list[float] | np.ndarray) -> tuple[float, bool]:
        """:meth:`step` for a batch of one (the single env): ``(reward, terminated)``."""
        self._act[0] = action
        self._run()
        r = self.res[0]
        reason = int(r[_TERMINATION])
        self.cls[0] = self._end_class(0, reason)
        return float(r[_REWARD]), reason > 0

    def _end_class(self, i: int, reason: int) -> int:
        """Event class of env ``i``'s termination code: classified jackknife, spin-out, or none."""
        if reason == Termination.JACKKNIFE:
            return int(self.classify(i))
        return int(jk.Event.SPIN_OUT) if reason == Termination.SPIN_OUT else int(jk.Event.NONE)

    def step_info(self) -> dict[str, np.ndarray]:
        """Per-step info arrays of the last :meth:`step` (vector env convention)."""
        res = self.res
        info = {key: res[:, slot].copy() for key, slot in self._step_info}
        info["termination"] = res[:, R.TERMINATION].astype(np.int64)
        info["braking"] = res[:, R.BRAKING] > 0.5
        info["jackknife_class"] = self.cls.copy()
        return info

    def classify(self, i: int) -> jk.Event:
        """Classify env ``i``'s articulation event from its recorded history."""
        n = int(min(self.hist_len[i], HISTORY))
        order = (np.arange(n) + (self.hist_len[i] - n)) % HISTORY
        h = self.hist[i, order]
        bits = h[-LOCK_WINDOW:, 3].astype(np.int64)  # locked axle groups over the last seconds
        locked = "drive" if np.any(bits & 2) else ("trailer" if np.any(bits & 4) else None)
        return jk.classify(h[:, 0], h[:, 1], h[:, 2], locked_axle=locked)

    def info_one(self, i: int, stepped: bool) -> dict[str, Any]:
        """The info dict of env ``i`` (single env convention), after reset or after a step."""
        z = self.z[i].tolist()
        speed = float(self.speed0[i])
        st = {name: (z[col] if col >= 0 else speed) for name, col in self._state_cols}
        info: dict[str, Any] = {
            "state": st,
            "episode_draw": _fresh(self.episode[i]),
            "t": float(self.t[i]) * self.cfg.dt,
        }
        if stepped:
            res = self.res[i].tolist()  # a list: index look-ups cost less than array ones
            for key, slot in self._step_info:
                info[key] = res[slot]
            info["termination"] = TERMINATION_NAMES[int(res[_TERMINATION])]
            info["braking"] = res[_BRAKING] > 0.5
            info["jackknife_class"] = _EVENT_NAMES[int(self.cls[i])]
        return info


_TERMINATION, _BRAKING, _REWARD = int(R.TERMINATION), int(R.BRAKING), int(R.REWARD)
#: result slots the observation reads (the brake entries of v1)
_OBSERVED_SLOTS = (int(R.BRAKING), int(R.BRAKE_USE_FRONT), int(R.BRAKE_USE_DRIVE), int(R.BRAKE_USE_TRAILER))
_OBSERVED = np.array(_OBSERVED_SLOTS, dtype=np.int64)


def steady_articulation_coefficient(
    p: VehicleParams, l_eff: float, articulation: float | None = None
) -> float:
    """``q`` of the linear model's steady articulation ``psi_ss = (-l_eff + q U^2) kappa``
    (exactly quadratic in the speed: the slip angles grow with ``U^2 kappa``), from the steady
    turn of ``p`` at :data:`~trailer_env.envs.episode.REFERENCE_TURN`; ``articulation``: that
    turn's articulation [rad] when already computed (the v1 draw's ``reference_articulation``)."""
    speed, kappa = v1draw.REFERENCE_TURN
    if articulation is None:
        articulation = steady.steady_turn(p, speed, kappa).articulation
    return (articulation / kappa + l_eff) / (speed * speed)


def _fresh(d: dict[str, Any]) -> dict[str, Any]:
    """A copy of a draw record with its nested dicts copied too (infos never share objects)."""
    out = dict(d)
    for k, v in out.items():
        if type(v) is dict:
            out[k] = dict(v)
    return out
