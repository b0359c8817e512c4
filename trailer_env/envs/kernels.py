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

from trailer_env.envs._batch import BatchKernels, stage
from trailer_env.envs.layout import HISTORY, N_C, N_LANE, N_NL, N_R, C, Lin, Nl, ObsEntry, R, Termination
from trailer_env.physics._jitable import jitable
from trailer_env.physics.brakes import actuation, lag
from trailer_env.physics.jackknife import articulation_limit_exceeded, slip_limit_exceeded
from trailer_env.physics.nonlinear import N_INPUT, NLInput, PIdx
from trailer_env.physics.sim import curvature_row, rk4_row

__all__ = ["Arrays", "C", "R", "N_C", "N_R", "HISTORY", "step_row", "batch_kernel", "observe"]


class Arrays(NamedTuple):
    """The arrays of a batch of N envs that the step reads and writes (persistent, in place)."""

    lin: np.ndarray  #: (N, N_LIN) linear model state (:class:`Lin`); (N, 0) on the nonlinear model
    nl: np.ndarray  #: (N, N_NL) nonlinear augmented state (:class:`Nl`); (N, 0) on the linear model
    act: np.ndarray  #: (N, n_act) actions of the step (:func:`~trailer_env.envs.layout.action_index`)
    prev_a: np.ndarray  #: (N, n_act) previous actions
    prev_art: np.ndarray  #: (N,) previous observed articulation error [rad]
    t: np.ndarray  #: (N,) int64 step counters
    ay: np.ndarray  #: (N,) tractor lateral acceleration [m/s^2]
    ax: np.ndarray  #: (N,) longitudinal acceleration over the last step [m/s^2]
    gust: np.ndarray  #: (N, 3) start, duration, force
    brake: np.ndarray  #: (N, 4) start, duration, axle input index (1..3, 0: none), demand
    drv: np.ndarray  #: (N, 5) driver's braking (pneumatic): start, duration, target pressures f, d, t
    brk: np.ndarray  #: (N, 4) lagged pressures front, drive, trailer and yaw-moment command
    bias: np.ndarray  #: (N,) hitch-angle sensor bias of the episode [rad]
    psi_q: np.ndarray  #: (N,) steady articulation psi_ss = (-l_eff + psi_q u^2) kappa [s^2/m^2]
    P: np.ndarray  #: (N, N_PARAM) plant vectors
    K: np.ndarray  #: (N, G) road curvature grids
    Ad: np.ndarray  #: (N, 7, 7) linear ZOH transition
    Bd: np.ndarray  #: (N, 7, n_in) linear ZOH input matrix (n_in 4 with the yaw-moment input)
    Arow: np.ndarray  #: (N, 7) V1 row of the continuous linear model (accelerometer)
    Brow: np.ndarray  #: (N, n_in)
    speed0: np.ndarray  #: (N,) episode speed [m/s]
    hist: np.ndarray  #: (N, HISTORY, 4) psi_err, tractor and trailer heading errors, locked bits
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
    """``(cmd, wind, braking)``: steering command [rad], gust force [N], driver braking flag at
    step ``t[r]`` (v0's instant event, or the pneumatic driver's event)."""
    c = k.c
    cmd = np.minimum(np.maximum(a, -1.0), 1.0) * c[C.STEER_CMD_MAX]
    time = k.t[r] * c[C.DT]
    g0, gd, gf = k.gust[r, 0], k.gust[r, 1], k.gust[r, 2]
    wind = 0.0
    if time >= g0 and time < g0 + gd:
        wind = gf * 0.5 * (1.0 - np.cos(2 * np.pi * (time - g0) / gd))  # 1-cos gust
    if c[C.PNEUMATIC] > 0.5:
        d0, dd = k.drv[r, 0], k.drv[r, 1]
        return cmd, wind, dd > 0 and time >= d0 and time < d0 + dd
    b0, bd, ba = k.brake[r, 0], k.brake[r, 1], k.brake[r, 2]
    braking = ba > 0 and time >= b0 and time < b0 + bd
    return cmd, wind, braking


