"""Yaw inertia from a compound-pendulum test (thesis Ch. 5, Eq. 5.1; Appendix D).

A body of mass ``m`` hung from a pivot a distance ``r_g`` above its cg swings with period
``tau = 2 pi sqrt(I_pivot / (m g r_g))``; with ``I_pivot = I_cg + m r_g^2`` (parallel axes)

    I_cg = m r_g (g (tau / 2 pi)^2 - r_g)                                   (thesis Eq. 5.1)

The equation is right as printed; Table D-3/D-6 list ``tau`` in "1/s" (it is seconds) and the
inertias in "kg m^4" (kg m^2).  ``I_cg`` is a small difference of two large terms, so it is very
sensitive to ``tau`` and ``r_g``: :func:`pendulum_inertia_from_trials` propagates the scatter of
the ten timed trials to a standard error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trailer_env.physics.params import G

# Thesis Appendix D, Table D-2: total time of 20 oscillations, ten trials (scale tractor).
TRACTOR_TRIAL_TIMES_S = (31.57, 31.03, 31.10, 31.44, 31.47, 31.22, 31.22, 31.53, 31.32, 31.29)
# Thesis Appendix D, Table D-5: total time of 20 oscillations, ten trials (scale trailer+container).
TRAILER_TRIAL_TIMES_S = (39.06, 38.82, 38.68, 39.80, 39.18, 38.24, 38.70, 38.64, 39.01, 38.74)
OSCILLATIONS_PER_TRIAL = 20
TRACTOR_MASS_KG = 3.08  # Table D-3
TRACTOR_PIVOT_M = 0.53  # Table D-3, r_g
TRAILER_MASS_KG = 5.21  # Table D-6 (chassis 1.39 + container 3.82, Table D-7)
TRAILER_PIVOT_M = 0.64  # Table D-6, r_g


def pendulum_inertia(mass: float, r_g: float, period: float, g: float = G) -> float:
    """Yaw inertia about the cg [kg m^2] from thesis Eq. 5.1.

    :param mass: body mass [kg], > 0
    :param r_g: pivot to cg distance [m], > 0
    :param period: period of one oscillation [s], > 0
    :param g: gravitational acceleration [m/s^2]
    """
    for name, value in (("mass", mass), ("r_g", r_g), ("period", period), ("g", g)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"pendulum_inertia: {name}={value!r} must be finite and > 0")
    inertia = mass * r_g * (g * (period / (2 * math.pi)) ** 2 - r_g)
    if inertia <= 0:
        raise ValueError(
            f"pendulum_inertia: period {period:g} s is too short for r_g={r_g:g} m "
            f"(needs tau > 2 pi sqrt(r_g/g) = {2 * math.pi * math.sqrt(r_g / g):.4f} s)"
        )
    return inertia


@dataclass(frozen=True)
class PendulumResult:
    """Inertia estimate from repeated timed trials."""

    mass: float  #: [kg]
    r_g: float  #: [m]
    period_mean: float  #: [s] mean period of one oscillation
    period_std: float  #: [s] sample standard deviation of the per-trial period
    inertia: float  #: [kg m^2] Eq. 5.1 at the mean period
    inertia_se: float  #: [kg m^2] standard error of ``inertia`` from the trial scatter
    inertia_trial_std: float  #: [kg m^2] spread of the per-trial inertias (sample std)
    dI_dr_g: float  #: [kg m] sensitivity to the pivot distance (for a measurement error budget)
    n_trials: int


def pendulum_inertia_from_trials(
    mass: float,
    r_g: float,
    trial_times: tuple[float, ...] | list[float],
    oscillations: int,
    g: float = G,
) -> PendulumResult:
    """Eq. 5.1 at the mean period of the trials, with the uncertainty the trials imply.

    The standard error propagates the standard error of the mean period linearly,
    ``dI/dtau = 2 m r_g g tau / (2 pi)^2``.
    """
    times = np.asarray(trial_times, dtype=float)
    if times.ndim != 1 or times.size < 2 or oscillations < 1:
        raise ValueError("need at least two trials and one oscillation per trial")
    periods = times / oscillations
    tau = float(periods.mean())
    tau_std = float(periods.std(ddof=1))
    inertia = pendulum_inertia(mass, r_g, tau, g)
    dI_dtau = 2.0 * mass * r_g * g * tau / (2 * math.pi) ** 2
    per_trial = np.array([pendulum_inertia(mass, r_g, float(t), g) for t in periods])
    return PendulumResult(
        mass=mass,
        r_g=r_g,
        period_mean=tau,
        period_std=tau_std,
        inertia=inertia,
        inertia_se=dI_dtau * tau_std / math.sqrt(periods.size),
        inertia_trial_std=float(per_trial.std(ddof=1)),
        dI_dr_g=mass * (g * (tau / (2 * math.pi)) ** 2 - 2.0 * r_g),
        n_trials=int(periods.size),
    )


def scale_tractor_inertia() -> PendulumResult:
    """Scale tractor, thesis Tables D-2/D-3 (the thesis reports 0.129 kg m^2)."""
    return pendulum_inertia_from_trials(
        TRACTOR_MASS_KG, TRACTOR_PIVOT_M, TRACTOR_TRIAL_TIMES_S, OSCILLATIONS_PER_TRIAL
    )


def scale_trailer_inertia() -> PendulumResult:
    """Scale trailer with container, thesis Tables D-5/D-6 (the thesis reports 0.98 kg m^2)."""
    return pendulum_inertia_from_trials(
        TRAILER_MASS_KG, TRAILER_PIVOT_M, TRAILER_TRIAL_TIMES_S, OSCILLATIONS_PER_TRIAL
    )
