"""Batched simulation kernels: the nonlinear plant plus lane (Frenet) kinematics, RK4.

The environment integrates the augmented state :class:`Z` = the plant state of
:class:`trailer_env.physics.nonlinear.NLState` followed by the road-frame coordinates of the tractor
cg: arc length ``s``, lateral offset ``e_y`` (+ left of the lane centre) and heading error
``e_psi``.  With road curvature ``kappa(s)`` (Frenet-Serret kinematics):

    sdot     = (u cos e_psi - v sin e_psi) / (1 - kappa e_y)
    e_ydot   =  u sin e_psi + v cos e_psi
    e_psidot =  r1 - kappa sdot

``kappa`` is linear between the samples of a per-vehicle grid of spacing ``ds`` (clothoid
transitions).  Two backends compute the same arithmetic: numpy over the batch, and a numba
kernel (one loop over vehicles, optionally parallel) that calls the very same
:func:`trailer_env.physics.nonlinear.plant_rhs`; they agree bit for bit (``tests/test_sim.py``).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from trailer_env.physics._jitable import HAVE_NUMBA, jitable
from trailer_env.physics.nonlinear import N_INPUT, N_PARAM, N_STATE, plant_rhs
from trailer_env.physics.tyres import TyreModel


class Z(IntEnum):
    """Indices of the augmented (plant + lane) state."""

    X = 0
    Y = 1
    THETA1 = 2
    PSI = 3
    U = 4
    V = 5
    R1 = 6
    R2 = 7
    DELTA = 8
    S = 9  #: arc length along the lane centre [m]
    EY = 10  #: lateral offset of the tractor cg from the lane centre [m], + left
    EPSI = 11  #: tractor heading minus lane heading [rad]


N_Z = len(Z)


@jitable
def lane_rhs(U, v, r1, ey, epsi, kappa):
    """Frenet kinematics of the tractor cg: ``(sdot, e_ydot, e_psidot)``."""
    ce, se = np.cos(epsi), np.sin(epsi)
    sdot = (U * ce - v * se) / (1.0 - kappa * ey)
    return sdot, U * se + v * ce, r1 - kappa * sdot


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


# ---------------------------------------------------------------------------------------------
# Row functions: one vehicle, written once for the compiled kernels and the pure-Python path
# ---------------------------------------------------------------------------------------------
@jitable
def curvature_row(krow, s, ds):
    """Curvature of one grid row at arc length ``s`` (same arithmetic as :func:`curvature_at`)."""
    g = krow.shape[0]
    q = np.maximum(s, 0.0) / ds
    i = np.minimum(np.floor(q), g - 2.0)
    f = q - i
    ii = int(i)
    return krow[ii] * (1.0 - f) + krow[ii + 1] * f


@jitable
def rhs_row(z, u, p, krow, ds, tyre, out):
    """Augmented derivative of one vehicle into ``out`` (12,)."""
    kappa = curvature_row(krow, z[9], ds)
    d = plant_rhs(
        z[2],
        z[3],
        z[4],
        z[5],
        z[6],
        z[7],
        z[8],
        u[0],
        u[1],
        u[2],
        u[3],
        u[4],
        u[5],
        p[0],
        p[1],
        p[2],
        p[3],
        p[4],
        p[5],
        p[6],
        p[7],
        p[8],
        p[9],
        p[10],
        p[11],
        p[12],
        p[13],
        p[14],
        p[15],
        p[16],
        p[17],
        p[18],
        p[19],
        tyre,
    )
    for j in range(9):
        out[j] = d[j]
    ln = lane_rhs(z[4], z[5], z[6], z[10], z[11], kappa)
    out[9] = ln[0]
    out[10] = ln[1]
    out[11] = ln[2]


@jitable
def rk4_row(x, u, p, krow, ds, dt, n_sub, tyre, work):
    """``n_sub`` RK4 sub-steps of one vehicle, in place on ``x``; ``work`` is (5, 12) scratch.

    Returns the lateral acceleration ``vdot + u r1`` at the new state.
    """
    h = dt / n_sub
    xt, k1, k2, k3, k4 = work[0], work[1], work[2], work[3], work[4]
    for _ in range(n_sub):
        rhs_row(x, u, p, krow, ds, tyre, k1)
        for j in range(12):
            xt[j] = x[j] + (0.5 * h) * k1[j]
        rhs_row(xt, u, p, krow, ds, tyre, k2)
        for j in range(12):
            xt[j] = x[j] + (0.5 * h) * k2[j]
        rhs_row(xt, u, p, krow, ds, tyre, k3)
        for j in range(12):
            xt[j] = x[j] + h * k3[j]
        rhs_row(xt, u, p, krow, ds, tyre, k4)
        for j in range(12):
            x[j] = x[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    rhs_row(x, u, p, krow, ds, tyre, k1)
    return k1[5] + x[4] * x[6]


# ---------------------------------------------------------------------------------------------
# numba backend: the same functions, compiled, one vehicle per loop iteration
# ---------------------------------------------------------------------------------------------
_KERNELS: dict = {}


def _build_kernels():  # pragma: no cover - compiled code is exercised through step()
    import numba

    def _make(parallel):
        rng = numba.prange if parallel else range

        @numba.njit(cache=True, parallel=parallel)
        def kernel(Zs, Uin, P, K, ds, dt, n_sub, tyre, out, ay):
            for r in rng(Zs.shape[0]):
                x = Zs[r].copy()
                work = np.empty((5, 12))
                ay[r] = rk4_row(x, Uin[r], P[r], K[r], ds, dt, n_sub, tyre, work)
                for j in range(12):
                    out[r, j] = x[j]

        return kernel

    _KERNELS["serial"] = _make(False)
    _KERNELS["parallel"] = _make(True)


PARALLEL_MIN_BATCH = 512  #: batches at least this large use the multi-threaded kernel


def step(
    Zs: np.ndarray,
    Uin: np.ndarray,
    P: np.ndarray,
    K: np.ndarray,
    ds: float,
    dt: float,
    n_sub: int,
    tyre: TyreModel | int,
    backend: str = "auto",
) -> tuple[np.ndarray, np.ndarray]:
    """Advance the batch one control step; returns ``(new_state, lateral_acceleration)``.

    :param backend: ``"numba"``, ``"numpy"`` or ``"auto"`` (numba when installed).
    """
    tyre = int(tyre)
    use_numba = backend == "numba" or (backend == "auto" and HAVE_NUMBA)
    if backend not in ("auto", "numba", "numpy"):
        raise ValueError(f"backend={backend!r}; choose 'auto', 'numba' or 'numpy'")
    if use_numba:
        if not HAVE_NUMBA:
            raise ImportError("backend='numba' needs numba: pip install 'trailer-env[fast]'")
        if not _KERNELS:
            _build_kernels()
        out = np.empty_like(Zs)
        ay = np.empty(Zs.shape[0])
        kern = _KERNELS["parallel" if Zs.shape[0] >= PARALLEL_MIN_BATCH else "serial"]
        kern(Zs, Uin, P, K, float(ds), float(dt), int(n_sub), tyre, out, ay)
        return out, ay
    new = step_numpy(Zs, Uin, P, K, ds, dt, n_sub, tyre)
    return new, lateral_acceleration(new, Uin, P, K, ds, tyre)