@stage
def brake_row(k, r, braking):
    """Pneumatic brakes (:mod:`trailer_env.physics.brakes`): the targets from the driver's
    pressures and the brake channels, one lag step, and the plant inputs they make:
    ``(b_front, b_drive, b_trailer, yaw_moment, hold)``."""
    c, brk, P = k.c, k.brk[r], k.P[r]
    rel, tb, yaw = 1.0, 0.0, 0.0
    if c[C.ACTUATION] > 0.5:
        a = k.act[r]
        yaw = np.minimum(np.maximum(a[1], -1.0), 1.0)
        tb = np.minimum(np.maximum(a[2], 0.0), 1.0)
        rel = np.minimum(np.maximum(1.0 + a[3], 0.0), 1.0)
    tf, td, tt = 0.0, 0.0, 0.0
    if braking:
        tf, td, tt = k.drv[r, 2] * rel, k.drv[r, 3] * rel, k.drv[r, 4] * rel
    tt = np.maximum(tt, tb)
    alpha = c[C.BRAKE_ALPHA]
    brk[0] = lag(brk[0], tf, alpha)
    brk[1] = lag(brk[1], td, alpha)
    brk[2] = lag(brk[2], tt, alpha)
    brk[3] = lag(brk[3], yaw, alpha)
    bf, br, bt, mz = actuation(
        brk[0], brk[1], brk[2], brk[3], P[PIdx.FZF], P[PIdx.FZR], P[PIdx.MU], c[C.TRACK]
    )
    active = max(brk[0], brk[1], brk[2], abs(brk[3])) > 0.01
    return bf, br, bt, mz, 0.0 if active else 1.0


@stage
def advance_linear(k, r, cmd, wind, mz, work):
    """Exact zero-order hold of the linear model (order-fixed products); sets ``ay[r]``.
    ``mz`` (yaw moment) enters when the model has that input column (v1)."""
    c, z, Ad, Bd, Arow, Brow = k.c, k.lin[r], k.Ad, k.Bd, k.Arow, k.Brow  # locals: no per-use unpacking
    n_in = Bd.shape[2]
    cmd_sat = np.minimum(np.maximum(cmd, -c[C.STEER_MAX]), c[C.STEER_MAX])
    uu = work[0, :n_in]
    uu[0] = cmd_sat
    uu[1] = curvature_row(k.K[r], z[Lin.S], c[C.DS])
    uu[2] = wind
    if n_in > 3:
        uu[3] = mz
    old = work[1, :N_LANE]
    for j in range(N_LANE):
        old[j] = z[j]
    for i in range(N_LANE):
        acc = 0.0
        for j in range(N_LANE):
            acc += Ad[r, i, j] * old[j]
        for j in range(n_in):
            acc += Bd[r, i, j] * uu[j]
        z[i] = acc
    acc = 0.0
    for j in range(N_LANE):
        acc += Arow[r, j] * z[j]
    for j in range(n_in):
        acc += Brow[r, j] * uu[j]
    k.ay[r] = acc + k.speed0[r] * z[Lin.R1]
    z[Lin.S] += k.speed0[r] * c[C.DT]


