"""Open-loop steering manoeuvres of the thesis (Appendix B, Figs B-1..B-4) and their simulation.

Two steer inputs, pure functions of time (``delta`` is the front road-wheel angle, + left):

* ``"constant-turn"``: :func:`step_steer`, the constant-radius turn of Fig. B-4;
* ``"lane-change"``: :func:`single_sine_steer`, the lane change of Figs B-1..B-3.

The thesis (Ch. 3, Appendix C's Simulink diagrams) does not print either profile.  The lane change
here is one full period of a sine-wave steer, ``delta = A sin(2 pi (t - t0) / T)`` on
``[t0, t0 + T]`` and zero elsewhere, with ``T = 2.5 s`` (0.4 Hz): the steer input of the single
lane change of ISO 14791 (lateral stability of heavy combinations), the manoeuvre used to measure
rearward amplification.  It returns the steer to zero; the combination ends on a heading close
to (not exactly) the initial one, displaced sideways.

:func:`run_linear_manoeuvre` integrates the corrected linear model (:mod:`trailer_env.physics.linear`,
thesis Eq. 3.1/3.2) together with the global kinematics (Eq. 3.3/3.4 and ``theta1dot = r1``) and
returns a :class:`Trajectory`.  A different vehicle model (e.g. a nonlinear one) can produce the
same :class:`Trajectory` with :func:`steer_profile`, :func:`integrate_piecewise` and
:func:`trajectory_from_states`; :data:`MODELS` lists the models implemented here.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from trailer_env._io import atomic_path
from trailer_env.physics import kinematics
from trailer_env.physics.linear import LinState, state_space
from trailer_env.physics.params import VehicleParams

MANOEUVRES = ("constant-turn", "lane-change")  #: manoeuvre names accepted everywhere
MODELS = ("linear",)  #: vehicle models with a simulation function in this module
CSV_COLUMNS = (
    "t",
    "x_tractor",
    "y_tractor",
    "x_hitch",
    "y_hitch",
    "x_trailer",
    "y_trailer",
    "articulation",
)  #: header of :func:`trajectory_to_csv` (SI units, radians)

MAX_SPEED = 100.0  #: [m/s] upper bound accepted for the forward speed (linear model)
MAX_STEER = math.pi / 4  #: [rad] bound on |road-wheel angle| (45 deg, beyond any lock angle)
MAX_DURATION = 3600.0  #: [s]
RTOL, ATOL = 1e-9, 1e-12  #: solve_ivp tolerances

#: [rad] validity bound of the linear model: :func:`run_linear_manoeuvre` stops the integration
#: when ``|psi|`` reaches it.  The model linearises ``sin psi ~ psi`` and ``cos psi ~ 1`` in the
#: hitch kinematics (at 30 deg ``cos psi`` is 0.87, a 13 % error) and keeps the tyres in their
#: linear range; 30 deg is also the jackknife criterion's articulation-error limit
#: (:class:`trailer_env.physics.jackknife.JackknifeCriteria`).  Above the critical speed the
#: linear model diverges exponentially and without the bound would report meaningless angles.
LINEAR_ARTICULATION_LIMIT = math.radians(30.0)
#: [rad] the same bound on the tractor's body slip angle ``|atan(V1 / U)|`` (the model takes
#: ``V1 << U``; 30 deg is the spin-out criterion's slip limit): above the critical speed the
#: combination can spin out (the tractor yaws ever faster) with the articulation still small.
LINEAR_SLIP_LIMIT = math.radians(30.0)
ARTICULATION_MARKS_DEG = (15.0, 30.0)  #: [deg] |articulation| levels whose crossing times are reported


class DivergedError(ArithmeticError):
    """A simulation reached a non-finite state (the model left its range of validity)."""


def _check(name: str, value: Any, lo: float, hi: float, *, lo_open: bool = False, unit: str = "") -> float:
    """``float(value)`` if finite and in the range, else a ValueError naming both."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} is not a number") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise ValueError(
            f"{name}={value!r}{' ' + unit if unit else ''} is outside the allowed range "
            f"{bracket}{lo:g}, {hi:g}]"
        )
    return v


# ---------------------------------------------------------------------------------------------
# Steer profiles
# ---------------------------------------------------------------------------------------------
def _scalar_or_array(x: np.ndarray) -> np.ndarray | float:
    return float(x) if x.ndim == 0 else x


