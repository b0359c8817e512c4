"""Numpy oracle of :mod:`trailer_env.physics.sim`: the augmented derivative and RK4 step
evaluated with numpy over the whole batch (no row functions), for the bit-identity tests."""

from __future__ import annotations

import numpy as np

from trailer_env.physics.nonlinear import N_INPUT, N_PARAM, N_STATE, plant_rhs
from trailer_env.physics.sim import Z, lane_rhs


def curvature_at(K: np.ndarray, s: np.ndarray, ds: float) -> np.ndarray:
    """Curvature of each row of the grid ``K`` (N, G) at arc length ``s`` (N,), linear in between."""
    g = K.shape[-1]
    q = np.maximum(s, 0.0) / ds
    i = np.minimum(np.floor(q), g - 2.0)
    f = q - i
    ii = i.astype(np.int64)
    rows = np.arange(K.shape[0])
    return K[rows, ii] * (1.0 - f) + K[rows, ii + 1] * f


def aug_derivatives(
    Zs: np.ndarray, Uin: np.ndarray, P: np.ndarray, K: np.ndarray, ds: float, tyre: int
) -> np.ndarray:
    """Derivative of the augmented state, numpy over the batch (N, 12)."""
    kappa = curvature_at(K, Zs[:, Z.S], ds)
    args = (
        tuple(Zs[:, k] for k in range(Z.THETA1, N_STATE))
        + tuple(Uin[:, k] for k in range(N_INPUT))
        + tuple(P[:, k] for k in range(N_PARAM))
    )
    d = plant_rhs(*args, tyre)
    ln = lane_rhs(Zs[:, Z.U], Zs[:, Z.V], Zs[:, Z.R1], Zs[:, Z.EY], Zs[:, Z.EPSI], kappa)
    return np.stack(np.broadcast_arrays(*d, *ln), axis=-1)


def step_numpy(
    Zs: np.ndarray, Uin: np.ndarray, P: np.ndarray, K: np.ndarray, ds: float, dt: float, n_sub: int, tyre: int
) -> np.ndarray:
    """One control step of ``n_sub`` RK4 sub-steps, inputs held; returns the new (N, 12) state."""
    h = dt / n_sub
    x = Zs
    for _ in range(n_sub):
        k1 = aug_derivatives(x, Uin, P, K, ds, tyre)
        k2 = aug_derivatives(x + (0.5 * h) * k1, Uin, P, K, ds, tyre)
        k3 = aug_derivatives(x + (0.5 * h) * k2, Uin, P, K, ds, tyre)
        k4 = aug_derivatives(x + h * k3, Uin, P, K, ds, tyre)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def lateral_acceleration(
    Zs: np.ndarray, Uin: np.ndarray, P: np.ndarray, K: np.ndarray, ds: float, tyre: int
) -> np.ndarray:
    """Tractor cg lateral acceleration ``vdot + u r1`` [m/s^2] (an accelerometer's reading)."""
    d = aug_derivatives(Zs, Uin, P, K, ds, tyre)
    return d[:, Z.V] + Zs[:, Z.U] * Zs[:, Z.R1]


def step(
    Zs: np.ndarray, Uin: np.ndarray, P: np.ndarray, K: np.ndarray, ds: float, dt: float, n_sub: int, tyre: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`trailer_env.physics.sim.step` in numpy: ``(new_state, lateral_acceleration)``."""
    new = step_numpy(Zs, Uin, P, K, ds, dt, n_sub, int(tyre))
    return new, lateral_acceleration(new, Uin, P, K, ds, int(tyre))
