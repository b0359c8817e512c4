"""Batched task logic shared by the single env and the native vector env.

One :class:`BatchCore` holds N independent episodes (each with its own random generator), so
that the single env (N = 1) and the vector env (N envs) run the same code and agree step for
step.  Physics comes from :mod:`trailer_env.physics.sim` (nonlinear) or the exact zero-order-hold
discretisation of :func:`trailer_env.physics.linear.lane_model` (linear).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from trailer_env.envs import kernels as task
from trailer_env.envs.config import OPTION_KEYS, TrailerEnvConfig
from trailer_env.physics import jackknife as jk
from trailer_env.physics import sim
from trailer_env.physics._jitable import HAVE_NUMBA
from trailer_env.physics.linear import LaneState, discretize, lane_model
from trailer_env.physics.nonlinear import PIdx, PlantConfig, plant_vector
from trailer_env.physics.params import G, VehicleParams
from trailer_env.physics.payload import Payload, max_payload, trailer_with_payload
from trailer_env.physics.presets import get_preset
from trailer_env.physics.road import constant_curvature, random_curvature
from trailer_env.physics.tyres import tyre_model


class Obs:
    """Indices of the observation vector (see ``docs/env.md`` for the table with units)."""

    EY = 0  #: lateral offset to the lane centre [m]
    EPSI = 1  #: heading error [rad]
    YAW_RATE = 2  #: tractor yaw rate [rad/s]
    AY = 3  #: tractor lateral acceleration [m/s^2]
    SPEED = 4  #: forward speed [m/s]
    KAPPA = 5  #: first of the curvature preview samples [1/m]


TERMINATION_NAMES = ("none", "jackknife", "spin_out", "lane_departure", "stopped")
HISTORY = task.HISTORY
ROAD_MARGIN = 150.0  #: [m] road beyond the longest episode (preview and braking)


def obs_layout(cfg: TrailerEnvConfig) -> dict[str, int]:
    """Index of every named observation entry for a configuration."""
    n_prev = len(cfg.preview_times)
    lay = {"ey": 0, "epsi": 1, "yaw_rate": 2, "ay": 3, "speed": 4}
    for k in range(n_prev):
        lay[f"kappa_{k}"] = 5 + k
    lay["delta"] = 5 + n_prev
    lay["psi"] = 6 + n_prev
    lay["psi_rate"] = 7 + n_prev
    return lay


def obs_bounds(cfg: TrailerEnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """Finite observation bounds (sensor ranges)."""
    n_prev = len(cfg.preview_times)
    hi = np.array([10.0, math.pi, 5.0, 50.0, 50.0] + [0.05] * n_prev + [0.7, math.pi, 10.0], dtype=np.float32)
    lo = -hi.copy()
    lo[Obs.SPEED] = 0.0
    return lo, hi


assert [r.name for r in task.R] == [
    "R_LANE",
    "R_ART",
    "R_STEER",
    "R_TERM",
    "REASON",
    "TRAILER_OFFSET",
    "ART_ERR",
    "CMD",
    "WIND",
    "BRAKING",
    "REWARD",
]  # info_one unpacks
_REASON, _REWARD = int(task.R.REASON), int(task.R.REWARD)
_EVENT_NAMES = {int(e): name for e, name in jk.EVENT_NAMES.items()}  #: by integer code


class BatchCore:
    """N episodes of the lane-keeping task, advanced together."""

    def __init__(self, cfg: TrailerEnvConfig, num_envs: int, max_steps: int | None = None):
        self.cfg = cfg
        self.n = int(num_envs)
        self.max_steps = max_steps
        self.full = get_preset(cfg.preset)
        self.linear = cfg.model == "linear"
        self.tyre = int(tyre_model(cfg.tyre if not self.linear else "linear"))
        self.plant_cfg = PlantConfig(
            tyre=cfg.tyre,
            steer_max=max(cfg.steer_cmd_max, 0.01),
            steer_rate_max=cfg.steer_rate_max,
            steer_tau=cfg.steer_tau,
            load_dependent_stiffness=cfg.load_dependent_stiffness,
            fz_ref=self.full.axle_loads,
        )
        horizon = (max_steps or 300) * cfg.dt
        length = cfg.speed_range[1] * horizon + ROAD_MARGIN + cfg.speed_range[1] * max(cfg.preview_times)
        self.n_grid = int(math.ceil(length / cfg.road_ds)) + 2
        n, g = self.n, self.n_grid
        self.K = np.zeros((n, g))
        self.P = np.zeros((n, len(PIdx)))
        self.Zs = np.zeros((n, len(sim.Z)))  # nonlinear state, or linear state in 0..6 + s in 9
        self.Ad = np.zeros((n, 7, 7))
        self.Bd = np.zeros((n, 7, 3))
        self.Arow = np.zeros((n, 7))  # V1 row of the continuous model, for the accelerometer
        self.Brow = np.zeros((n, 3))
        self.ay = np.zeros(n)
        self.speed0 = np.zeros(n)
        self.t = np.zeros(n, dtype=np.int64)
        self.prev_action = np.zeros(n)
        self.prev_art_err = np.zeros(n)
        self.episode: list[dict[str, Any]] = [{} for _ in range(n)]
        self.params: list[VehicleParams | None] = [None] * n
        self.gust = np.zeros((n, 3))  # start, duration, force
        self.brake = np.zeros((n, 4))  # start, duration, axle index (1..3), demand
        self.hist = np.zeros((n, HISTORY, 3))  # psi_err, tractor heading err, trailer heading err
        self.hist_len = np.zeros(n, dtype=np.int64)
        self.l_eff = self.full.e + self.full.h + self.full.d - self.full.b  # psi_ss = -l_eff kappa
        self.l_rear = self.full.d + self.full.e + self.full.h
        self.rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(n)]
        self.last_obs = np.zeros((n, obs_bounds(cfg)[0].size), dtype=np.float32)
        self.obs_lo, self.obs_hi = obs_bounds(cfg)
        self.lo64, self.hi64 = self.obs_lo.astype(np.float64), self.obs_hi.astype(np.float64)
        self.prev_t = np.asarray(cfg.preview_times, dtype=np.float64)
        self.res = np.zeros((n, task.N_R))
        #: per-env episode quantities as arrays (vector-env infos); NaN where not applicable
        self.episode_arrays = {
            k: np.full(n, np.nan) for k in ("speed", "mu", "payload_mass", "trailer_mass", "trailer_e")
        }
        self.cls = np.zeros(n, dtype=np.int64)
        self._zero_noise = np.zeros((n, 2))
        self._all = np.arange(n)
        crit = jk.JackknifeCriteria()
        c = np.zeros(task.N_C)
        c[[task.C.DT, task.C.NSUB, task.C.STEER_CMD_MAX, task.C.STEER_MAX]] = (
            cfg.dt,
            cfg.n_substeps,
            cfg.steer_cmd_max,
            self.plant_cfg.steer_max,
        )
        c[[task.C.LANE_LIMIT, task.C.W_LANE, task.C.W_ART, task.C.W_STEER, task.C.W_RATE]] = (
            cfg.lane_limit,
            cfg.w_lane,
            cfg.w_articulation,
            cfg.w_steer,
            cfg.w_steer_rate,
        )
        c[[task.C.JK_PEN, task.C.DEP_PEN, task.C.STOP_SPEED]] = (
            cfg.jackknife_penalty,
            cfg.departure_penalty,
            cfg.stop_speed,
        )
        c[[task.C.ERR_LIMIT, task.C.ABS_LIMIT, task.C.SPIN_TAN]] = (
            crit.error_limit,
            crit.absolute_limit,
            math.tan(crit.spin_slip_limit),
        )
        c[[task.C.L_EFF, task.C.D, task.C.L_T, task.C.L_REAR]] = (
            self.l_eff,
            self.full.d,
            self.full.e + self.full.h,
            self.l_rear,
        )
        c[[task.C.BIAS, task.C.DS, task.C.LINEAR, task.C.TYRE]] = (
            cfg.articulation_bias,
            cfg.road_ds,
            1.0 if self.linear else 0.0,
            self.tyre,
        )
        self.consts = c
        self.use_numba = cfg.backend == "numba" or (cfg.backend == "auto" and HAVE_NUMBA)
        self._noisy = cfg.articulation_noise > 0 or cfg.articulation_rate_noise > 0
        self._act = np.zeros(n)  #: actions of the step being taken (kernel input)
        self._args = self._kernel_args(self._zero_noise)
        self._kern = task.batch_kernel(n, self.use_numba)

    # ------------------------------------------------------------------------------ reset
    def reset_one(self, i: int, options: dict[str, Any] | None = None) -> None:
        """Draw a new episode for env ``i`` from ``self.rngs[i]`` (all draws always made)."""
        cfg, rng = self.cfg, self.rngs[i]
        opts = dict(options or {})
        unknown = sorted(set(opts) - set(OPTION_KEYS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid options: {list(OPTION_KEYS)}")
        L = self.full.trailer_length
        rand = rng.random

        def uniform(lo_hi: tuple[float, float]) -> float:
            # the draw of rng.uniform(lo, hi), bit for bit (lo + (hi - lo) * next_double), cheaper
            return lo_hi[0] + (lo_hi[1] - lo_hi[0]) * rand()

        speed = uniform(cfg.speed_range)
        mmax = max_payload(self.full)
        for _ in range(100):  # loads that would put the cg too near the axle are redrawn
            mass = uniform(cfg.payload_fraction_range) * mmax
            length = uniform(cfg.payload_length_fraction_range) * L
            front = rand() * (L - length)
            p = trailer_with_payload(self.full, Payload(mass, front, length))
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
        # scripted overrides
        speed = float(opts.get("speed", speed))
        if any(k in opts for k in ("payload_mass", "payload_front", "payload_length")):
            mass = float(opts.get("payload_mass", mass))
            length = float(opts.get("payload_length", length))
            front = float(opts.get("payload_front", front))
            p = trailer_with_payload(self.full, Payload(mass, front, length))
        mu = float(opts.get("mu", mu))
        ey0, epsi0, psi0 = (
            float(opts.get("ey0", ey0)),
            float(opts.get("epsi0", epsi0)),
            float(opts.get("psi0", psi0)),
        )
        if "gust" in opts:
            gust_on, gust = opts["gust"] is not None, opts["gust"] or (0.0, 1.0, 0.0)
        if "brake" in opts:
            brake_on, brake = opts["brake"] is not None, opts["brake"] or (0.0, 1.0, "drive", 0.0)
        if not (math.isfinite(speed) and 1.0 <= speed <= 45.0):
            raise ValueError(f"option speed={speed!r} m/s must be in [1, 45]")
        if not (0.05 <= mu <= 1.5):
            raise ValueError(f"option mu={mu!r} must be in [0.05, 1.5]")
        # road
        if "road" in opts:
            road = np.asarray(opts["road"], dtype=float)
            if road.ndim != 1 or road.size < 2 or not np.all(np.isfinite(road)):
                raise ValueError("option road must be a 1-D finite array of curvature samples")
            K = np.full(self.n_grid, road[-1])
            K[: min(road.size, self.n_grid)] = road[: self.n_grid]
        elif "curvature" in opts:
            K = constant_curvature(self.n_grid * cfg.road_ds, cfg.road_ds, float(opts["curvature"]), 30.0)
        else:
            kmax = float(
                opts.get("kappa_max", min(cfg.kappa_max, cfg.lateral_accel_fraction * mu * G / speed**2))
            )
            K = random_curvature(
                np.random.default_rng(road_seed), self.n_grid * cfg.road_ds, cfg.road_ds, kmax
            )
        self.K[i] = K[: self.n_grid]
        self.params[i] = p
        self.gust[i] = gust if gust_on else (0.0, 1.0, 0.0)
        axle_idx = {"front": 1, "drive": 2, "trailer": 3}
        if brake_on and brake[2] not in axle_idx:
            raise ValueError(f"brake axle {brake[2]!r}; choose one of {sorted(axle_idx)}")
        self.brake[i] = (brake[0], brake[1], axle_idx[brake[2]], brake[3]) if brake_on else (0, 0, 0, 0)
        self.Zs[i] = 0.0
        if self.linear:
            A, B = lane_model(p, speed, cfg.steer_tau)
            self.Ad[i], self.Bd[i] = discretize(A, B, cfg.dt)
            self.Arow[i], self.Brow[i] = A[LaneState.V1], B[LaneState.V1]
            self.Zs[i, [LaneState.EY, LaneState.EPSI, LaneState.PSI]] = (ey0, epsi0, psi0)
            self.P[i] = plant_vector(p, self.plant_cfg.replace(tyre="linear"), mu)
        else:
            self.P[i] = plant_vector(p, self.plant_cfg, mu)
            z = self.Zs[i]
            z[sim.Z.Y], z[sim.Z.THETA1], z[sim.Z.PSI], z[sim.Z.U] = ey0, epsi0, psi0, speed
            z[sim.Z.EY], z[sim.Z.EPSI] = ey0, epsi0
        self.speed0[i] = speed
        self.t[i] = 0
        self.prev_action[i] = 0.0
        self.ay[i] = 0.0
        self.hist_len[i] = 0
        self.episode[i] = {
            "speed": speed,
            "mu": mu if not self.linear else None,
            "payload_mass": mass,
            "payload_front": front,
            "payload_length": length,
            "trailer_mass": p.m2,
            "trailer_e": p.e,
            "trailer_h": p.h,
            "trailer_I2": p.I2,
            "gust": tuple(self.gust[i]) if gust_on else None,
            "brake": brake if brake_on else None,
        }
        for key, arr in self.episode_arrays.items():
            val = self.episode[i][key]
            arr[i] = np.nan if val is None else val
        self.prev_art_err[i] = task.observe(
            i,
            self.Zs,
            self.ay,
            self.speed0,
            self.K,
            self._noise(np.array([i])),
            self.consts,
            self.prev_t,
            self.lo64,
            self.hi64,
            self.last_obs,
            self.use_numba,
        )

    # ------------------------------------------------------------------------------ helpers
    def _noise(self, idx: np.ndarray) -> np.ndarray:
        """Sensor noise (N, 2) for envs ``idx`` drawn from their generators (zeros if noise-free)."""
        cfg = self.cfg
        if not self._noisy:
            return self._zero_noise  # read-only to the kernel
        noise = np.zeros((self.n, 2))
        for i in idx:
            noise[i, 0] = cfg.articulation_noise * self.rngs[i].standard_normal()
            noise[i, 1] = cfg.articulation_rate_noise * self.rngs[i].standard_normal()
        return noise

    def true_state(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """Named true state of envs ``idx`` (road frame and bodies); fresh arrays."""
        return self.true_state_of(self.Zs[idx], self.speed0[idx])

    def true_state_of(self, z: np.ndarray, speed0: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Named columns of state rows ``z`` (views into ``z``); ``speed0`` (default: all envs')
        is the linear model's speed."""
        if self.linear:
            u = (self.speed0 if speed0 is None else speed0).copy()
            return {
                "ey": z[:, LaneState.EY],
                "epsi": z[:, LaneState.EPSI],
                "v": z[:, LaneState.V1],
                "r1": z[:, LaneState.R1],
                "r2": z[:, LaneState.R2],
                "psi": z[:, LaneState.PSI],
                "delta": z[:, LaneState.DELTA],
                "u": u,
                "s": z[:, sim.Z.S],
            }
        return {
            "ey": z[:, sim.Z.EY],
            "epsi": z[:, sim.Z.EPSI],
            "v": z[:, sim.Z.V],
            "r1": z[:, sim.Z.R1],
            "r2": z[:, sim.Z.R2],
            "psi": z[:, sim.Z.PSI],
            "delta": z[:, sim.Z.DELTA],
            "u": z[:, sim.Z.U],
            "s": z[:, sim.Z.S],
            "x": z[:, sim.Z.X],
            "y": z[:, sim.Z.Y],
            "theta1": z[:, sim.Z.THETA1],
        }

    # ------------------------------------------------------------------------------ step
    def _kernel_args(self, noise: np.ndarray) -> tuple:
        """The arrays of :func:`trailer_env.envs.kernels.task_row` (persistent; updated in place)."""
        return (
            self.Zs,
            self._act,
            self.prev_action,
            self.prev_art_err,
            self.t,
            self.ay,
            self.gust,
            self.brake,
            self.P,
            self.K,
            self.Ad,
            self.Bd,
            self.Arow,
            self.Brow,
            self.speed0,
            self.hist,
            self.hist_len,
            noise,
            self.consts,
            self.prev_t,
            self.lo64,
            self.hi64,
            self.last_obs,
            self.res,
        )

    def _run(self) -> None:
        if self._noisy:
            self._kern(*self._kernel_args(self._noise(self._all)))
        else:
            self._kern(*self._args)

    def step(self, actions: np.ndarray):
        """Advance every env one control step (:func:`trailer_env.envs.kernels.task_row`).

        Returns ``obs, reward, terminated, info`` (arrays over the batch).
        """
        self._act[:] = actions
        self._run()
        res = self.res
        reason = res[:, task.R.REASON].astype(np.int64)
        terminated = reason > 0
        self.cls[:] = 0
        for i in np.nonzero(terminated)[0]:
            self.cls[i] = self._end_class(i, int(reason[i]))
        return self.last_obs, res[:, task.R.REWARD], terminated

    def step_one(self, action: float) -> tuple[float, bool]:
        """:meth:`step` for a batch of one (the single env): ``(reward, terminated)``."""
        self._act[0] = action
        self._run()
        r = self.res[0]
        reason = int(r[_REASON])
        self.cls[0] = self._end_class(0, reason)
        return float(r[_REWARD]), reason > 0

    def _end_class(self, i: int, reason: int) -> int:
        """Event class of env ``i``'s termination code: classified jackknife, spin-out, or none."""
        if reason == 1:
            return int(self.classify(i))
        return int(jk.Event.SPIN_OUT) if reason == 2 else int(jk.Event.NONE)

    def step_info(self) -> dict[str, np.ndarray]:
        """Per-step info arrays of the last :meth:`step` (vector env convention)."""
        res = self.res
        return {
            "reward_lane": res[:, task.R.R_LANE].copy(),
            "reward_articulation": res[:, task.R.R_ART].copy(),
            "reward_steer": res[:, task.R.R_STEER].copy(),
            "reward_terminal": res[:, task.R.R_TERM].copy(),
            "termination": res[:, task.R.REASON].astype(np.int64),
            "jackknife_class": self.cls.copy(),
            "trailer_offset": res[:, task.R.TRAILER_OFFSET].copy(),
            "articulation_error": res[:, task.R.ART_ERR].copy(),
            "steer_command": res[:, task.R.CMD].copy(),
            "wind_force": res[:, task.R.WIND].copy(),
            "braking": res[:, task.R.BRAKING] > 0.5,
        }

    def classify(self, i: int) -> jk.Event:
        """Classify env ``i``'s articulation event from its recorded history."""
        n = int(min(self.hist_len[i], HISTORY))
        order = (np.arange(n) + (self.hist_len[i] - n)) % HISTORY
        h = self.hist[i, order]
        return jk.classify(h[:, 0], h[:, 1], h[:, 2])

    _STATE_KEYS_LIN = ("ey", "epsi", "v", "r1", "r2", "psi", "delta")
    _STATE_KEYS_NL = ("x", "y", "theta1", "psi", "u", "v", "r1", "r2", "delta", "s", "ey", "epsi")

    def info_one(self, i: int, stepped: bool) -> dict[str, Any]:
        """The info dict of env ``i`` (single env convention), after reset or after a step."""
        z = self.Zs[i].tolist()
        if self.linear:
            st = dict(zip(self._STATE_KEYS_LIN, z[:7]))
            st["u"] = float(self.speed0[i])
            st["s"] = z[9]
        else:
            st = dict(zip(self._STATE_KEYS_NL, z))
        info: dict[str, Any] = {
            "state": st,
            "episode_draw": dict(self.episode[i]),
            "t": float(self.t[i]) * self.cfg.dt,
        }
        if stepped:
            # unpacked in task.R order (checked at import); attribute look-ups cost more than the dict
            lane, art, steer, term, reason, toff, art_err, cmd, wind, braking, _ = self.res[i].tolist()
            info.update(
                {
                    "reward_lane": lane,
                    "reward_articulation": art,
                    "reward_steer": steer,
                    "reward_terminal": term,
                    "termination": TERMINATION_NAMES[int(reason)],
                    "jackknife_class": _EVENT_NAMES[int(self.cls[i])],
                    "trailer_offset": toff,
                    "articulation_error": art_err,
                    "steer_command": cmd,
                    "wind_force": wind,
                    "braking": braking > 0.5,
                }
            )
        return info