def step_steer(t: ArrayLike, amplitude: float, t0: float = 0.0, ramp: float = 0.0) -> np.ndarray | float:
    """Step (optionally ramped) steer for the constant-radius turn (thesis Fig. B-4).

    ``delta(t) = 0`` for ``t < t0``; ``A (t - t0) / ramp`` for ``t0 <= t < t0 + ramp``;
    ``A`` for ``t >= t0 + ramp`` (with ``ramp = 0`` a pure step, ``delta(t0) = A``).

    :param t: time(s) [s], float or array
    :param amplitude: final road-wheel angle ``A`` [rad], + left
    :param t0: start of the steer [s], >= 0
    :param ramp: duration of the linear ramp to ``A`` [s], >= 0
    :return: ``delta`` [rad], a float for a scalar ``t``, else an array shaped like ``t``
    """
    t0 = _check("t0", t0, 0.0, MAX_DURATION, unit="s")
    ramp = _check("ramp", ramp, 0.0, MAX_DURATION, unit="s")
    t = np.asarray(t, dtype=float)
    if ramp > 0.0:
        frac = np.clip((t - t0) / ramp, 0.0, 1.0)
    else:
        frac = (t >= t0).astype(float)
    return _scalar_or_array(float(amplitude) * frac)


def single_sine_steer(
    t: ArrayLike, amplitude: float, period: float = 2.5, t0: float = 0.5
) -> np.ndarray | float:
    """One full sine period of steer, the lane change (thesis Figs B-1..B-3).

    ``delta(t) = A sin(2 pi (t - t0) / T)`` for ``t0 <= t <= t0 + T``, zero elsewhere: left for
    the first half period, right for the second.  The thesis gives no profile; ``T = 2.5 s``
    (0.4 Hz) is the single-period sine steer of ISO 14791's single lane change, the test input
    for rearward amplification.

    :param t: time(s) [s], float or array
    :param amplitude: peak road-wheel angle ``A`` [rad], + left first
    :param period: duration ``T`` of the one sine period [s], > 0
    :param t0: start of the steer [s], >= 0
    :return: ``delta`` [rad], a float for a scalar ``t``, else an array shaped like ``t``
    """
    period = _check("period", period, 0.0, MAX_DURATION, lo_open=True, unit="s")
    t0 = _check("t0", t0, 0.0, MAX_DURATION, unit="s")
    t = np.asarray(t, dtype=float)
    on = (t >= t0) & (t <= t0 + period)
    return _scalar_or_array(np.where(on, float(amplitude) * np.sin(2 * np.pi * (t - t0) / period), 0.0))


@dataclass(frozen=True)
class SteerProfile:
    """A steer input ``delta(t)`` with the times an integrator must not step across."""

    manoeuvre: str  #: one of :data:`MANOEUVRES`
    function: Callable[[ArrayLike], np.ndarray | float]  #: ``t -> delta`` [rad]
    breakpoints: tuple[float, ...]  #: [s] kinks or jumps of the profile
    time_scale: float  #: [s] shortest feature of the profile (``inf`` for a pure step)

    def __call__(self, t: ArrayLike) -> np.ndarray | float:
        """``delta(t)`` [rad]."""
        return self.function(t)


_PROFILE_OPTIONS = {"constant-turn": ("t0", "ramp"), "lane-change": ("period", "t0")}


