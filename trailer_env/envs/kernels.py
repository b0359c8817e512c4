"""The task of one control step for one vehicle, written once (compiled batch kernel or Python).

:func:`step_row` does everything a step of the environment does for env ``r``, one stage
function each, in this order: :func:`plant_inputs` (steering command, gust, braking), the physics
(:func:`advance_linear`: exact ZOH; :func:`advance_nonlinear`: RK4 of
:mod:`trailer_env.physics.sim`), :func:`observe_row`, :func:`reward_row`, :func:`terminate_row`,
:func:`history_row`, and the result slots (:class:`~trailer_env.envs.layout.R`).  Every stage
reads and writes the batch's arrays through one :class:`Arrays` structure, with the named
indices of :mod:`trailer_env.envs.layout`.  With numba it runs inside one compiled loop over the
batch (:func:`batch_kernel`); without, the same functions run in a Python loop, with
bit-identical results.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from trailer_env.envs.layout import HISTORY, N_C, N_LANE, N_NL, N_R, C, Lin, Nl, ObsEntry, R, Termination
from trailer_env.physics._jitable import HAVE_NUMBA, jitable
from trailer_env.physics.jackknife import articulation_limit_exceeded, slip_limit_exceeded
from trailer_env.physics.nonlinear import N_INPUT, NLInput
from trailer_env.physics.sim import curvature_row, rk4_row


def stage(fn):
    """A stage of the step: :func:`jitable`, compiled without reference counting (passing the
    Arrays structure would otherwise count references to each of its arrays at every stage).
    A stage allocates nothing: its scratch is the caller's ``work`` (:func:`work_buffer`)."""
    if not HAVE_NUMBA:  # pragma: no cover
        return fn
    from numba.extending import register_jitable

    return register_jitable(_nrt=False)(fn)


__all__ = ["Arrays", "C", "R", "N_C", "N_R", "HISTORY", "step_row", "batch_kernel", "observe"]


class Arrays(NamedTuple):
    """The arrays of a batch of N envs that the step reads and writes (persistent, in place)."""

    lin: np.ndarray  #: (N, N_LIN) linear model state (:class:`Lin`); (N, 0) on the nonlinear model
    nl: np.ndarray  #: (N, N_NL) nonlinear augmented state (:class:`Nl`); (N, 0) on the linear model
    act: np.ndarray  #: (N,) actions of the step
    prev_a: np.ndarray  #: (N,) previous actions
    prev_art: np.ndarray  #: (N,) previous observed articulation error [rad]
    t: np.ndarray  #: (N,) int64 step counters
    ay: np.ndarray  #: (N,) tractor lateral acceleration [m/s^2]
    gust: np.ndarray  #: (N, 3) start, duration, force
    brake: np.ndarray  #: (N, 4) start, duration, axle input index (1..3, 0: none), demand
    P: np.ndarray  #: (N, N_PARAM) plant vectors
    K: np.ndarray  #: (N, G) road curvature grids
    Ad: np.ndarray  #: (N, 7, 7) linear ZOH transition
    Bd: np.ndarray  #: (N, 7, 3) linear ZOH input matrix
    Arow: np.ndarray  #: (N, 7) V1 row of the continuous linear model (accelerometer)
    Brow: np.ndarray  #: (N, 3)
    speed0: np.ndarray  #: (N,) episode speed [m/s]
    hist: np.ndarray  #: (N, HISTORY, 3) psi_err, tractor and trailer heading errors
    hist_len: np.ndarray  #: (N,) int64
    noise: np.ndarray  #: (N, 2) sensor noise of this step (articulation, articulation rate)
    c: np.ndarray  #: (N_C,) task constants (:class:`C`)
    prev_t: np.ndarray  #: (K,) preview times [s]
    at: np.ndarray  #: (N_OBS_ENTRIES,) int64 observation index of each entry (``obs_offsets``)
    lo: np.ndarray  #: (n_obs,) float64 lower observation bounds
    hi: np.ndarray  #: (n_obs,) float64 upper observation bounds
    obs: np.ndarray  #: (N, n_obs) float32 observations
    res: np.ndarray  #: (N, N_R) per-step results (:class:`R`)


