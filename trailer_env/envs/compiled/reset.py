"""The v1 resets of many sub-envs in two compiled calls.

The Python reset (:func:`trailer_env.envs.reset.reset_v1`: the draw of
:func:`trailer_env.envs.episode.draw_episode`, the loaded vehicle, the plant vector and the
initial state) costs about 0.15 ms of Python per episode, most of a vector-env step with random
actions at N = 4096.  For resets without options, :func:`reset_compiled` runs the same
computation for every sub-env that finished, in this order:

1. :func:`draws` (compiled, serial): each sub-env's uniforms and road seed, then the first
   observation's sensor noise, from its own ``numpy.random.Generator`` (numba's
   ``Generator.random``, ``integers`` and ``standard_normal``: numpy's bits and states); the
   load class, the payload, the trailer's mass properties, the static axle loads and the axle
   stiffness, friction and speed;
2. :func:`finish` (compiled; on numba's threads at the step kernel's batch sizes, rows being
   independent): the rear loads' critical-speed search (the compiled search of
   :func:`~trailer_env.physics.linear.critical_speed`; a search that needs its Python path is
   left to the caller, then finished), the sway-speed rule, the road stage, the initial state,
   gust, braking and sensor bias, the plant vector, the arrays of the step kernel and the first
   observation (:func:`~trailer_env.envs.kernels.observe_row`).

Every quantity comes from the function the Python reset calls for it, compiled here: the draw's
stages (:func:`~trailer_env.envs.episode.payload_draw`, ``friction``, ``sway_speed``,
``bend_limit``, ``events``, the road stage), the physics of the loaded combination
(:mod:`trailer_env.physics.loading`, :func:`~trailer_env.physics.params.model_axle_loads`,
:func:`~trailer_env.physics.plant_params.pack_plant`,
:func:`~trailer_env.physics.steady.articulation_coefficient`) and the episode's start
(:func:`~trailer_env.envs.kernels.start_state`, :func:`~trailer_env.envs.kernels.start_row`).
Their squares are libm's ``pow`` and their ``sin`` and ``atan`` libm's, compiled or not
(:mod:`trailer_env.physics.mathfn`), so the compiled reset needs no check of the machine it
runs on: it is used wherever numba is.  The kernels read the constant vector of
:mod:`trailer_env.envs.compiled.constants` and write one record row per sub-env
(:class:`~trailer_env.envs.record.Rec`), from which the episode records and the vehicles are
built when first read.  ``tests/envs/test_compiled_reset.py`` compares whole episodes, records
and vehicles with the Python reset (``core._compiled_reset = False``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from trailer_env.envs import episode as v1draw
from trailer_env.envs import record as records
from trailer_env.envs.compiled.constants import K
from trailer_env.envs.episode import bend_limit, choice, events, friction, payload_draw, sway_speed, uniform
from trailer_env.envs.kernels import (
    OBSERVED_RESULTS,
    Arrays,
    observe_row,
    start_row,
    start_state,
    work_buffer,
)
from trailer_env.envs.record import N_AFTER_ROAD, N_BEFORE_ROAD, REAR, Rec
from trailer_env.physics import _eigscan, loading
from trailer_env.physics import truck as trk
from trailer_env.physics._jitable import HAVE_NUMBA
from trailer_env.physics._linjit import fill_coefficients, lazy_njit
from trailer_env.physics.linear import _STABILITY_TOL, OSCILLATORY_IMAG
from trailer_env.physics.mathfn import pow2
from trailer_env.physics.params import VehicleParams, first_bad_axle, model_axle_loads
from trailer_env.physics.plant_params import pack_plant, plant_vector
from trailer_env.physics.steady import articulation_coefficient

if TYPE_CHECKING:
    from trailer_env.envs.core import BatchCore


def available() -> bool:
    """Whether the compiled reset can run here: numba is installed (no other condition)."""
    return HAVE_NUMBA


def _draws_py(gens, idx, c, load_probs, mu_probs, mu_classes, rec, seeds, noise):  # pragma: no cover
    """Every generator draw of the resets of the sub-envs ``idx`` (the draw's uniforms and road
    seed, then the first observation's sensor noise into ``noise``) and steps 1-3 of the draw,
    into their rows of ``rec`` and ``seeds``.  Returns how many loads fail a check."""
    n_invalid = 0
    u = np.empty(N_BEFORE_ROAD)
    for j in range(idx.size):
        i = idx[j]
        g = gens[i]
        row = rec[i]
        for q in range(u.size):
            u[q] = g.random()
        seeds[i] = g.integers(0, 9223372036854775807)  # rng.integers(2**63 - 1)
        for q in range(N_AFTER_ROAD):
            row[Rec.W + q] = g.random()
        # 1. load (episode._payload, truck.loaded_vehicle)
        cls = choice(u[0], load_probs)
        mass, cg, length = payload_draw(
            cls, u[1], u[2], u[3], c[K.LIGHT_MAX], c[K.MAX_PAYLOAD], c[K.NCG_LO], c[K.NCG_HI],
            c[K.REAR_LO], c[K.REAR_HI], c[K.RCG_LO], c[K.RCG_HI], c[K.DECK_FRONT], c[K.DECK_REAR],
            c[K.DECK_LEN],
        )  # fmt: skip
        fault = loading.payload_fault(
            mass, cg, length, c[K.MAX_PAYLOAD], c[K.DECK_FRONT], c[K.DECK_REAR], c[K.DECK_LEN]
        )
        m2, e, I2 = loading.slab_mass_properties(
            c[K.TARE_MASS], c[K.TARE_CG], c[K.TARE_I], c[K.WIDTH], mass, cg, length
        )
        bad = fault != 0 or c[K.TR_MASS] + m2 > c[K.MAX_GCW]  # the Python path raises the error
        front, drive, rear = loading.truck_axle_loads(
            c[K.TR_MASS], c[K.TR_WB], c[K.TR_A], c[K.TR_B], c[K.LEAD], c[K.TRAILER_WB], m2, e
        )
        row[Rec.CLS], row[Rec.MASS], row[Rec.CG], row[Rec.LEN] = cls, mass, cg, length
        row[Rec.M2], row[Rec.E], row[Rec.I2], row[Rec.H] = m2, e, I2, c[K.TRAILER_WB] - e
        ky1, fz0, ky2 = c[K.P_KY1], c[K.FZ0], c[K.P_KY2]
        row[Rec.CF] = loading.axle_stiffness(ky1, fz0, ky2, c[K.N_STEER], front)
        row[Rec.CR] = loading.axle_stiffness(ky1, fz0, ky2, c[K.N_DRIVE], drive)
        row[Rec.CT] = loading.axle_stiffness(ky1, fz0, ky2, c[K.N_TRAILER], rear)
        row[Rec.INVALID] = 1.0 if bad else 0.0
        n_invalid += 1 if bad else 0
        # 2. friction, 3. speed
        mu_k = choice(u[4], mu_probs)
        row[Rec.MU_K] = mu_k
        row[Rec.MU] = friction(mu_classes[mu_k], c[K.MU_JITTER], u[5])
        row[Rec.SPEED] = uniform(u[6], c[K.SPEED_LO], c[K.SPEED_HI])
        row[Rec.FACTOR] = uniform(u[7], c[K.SF_LO], c[K.SF_HI])
        row[Rec.CRIT], row[Rec.MODE], row[Rec.CRIT_GIVEN] = np.nan, 0.0, 0.0
        if c[K.NOISY] != 0.0:  # _draw_noise: after the draw's uniforms, from the same generator
            noise[i, 0] = g.standard_normal() * c[K.NOISE_A]
            noise[i, 1] = g.standard_normal() * c[K.NOISE_R]
    return n_invalid


def _make_finish(loop):  # pragma: no cover - compiled by numba
    """:func:`_finish_py` over ``loop`` (``range``, or ``numba.prange``: the threaded variant, a
    distinct function so that numba's cache keeps the two apart), calling the compiled row
    function :data:`_FINISH_ROW` (compiled once for both, so that the threaded loop stays
    small).  The row is a module global, not a closure variable: numba keys a cached closure by
    the pickle of its cells, and a dispatcher's pickle holds a per-process id, so a dispatcher
    in a cell would make every process compile the loop again."""

    def _finish_py(
        idx, c, rec, seeds, speeds, bad_load, obs_slots,
        lin, nl, act, prev_a, prev_art, t, ay, ax, gust, brake, drv, brk, bias, psi_q, P, Kg, Ad,
        Bd, Arow, Brow, speed0, hist, hist_len, noise, cc, prev_t, at, lo, hi, obs, res,
    ):  # fmt: skip
        """Steps 3 (the rear loads' critical speed and the sway-speed rule) to 8 of the draw, the
        plant and the first observation of the sub-envs ``idx`` (``reset_v1``, ``init_plant``,
        ``observe``); rows are independent.

        The critical speed is :func:`~trailer_env.physics.linear.critical_speed`'s compiled
        search on the grid ``speeds``; a row whose search needs the Python path (its
        ``FALLBACK``) gets ``Rec.CRIT_GIVEN = -1`` and is left for the caller, who gives the
        speed (``CRIT_GIVEN = 1``) and calls again.  Returns the number of rows left so, plus
        1000 times the number whose static axle loads are not positive (the Python path raises
        the error; ``bad_load`` set)."""
        k = Arrays(
            lin, nl, act, prev_a, prev_art, t, ay, ax, gust, brake, drv, brk, bias, psi_q, P, Kg, Ad,
            Bd, Arow, Brow, speed0, hist, hist_len, noise, cc, prev_t, at, lo, hi, obs, res,
        )  # fmt: skip
        n_bad = 0
        for j in loop(idx.size):
            i = idx[j]
            n_bad += _FINISH_ROW(k, c, rec[i], i, seeds[i], speeds, bad_load, obs_slots)
        return n_bad

    return _finish_py


def _finish_row(k, c, row, i, seed, speeds, bad_load, obs_slots):  # pragma: no cover - numba
    """Row ``i`` of :func:`_finish_py`: 0, 1 (left to Python) or 1000 (a bad axle load)."""
    Kg = k.K
    m1, I1, a, b, d = c[K.TR_MASS], c[K.TR_I], c[K.TR_A], c[K.TR_B], c[K.D]
    m2, e, I2, h = row[Rec.M2], row[Rec.E], row[Rec.I2], row[Rec.H]
    cf, cr, ct = row[Rec.CF], row[Rec.CR], row[Rec.CT]
    coef = np.empty(12)
    fill_coefficients(coef, a, b, d, e, h, cf, cr, ct, m1, m2, I1, I2)
    mu = row[Rec.MU]
    speed = row[Rec.SPEED]
    cls = int(row[Rec.CLS])
    if cls == REAR and row[Rec.CRIT_GIVEN] == 0.0:  # linear.critical_speed, compiled
        status, u_c, _, im = _eigscan._critical_py(
            coef, speeds, _STABILITY_TOL, _eigscan.MARGIN, _eigscan.BRENT_XTOL, _eigscan._RTOL,
            _eigscan.BRENT_MAXITER,
        )  # fmt: skip
        if status == _eigscan.FALLBACK:
            row[Rec.CRIT_GIVEN] = -1.0
            return 1
        if status == _eigscan.FOUND:
            row[Rec.CRIT], row[Rec.MODE] = u_c, 1.0 if abs(im) > OSCILLATORY_IMAG else 2.0
    crit = row[Rec.CRIT]
    if cls == REAR and crit == crit and row[Rec.MODE] == 1.0:
        speed = sway_speed(crit, row[Rec.FACTOR], c[K.SPEED_HI])
    row[Rec.SPEED] = speed
    # 4. road (episode._road_stage_py, the Python draw's compiled stage)
    kmax = bend_limit(c[K.KAPPA_MAX], c[K.LAF], mu, speed)
    l_rear = d + e + h
    road, sharpest, offtrack, flattened, entry, psi_ref = v1draw._road_stage_py(
        seed, c[K.ROAD_LEN], c[K.DS], kmax, coef, l_rear, pow2(l_rear), speed, mu, c[K.LIMIT]
    )
    for q in range(int(c[K.N_GRID])):
        Kg[i, q] = road[q]
    row[Rec.SHARPEST], row[Rec.OFFTRACK], row[Rec.FLATTENED] = sharpest, offtrack, flattened
    # 5.-8. initial state, gust, braking, sensor bias
    (ey0, epsi0, psi0, gust_on, g_start, g_dur, g_force, brake_on, in_bend, start, duration,
     pf, pd, pt, lock, bias) = events(
        row[Rec.W :], c[K.EY_LO], c[K.EY_HI], c[K.EPSI_LO], c[K.EPSI_HI], c[K.PSI_LO], c[K.PSI_HI],
        c[K.GUST_P], c[K.EW_LO], c[K.EW_HI], c[K.GD_LO], c[K.GD_HI], c[K.GUST_F], c[K.BRAKE_P],
        c[K.BEND_P], c[K.BD_LO], c[K.BD_HI], c[K.BDEM_LO], c[K.BDEM_HI], c[K.LOCK_P],
        c[K.TRAILER_SHARE], c[K.BIAS0], c[K.BIAS_MAX], entry,
    )  # fmt: skip
    row[Rec.EY0], row[Rec.EPSI0], row[Rec.PSI0] = ey0, epsi0, psi0
    row[Rec.GUST_ON], row[Rec.GUST_START], row[Rec.GUST_DUR] = gust_on, g_start, g_dur
    row[Rec.GUST_FORCE], row[Rec.BRAKE_ON], row[Rec.BRAKE_START] = g_force, brake_on, start
    row[Rec.BRAKE_DUR], row[Rec.P_FRONT], row[Rec.P_DRIVE], row[Rec.P_TRAILER] = duration, pf, pd, pt
    row[Rec.LOCK], row[Rec.IN_BEND], row[Rec.BIAS] = lock, in_bend, bias
    # the arrays (reset.reset_v1, reset.init_plant)
    if gust_on:
        k.gust[i, 0], k.gust[i, 1], k.gust[i, 2] = g_start, g_dur, g_force
    else:
        k.gust[i, 0], k.gust[i, 1], k.gust[i, 2] = 0.0, 1.0, 0.0
    k.brake[i, :] = 0.0
    if brake_on:
        k.drv[i, 0], k.drv[i, 1], k.drv[i, 2], k.drv[i, 3], k.drv[i, 4] = start, duration, pf, pd, pt
    else:
        k.drv[i, :] = 0.0
    k.bias[i] = bias
    k.psi_q[i] = articulation_coefficient(psi_ref, c[K.REF_SPEED], c[K.REF_KAPPA], c[K.L_EFF])
    # plant_vector: VehicleParams.axle_loads, its check, then the packed vector
    fzf, fzr, fzt = model_axle_loads(m1, a, b, d, m2, e, h)
    bad = 0
    if first_bad_axle(fzf, fzr, fzt, m2) >= 0:
        bad_load[i] = True
        bad = 1000
    pack_plant(
        k.P[i], m1, I1, a, b, d, m2, I2, e, h, cf, cr, ct, fzf, fzr, fzt, mu, c[K.XW],
        c[K.STEER_MAX], c[K.STEER_RATE], c[K.STEER_TAU],
    )  # fmt: skip
    start_state(k.nl[i], ey0, epsi0, psi0, speed)
    start_row(k, i, speed, obs_slots)
    # the first observation (its sensor noise was drawn with the episode's draws)
    k.prev_art[i] = observe_row(k, i, work_buffer(k.obs.shape[1]))
    return bad


draws = lazy_njit(_draws_py)
_COMPILED: dict[Any, Any] = {}  #: the serial (False) and threaded (True) loops of the finish
_FINISH_ROW: Any = None  #: :func:`_finish_row` compiled (numba's dispatcher), set on first use


def finish(threaded: bool, *args: Any) -> int:
    """The finish of :func:`_make_finish` compiled, on numba's threads (``threaded``) or
    serial: the same bits."""
    global _FINISH_ROW
    fn = _COMPILED.get(threaded)
    if fn is None:
        import numba

        if _FINISH_ROW is None:
            _FINISH_ROW = numba.njit(cache=True)(_finish_row)
        body = _make_finish(numba.prange if threaded else range)
        fn = _COMPILED[threaded] = numba.njit(cache=True, parallel=threaded)(body)
    return int(fn(*args))


def reset_compiled(core: BatchCore, idx: np.ndarray, gens: Any) -> None:
    """The compiled v1 reset of envs ``idx`` (int64) with the generators ``gens`` (a numba typed
    list of ``core.rngs``); a load or a vehicle that fails a check raises the Python reset's
    error."""
    assert core.truck is not None
    rec, probs = core._rec, core._probs
    if draws(gens, idx, core._kc, probs[0], probs[1], probs[2], rec, core._seeds, core._noise_buf):
        for i in idx[rec[idx, Rec.INVALID] != 0.0].tolist():
            trk.loaded_vehicle(core.truck, payload(core, i))  # raises the check's error
        raise AssertionError("a load the compiled check rejects passed loaded_vehicle")
    threaded = core._threaded_reset and idx.size > 1
    args = (core._kc, rec, core._seeds, core._crit_speeds, core._bad_load, OBSERVED_RESULTS, *core._args)
    status = finish(threaded, idx, *args)
    bad_load = status >= 1000
    if status % 1000:  # rear loads whose critical-speed search needs the Python path
        left = idx[rec[idx, Rec.CRIT_GIVEN] < 0.0]
        for i in left.tolist():
            cs = v1draw.critical_speed(vehicle(core, i), u_max=core._u_max)
            rec[i, Rec.CRIT] = np.nan if cs.speed is None else cs.speed
            rec[i, Rec.MODE] = records.MODES.index(cs.mode)
            rec[i, Rec.CRIT_GIVEN] = 1.0
        bad_load = finish(False, left, *args) >= 1000 or bad_load
    if bad_load:
        for i in np.nonzero(core._bad_load)[0].tolist():
            core._bad_load[i] = False
            plant_vector(vehicle(core, i), core.plant_cfg, float(rec[i, Rec.MU]))  # raises
        raise AssertionError("a vehicle the compiled check rejects passed plant_vector")
    ids = idx.tolist()
    core.episode.defer(ids)
    core.params.defer(ids)
    arrays = core.episode_arrays
    if len(ids) > 8:
        for key, col in EPISODE_ARRAYS.items():
            arrays[key][idx] = rec[idx, col]
    else:  # a few resets: element by element costs less than fancy indexing
        for i in ids:
            row = rec[i]
            for key, col in EPISODE_ARRAYS.items():
                arrays[key][i] = row[col]


#: the vector env's per-episode arrays (``BatchCore.episode_arrays``) and their record columns
EPISODE_ARRAYS = {
    "speed": Rec.SPEED,
    "mu": Rec.MU,
    "payload_mass": Rec.MASS,
    "trailer_mass": Rec.M2,
    "trailer_e": Rec.E,
}


def record(core: Any, i: int) -> dict[str, Any]:
    """Sub-env ``i``'s episode record (``info["episode_draw"]``) from its record row."""
    return records.record(core._rec[i])


def columns(core: Any, idx: np.ndarray) -> dict[str, Any]:
    """The records of sub-envs ``idx`` key by key (:func:`trailer_env.envs.record.columns`)."""
    return records.columns(core._rec[idx])


def payload(core: Any, i: int) -> trk.Payload:
    """Sub-env ``i``'s payload from its record row."""
    r = core._rec[i]
    return trk.Payload(float(r[Rec.MASS]), float(r[Rec.CG]), float(r[Rec.LEN]))


def vehicle(core: Any, i: int) -> VehicleParams:
    """Sub-env ``i``'s :class:`~trailer_env.physics.params.VehicleParams` (validated), the
    object :func:`~trailer_env.physics.truck.loaded_vehicle` builds, from its record row."""
    r = core._rec[i].tolist()
    return trk.combination(core.truck, r[Rec.M2], r[Rec.E], r[Rec.I2], r[Rec.CF], r[Rec.CR], r[Rec.CT])