@stage
def advance_nonlinear(k, r, cmd, wind, braking, bf, br, bt, mz, hold, work):
    """RK4 sub-steps of the nonlinear model, inputs held; sets ``ay[r]``.  Brakes: v0's instant
    event (``braking``), or the pneumatic demands ``bf, br, bt``, yaw moment and ``hold``."""
    c = k.c
    uin = work[5, :N_INPUT]
    uin[NLInput.DELTA_CMD] = cmd
    if c[C.PNEUMATIC] > 0.5:
        uin[NLInput.BRAKE_FRONT] = bf
        uin[NLInput.BRAKE_DRIVE] = br
        uin[NLInput.BRAKE_TRAILER] = bt
        uin[NLInput.HOLD] = hold
        uin[NLInput.YAW_MOMENT] = mz
    else:
        for j in range(NLInput.BRAKE_FRONT, NLInput.BRAKE_TRAILER + 1):
            uin[j] = 0.0
        if braking:
            uin[int(k.brake[r, 2])] = k.brake[r, 3]
        uin[NLInput.HOLD] = 0.0 if braking else 1.0
        uin[NLInput.YAW_MOMENT] = 0.0
    uin[NLInput.WIND] = wind
    k.ay[r] = rk4_row(
        k.nl[r], uin, k.P[r], k.K[r], c[C.DS], c[C.DT], int(c[C.NSUB]), int(c[C.TYRE]), work[:5]
    )


@stage
def observe_row(k, r, work):
    """Write env ``r``'s observation into ``obs[r]`` (float32, clipped to the sensor ranges);
    returns the observed articulation error ``|psi_obs - psi_ss|`` [rad] against the steady
    articulation of the observed curvature (kinematic, or at the observed speed: v1)."""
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
    vals[at[ObsEntry.PSI]] = psi + k.bias[r] + k.noise[r, 0]
    vals[at[ObsEntry.PSI_RATE]] = (r2 - r1) + k.noise[r, 1]
    if c[C.OBS_BRAKES] > 0.5:
        res = k.res[r]
        on = res[R.BRAKING] > 0.5
        vals[at[ObsEntry.DRIVER_BRAKE_FRONT]] = k.drv[r, 2] if on else 0.0
        vals[at[ObsEntry.DRIVER_BRAKE_DRIVE]] = k.drv[r, 3] if on else 0.0
        vals[at[ObsEntry.DRIVER_BRAKE_TRAILER]] = k.drv[r, 4] if on else 0.0
        vals[at[ObsEntry.DRIVER_BRAKING]] = 1.0 if on else 0.0
        vals[at[ObsEntry.BRAKE_USE_FRONT]] = res[R.BRAKE_USE_FRONT]
        vals[at[ObsEntry.BRAKE_USE_DRIVE]] = res[R.BRAKE_USE_DRIVE]
        vals[at[ObsEntry.BRAKE_USE_TRAILER]] = res[R.BRAKE_USE_TRAILER]
        vals[at[ObsEntry.AX]] = k.ax[r]
    for j in range(vals.shape[0]):
        obs[r, j] = np.minimum(np.maximum(vals[j], lo[j]), hi[j])
    kappa_obs = np.float64(obs[r, at[ObsEntry.KAPPA]])
    if c[C.ART_STEADY] > 0.5:
        u_obs = np.float64(obs[r, at[ObsEntry.SPEED]])
        psi_ss = (-c[C.L_EFF] + k.psi_q[r] * u_obs * u_obs) * kappa_obs
    else:
        psi_ss = -c[C.L_EFF] * kappa_obs
    return np.abs(np.float64(obs[r, at[ObsEntry.PSI]]) - psi_ss)


@stage
def reward_row(k, r, a, art_obs, toff):
    """``(r_lane, r_art, r_steer)``: the per-step reward terms, from the observation (the
    lane term on the worse of the observed offset and the trailer axle's with ``lane_reward="worse"``)."""
    c = k.c
    growth = np.maximum(art_obs - k.prev_art[r], 0.0)
    ey_obs = np.float64(k.obs[r, k.at[ObsEntry.EY]])
    # squares as products: numba compiles x**2 to x * x, Python's x**2 is libm's pow(x, 2.0),
    # which differs in the last bit for about one value in 1200; with products both paths agree
    if c[C.LANE_WORSE] > 0.5:
        q = np.maximum(np.abs(ey_obs), np.abs(toff)) / c[C.LANE_LIMIT]
    else:
        q = ey_obs / c[C.LANE_LIMIT]
    r_lane = c[C.W_LANE] * (1.0 - np.minimum(q * q, 1.0))
    r_art = -c[C.W_ART] * (growth * (180.0 / np.pi))
    da = a - k.prev_a[r, 0]
    r_steer = -c[C.W_STEER] * a * a - c[C.W_RATE] * (da * da)
    return r_lane, r_art, r_steer