# ------------------------------------------------------------------------------ stages
@stage
def true_row(k, r):
    """``(ey, epsi, v, r1, r2, psi, delta, u, s)`` of env ``r``'s state (either model)."""
    if k.c[C.LINEAR] > 0.5:
        z = k.lin[r]
        return (
            z[Lin.EY],
            z[Lin.EPSI],
            z[Lin.V1],
            z[Lin.R1],
            z[Lin.R2],
            z[Lin.PSI],
            z[Lin.DELTA],
            k.speed0[r],
            z[Lin.S],
        )
    z = k.nl[r]
    return z[Nl.EY], z[Nl.EPSI], z[Nl.V], z[Nl.R1], z[Nl.R2], z[Nl.PSI], z[Nl.DELTA], z[Nl.U], z[Nl.S]


@stage
def plant_inputs(k, r, a):
    """``(cmd, wind, braking)``: steering command [rad], gust force [N], braking flag at step ``t[r]``."""
    c = k.c
    cmd = np.minimum(np.maximum(a, -1.0), 1.0) * c[C.STEER_CMD_MAX]
    time = k.t[r] * c[C.DT]
    g0, gd, gf = k.gust[r, 0], k.gust[r, 1], k.gust[r, 2]
    wind = 0.0
    if time >= g0 and time < g0 + gd:
        wind = gf * 0.5 * (1.0 - np.cos(2 * np.pi * (time - g0) / gd))  # 1-cos gust
    b0, bd, ba = k.brake[r, 0], k.brake[r, 1], k.brake[r, 2]
    braking = ba > 0 and time >= b0 and time < b0 + bd
    return cmd, wind, braking


@stage
def advance_linear(k, r, cmd, wind, work):
    """Exact zero-order hold of the linear model (order-fixed products); sets ``ay[r]``."""
    c, z, Ad, Bd, Arow, Brow = k.c, k.lin[r], k.Ad, k.Bd, k.Arow, k.Brow  # locals: no per-use unpacking
    cmd_sat = np.minimum(np.maximum(cmd, -c[C.STEER_MAX]), c[C.STEER_MAX])
    uu = work[0, :3]
    uu[0] = cmd_sat
    uu[1] = curvature_row(k.K[r], z[Lin.S], c[C.DS])
    uu[2] = wind
    old = work[1, :N_LANE]
    for j in range(N_LANE):
        old[j] = z[j]
    for i in range(N_LANE):
        acc = 0.0
        for j in range(N_LANE):
            acc += Ad[r, i, j] * old[j]
        for j in range(3):
            acc += Bd[r, i, j] * uu[j]
        z[i] = acc
    acc = 0.0
    for j in range(N_LANE):
        acc += Arow[r, j] * z[j]
    for j in range(3):
        acc += Brow[r, j] * uu[j]
    k.ay[r] = acc + k.speed0[r] * z[Lin.R1]
    z[Lin.S] += k.speed0[r] * c[C.DT]


@stage
def advance_nonlinear(k, r, cmd, wind, braking, work):
    """RK4 sub-steps of the nonlinear model, inputs held; sets ``ay[r]``."""
    c = k.c
    uin = work[5, :N_INPUT]
    uin[NLInput.DELTA_CMD] = cmd
    for j in range(NLInput.BRAKE_FRONT, NLInput.BRAKE_TRAILER + 1):
        uin[j] = 0.0
    if braking:
        uin[int(k.brake[r, 2])] = k.brake[r, 3]
    uin[NLInput.WIND] = wind
    uin[NLInput.HOLD] = 0.0 if braking else 1.0
    uin[NLInput.YAW_MOMENT] = 0.0
    k.ay[r] = rk4_row(
        k.nl[r], uin, k.P[r], k.K[r], c[C.DS], c[C.DT], int(c[C.NSUB]), int(c[C.TYRE]), work[:5]
    )