def steer_profile(manoeuvre: str, amplitude: float, **profile_kwargs: float) -> SteerProfile:
    """The steer input of a named manoeuvre.

    :param manoeuvre: ``"constant-turn"`` (:func:`step_steer`) or ``"lane-change"``
        (:func:`single_sine_steer`)
    :param amplitude: steer amplitude [rad], + left
    :param profile_kwargs: options of the profile function (``t0``, ``ramp`` / ``period``, ``t0``)
    """
    if manoeuvre not in MANOEUVRES:
        raise ValueError(f"unknown manoeuvre {manoeuvre!r}; choose from {', '.join(MANOEUVRES)}")
    amplitude = _check("steer amplitude", amplitude, -MAX_STEER, MAX_STEER, unit="rad")
    allowed = _PROFILE_OPTIONS[manoeuvre]
    bad = sorted(set(profile_kwargs) - set(allowed))
    if bad:
        raise ValueError(
            f"unknown option(s) {', '.join(bad)} for manoeuvre {manoeuvre!r}; allowed: {', '.join(allowed)}"
        )
    if manoeuvre == "constant-turn":
        fn = functools.partial(step_steer, amplitude=amplitude, **profile_kwargs)
        fn(t=0.0)  # validates the options
        t0, ramp = float(profile_kwargs.get("t0", 0.0)), float(profile_kwargs.get("ramp", 0.0))
        return SteerProfile(manoeuvre, fn, (t0, t0 + ramp), ramp if ramp > 0 else math.inf)
    fn = functools.partial(single_sine_steer, amplitude=amplitude, **profile_kwargs)
    fn(t=0.0)
    t0, period = float(profile_kwargs.get("t0", 0.5)), float(profile_kwargs.get("period", 2.5))
    return SteerProfile(manoeuvre, fn, (t0, t0 + period), period)


