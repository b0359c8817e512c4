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

This module holds the linear simulation and its validity bounds; the steer profiles are in
:mod:`trailer_env.analysis.steer_profiles`, :class:`Trajectory` and its CSV file in
:mod:`trailer_env.analysis.trajectory`, and the piecewise integration in
:mod:`trailer_env.analysis.integration`.  Their public names are importable from here too.
"""

from __future__ import annotations

import math

import numpy as np

from trailer_env.analysis.integration import ATOL, RTOL, Integrated, integrate_piecewise, time_grid
from trailer_env.analysis.steer_profiles import (
    MANOEUVRES,
    MAX_DURATION,
    MAX_STEER,
    SteerProfile,
    _check,
    single_sine_steer,
    steer_profile,
    step_steer,
)
from trailer_env.analysis.trajectory import (
    ARTICULATION_MARKS_DEG,
    CSV_COLUMNS,
    Trajectory,
    crossing_time,
    trajectory_from_states,
    trajectory_to_csv,
)
from trailer_env.physics import kinematics
from trailer_env.physics.linear import LinState, state_space
from trailer_env.physics.params import VehicleParams

__all__ = [
    "ARTICULATION_MARKS_DEG",
    "ATOL",
    "CSV_COLUMNS",
    "LINEAR_ARTICULATION_LIMIT",
    "LINEAR_SLIP_LIMIT",
    "MANOEUVRES",
    "MAX_DURATION",
    "MAX_SPEED",
    "MAX_STEER",
    "MODELS",
    "RTOL",
    "DivergedError",
    "Integrated",
    "SteerProfile",
    "Trajectory",
    "crossing_time",
    "integrate_piecewise",
    "run_linear_manoeuvre",
    "single_sine_steer",
    "step_steer",
    "steer_profile",
    "time_grid",
    "trajectory_from_states",
    "trajectory_to_csv",
]

MODELS = ("linear",)  #: vehicle models with a simulation function in this module
MAX_SPEED = 100.0  #: [m/s] upper bound accepted for the forward speed (linear model)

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


class DivergedError(ArithmeticError):
    """A simulation reached a non-finite state (the model left its range of validity)."""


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
