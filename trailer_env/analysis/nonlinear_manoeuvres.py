"""The thesis manoeuvres on the nonlinear model (same :class:`~trailer_env.analysis.manoeuvres.Trajectory`).

The steer profile of :mod:`trailer_env.analysis.manoeuvres` is the *command* to a fast steering actuator
(20 ms lag, 10 rad/s rate limit: close to the linear model's ideal steer), held over each
output step; RK4 with ``n_sub`` sub-steps per step.  A braking scenario applies a demand to one
axle from a start time on, with the speed then free (``hold = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trailer_env.analysis.manoeuvres import Trajectory, steer_profile, time_grid, trajectory_from_states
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
    """Integrate a manoeuvre on the nonlinear model; returns a :class:`Trajectory`."""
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
        out[k] = x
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
    )