# ---------------------------------------------------------------------------------------------
# Trajectory
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Trajectory:
    """A simulated manoeuvre, sampled at the times ``t`` (all arrays read-only, SI units).

    ``states`` holds the body-axis state in :class:`~trailer_env.physics.linear.LinState` order
    ``[V1, r1, r2, psi]``; ``X, Y, theta1`` the tractor cg and heading in the global frame;
    hitch and trailer cg follow from thesis Eq. 3.5-3.8.  ``speed`` is the forward speed at each
    sample (constant for the linear model; a model with braking may vary it).
    """

    t: np.ndarray  #: (n,) [s]
    states: np.ndarray  #: (n, 4) [m/s, rad/s, rad/s, rad]
    steer: np.ndarray  #: (n,) front road-wheel angle [rad]
    X: np.ndarray  #: (n,) tractor cg [m]
    Y: np.ndarray  #: (n,) tractor cg [m]
    theta1: np.ndarray  #: (n,) tractor heading [rad]
    x_hitch: np.ndarray  #: (n,) [m]
    y_hitch: np.ndarray  #: (n,) [m]
    x_trailer: np.ndarray  #: (n,) trailer cg [m]
    y_trailer: np.ndarray  #: (n,) trailer cg [m]
    articulation: np.ndarray  #: (n,) psi = theta2 - theta1 [rad]
    speed: np.ndarray  #: (n,) forward speed U [m/s]
    preset: str  #: name of the parameter set
    model: str  #: e.g. "linear"
    manoeuvre: str  #: one of :data:`MANOEUVRES`
    #: why the simulation ended before the requested duration ("" if it did not)
    stop_reason: str = ""
    #: terminal stability event (:class:`trailer_env.physics.jackknife.Event` name, lower case)
    #: when the model classifies one ("" if it does not, "none" if none happened)
    event: str = ""
    event_time: float | None = None  #: [s] time the event's terminal criterion was met

    def __post_init__(self) -> None:
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if n < 1:
            raise ValueError(f"Trajectory: t must be a non-empty 1-D array, got shape {np.shape(self.t)}")
        for name in (
            "t",
            "states",
            "steer",
            "X",
            "Y",
            "theta1",
            "x_hitch",
            "y_hitch",
            "x_trailer",
            "y_trailer",
            "articulation",
            "speed",
        ):
            arr = np.array(getattr(self, name), dtype=float)  # private copy
            want = (n, len(LinState)) if name == "states" else (n,)
            if arr.shape != want:
                raise ValueError(f"Trajectory: {name} has shape {arr.shape}, expected {want}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def theta2(self) -> np.ndarray:
        """Trailer heading ``theta1 + psi`` [rad]."""
        return kinematics.trailer_heading(self.theta1, self.articulation)

    @property
    def yaw_rate(self) -> np.ndarray:
        """Tractor yaw rate r1 [rad/s]."""
        return self.states[:, LinState.R1]

    def articulation_crossing(self, level_deg: float) -> float | None:
        """First time [s] ``|articulation|`` reaches ``level_deg`` (linear interpolation), or None."""
        return crossing_time(self.t, np.abs(self.articulation), math.radians(level_deg))

    def summary(self) -> dict[str, float | str | None]:
        """Headline numbers: final heading, peak |articulation|, final lateral offset, and more.

        Also the times ``|articulation|`` crossed :data:`ARTICULATION_MARKS_DEG` (None: never),
        the stop reason and the classified event (see the fields of the same names).
        """
        marks: dict[str, float | str | None] = {
            f"articulation_{level:g}deg_time_s": self.articulation_crossing(level)
            for level in ARTICULATION_MARKS_DEG
        }
        return {
            "duration_s": float(self.t[-1] - self.t[0]),
            "final_heading_deg": math.degrees(float(self.theta1[-1])),
            "final_articulation_deg": math.degrees(float(self.articulation[-1])),
            "peak_articulation_deg": math.degrees(float(np.max(np.abs(self.articulation)))),
            "peak_yaw_rate_deg_s": math.degrees(float(np.max(np.abs(self.yaw_rate)))),
            "final_x_m": float(self.X[-1]),
            "final_y_m": float(self.Y[-1]),
            "final_trailer_offset_m": float(self.y_trailer[-1] - self.Y[-1]),
            **marks,
            "stop_reason": self.stop_reason,
            "event": self.event,
            "event_time_s": self.event_time,
        }


def crossing_time(t: ArrayLike, values: ArrayLike, level: float) -> float | None:
    """First time ``values`` reaches ``level`` (interpolated between samples), or None if never.

    :param t: increasing sample times (n,) [s]
    :param values: samples (n,)
    :param level: the threshold
    """
    t, v = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    hit = np.flatnonzero(v >= level * (1.0 - 1e-12))  # a stop exactly at the level counts
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0 or v[k] == v[k - 1]:
        return float(t[k])
    return float(t[k - 1] + (level - v[k - 1]) / (v[k] - v[k - 1]) * (t[k] - t[k - 1]))


def trajectory_from_states(
    params: VehicleParams,
    t: np.ndarray,
    states: np.ndarray,
    steer: np.ndarray,
    X: np.ndarray,
    Y: np.ndarray,
    theta1: np.ndarray,
    speed: np.ndarray | float,
    *,
    model: str,
    manoeuvre: str,
    **extra: Any,
) -> Trajectory:
    """Build a :class:`Trajectory` from body states and the tractor's global pose (any model).

    :param params: vehicle parameters (``d`` and ``e`` place hitch and trailer, Eq. 3.5-3.8)
    :param t: sample times (n,) [s]
    :param states: (n, 4) ``[V1, r1, r2, psi]``
    :param steer: (n,) road-wheel angle [rad]
    :param X: (n,) tractor cg [m]
    :param Y: (n,) tractor cg [m]
    :param theta1: (n,) tractor heading [rad]
    :param speed: forward speed [m/s], a float or (n,)
    :param model: model name recorded in the trajectory
    :param manoeuvre: manoeuvre name recorded in the trajectory
    :param extra: the optional fields ``stop_reason``, ``event``, ``event_time``
    """
    states = np.asarray(states, dtype=float)
    psi = states[:, LinState.PSI]
    xh, yh = kinematics.hitch_position(X, Y, theta1, params)  # Eq. 3.5/3.6
    xt, yt = kinematics.trailer_position(X, Y, theta1, psi, params)  # Eq. 3.7/3.8
    return Trajectory(
        t=t,
        states=states,
        steer=steer,
        X=X,
        Y=Y,
        theta1=theta1,
        x_hitch=xh,
        y_hitch=yh,
        x_trailer=xt,
        y_trailer=yt,
        articulation=psi,
        speed=np.broadcast_to(np.asarray(speed, dtype=float), np.shape(t)),
        preset=params.name,
        model=model,
        manoeuvre=manoeuvre,
        **extra,
    )


# ---------------------------------------------------------------------------------------------
# Integration
# ---------------------------------------------------------------------------------------------
def time_grid(duration: float, dt: float) -> np.ndarray:
    """Output times ``0, dt, ..., duration`` (``duration`` rounded to a whole number of ``dt``).

    :param duration: [s], in (0, 3600]
    :param dt: sample interval [s], in (0, duration]
    """
    duration = _check("duration", duration, 0.0, MAX_DURATION, lo_open=True, unit="s")
    dt = _check("dt", dt, 0.0, duration, lo_open=True, unit="s")
    n = int(round(duration / dt))
    return np.arange(n + 1) * dt


class Integrated(NamedTuple):
    """Result of :func:`integrate_piecewise`."""

    t: np.ndarray  #: (m,) the output times reached; with a stop, then the stop time
    y: np.ndarray  #: (m, len(y0)) the states at ``t``
    stop_time: float | None  #: [s] when ``stop_when`` reached zero (None: ran to the end)


def integrate_piecewise(
    rhs: Callable[[float, np.ndarray, float], np.ndarray],
    y0: np.ndarray,
    t_eval: np.ndarray,
    profile: SteerProfile,
    *,
    method: str = "DOP853",
    stop_when: Callable[[float, np.ndarray], float] | None = None,
) -> Integrated:
    """Integrate ``ydot = rhs(t, y, delta(t))`` over ``t_eval``, restarting at each breakpoint.

    The profile's jumps and kinks are integration boundaries, so no step straddles them; inside a
    segment the steer is evaluated just left of the segment end (a step at ``t0`` acts from ``t0``
    on).  ``max_step`` is 1/40 of the profile's time scale (at most 1/50 of the run).

    :param rhs: ``(t, y, delta) -> ydot``, must not modify ``y``
    :param y0: initial state
    :param t_eval: increasing output times starting at the initial time
    :param profile: steer input
    :param method: a :func:`scipy.integrate.solve_ivp` method
    :param stop_when: ``(t, y) -> g``, positive at ``y0``: the integration ends where ``g`` reaches
        zero (a terminal :func:`~scipy.integrate.solve_ivp` event), the result then holds the
        output times before it and the stop time with its state
    :return: the output times reached, the states there and the stop time
    """
    t_eval = np.asarray(t_eval, dtype=float)
    t_start, t_end = float(t_eval[0]), float(t_eval[-1])
    max_step = min(profile.time_scale / 40.0, (t_end - t_start) / 50.0)
    edges = [t_start, *sorted(b for b in set(profile.breakpoints) if t_start < b < t_end), t_end]
    out = np.empty((t_eval.size, np.size(y0)))
    y = np.array(y0, dtype=float)
    events = None
    if stop_when is not None:

        def event(t: float, yy: np.ndarray) -> float:
            return stop_when(t, yy)

        event.terminal = True  # type: ignore[attr-defined]
        events = [event]
    for k, (ta, tb) in enumerate(itertools.pairwise(edges)):
        last = k == len(edges) - 2
        mask = (t_eval >= ta) & ((t_eval <= tb) if last else (t_eval < tb))
        t_left = tb - 1e-9 * (tb - ta)

        def seg_rhs(t: float, yy: np.ndarray, _ta: float = ta, _tl: float = t_left) -> np.ndarray:
            return rhs(t, yy, float(profile(min(max(t, _ta), _tl))))

        t_seg = t_eval[mask]
        if t_seg.size == 0 or t_seg[-1] < tb:
            t_seg = np.append(t_seg, tb)  # also report the segment's end state
        sol = solve_ivp(
            seg_rhs,
            (ta, tb),
            y,
            method=method,
            t_eval=t_seg,
            rtol=RTOL,
            atol=ATOL,
            max_step=max_step,
            events=events,
        )
        if not sol.success:
            raise RuntimeError(f"integration failed on [{ta:g}, {tb:g}] s: {sol.message}")
        if sol.status == 1:  # the stop event
            t_stop = float(sol.t_events[0][0])
            n_before = int(np.count_nonzero(t_eval < t_stop))
            n_seg = n_before - int(np.count_nonzero(t_eval < ta))
            idx = np.flatnonzero(mask)[:n_seg]
            out[idx] = sol.y.T[:n_seg]
            t_out = np.append(t_eval[:n_before], t_stop)
            y_out = np.vstack([out[:n_before], sol.y_events[0][0]])
            return Integrated(t_out, y_out, t_stop)
        out[mask] = sol.y.T[: int(mask.sum())]
        y = sol.y[:, -1]
    return Integrated(t_eval, out, None)


# Augmented state of the linear simulation: body states, then the global pose.
_X, _Y, _TH = len(LinState), len(LinState) + 1, len(LinState) + 2


def run_linear_manoeuvre(
    params: VehicleParams,
    manoeuvre: str,
    speed: float,
    steer_rad: float,
    duration: float,
    dt: float = 0.01,
    **profile_kwargs: float,
) -> Trajectory:
    """Simulate a manoeuvre with the corrected linear model at constant speed.

    Integrates ``xdot = A x + B delta(t)`` (thesis Eq. 3.2, :func:`~trailer_env.physics.linear.state_space`)
    augmented with the global pose: ``Xdot, Ydot`` from Eq. 3.3/3.4 and ``theta1dot = r1``.
    Starts at rest state zero (straight running), tractor cg at the origin heading +X.

    The integration stops where ``|psi|`` reaches :data:`LINEAR_ARTICULATION_LIMIT` (30 deg)
    or the tractor's body slip angle reaches :data:`LINEAR_SLIP_LIMIT` (30 deg), the model's
    validity bounds (a terminal event, so a diverging run above the critical speed ends in
    bounded time): the trajectory then ends at that time and its ``stop_reason`` says so.

    :param params: vehicle parameters
    :param manoeuvre: ``"constant-turn"`` or ``"lane-change"``
    :param speed: constant forward speed U [m/s], in (0, 100]
    :param steer_rad: steer amplitude [rad], in [-pi/4, pi/4], + left
    :param duration: simulated time [s], in (0, 3600]
    :param dt: output sample interval [s]
    :param profile_kwargs: options of the steer profile (see :func:`steer_profile`)
    """
    U = _check("speed", speed, 0.0, MAX_SPEED, lo_open=True, unit="m/s")
    profile = steer_profile(manoeuvre, steer_rad, **profile_kwargs)
    t = time_grid(duration, dt)
    A, B = state_space(params, U)
    b = B[:, 0]

    def rhs(_t: float, y: np.ndarray, delta: float) -> np.ndarray:
        x = y[:_X]
        dy = np.empty_like(y)
        dy[:_X] = A @ x + b * delta  # Eq. 3.2
        dy[_X], dy[_Y] = kinematics.planar_velocity(U, x[LinState.V1], y[_TH])  # Eq. 3.3/3.4
        dy[_TH] = x[LinState.R1]  # theta1dot = r1
        return dy

    def margins(y: np.ndarray) -> tuple[float, float]:
        slip = math.atan(abs(float(y[LinState.V1])) / U)
        return LINEAR_ARTICULATION_LIMIT - abs(float(y[LinState.PSI])), LINEAR_SLIP_LIMIT - slip

    t, y, t_stop = integrate_piecewise(
        rhs, np.zeros(len(LinState) + 3), t, profile, stop_when=lambda _t, y: min(margins(y))
    )
    stop_reason = ""
    if t_stop is not None:
        psi_margin, slip_margin = margins(y[-1])
        what, limit = (
            ("|articulation|", LINEAR_ARTICULATION_LIMIT)
            if psi_margin <= slip_margin
            else ("the tractor body slip angle", LINEAR_SLIP_LIMIT)
        )
        stop_reason = (
            f"{what} reached {math.degrees(limit):g} deg at t = {t_stop:.3f} s: "
            "the linear (small-angle) model is not valid beyond; integration stopped"
        )
    return trajectory_from_states(
        params,
        t,
        y[:, :_X],
        np.asarray(profile(t)),
        y[:, _X],
        y[:, _Y],
        y[:, _TH],
        U,
        model="linear",
        manoeuvre=manoeuvre,
        stop_reason=stop_reason,
    )


# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------
def trajectory_to_csv(traj: Trajectory, path: str | os.PathLike) -> Path:
    """Write the global paths as CSV with the columns :data:`CSV_COLUMNS`, atomically.

    The file is written to a temporary file in the target directory and moved into place with
    :func:`os.replace`, so a reader never sees a partial file.

    :param traj: the trajectory
    :param path: output file; its directory must exist
    :return: the path written
    """
    path = Path(path)
    data = np.column_stack(
        [
            traj.t,
            traj.X,
            traj.Y,
            traj.x_hitch,
            traj.y_hitch,
            traj.x_trailer,
            traj.y_trailer,
            traj.articulation,
        ]
    )
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        np.savetxt(fh, data, fmt="%.12g", delimiter=",", header=",".join(CSV_COLUMNS), comments="")
    return path
