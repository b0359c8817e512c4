"""The layout and the records of the compiled v1 reset (:mod:`trailer_env.envs._reset_kernels`).

The compiled reset reads one constant vector per configuration (:class:`K`, packed by
:func:`constants`) and writes one record row per sub-env (:class:`Rec`).  The episode record
(``info["episode_draw"]``: :func:`record`, :func:`columns`) and the vehicle's
:class:`~trailer_env.physics.params.VehicleParams` (:func:`vehicle`) are built from the record
row when first read, with the values, keys and types of the Python reset
(:func:`trailer_env.envs.reset.reset_v1`).
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any

import numpy as np

from trailer_env.envs import episode as v1draw
from trailer_env.physics import truck as trk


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
    SPEED = 13  #: the uniform speed draw, then (the compiled finish) the episode's speed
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
    CRIT_GIVEN = 37  #: 0: the compiled finish searches the critical speed; 1: given; -1: left to Python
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
