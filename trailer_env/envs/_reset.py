"""The v1 resets of many sub-envs in two compiled calls, with the bits of the Python reset.

:meth:`BatchCore._reset_v1 <trailer_env.envs.core.BatchCore._reset_v1>` (the draw of
:func:`trailer_env.envs.episode.draw_episode`, the loaded vehicle, the plant vector and the
initial state) costs about 0.15 ms of Python per episode, most of a vector-env step with random
actions at N = 4096.  For resets without options, :meth:`BatchCore.reset_many
<trailer_env.envs.core.BatchCore.reset_many>` runs the same computation for every sub-env that
finished, in this order:

1. :func:`draws` (compiled, serial): each sub-env's 24 uniforms and road seed, then the first
   observation's sensor noise, from its own ``numpy.random.Generator`` (numba's
   ``Generator.random``, ``integers`` and ``standard_normal``: numpy's bits and states); the
   load class, the payload, the trailer's mass properties, the static axle loads and the tyre
   law's axle stiffness (:mod:`trailer_env.physics.truck`), friction and speed;
2. :func:`finish` (compiled; on numba's threads at the step kernel's batch sizes, rows being
   independent): the rear loads' critical-speed search (the compiled search of
   :func:`~trailer_env.physics.linear.critical_speed`; a search that needs its Python path is
   left to the caller, then finished), the sway-speed rule, the road stage of the Python draw
   (the same compiled function), the initial state, gust, braking and sensor bias, the plant
   vector, the arrays of the step kernel and the first observation
   (:func:`~trailer_env.envs.kernels.observe_row`).

The episode record (``info["episode_draw"]``) and the vehicle's
:class:`~trailer_env.physics.params.VehicleParams` are built from the record row :class:`Rec`
when first read.  Every expression is the Python one, in its order.  Two places need care:

* Python's ``x**2`` is C's ``pow(x, 2.0)``, which differs from numba's ``x * x`` in the last
  bit for about one value in 1200: the squares here are ``x ** two`` with ``two`` read from the
  constant vector, which numba compiles to the same libm ``pow`` call;
* the tyre law's ``sin`` and ``arctan`` are numpy's loops in Python and libm's here: the same
  bits where numpy's loops call libm, not where numpy has SIMD routines of its own.

:func:`agrees` checks these primitives (generator draws and states, ``pow``, the tyre law) once
per process against numpy and Python, and the reset falls back to the Python path where they
differ.  ``tests/envs/test_compiled_reset.py`` compares whole episodes, records and vehicles
against the Python reset.
"""

from __future__ import annotations

import math
import warnings
from enum import IntEnum
from typing import Any

import numpy as np

from trailer_env.envs import episode as v1draw
from trailer_env.envs._noise import typed_list
from trailer_env.envs.kernels import Arrays, observe_row, work_buffer
from trailer_env.envs.layout import Nl
from trailer_env.physics import _eigscan
from trailer_env.physics import truck as trk
from trailer_env.physics._jitable import HAVE_NUMBA
from trailer_env.physics._linjit import lazy_njit
from trailer_env.physics.brakes import LOCK_PRESSURE
from trailer_env.physics.linear import _STABILITY_TOL, OSCILLATORY_IMAG
from trailer_env.physics.nonlinear import PIdx
from trailer_env.physics.params import G
from trailer_env.physics.steady import steady_turn_compiled  # noqa: F401 - compiled callee

_CHECKED: list[bool] = []  #: the once-per-process check's verdict