@stage
def effort_row(k, r, u):
    """``(r_progress, r_brake)``: progress ``w_progress u / u_0`` and the brake channels' effort
    ``-w_brake (yaw^2 + trailer_brake^2 + (1 - release)^2)`` (v1)."""
    c = k.c
    r_prog = c[C.W_PROGRESS] * u / k.speed0[r]
    r_brake = 0.0
    if c[C.ACTUATION] > 0.5:
        a = k.act[r]
        yaw = np.minimum(np.maximum(a[1], -1.0), 1.0)
        tb = np.minimum(np.maximum(a[2], 0.0), 1.0)
        rel = np.minimum(np.maximum(1.0 + a[3], 0.0), 1.0)
        r_brake = -c[C.W_BRAKE] * (yaw * yaw + tb * tb + (1.0 - rel) * (1.0 - rel))
    return r_prog, r_brake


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
def history_row(k, r, art_err, epsi, psi, locked):
    """Append ``(psi - psi_ss, tractor heading error, trailer heading error, locked bits)`` to
    the ring buffer."""
    slot = k.hist_len[r] % HISTORY
    k.hist[r, slot, 0] = art_err
    k.hist[r, slot, 1] = epsi
    k.hist[r, slot, 2] = epsi + psi
    k.hist[r, slot, 3] = locked
    k.hist_len[r] += 1


@stage
def step_row(k, r, work):
    """One control step of env ``r`` (see module docstring); updates ``k``'s arrays in place."""
    c, res = k.c, k.res
    a = k.act[r, 0]
    cmd, wind, braking = plant_inputs(k, r, a)
    bf, br, bt, mz, hold = 0.0, 0.0, 0.0, 0.0, 1.0
    if c[C.PNEUMATIC] > 0.5:
        bf, br, bt, mz, hold = brake_row(k, r, braking)
    res[r, R.BRAKING] = 1.0 if braking else 0.0
    res[r, R.BRAKE_USE_FRONT] = bf
    res[r, R.BRAKE_USE_DRIVE] = br
    res[r, R.BRAKE_USE_TRAILER] = bt
    u_before = k.speed0[r] if c[C.LINEAR] > 0.5 else k.nl[r, Nl.U]
    if c[C.LINEAR] > 0.5:
        advance_linear(k, r, cmd, wind, mz, work)
    else:
        advance_nonlinear(k, r, cmd, wind, braking, bf, br, bt, mz, hold, work)
    k.t[r] += 1
    ey, epsi, v, r1, r2, psi, delta, u, s = true_row(k, r)
    k.ax[r] = (u - u_before) / c[C.DT]
    art_obs = observe_row(k, r, work)
    kappa = curvature_row(k.K[r], s, c[C.DS])
    reason, r_term, toff, art_err = terminate_row(k, r, ey, epsi, v, psi, u, kappa)
    r_lane, r_art, r_steer = reward_row(k, r, a, art_obs, toff)
    locked = (1.0 if bf >= 1.0 else 0.0) + (2.0 if br >= 1.0 else 0.0) + (4.0 if bt >= 1.0 else 0.0)
    history_row(k, r, art_err, epsi, psi, locked)
    for j in range(k.act.shape[1]):
        k.prev_a[r, j] = k.act[r, j]
    k.prev_art[r] = art_obs
    res[r, R.REWARD_LANE] = r_lane
    res[r, R.REWARD_ARTICULATION] = r_art
    res[r, R.REWARD_STEER] = r_steer
    res[r, R.REWARD_TERMINAL] = r_term
    res[r, R.TERMINATION] = reason
    res[r, R.TRAILER_OFFSET] = toff
    res[r, R.ARTICULATION_ERROR] = art_err
    res[r, R.STEER_COMMAND] = cmd
    res[r, R.WIND_FORCE] = wind
    res[r, R.YAW_MOMENT] = mz
    res[r, R.LOCKED] = locked
    dev = np.maximum(np.abs(ey), np.abs(toff))
    cost = np.abs(art_err) > c[C.COST_ART] or dev > c[C.COST_LANE] * c[C.LANE_LIMIT]
    res[r, R.COST] = 1.0 if cost else 0.0
    total = r_lane + r_art + r_steer + r_term
    if c[C.PNEUMATIC] > 0.5 or c[C.ACTUATION] > 0.5 or c[C.W_PROGRESS] > 0.0:
        r_prog, r_brake = effort_row(k, r, u)
        res[r, R.REWARD_PROGRESS] = r_prog
        res[r, R.REWARD_BRAKE] = r_brake
        total = total + r_prog + r_brake
    res[r, R.REWARD] = total