@stage
def observe_row(k, r, work):
    """Write env ``r``'s observation into ``obs[r]`` (float32, clipped to the sensor ranges);
    returns the observed articulation error ``|psi_obs - psi_ss(kappa_obs)|`` [rad]."""
    c, at, obs, krow, prev_t, lo, hi = k.c, k.at, k.obs, k.K[r], k.prev_t, k.lo, k.hi
    ey, epsi, v, r1, r2, psi, delta, u, s = true_row(k, r)
    vals = work[6, : obs.shape[1]]
    vals[at[ObsEntry.EY]] = ey
    vals[at[ObsEntry.EPSI]] = epsi
    vals[at[ObsEntry.YAW_RATE]] = r1
    vals[at[ObsEntry.AY]] = k.ay[r]
    vals[at[ObsEntry.SPEED]] = u
    for j in range(prev_t.shape[0]):
        vals[at[ObsEntry.KAPPA] + j] = curvature_row(krow, s + u * prev_t[j], c[C.DS])
    vals[at[ObsEntry.DELTA]] = delta
    vals[at[ObsEntry.PSI]] = psi + c[C.BIAS] + k.noise[r, 0]
    vals[at[ObsEntry.PSI_RATE]] = (r2 - r1) + k.noise[r, 1]
    for j in range(vals.shape[0]):
        obs[r, j] = np.minimum(np.maximum(vals[j], lo[j]), hi[j])
    psi_ss = -c[C.L_EFF] * np.float64(obs[r, at[ObsEntry.KAPPA]])
    return np.abs(np.float64(obs[r, at[ObsEntry.PSI]]) - psi_ss)


@stage
def reward_row(k, r, a, art_obs):
    """``(r_lane, r_art, r_steer)``: the per-step reward terms, from the observation."""
    c = k.c
    growth = np.maximum(art_obs - k.prev_art[r], 0.0)
    ey_obs = np.float64(k.obs[r, k.at[ObsEntry.EY]])
    r_lane = c[C.W_LANE] * (1.0 - np.minimum((ey_obs / c[C.LANE_LIMIT]) ** 2, 1.0))
    r_art = -c[C.W_ART] * (growth * (180.0 / np.pi))
    r_steer = -c[C.W_STEER] * a * a - c[C.W_RATE] * (a - k.prev_a[r]) ** 2
    return r_lane, r_art, r_steer


@jitable
def trailer_offset(c, ey, epsi, psi, kappa):
    """Lateral offset of the trailer axle from the lane centre [m] (small-curvature geometry)."""
    return (
        ey - c[C.D] * np.sin(epsi) - c[C.L_T] * np.sin(epsi + psi) - 0.5 * kappa * c[C.L_REAR] * c[C.L_REAR]
    )


@stage
def terminate_row(k, r, ey, epsi, v, psi, u, kappa):
    """``(reason, r_term, toff, art_err)`` from the true state: the :class:`Termination` code
    (the most severe applies), its terminal reward, the trailer offset and ``psi - psi_ss``."""
    c = k.c
    psi_ss = -c[C.L_EFF] * kappa
    art_err = psi - psi_ss
    jack = articulation_limit_exceeded(psi, psi_ss, c[C.ERR_LIMIT], c[C.ABS_LIMIT])
    spin = c[C.LINEAR] < 0.5 and slip_limit_exceeded(u, v, c[C.SPIN_TAN])
    toff = trailer_offset(c, ey, epsi, psi, kappa)
    depart = np.abs(ey) > c[C.LANE_LIMIT] or np.abs(toff) > c[C.LANE_LIMIT]
    z = k.lin[r] if c[C.LINEAR] > 0.5 else k.nl[r]
    finite = True
    for j in range(z.shape[0]):
        if not np.isfinite(z[j]):
            finite = False
    reason = Termination.NONE.value
    if u < c[C.STOP_SPEED]:
        reason = Termination.STOPPED.value
    if depart:
        reason = Termination.LANE_DEPARTURE.value
    if spin:
        reason = Termination.SPIN_OUT.value
    if jack or not finite:
        reason = Termination.JACKKNIFE.value
    r_term = 0.0
    if reason == Termination.LANE_DEPARTURE:
        r_term = -c[C.DEP_PEN]
    if reason == Termination.JACKKNIFE or reason == Termination.SPIN_OUT:
        r_term = -c[C.JK_PEN]
    return reason, r_term, toff, art_err


@stage
def history_row(k, r, art_err, epsi, psi):
    """Append ``(psi - psi_ss, tractor heading error, trailer heading error)`` to the ring buffer."""
    slot = k.hist_len[r] % HISTORY
    k.hist[r, slot, 0] = art_err
    k.hist[r, slot, 1] = epsi
    k.hist[r, slot, 2] = epsi + psi
    k.hist_len[r] += 1