class K(IntEnum):
    """Slots of the constant vector of :func:`constants` (one per configuration)."""

    TWO = 0  #: 2.0, read at run time so that ``x ** two`` stays a libm ``pow`` call
    LIGHT_MAX = 1
    MAX_PAYLOAD = 2
    NCG_LO = 3
    NCG_HI = 4
    REAR_LO = 5
    REAR_HI = 6
    RCG_LO = 7
    RCG_HI = 8
    DECK_FRONT = 9
    DECK_REAR = 10
    DECK_LEN = 11
    MIN_LEN = 12
    TARE_MASS = 13
    TARE_CG = 14
    TARE_I = 15
    WIDTH = 16
    TRAILER_WB = 17
    TR_MASS = 18
    TR_WB = 19
    TR_A = 20
    TR_B = 21
    LEAD = 22
    TR_I = 23
    D = 24
    MAX_GCW = 25
    P_KY1 = 26
    FZ0 = 27
    P_KY2 = 28
    N_STEER = 29
    N_DRIVE = 30
    N_TRAILER = 31
    MU_JITTER = 32
    SPEED_LO = 33
    SPEED_HI = 34
    SF_LO = 35
    SF_HI = 36
    KAPPA_MAX = 37
    LAF = 38
    LIMIT = 39
    ROAD_LEN = 40
    DS = 41
    EY_LO = 42
    EY_HI = 43
    EPSI_LO = 44
    EPSI_HI = 45
    PSI_LO = 46
    PSI_HI = 47
    GUST_P = 48
    EW_LO = 49
    EW_HI = 50
    GD_LO = 51
    GD_HI = 52
    GUST_F = 53
    BRAKE_P = 54
    BEND_P = 55
    BD_LO = 56
    BD_HI = 57
    BDEM_LO = 58
    BDEM_HI = 59
    LOCK_P = 60
    TRAILER_SHARE = 61
    BIAS0 = 62
    BIAS_MAX = 63
    L_EFF = 64
    XW = 65
    STEER_MAX = 66
    STEER_RATE = 67
    STEER_TAU = 68
    NOISE_A = 69
    NOISE_R = 70
    NOISY = 71
    N_GRID = 72
    REF_SPEED = 73
    REF_KAPPA = 74


N_K = len(K)


class Rec(IntEnum):
    """Columns of a sub-env's record row: its last compiled draw."""

    CLS = 0  #: load class (index of ``LOAD_CLASSES``)
    MASS = 1  #: payload [kg]
    CG = 2  #: payload cg [m behind the kingpin]
    LEN = 3  #: payload extent [m]
    M2 = 4
    E = 5
    I2 = 6
    H = 7
    CF = 8
    CR = 9
    CT = 10
    MU_K = 11  #: friction class (index of ``MU_CLASS_NAMES``)
    MU = 12
    SPEED = 13  #: the uniform speed draw, then (:func:`finish`) the episode's speed
    FACTOR = 14  #: the sway-speed factor
    INVALID = 15  #: 1: the load or the vehicle fails a check (the Python path raises its error)
    CRIT = 16  #: critical speed [m/s] of a rear load (NaN: none, or not a rear load)
    MODE = 17  #: 0 none, 1 oscillatory, 2 divergent
    SHARPEST = 18
    OFFTRACK = 19
    FLATTENED = 20
    EY0 = 21
    EPSI0 = 22
    PSI0 = 23
    GUST_ON = 24
    GUST_START = 25
    GUST_DUR = 26
    GUST_FORCE = 27
    BRAKE_ON = 28
    BRAKE_START = 29
    BRAKE_DUR = 30
    P_FRONT = 31
    P_DRIVE = 32
    P_TRAILER = 33
    LOCK = 34  #: the group locked: 0 none, 1 drive, 2 trailer
    IN_BEND = 35
    BIAS = 36
    CRIT_GIVEN = 37  #: 0: :func:`finish` searches the critical speed; 1: given; -1: left to Python
    W = 38  #: the 15 uniforms drawn after the road seed, W .. W + 14


N_REC = int(Rec.W) + v1draw._N_AFTER_ROAD
MODES = (None, "oscillatory", "divergent")  #: codes of ``Rec.MODE``
_LOCKS = (None, "drive", "trailer")
#: the names of ``MODES`` and ``_LOCKS`` in the episode record ("none" for ``None``)
_MODE_NAMES = tuple(v1draw.NONE if m is None else m for m in MODES)
_LOCK_NAMES = tuple(v1draw.NONE if m is None else m for m in _LOCKS)
REAR = v1draw.LOAD_CLASSES.index("rear")
#: the vector env's per-episode arrays (``BatchCore.episode_arrays``) and their record columns
EPISODE_ARRAYS = {
    "speed": Rec.SPEED,
    "mu": Rec.MU,
    "payload_mass": Rec.MASS,
    "trailer_mass": Rec.M2,
    "trailer_e": Rec.E,
}


