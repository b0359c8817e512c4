"""The task of one control step for one vehicle, written once (compiled batch kernel or Python).

:func:`task_row` does everything a step of the environment does for env ``r``: the inputs of
the plant (steering command, gust, braking), the physics (exact ZOH for the linear model, RK4 of
:mod:`trailer_env.physics.sim` for the nonlinear one), the observation, the reward terms, the
termination code and the articulation history.  With numba it runs inside one compiled loop
over the batch (:func:`batch_kernel`); without, the same function runs in a Python loop, with
bit-identical results.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from trailer_env.physics._jitable import HAVE_NUMBA, jitable
from trailer_env.physics.jackknife import articulation_limit_exceeded, slip_limit_exceeded
from trailer_env.physics.sim import curvature_row, rk4_row


class C(IntEnum):
    """Indices of the packed task constants."""

    DT = 0
    NSUB = 1
    STEER_CMD_MAX = 2
    STEER_MAX = 3
    LANE_LIMIT = 4
    W_LANE = 5
    W_ART = 6
    W_STEER = 7
    W_RATE = 8
    JK_PEN = 9
    DEP_PEN = 10
    STOP_SPEED = 11
    ERR_LIMIT = 12
    ABS_LIMIT = 13
    SPIN_TAN = 14
    L_EFF = 15
    D = 16
    L_T = 17
    L_REAR = 18
    BIAS = 19
    DS = 20
    LINEAR = 21
    TYRE = 22


N_C = len(C)


class R(IntEnum):
    """Indices of the per-step results of :func:`task_row`."""

    R_LANE = 0
    R_ART = 1
    R_STEER = 2
    R_TERM = 3
    REASON = 4
    TRAILER_OFFSET = 5
    ART_ERR = 6
    CMD = 7
    WIND = 8
    BRAKING = 9
    REWARD = 10


N_R = len(R)
HISTORY = 200  #: steps of articulation history kept for the classification


@jitable
def true_row(z, linear, speed0):
    """``(ey, epsi, v, r1, r2, psi, delta, u, s)`` of one env's state row."""
    if linear > 0.5:
        return z[0], z[1], z[2], z[3], z[4], z[5], z[6], speed0, z[9]
    return z[10], z[11], z[5], z[6], z[7], z[3], z[8], z[4], z[9]


@jitable
def observe_row(r, Zs, ay, speed0, K, noise, c, prev_t, lo, hi, obs):
    """Write env ``r``'s observation into ``obs[r]`` (float32, clipped to the sensor ranges);
    returns the observed articulation error ``|psi_obs - psi_ss(kappa_obs)|`` [rad]."""
    ey, epsi, v, r1, r2, psi, delta, u, s = true_row(Zs[r], c[21], speed0[r])
    n_prev = prev_t.shape[0]
    vals = np.empty(8 + n_prev)
    vals[0] = ey
    vals[1] = epsi
    vals[2] = r1
    vals[3] = ay[r]
    vals[4] = u
    for k in range(n_prev):
        vals[5 + k] = curvature_row(K[r], s + u * prev_t[k], c[20])
    vals[5 + n_prev] = delta
    vals[6 + n_prev] = psi + c[19] + noise[r, 0]
    vals[7 + n_prev] = (r2 - r1) + noise[r, 1]
    for k in range(vals.shape[0]):
        obs[r, k] = np.minimum(np.maximum(vals[k], lo[k]), hi[k])
    psi_ss = -c[15] * np.float64(obs[r, 5])
    return np.abs(np.float64(obs[r, 6 + n_prev]) - psi_ss)