@stage
def step_row(k, r, work):
    """One control step of env ``r`` (see module docstring); updates ``k``'s arrays in place."""
    a = k.act[r]
    cmd, wind, braking = plant_inputs(k, r, a)
    if k.c[C.LINEAR] > 0.5:
        advance_linear(k, r, cmd, wind, work)
    else:
        advance_nonlinear(k, r, cmd, wind, braking, work)
    k.t[r] += 1
    art_obs = observe_row(k, r, work)
    ey, epsi, v, r1, r2, psi, delta, u, s = true_row(k, r)
    kappa = curvature_row(k.K[r], s, k.c[C.DS])
    r_lane, r_art, r_steer = reward_row(k, r, a, art_obs)
    reason, r_term, toff, art_err = terminate_row(k, r, ey, epsi, v, psi, u, kappa)
    history_row(k, r, art_err, epsi, psi)
    k.prev_a[r] = a
    k.prev_art[r] = art_obs
    res = k.res
    res[r, R.REWARD_LANE] = r_lane
    res[r, R.REWARD_ARTICULATION] = r_art
    res[r, R.REWARD_STEER] = r_steer
    res[r, R.REWARD_TERMINAL] = r_term
    res[r, R.TERMINATION] = reason
    res[r, R.TRAILER_OFFSET] = toff
    res[r, R.ARTICULATION_ERROR] = art_err
    res[r, R.STEER_COMMAND] = cmd
    res[r, R.WIND_FORCE] = wind
    res[r, R.BRAKING] = 1.0 if braking else 0.0
    res[r, R.REWARD] = r_lane + r_art + r_steer + r_term


# ------------------------------------------------------------------------------ kernels
_KERNELS: dict = {}
PARALLEL_MIN_BATCH = 512  #: batches at least this large use the multi-threaded kernel


@jitable
def work_buffer(n_obs):
    """Scratch of one env's step: rows 0-4 the RK4 stages (rows 0-1 the linear model's input
    and old state), row 5 the plant input, row 6 the observation before clipping."""
    return np.empty((7, max(N_NL, n_obs)))


def _build():  # pragma: no cover - compiled code is exercised through batch_kernel()
    import numba

    def make(parallel):
        rng = numba.prange if parallel else range

        # The parameters are the fields of Arrays, in order (positional arguments are the
        # dispatcher's fast path; the structure is rebuilt inside, for free).
        @numba.njit(cache=True, parallel=parallel)
        def kernel(
            lin, nl, act, prev_a, prev_art, t, ay, gust, brake, P, K, Ad, Bd, Arow, Brow,
            speed0, hist, hist_len, noise, c, prev_t, at, lo, hi, obs, res,
        ):  # fmt: skip
            k = Arrays(
                lin, nl, act, prev_a, prev_art, t, ay, gust, brake, P, K, Ad, Bd, Arow, Brow,
                speed0, hist, hist_len, noise, c, prev_t, at, lo, hi, obs, res,
            )  # fmt: skip
            for r in rng(act.shape[0]):
                work = work_buffer(obs.shape[1])
                step_row(k, r, work)

        return kernel

    _KERNELS["serial"] = make(False)
    _KERNELS["parallel"] = make(True)

    @numba.njit(cache=True)
    def observe_kernel(r, *arrays):  # star arguments: cheaper to dispatch than the NamedTuple
        k = Arrays(*arrays)
        return observe_row(k, r, work_buffer(k.obs.shape[1]))

    _KERNELS["observe"] = observe_kernel


def _compiled() -> dict:
    """The compiled kernels (built, or loaded from numba's cache, on first use)."""
    if not HAVE_NUMBA:
        raise ImportError("backend='numba' needs numba: pip install 'trailer-env[fast]'")
    if not _KERNELS:
        _build()
    return _KERNELS


def observe(k: Arrays, r: int, use_numba: bool) -> float:
    """:func:`observe_row` for env ``r`` (compiled with numba, else in Python; identical results)."""
    if use_numba:
        return _compiled()["observe"](r, *k)
    return observe_row(k, r, work_buffer(k.obs.shape[1]))


def batch_kernel(n: int, use_numba: bool):
    """The function that runs :func:`step_row` for every env of a batch of ``n``, called as
    ``fn(*arrays)`` with an :class:`Arrays`."""
    if use_numba:
        return _compiled()["parallel" if n >= PARALLEL_MIN_BATCH else "serial"]
    return _python_batch


def _python_batch(*arrays: np.ndarray) -> None:
    k = Arrays(*arrays)
    work = work_buffer(k.obs.shape[1])
    for r in range(k.act.shape[0]):
        step_row(k, r, work)
