"""The thesis manoeuvres on the nonlinear model (same :class:`~trailer_env.analysis.manoeuvres.Trajectory`).

The steer profile of :mod:`trailer_env.analysis.manoeuvres` is the *command* to a fast steering actuator
(20 ms lag, 10 rad/s rate limit: close to the linear model's ideal steer), held over each
output step; RK4 with ``n_sub`` sub-steps per step.  A braking scenario applies a demand to one
axle from a start time on, with the speed then free (``hold = 0``).

The forward speed is capped at :data:`MAX_SPEED` (40 m/s); a state that stops being finite
raises :class:`~trailer_env.analysis.manoeuvres.DivergedError` naming the time.  The trajectory
carries the terminal stability event (:func:`stability_event`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trailer_env.analysis.manoeuvres import (
    DivergedError,
    Trajectory,
    _check,
    steer_profile,
    time_grid,
    trajectory_from_states,
)
from trailer_env.physics import jackknife as jk
from trailer_env.physics.nonlinear import (
    NLState,
    PlantConfig,
    make_input,
    plant_vector,
    rk4_step,
    straight_state,
)
from trailer_env.physics.params import VehicleParams

AXLES = {"front": 0, "drive": 1, "trailer": 2}

#: [m/s] upper bound of the forward speed (144 km/h): well above any heavy truck's governed
#: speed (about 25 m/s) and the range the tyre models and the env's scenarios cover
MAX_SPEED = 40.0
#: without braking, the stability event is sought from the steer's end plus this many trailer
#: wheelbases ``e + h`` travelled (the trailer's path relaxes over about one wheelbase of travel)
SETTLE_LENGTHS = 3.0


@dataclass(frozen=True)
class BrakingScenario:
    """Brake ``axle`` with ``demand`` (fraction of mu Fz; 1 locks) from ``start`` [s] on."""

    axle: str = "drive"
    start: float = 2.0
    demand: float = 1.0

    def __post_init__(self) -> None:
        if self.axle not in AXLES:
            raise ValueError(f"braking axle {self.axle!r}; choose one of {sorted(AXLES)}")
        if not (0.0 <= self.demand <= 1.0):
            raise ValueError(f"braking demand {self.demand!r} must be in [0, 1]")
        if not self.start >= 0.0:
            raise ValueError(f"braking start {self.start!r} s must be >= 0")


def run_nonlinear_manoeuvre(
    params: VehicleParams,
    manoeuvre: str,
    speed: float,
    steer_rad: float,
    duration: float,
    dt: float = 0.01,
    tyre: str = "fiala",
    mu: float = 0.8,
    braking: BrakingScenario | None = None,
    n_sub: int = 4,
    **profile_kwargs: float,
) -> Trajectory:
    """Integrate a manoeuvre on the nonlinear model; returns a :class:`Trajectory`.

    :param speed: initial forward speed [m/s], in (0, :data:`MAX_SPEED`]
    :raises DivergedError: the state became non-finite
    """
    speed = _check("speed", speed, 0.0, MAX_SPEED, lo_open=True, unit="m/s")
    cfg = PlantConfig(tyre=tyre, mu=mu, steer_tau=0.02, steer_rate_max=10.0)
    P = plant_vector(params, cfg)
    T = cfg.tyre_id
    profile = steer_profile(manoeuvre, steer_rad, **profile_kwargs)
    t = time_grid(duration, dt)
    x = straight_state(speed)
    out = np.empty((t.size, x.size))
    out[0] = x
    for k in range(1, t.size):
        brakes = [0.0, 0.0, 0.0]
        hold = 1.0
        if braking is not None and t[k - 1] >= braking.start:
            brakes[AXLES[braking.axle]] = braking.demand
            hold = 0.0
        u = make_input(float(profile(t[k - 1])), brakes, 0.0, hold)
        x = rk4_step(x, u, P, T, t[k] - t[k - 1], n_sub)
        if not np.all(np.isfinite(x)):
            raise DivergedError(
                f"the nonlinear model's state became non-finite at t = {t[k]:.3f} s "
                f"(speed {speed:g} m/s, mu {mu:g}); simulation stopped"
            )
        out[k] = x
    if braking is not None:  # the path at the braking start (as tests/physics/test_nonlinear.py)
        t_ref = braking.start
    else:  # once the steer is applied and the trailer has settled onto the tractor's path
        t_ref = max(profile.breakpoints) + SETTLE_LENGTHS * (params.e + params.h) / speed
    k_ref = min(int(np.searchsorted(t, t_ref)), t.size - 1)
    kappa = float(out[k_ref, NLState.R1] / out[k_ref, NLState.U])
    locked = braking.axle if braking is not None and braking.demand >= 1.0 else None
    event, event_time = stability_event(out, t, P, k_ref, kappa, locked)
    states = out[:, [NLState.V, NLState.R1, NLState.R2, NLState.PSI]]
    return trajectory_from_states(
        params,
        t,
        states,
        out[:, NLState.DELTA],
        out[:, NLState.X],
        out[:, NLState.Y],
        out[:, NLState.THETA1],
        out[:, NLState.U],
        model=f"nonlinear-{tyre}",
        manoeuvre=manoeuvre,
        event=event.name.lower(),
        event_time=event_time,
    )


def stability_event(
    H: np.ndarray,
    t: np.ndarray,
    P: np.ndarray,
    k_ref: int,
    kappa: float,
    locked_axle: str | None = None,
) -> tuple[jk.Event, float | None]:
    """The terminal stability event of a nonlinear history and the time its criterion was met.

    The reference path is a curve of curvature ``kappa`` from sample ``k_ref`` on; in
    :func:`run_nonlinear_manoeuvre` the curve the combination was on, ``r1 / u``, at the
    braking start (as the lock tests of the nonlinear model), or without braking at the steer's
    end plus :data:`SETTLE_LENGTHS` trailer wheelbases of travel.  Path heading
    ``theta1(k_ref) + kappa s`` with ``s`` the distance travelled since; steady articulation
    ``psi_ss = -(e + h + d - b) kappa``.

    The event is the first sample from ``k_ref`` on where the articulation criterion
    (:func:`~trailer_env.physics.jackknife.articulation_exceeded`: ``|psi - psi_ss|`` > 30 deg
    or ``|psi|`` > 60 deg) is met, classified by :func:`~trailer_env.physics.jackknife.classify`
    over the history up to it (``locked_axle``, a braked axle at demand 1, is the lock).  Without
    one, ``Event.SPIN_OUT`` at the first sample (from the start) where the tractor's body slip
    exceeds the spin-out limit (the whole combination diverging), else ``Event.NONE`` and None.

    :param H: (n, N_STATE) nonlinear states at ``t``
    :param t: sample times (n,) [s]
    :param P: plant vector
    :param k_ref: index of the reference sample
    :param kappa: curvature of the reference path [1/m]
    :param locked_axle: the axle locked at ``k_ref`` ("drive" or "trailer"), if any
    """
    h, th = H[k_ref:], t[k_ref:]
    u = h[:, NLState.U]
    psi_ss = float(jk.steady_articulation(P, kappa))
    speed = np.hypot(u, h[:, NLState.V])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(th))])
    path = h[0, NLState.THETA1] + kappa * s
    artic = np.flatnonzero(jk.articulation_exceeded(h[:, NLState.PSI], psi_ss))
    if artic.size == 0:
        spin = np.flatnonzero(jk.spun_out(H[:, NLState.U], H[:, NLState.V]))  # over the whole run
        return (jk.Event.SPIN_OUT, float(t[spin[0]])) if spin.size else (jk.Event.NONE, None)
    end = int(artic[0])
    w = slice(0, end + 1)
    event = jk.classify(
        h[w, NLState.PSI] - psi_ss,
        (h[:, NLState.THETA1] - path)[w],
        (h[:, NLState.THETA1] + h[:, NLState.PSI] - path)[w],
        locked_axle=locked_axle,
    )
    return event, float(th[end])
