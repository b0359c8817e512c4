"""The constant vector of the compiled v1 reset (:mod:`trailer_env.envs.compiled.reset`): one
per configuration, every setting of the draw and the truck the reset reads, by name (:class:`K`).
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any

import numpy as np

from trailer_env.envs import episode as v1draw


class K(IntEnum):
    """Slots of the constant vector of :func:`constants` (one per configuration)."""

    LIGHT_MAX = 0
    MAX_PAYLOAD = 1
    NCG_LO = 2
    NCG_HI = 3
    REAR_LO = 4
    REAR_HI = 5
    RCG_LO = 6
    RCG_HI = 7
    DECK_FRONT = 8
    DECK_REAR = 9
    DECK_LEN = 10
    TARE_MASS = 11
    TARE_CG = 12
    TARE_I = 13
    WIDTH = 14
    TRAILER_WB = 15
    TR_MASS = 16
    TR_WB = 17
    TR_A = 18
    TR_B = 19
    LEAD = 20
    TR_I = 21
    D = 22
    MAX_GCW = 23
    P_KY1 = 24
    FZ0 = 25
    P_KY2 = 26
    N_STEER = 27
    N_DRIVE = 28
    N_TRAILER = 29
    MU_JITTER = 30
    SPEED_LO = 31
    SPEED_HI = 32
    SF_LO = 33
    SF_HI = 34
    KAPPA_MAX = 35
    LAF = 36
    LIMIT = 37
    ROAD_LEN = 38
    DS = 39
    EY_LO = 40
    EY_HI = 41
    EPSI_LO = 42
    EPSI_HI = 43
    PSI_LO = 44
    PSI_HI = 45
    GUST_P = 46
    EW_LO = 47
    EW_HI = 48
    GD_LO = 49
    GD_HI = 50
    GUST_F = 51
    BRAKE_P = 52
    BEND_P = 53
    BD_LO = 54
    BD_HI = 55
    BDEM_LO = 56
    BDEM_HI = 57
    LOCK_P = 58
    TRAILER_SHARE = 59
    BIAS0 = 60
    BIAS_MAX = 61
    L_EFF = 62
    XW = 63
    STEER_MAX = 64
    STEER_RATE = 65
    STEER_TAU = 66
    NOISE_A = 67
    NOISE_R = 68
    NOISY = 69
    N_GRID = 70
    REF_SPEED = 71
    REF_KAPPA = 72


N_K = len(K)


def constants(core: Any) -> np.ndarray:
    """The constant vector :class:`K` of a :class:`~trailer_env.envs.core.BatchCore`."""
    cfg, truck = core.cfg, core.truck
    tr, t, ty = truck.tractor, truck.trailer, truck.tyre
    pc = core.plant_cfg
    v = {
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