def constants(core: Any) -> np.ndarray:
    """The constant vector :class:`K` of a :class:`~trailer_env.envs.core.BatchCore`."""
    cfg, truck = core.cfg, core.truck
    tr, t, ty = truck.tractor, truck.trailer, truck.tyre
    pc = core.plant_cfg
    v = {
        K.TWO: 2.0,
        K.LIGHT_MAX: cfg.light_payload_max,
        K.MAX_PAYLOAD: t.max_payload,
        K.NCG_LO: cfg.normal_cg_range[0],
        K.NCG_HI: cfg.normal_cg_range[1],
        K.REAR_LO: cfg.rear_payload_range[0],
        K.REAR_HI: cfg.rear_payload_range[1],
        K.RCG_LO: cfg.rear_cg_range[0],
        K.RCG_HI: cfg.rear_cg_range[1],
        K.DECK_FRONT: t.deck_front,
        K.DECK_REAR: t.deck_rear,
        K.DECK_LEN: t.deck_length,
        K.MIN_LEN: v1draw.MIN_PAYLOAD_LENGTH,
        K.TARE_MASS: t.tare_mass,
        K.TARE_CG: t.tare_cg,
        K.TARE_I: t.tare_inertia,
        K.WIDTH: t.width,
        K.TRAILER_WB: t.wheelbase,
        K.TR_MASS: tr.mass,
        K.TR_WB: tr.wheelbase,
        K.TR_A: tr.a,
        K.TR_B: tr.b,
        K.LEAD: tr.fifth_wheel_lead,
        K.TR_I: tr.yaw_inertia,
        K.D: tr.b - tr.fifth_wheel_lead,
        K.MAX_GCW: truck.max_gcw * (1 + 1e-9),
        K.P_KY1: ty.p_ky1,
        K.FZ0: ty.fz0,
        K.P_KY2: ty.p_ky2,
        K.N_STEER: tr.tyres[0],
        K.N_DRIVE: tr.tyres[1],
        K.N_TRAILER: t.tyres,
        K.MU_JITTER: cfg.mu_jitter,
        K.SPEED_LO: cfg.speed_range[0],
        K.SPEED_HI: cfg.speed_range[1],
        K.SF_LO: cfg.sway_speed_factor_range[0],
        K.SF_HI: cfg.sway_speed_factor_range[1],
        K.KAPPA_MAX: cfg.kappa_max,
        K.LAF: cfg.lateral_accel_fraction,
        K.LIMIT: cfg.lane_limit - cfg.steady_margin,
        K.ROAD_LEN: core.n_grid * cfg.road_ds,
        K.DS: cfg.road_ds,
        K.EY_LO: cfg.ey0_range[0],
        K.EY_HI: cfg.ey0_range[1],
        K.EPSI_LO: cfg.epsi0_range[0],
        K.EPSI_HI: cfg.epsi0_range[1],
        K.PSI_LO: cfg.psi0_range[0],
        K.PSI_HI: cfg.psi0_range[1],
        K.GUST_P: cfg.gust_probability,
        K.EW_LO: cfg.event_window[0],
        K.EW_HI: cfg.event_window[1],
        K.GD_LO: cfg.gust_duration_range[0],
        K.GD_HI: cfg.gust_duration_range[1],
        K.GUST_F: cfg.gust_force_max,
        K.BRAKE_P: cfg.brake_probability,
        K.BEND_P: cfg.brake_in_bend_probability,
        K.BD_LO: cfg.brake_duration_range[0],
        K.BD_HI: cfg.brake_duration_range[1],
        K.BDEM_LO: cfg.brake_demand_range[0],
        K.BDEM_HI: cfg.brake_demand_range[1],
        K.LOCK_P: cfg.lock_probability,
        K.TRAILER_SHARE: cfg.brake_trailer_share,
        K.BIAS0: cfg.articulation_bias,
        K.BIAS_MAX: cfg.articulation_bias_max,
        K.L_EFF: core.l_eff,
        K.XW: 0.5 * t.deck_length if pc.wind_cp is None else pc.wind_cp,
        K.STEER_MAX: pc.steer_max,
        K.STEER_RATE: pc.steer_rate_max,
        K.STEER_TAU: pc.steer_tau,
        K.NOISE_A: cfg.articulation_noise,
        K.NOISE_R: cfg.articulation_rate_noise,
        K.NOISY: 1.0 if core._noisy else 0.0,
        K.N_GRID: core.n_grid,
        K.REF_SPEED: v1draw.REFERENCE_TURN[0],
        K.REF_KAPPA: v1draw.REFERENCE_TURN[1],
    }
    assert set(v) == set(K)
    out = np.zeros(N_K)
    for key, val in v.items():
        out[key] = val
    return out


def _choice_c(u, probs):  # pragma: no cover - compiled by numba
    """:func:`~trailer_env.envs.episode._choice`."""
    acc = 0.0
    for k in range(probs.size):
        acc += probs[k]
        if u < acc:
            return k
    return probs.size - 1