@jitable
def task_row(
    r,
    Zs,
    A,
    prev_a,
    prev_art,
    t,
    ay,
    gust,
    brake,
    P,
    K,
    Ad,
    Bd,
    Arow,
    Brow,
    speed0,
    hist,
    hist_len,
    noise,
    c,
    prev_t,
    lo,
    hi,
    obs,
    res,
    work,
):
    """One control step of env ``r`` (see module docstring); updates the arrays in place."""
    z = Zs[r]
    a = A[r]
    cmd = np.minimum(np.maximum(a, -1.0), 1.0) * c[2]
    time = t[r] * c[0]
    g0, gd, gf = gust[r, 0], gust[r, 1], gust[r, 2]
    wind = 0.0
    if time >= g0 and time < g0 + gd:
        wind = gf * 0.5 * (1.0 - np.cos(2 * np.pi * (time - g0) / gd))  # 1-cos gust
    b0, bd, ba, bv = brake[r, 0], brake[r, 1], brake[r, 2], brake[r, 3]
    braking = ba > 0 and time >= b0 and time < b0 + bd
    if c[21] > 0.5:  # linear: exact zero-order hold, order-fixed products
        cmd_sat = np.minimum(np.maximum(cmd, -c[3]), c[3])
        uu = work[0, :3]
        uu[0] = cmd_sat
        uu[1] = curvature_row(K[r], z[9], c[20])
        uu[2] = wind
        old = work[1, :7]
        for j in range(7):
            old[j] = z[j]
        for i in range(7):
            acc = 0.0
            for j in range(7):
                acc += Ad[r, i, j] * old[j]
            for j in range(3):
                acc += Bd[r, i, j] * uu[j]
            z[i] = acc
        acc = 0.0
        for j in range(7):
            acc += Arow[r, j] * z[j]
        for j in range(3):
            acc += Brow[r, j] * uu[j]
        ay[r] = acc + speed0[r] * z[3]
        z[9] += speed0[r] * c[0]
    else:
        uin = work[5, :6]
        uin[0] = cmd
        for k in range(1, 4):
            uin[k] = 0.0
        if braking:
            uin[int(ba)] = bv
        uin[4] = wind
        uin[5] = 0.0 if braking else 1.0
        ay[r] = rk4_row(z, uin, P[r], K[r], c[20], c[0], int(c[1]), int(c[22]), work[:5])
    t[r] += 1
    art_obs = observe_row(r, Zs, ay, speed0, K, noise, c, prev_t, lo, hi, obs)
    ey, epsi, v, r1, r2, psi, delta, u, s = true_row(z, c[21], speed0[r])
    kappa = curvature_row(K[r], s, c[20])
    # reward terms from the observation
    growth = np.maximum(art_obs - prev_art[r], 0.0)
    ey_obs = np.float64(obs[r, 0])
    r_lane = c[5] * (1.0 - np.minimum((ey_obs / c[4]) ** 2, 1.0))
    r_art = -c[6] * (growth * (180.0 / np.pi))
    r_steer = -c[7] * a * a - c[8] * (a - prev_a[r]) ** 2
    # termination from the true state
    psi_ss = -c[15] * kappa
    art_err = psi - psi_ss
    jack = articulation_limit_exceeded(psi, psi_ss, c[12], c[13])
    spin = c[21] < 0.5 and slip_limit_exceeded(u, v, c[14])
    toff = ey - c[16] * np.sin(epsi) - c[17] * np.sin(epsi + psi) - 0.5 * kappa * c[18] * c[18]
    depart = np.abs(ey) > c[4] or np.abs(toff) > c[4]
    finite = True
    for j in range(z.shape[0]):
        if not np.isfinite(z[j]):
            finite = False
    reason = 0
    if u < c[11]:
        reason = 4
    if depart:
        reason = 3
    if spin:
        reason = 2
    if jack or not finite:
        reason = 1
    r_term = 0.0
    if reason == 3:
        r_term = -c[10]
    if reason == 1 or reason == 2:
        r_term = -c[9]
    slot = hist_len[r] % HISTORY
    hist[r, slot, 0] = art_err
    hist[r, slot, 1] = epsi
    hist[r, slot, 2] = epsi + psi
    hist_len[r] += 1
    prev_a[r] = a
    prev_art[r] = art_obs
    res[r, 0] = r_lane
    res[r, 1] = r_art
    res[r, 2] = r_steer
    res[r, 3] = r_term
    res[r, 4] = reason
    res[r, 5] = toff
    res[r, 6] = art_err
    res[r, 7] = cmd
    res[r, 8] = wind
    res[r, 9] = 1.0 if braking else 0.0
    res[r, 10] = r_lane + r_art + r_steer + r_term


_KERNELS: dict = {}
PARALLEL_MIN_BATCH = 512  #: batches at least this large use the multi-threaded kernel


def _build():  # pragma: no cover - compiled code is exercised through batch_kernel()
    import numba

    def make(parallel):
        rng = numba.prange if parallel else range

        @numba.njit(cache=True, parallel=parallel)
        def kernel(
            Zs,
            A,
            prev_a,
            prev_art,
            t,
            ay,
            gust,
            brake,
            P,
            K,
            Ad,
            Bd,
            Arow,
            Brow,
            speed0,
            hist,
            hist_len,
            noise,
            c,
            prev_t,
            lo,
            hi,
            obs,
            res,
        ):
            for r in rng(Zs.shape[0]):
                work = np.empty((6, 12))
                task_row(
                    r,
                    Zs,
                    A,
                    prev_a,
                    prev_art,
                    t,
                    ay,
                    gust,
                    brake,
                    P,
                    K,
                    Ad,
                    Bd,
                    Arow,
                    Brow,
                    speed0,
                    hist,
                    hist_len,
                    noise,
                    c,
                    prev_t,
                    lo,
                    hi,
                    obs,
                    res,
                    work,
                )

        return kernel

    _KERNELS["serial"] = make(False)
    _KERNELS["parallel"] = make(True)
    _KERNELS["observe"] = numba.njit(cache=True)(observe_row)


def _compiled() -> dict:
    """The compiled kernels (built, or loaded from numba's cache, on first use)."""
    if not HAVE_NUMBA:
        raise ImportError("backend='numba' needs numba: pip install 'trailer-env[fast]'")
    if not _KERNELS:
        _build()
    return _KERNELS


def observe(r, Zs, ay, speed0, K, noise, c, prev_t, lo, hi, obs, use_numba: bool) -> float:
    """:func:`observe_row` for env ``r`` (compiled with numba, else in Python; identical results)."""
    fn = _compiled()["observe"] if use_numba else observe_row
    return fn(r, Zs, ay, speed0, K, noise, c, prev_t, lo, hi, obs)


def batch_kernel(n: int, use_numba: bool):
    """The function that runs :func:`task_row` for every env of a batch of ``n``: called with the
    arrays of :func:`task_row`'s signature (without ``r`` and ``work``)."""
    if use_numba:
        return _compiled()["parallel" if n >= PARALLEL_MIN_BATCH else "serial"]
    return _python_batch


def _python_batch(*arrays) -> None:
    work = np.empty((6, 12))
    for r in range(arrays[0].shape[0]):
        task_row(r, *arrays, work)