# ------------------------------------------------------------------------------ kernels
PARALLEL_MIN_BATCH = 512  #: batches at least this large use the multi-threaded kernel


@jitable
def work_buffer(n_obs):
    """Scratch of one env's step: rows 0-4 the RK4 stages (rows 0-1 the linear model's input
    and old state), row 5 the plant input, row 6 the observation before clipping."""
    return np.empty((7, max(N_NL, n_obs)))


#: the result slots the observation reads (the brake entries of v1): cleared at an episode's start
OBSERVED_RESULTS = np.array(
    [R.BRAKING, R.BRAKE_USE_FRONT, R.BRAKE_USE_DRIVE, R.BRAKE_USE_TRAILER], dtype=np.int64
)


@jitable
def start_state(z, ey0, epsi0, psi0, speed):
    """The nonlinear state row ``z`` (:class:`~trailer_env.envs.layout.Nl`) at the start of an
    episode: offset, heading error and articulation, at ``speed``, all else zero (the Python
    and the compiled reset)."""
    z[:] = 0.0
    z[Nl.Y], z[Nl.THETA1], z[Nl.PSI], z[Nl.U] = ey0, epsi0, psi0, speed
    z[Nl.EY], z[Nl.EPSI] = ey0, epsi0


@jitable
def start_row(k, r, speed, slots):
    """Env ``r``'s per-episode arrays at the start of an episode (the Python and the compiled
    reset): its speed, the step counter, the previous actions, accelerations, brake pressures
    and history cleared, and the result ``slots`` the first observation reads."""
    k.speed0[r] = speed
    k.t[r] = 0
    k.prev_a[r, :] = 0.0
    k.ay[r] = 0.0
    k.ax[r] = 0.0
    k.brk[r, :] = 0.0
    for q in range(slots.size):
        k.res[r, slots[q]] = 0.0
    k.hist_len[r] = 0


_KERNELS = BatchKernels(Arrays, step_row, observe_row, work_buffer)  # the compiled ones on first use


def _compiled() -> dict:
    """The compiled kernels (built, or loaded from numba's cache, on first use)."""
    return _KERNELS.compiled()


def observe(k: Arrays, r: int, use_numba: bool) -> float:
    """:func:`observe_row` for env ``r`` (compiled with numba, else in Python; identical results)."""
    return _KERNELS.observe(k, r, use_numba)


def batch_kernel(n: int, use_numba: bool, threaded: bool | None = None):
    """The function that runs :func:`step_row` for every env of a batch of ``n``, called as
    ``fn(*arrays)`` with an :class:`Arrays`.

    :param threaded: the multi-threaded kernel (numba's threads) or the serial one; ``None``:
        threaded from :data:`PARALLEL_MIN_BATCH` rows.  Rows are independent: the same bits
        either way.  A threaded kernel brings GNU OpenMP's rules to the process (docs/env.md).
    """
    return _KERNELS.batch_kernel(n, use_numba, threaded, PARALLEL_MIN_BATCH)