def _stiffness_c(c, n, fz):  # pragma: no cover - compiled by numba
    """``n * TRUCK_TYRE.stiffness(fz / n)`` (:func:`trailer_env.physics.truck.axle_stiffness`)."""
    x = fz / n
    x = x if x > 0.0 or x != x else 0.0
    return n * (c[K.P_KY1] * c[K.FZ0] * np.sin(2.0 * np.arctan(x / (c[K.P_KY2] * c[K.FZ0]))))


def _draws_py(gens, idx, c, load_probs, mu_probs, mu_classes, rec, seeds, noise):  # pragma: no cover
    """Every generator draw of the resets of the sub-envs ``idx`` (the draw's 24 uniforms and
    road seed, then the first observation's sensor noise into ``noise``) and steps 1-3 of the
    draw, into their rows of ``rec`` and ``seeds``.  Returns how many loads fail a check."""
    two = c[K.TWO]
    n_invalid = 0
    for j in range(idx.size):
        i = idx[j]
        g = gens[i]
        row = rec[i]
        u = np.empty(v1draw._N_BEFORE_ROAD)
        for q in range(u.size):
            u[q] = g.random()
        seeds[i] = g.integers(0, 9223372036854775807)  # rng.integers(2**63 - 1)
        for q in range(v1draw._N_AFTER_ROAD):
            row[Rec.W + q] = g.random()
        # 1. load (episode._payload, truck.loaded_vehicle)
        cls = _choice_c(u[0], load_probs)
        if cls == 0:
            mass = 0.0
            cg = 0.5 * (c[K.DECK_FRONT] + c[K.DECK_REAR])
            length = c[K.DECK_LEN]
        else:
            if cls == 1:
                mass = u[1] * c[K.LIGHT_MAX]
                lo, hi = c[K.NCG_LO], c[K.NCG_HI]
            elif cls == 2:
                mass = u[1] * c[K.MAX_PAYLOAD]
                lo, hi = c[K.NCG_LO], c[K.NCG_HI]
            else:
                mass = c[K.REAR_LO] + (c[K.REAR_HI] - c[K.REAR_LO]) * u[1]
                lo, hi = c[K.RCG_LO], c[K.RCG_HI]
            cg = lo + (hi - lo) * u[2]
            r1, r2 = cg - c[K.DECK_FRONT], c[K.DECK_REAR] - cg
            room = 2.0 * (r2 if r2 < r1 else r1)
            length = c[K.MIN_LEN] + (room - c[K.MIN_LEN]) * u[3]
        # Payload.check and the gross-weight check: the Python path raises the error
        bad = not (np.isfinite(mass) and 0.0 <= mass <= c[K.MAX_PAYLOAD])
        bad = bad or not (np.isfinite(length) and 0.0 < length <= c[K.DECK_LEN])
        plo, phi = c[K.DECK_FRONT] + 0.5 * length, c[K.DECK_REAR] - 0.5 * length
        bad = bad or not (np.isfinite(cg) and plo - 1e-9 <= cg <= phi + 1e-9)
        mt = c[K.TARE_MASS]
        m2 = mt + mass
        e = (mt * c[K.TARE_CG] + mass * cg) / m2
        i_payload = mass * (length**two + c[K.WIDTH] ** two) / 12.0
        I2 = c[K.TARE_I] + mt * (c[K.TARE_CG] - e) ** two + i_payload + mass * (cg - e) ** two
        bad = bad or c[K.TR_MASS] + m2 > c[K.MAX_GCW]
        wb, twb, lead = c[K.TR_WB], c[K.TRAILER_WB], c[K.LEAD]
        kingpin = m2 * G * (twb - e) / twb
        front = c[K.TR_MASS] * G * c[K.TR_B] / wb + kingpin * lead / wb
        drive = c[K.TR_MASS] * G * c[K.TR_A] / wb + kingpin * (wb - lead) / wb
        rear = m2 * G * e / twb
        row[Rec.CLS], row[Rec.MASS], row[Rec.CG], row[Rec.LEN] = cls, mass, cg, length
        row[Rec.M2], row[Rec.E], row[Rec.I2], row[Rec.H] = m2, e, I2, twb - e
        row[Rec.CF] = _stiffness_c(c, c[K.N_STEER], front)
        row[Rec.CR] = _stiffness_c(c, c[K.N_DRIVE], drive)
        row[Rec.CT] = _stiffness_c(c, c[K.N_TRAILER], rear)
        row[Rec.INVALID] = 1.0 if bad else 0.0
        n_invalid += 1 if bad else 0
        # 2. friction, 3. speed
        mu_k = _choice_c(u[4], mu_probs)
        row[Rec.MU_K] = mu_k
        row[Rec.MU] = mu_classes[mu_k] * (1.0 + c[K.MU_JITTER] * (2.0 * u[5] - 1.0))
        row[Rec.SPEED] = c[K.SPEED_LO] + (c[K.SPEED_HI] - c[K.SPEED_LO]) * u[6]
        row[Rec.FACTOR] = c[K.SF_LO] + (c[K.SF_HI] - c[K.SF_LO]) * u[7]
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
        plant and the first observation of the sub-envs ``idx`` (``_reset_v1``, ``_init_plant``,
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
    nl, prev_a, prev_art, t, ay, ax = k.nl, k.prev_a, k.prev_art, k.t, k.ay, k.ax
    gust, brake, drv, brk, bias, psi_q, P, Kg = k.gust, k.brake, k.drv, k.brk, k.bias, k.psi_q, k.P, k.K
    speed0, hist_len, res = k.speed0, k.hist_len, k.res
    two = c[K.TWO]
    n_grid = int(c[K.N_GRID])
    bad = 0
    work = work_buffer(k.obs.shape[1])
    coef = np.empty(12)
    cls = int(row[Rec.CLS])
    m1, I1, a, b, d = c[K.TR_MASS], c[K.TR_I], c[K.TR_A], c[K.TR_B], c[K.D]
    m2, e, I2, h = row[Rec.M2], row[Rec.E], row[Rec.I2], row[Rec.H]
    cf, cr, ct = row[Rec.CF], row[Rec.CR], row[Rec.CT]
    coef[0], coef[1], coef[2], coef[3], coef[4], coef[5] = a, b, d, e + h, cf, cr
    coef[6], coef[7], coef[8], coef[9], coef[10], coef[11] = ct, m1, m2, e, I1, I2
    mu = row[Rec.MU]
    speed = row[Rec.SPEED]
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
        x = crit * row[Rec.FACTOR]
        speed = c[K.SPEED_HI] if c[K.SPEED_HI] < x else x
    row[Rec.SPEED] = speed
    # 4. road (episode._road_stage_py, the Python draw's compiled stage)
    x = c[K.LAF] * mu * G / speed**two
    kmax = x if x < c[K.KAPPA_MAX] else c[K.KAPPA_MAX]
    l_rear = d + e + h
    road, sharpest, offtrack, flattened, entry, psi_ref = v1draw._road_stage_py(
        seed, c[K.ROAD_LEN], c[K.DS], kmax, coef, l_rear, l_rear**two, speed, mu, c[K.LIMIT]
    )
    for q in range(n_grid):
        Kg[i, q] = road[q]
    row[Rec.SHARPEST], row[Rec.OFFTRACK], row[Rec.FLATTENED] = sharpest, offtrack, flattened
    # 5.-8. initial state, gust, braking, sensor bias
    w = row[Rec.W :]
    ey0 = c[K.EY_LO] + (c[K.EY_HI] - c[K.EY_LO]) * w[0]
    epsi0 = c[K.EPSI_LO] + (c[K.EPSI_HI] - c[K.EPSI_LO]) * w[1]
    psi0 = c[K.PSI_LO] + (c[K.PSI_HI] - c[K.PSI_LO]) * w[2]
    gust_on = w[3] < c[K.GUST_P]
    g_start = c[K.EW_LO] + (c[K.EW_HI] - c[K.EW_LO]) * w[4]
    g_dur = c[K.GD_LO] + (c[K.GD_HI] - c[K.GD_LO]) * w[5]
    g_force = (2.0 * w[6] - 1.0) * c[K.GUST_F]
    brake_on = w[7] < c[K.BRAKE_P]
    in_bend = w[8] < c[K.BEND_P]
    start = c[K.EW_LO] + (c[K.EW_HI] - c[K.EW_LO]) * w[9]
    duration = c[K.BD_LO] + (c[K.BD_HI] - c[K.BD_LO]) * w[10]
    base = c[K.BDEM_LO] + (c[K.BDEM_HI] - c[K.BDEM_LO]) * w[11]
    lock = w[12] < c[K.LOCK_P]
    lock_k = 2 if w[13] < c[K.TRAILER_SHARE] else 1
    if in_bend and entry >= 0.0:
        x = c[K.EW_LO] if c[K.EW_LO] > entry else entry
        start = c[K.EW_HI] if c[K.EW_HI] < x else x
    else:
        in_bend = False
    pf, pd, pt = base, base, base
    if lock:
        if lock_k == 1:
            pd = LOCK_PRESSURE
        else:
            pt = LOCK_PRESSURE
    row[Rec.EY0], row[Rec.EPSI0], row[Rec.PSI0] = ey0, epsi0, psi0
    row[Rec.GUST_ON], row[Rec.GUST_START], row[Rec.GUST_DUR] = gust_on, g_start, g_dur
    row[Rec.GUST_FORCE], row[Rec.BRAKE_ON], row[Rec.BRAKE_START] = g_force, brake_on, start
    row[Rec.BRAKE_DUR], row[Rec.P_FRONT], row[Rec.P_DRIVE], row[Rec.P_TRAILER] = duration, pf, pd, pt
    row[Rec.LOCK] = lock_k if lock else 0
    row[Rec.IN_BEND] = in_bend
    row[Rec.BIAS] = c[K.BIAS0] + c[K.BIAS_MAX] * (2.0 * w[14] - 1.0)
    # the arrays (_reset_v1, _init_plant)
    if gust_on:
        gust[i, 0], gust[i, 1], gust[i, 2] = g_start, g_dur, g_force
    else:
        gust[i, 0], gust[i, 1], gust[i, 2] = 0.0, 1.0, 0.0
    brake[i, :] = 0.0
    if brake_on:
        drv[i, 0], drv[i, 1], drv[i, 2], drv[i, 3], drv[i, 4] = start, duration, pf, pd, pt
    else:
        drv[i, :] = 0.0
    bias[i] = row[Rec.BIAS]
    psi_q[i] = (psi_ref / c[K.REF_KAPPA] + c[K.L_EFF]) / (c[K.REF_SPEED] * c[K.REF_SPEED])
    # plant_vector: VehicleParams.axle_loads, then the packed vector
    L = a + b
    fk = m2 * G * h / (e + h)
    fzf = (m1 * G * b + fk * (b - d)) / L
    fzr = (m1 * G * a + fk * (a + d)) / L
    fzt = m2 * G * e / (e + h)
    if not (fzf > 0 and fzr > 0 and (fzt > 0 or m2 == 0)):
        bad_load[i] = True
        bad = 1000
    p = P[i]
    p[:] = 0.0
    p[PIdx.M1], p[PIdx.I1], p[PIdx.A], p[PIdx.B], p[PIdx.D] = m1, I1, a, b, d
    p[PIdx.M2], p[PIdx.I2], p[PIdx.E], p[PIdx.H] = m2, I2, e, h
    p[PIdx.CF], p[PIdx.CR], p[PIdx.CT] = cf, cr, ct
    p[PIdx.FZF] = 0.0 if 0.0 > fzf else fzf
    p[PIdx.FZR] = 0.0 if 0.0 > fzr else fzr
    p[PIdx.FZT] = 0.0 if 0.0 > fzt else fzt
    p[PIdx.MU], p[PIdx.XW] = mu, c[K.XW]
    p[PIdx.STEER_MAX], p[PIdx.STEER_RATE], p[PIdx.STEER_TAU] = (
        c[K.STEER_MAX],
        c[K.STEER_RATE],
        c[K.STEER_TAU],
    )
    z = nl[i]
    z[:] = 0.0
    z[Nl.Y], z[Nl.THETA1], z[Nl.PSI], z[Nl.U] = ey0, epsi0, psi0, speed
    z[Nl.EY], z[Nl.EPSI] = ey0, epsi0
    speed0[i] = speed
    t[i] = 0
    prev_a[i, :] = 0.0
    ay[i] = 0.0
    ax[i] = 0.0
    brk[i, :] = 0.0
    for q in range(obs_slots.size):
        res[i, obs_slots[q]] = 0.0
    hist_len[i] = 0
    # the first observation (its sensor noise was drawn with the episode's draws)
    prev_art[i] = observe_row(k, i, work)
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


if HAVE_NUMBA:  # callees of the compiled stages
    from numba.extending import register_jitable

    _choice_c = register_jitable(_choice_c)
    _stiffness_c = register_jitable(_stiffness_c)


def record(core: Any, i: int) -> dict[str, Any]:
    """Sub-env ``i``'s episode record (``info["episode_draw"]``) from its record row: the dict of
    :meth:`~trailer_env.envs.episode.EpisodeDraw.info` with the reset's ``speed``, ``mu`` and
    ``gust``, the same keys in the same order, Python numbers."""
    r = core._rec[i].tolist()
    gust_on = bool(r[Rec.GUST_ON])
    gust = (r[Rec.GUST_START], r[Rec.GUST_DUR], r[Rec.GUST_FORCE]) if gust_on else v1draw.NO_EVENT
    crit = math.inf if r[Rec.CRIT] != r[Rec.CRIT] else r[Rec.CRIT]  # inf: none
    if r[Rec.BRAKE_ON]:
        brake = {
            "brake_start": r[Rec.BRAKE_START],
            "brake_duration": r[Rec.BRAKE_DUR],
            "brake_pressure": (r[Rec.P_FRONT], r[Rec.P_DRIVE], r[Rec.P_TRAILER]),
            "lock_axle": _LOCK_NAMES[int(r[Rec.LOCK])],
            "brake_in_bend": bool(r[Rec.IN_BEND]),
        }
    else:
        brake = v1draw.brake_info(None)
    m2, speed = r[Rec.M2], r[Rec.SPEED]
    return {
        "load_class": v1draw.LOAD_CLASSES[int(r[Rec.CLS])],
        "payload_mass": r[Rec.MASS],
        "payload_cg": r[Rec.CG],
        "payload_length": r[Rec.LEN],
        "trailer_mass": m2,
        "trailer_e": r[Rec.E],
        "trailer_h": r[Rec.H],
        "trailer_I2": r[Rec.I2],
        "mu_class": v1draw.MU_CLASS_NAMES[int(r[Rec.MU_K])],
        "mu": r[Rec.MU],
        "speed": speed,
        "gust": gust,
        "gust_per_trailer_mass": gust[2] / m2 if gust_on else 0.0,
        **brake,
        "articulation_bias": r[Rec.BIAS],
        "critical_speed": crit,
        "critical_mode": _MODE_NAMES[int(r[Rec.MODE])],
        "above_critical_speed": speed > crit,  # False without one (inf)
        "sharpest_bend": r[Rec.SHARPEST],
        "steady_offtracking": r[Rec.OFFTRACK],
        "bends_flattened": int(r[Rec.FLATTENED]),
    }


def columns(core: Any, idx: np.ndarray) -> dict[str, Any]:
    """The records of sub-envs ``idx`` key by key (the values :func:`record` gives): an array
    for number keys, a list for the others."""
    r = core._rec[idx]

    def col(c: int) -> list[Any]:
        return r[:, c].tolist()

    gust_on, brake_on = r[:, Rec.GUST_ON] != 0.0, r[:, Rec.BRAKE_ON] != 0.0
    crit, speed = r[:, Rec.CRIT], r[:, Rec.SPEED]
    gusts = zip(gust_on.tolist(), col(Rec.GUST_START), col(Rec.GUST_DUR), col(Rec.GUST_FORCE), strict=True)
    brakes = list(zip(
        brake_on.tolist(), col(Rec.P_FRONT), col(Rec.P_DRIVE), col(Rec.P_TRAILER), col(Rec.LOCK),
        col(Rec.IN_BEND), strict=True,
    ))  # fmt: skip
    classes, mu_classes = v1draw.LOAD_CLASSES, v1draw.MU_CLASS_NAMES
    return {
        "load_class": [classes[int(x)] for x in col(Rec.CLS)],
        "payload_mass": r[:, Rec.MASS],
        "payload_cg": r[:, Rec.CG],
        "payload_length": r[:, Rec.LEN],
        "trailer_mass": r[:, Rec.M2],
        "trailer_e": r[:, Rec.E],
        "trailer_h": r[:, Rec.H],
        "trailer_I2": r[:, Rec.I2],
        "mu_class": [mu_classes[int(x)] for x in col(Rec.MU_K)],
        "mu": r[:, Rec.MU],
        "speed": speed,
        "gust": [(s, d, f) if on else v1draw.NO_EVENT for on, s, d, f in gusts],
        "gust_per_trailer_mass": np.where(gust_on, r[:, Rec.GUST_FORCE] / r[:, Rec.M2], 0.0),
        "brake_start": np.where(brake_on, r[:, Rec.BRAKE_START], np.inf),
        "brake_duration": np.where(brake_on, r[:, Rec.BRAKE_DUR], 0.0),
        "brake_pressure": [(f, d, t) if on else (0.0, 0.0, 0.0) for on, f, d, t, _, _ in brakes],
        "lock_axle": [_LOCK_NAMES[int(k)] if on else v1draw.NONE for on, _, _, _, k, _ in brakes],
        "brake_in_bend": [bool(b) and on for on, _, _, _, _, b in brakes],
        "articulation_bias": r[:, Rec.BIAS],
        "critical_speed": np.where(np.isnan(crit), np.inf, crit),
        "critical_mode": [_MODE_NAMES[int(x)] for x in col(Rec.MODE)],
        "above_critical_speed": (speed > crit).tolist(),  # False where there is none (NaN)
        "sharpest_bend": r[:, Rec.SHARPEST],
        "steady_offtracking": r[:, Rec.OFFTRACK],
        "bends_flattened": r[:, Rec.FLATTENED],
    }


def payload(core: Any, i: int) -> trk.Payload:
    """Sub-env ``i``'s payload from its record row."""
    r = core._rec[i]
    return trk.Payload(float(r[Rec.MASS]), float(r[Rec.CG]), float(r[Rec.LEN]))


def vehicle(core: Any, i: int) -> Any:
    """Sub-env ``i``'s :class:`~trailer_env.physics.params.VehicleParams` (validated), the
    object :func:`~trailer_env.physics.truck.loaded_vehicle` builds, from its record row."""
    truck = core.truck
    tr, t = truck.tractor, truck.trailer
    r = core._rec[i].tolist()
    from trailer_env.physics.params import VehicleParams

    return VehicleParams(
        name=truck.name, m1=tr.mass, I1=tr.yaw_inertia, a=tr.a, b=tr.b, d=tr.b - tr.fifth_wheel_lead,
        C_f=r[Rec.CF], C_r=r[Rec.CR], m2=r[Rec.M2], I2=r[Rec.I2], e=r[Rec.E], h=r[Rec.H], C_t=r[Rec.CT],
        track_width=tr.track_width, tractor_length=tr.length, trailer_length=t.deck_length,
        trailer_width=t.width,
    )  # fmt: skip


def agrees() -> bool:
    """Whether, here, numba's generator draws, its run-time ``pow`` and the compiled tyre law
    give the bits of numpy and Python (checked once per process; ``False`` without numba)."""
    if not HAVE_NUMBA:
        return False
    if not _CHECKED:
        _CHECKED.append(_check())
        if not _CHECKED[0]:
            warnings.warn(
                "the compiled reset is off on this machine: numba's generator draws, pow or tyre "
                "law differ from numpy's and Python's in the last bit here; every reset takes the "
                "Python path (the same episodes, slower); please report the CPU, numpy and numba "
                "versions",
                RuntimeWarning,
                stacklevel=3,
            )
    return _CHECKED[0]


def _check() -> bool:
    ours = [np.random.default_rng(s) for s in (0, 2**63 + 5)]
    ref = [np.random.default_rng(s) for s in (0, 2**63 + 5)]
    got = _probe(typed_list(ours), 2000)
    want = np.zeros_like(got)
    for j, g in enumerate(ref):
        for q in range(2000):
            want[j, q, 0] = g.random()
            want[j, q, 1] = float(g.integers(2**63 - 1))
            want[j, q, 2] = g.standard_normal()
    same_state = all(a.bit_generator.state == b.bit_generator.state for a, b in zip(ours, ref, strict=True))
    x = np.random.default_rng(1).uniform(-60.0, 60.0, 4000)
    fz = np.random.default_rng(2).uniform(-1e3, 2e5, 4000)
    tyre = trk.TRUCK_TYRE
    c = np.zeros(N_K)
    c[K.TWO], c[K.P_KY1], c[K.FZ0], c[K.P_KY2] = 2.0, tyre.p_ky1, tyre.fz0, tyre.p_ky2
    sq, stiff = _prims(x, fz, c)
    want_sq = np.array([v**2 for v in x.tolist()])
    want_stiff = np.array([8 * tyre.stiffness(f / 8) for f in fz.tolist()])
    return bool(
        np.array_equal(got, want) and same_state and np.array_equal(sq, want_sq)
        and np.array_equal(stiff, want_stiff)
    )  # fmt: skip


def _probe_py(gens, n):  # pragma: no cover - compiled by numba
    out = np.zeros((len(gens), n, 3))
    for j in range(len(gens)):
        g = gens[j]
        for q in range(n):
            out[j, q, 0] = g.random()
            out[j, q, 1] = float(g.integers(0, 9223372036854775807))
            out[j, q, 2] = g.standard_normal()
    return out


def _prims_py(x, fz, c):  # pragma: no cover - compiled by numba
    two = c[K.TWO]
    sq = np.empty(x.size)
    stiff = np.empty(fz.size)
    for q in range(x.size):
        sq[q] = x[q] ** two
    for q in range(fz.size):
        stiff[q] = _stiffness_c(c, 8.0, fz[q])
    return sq, stiff


_probe = lazy_njit(_probe_py)
_prims = lazy_njit(_prims_py)
