"""Compound-pendulum yaw inertia (thesis Eq. 5.1, Appendix D) and its uncertainty."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest

from trailer_env.physics import inertia
from trailer_env.physics.inertia import (
    pendulum_inertia,
    pendulum_inertia_from_trials,
    scale_tractor_inertia,
    scale_trailer_inertia,
)

TWO_PI = 2 * math.pi


def test_trial_data_are_the_thesis_tables():
    # Table D-2 / D-5 totals of the ten trials and the printed averages
    assert sum(inertia.TRACTOR_TRIAL_TIMES_S) == pytest.approx(313.19, abs=1e-9)
    assert sum(inertia.TRAILER_TRIAL_TIMES_S) == pytest.approx(388.87, abs=1e-9)
    assert round(sum(inertia.TRACTOR_TRIAL_TIMES_S) / 10, 2) == 31.32
    assert round(sum(inertia.TRAILER_TRIAL_TIMES_S) / 10, 2) == 38.89


def test_tractor_by_hand():
    # Table D-2: 313.19 s for 10 x 20 oscillations -> tau = 313.19/200 = 1.56595 s
    tau = 313.19 / 200
    # tau/(2 pi) = 0.249229; squared 0.0621149; times g = 0.609348 m; minus r_g = 0.079348 m
    lever = 9.81 * (tau / TWO_PI) ** 2 - 0.53
    assert lever == pytest.approx(0.079348, abs=1e-6)
    I_hand = 3.08 * 0.53 * lever  # 1.6324 kg m * 0.079348 m = 0.12953 kg m^2
    assert I_hand == pytest.approx(0.12953, abs=1e-5)
    res = scale_tractor_inertia()
    assert res.period_mean == pytest.approx(1.56595, rel=1e-12)
    assert res.inertia == pytest.approx(I_hand, rel=1e-12)
    assert res.n_trials == 10 and res.mass == 3.08 and res.r_g == 0.53
    # Table D-4 prints 0.129 (truncated); the rounded tau = 1.57 s of Table D-3 would give 0.135:
    assert pendulum_inertia(3.08, 0.53, 1.57) == pytest.approx(0.13468, abs=1e-5)


def test_trailer_by_hand():
    # Table D-5: 388.87 s for 10 x 20 oscillations -> tau = 1.94435 s
    tau = 388.87 / 200
    # tau/(2 pi) = 0.309453; squared 0.0957611; times g = 0.939416 m; minus r_g = 0.299416 m
    lever = 9.81 * (tau / TWO_PI) ** 2 - 0.64
    assert lever == pytest.approx(0.299416, abs=1e-6)
    I_hand = 5.21 * 0.64 * lever  # 3.3344 kg m * 0.299416 m = 0.99837 kg m^2
    assert I_hand == pytest.approx(0.99837, abs=1e-5)
    res = scale_trailer_inertia()
    assert res.period_mean == pytest.approx(1.94435, rel=1e-12)
    assert res.inertia == pytest.approx(I_hand, rel=1e-12)
    # Table D-7's 0.98 is what the rounded tau = 1.94 s of Table D-6 gives (0.98437):
    assert pendulum_inertia(5.21, 0.64, 1.94) == pytest.approx(0.98437, abs=1e-5)


def test_parallel_axis_round_trip():
    """Eq. 5.1 inverts tau = 2 pi sqrt((I + m r^2)/(m g r)) for a compound pendulum."""
    m, r, inertia = 2.0, 0.4, 0.07
    tau = TWO_PI * math.sqrt((inertia + m * r * r) / (m * 9.81 * r))
    assert pendulum_inertia(m, r, tau) == pytest.approx(inertia, rel=1e-12)
    assert pendulum_inertia(m, r, tau, g=9.80665) != pytest.approx(inertia, rel=1e-6)


@pytest.mark.parametrize("which", [scale_tractor_inertia, scale_trailer_inertia])
def test_uncertainty_matches_finite_difference(which):
    res = which()
    times = inertia.TRACTOR_TRIAL_TIMES_S if which is scale_tractor_inertia else inertia.TRAILER_TRIAL_TIMES_S
    periods = [t / 20 for t in times]
    tau_std = statistics.stdev(periods)
    assert res.period_std == pytest.approx(tau_std, rel=1e-12)
    h = 1e-6
    dI_dtau = (
        pendulum_inertia(res.mass, res.r_g, res.period_mean + h)
        - pendulum_inertia(res.mass, res.r_g, res.period_mean - h)
    ) / (2 * h)
    assert res.inertia_se == pytest.approx(dI_dtau * tau_std / math.sqrt(10), rel=1e-7)
    dI_dr = (
        pendulum_inertia(res.mass, res.r_g + h, res.period_mean)
        - pendulum_inertia(res.mass, res.r_g - h, res.period_mean)
    ) / (2 * h)
    assert res.dI_dr_g == pytest.approx(dI_dr, rel=1e-7)
    per_trial = [pendulum_inertia(res.mass, res.r_g, t) for t in periods]
    assert res.inertia_trial_std == pytest.approx(statistics.stdev(per_trial), rel=1e-10)
    # linearisation is adequate over the trial scatter: the two estimates agree to 1 %
    assert res.inertia_trial_std / math.sqrt(10) == pytest.approx(res.inertia_se, rel=1e-2)


def test_sensitivity_numbers():
    """Numbers quoted in docs: the inertia is a small difference of large terms."""
    t = scale_tractor_inertia()
    # dI/dtau = 2 m r_g g tau/(2 pi)^2 = 2*3.08*0.53*9.81*1.56595/39.4784 = 1.2704 kg m^2/s
    dI_dtau = 2 * 3.08 * 0.53 * 9.81 * 1.56595 / TWO_PI**2
    assert dI_dtau == pytest.approx(1.2704, abs=1e-4)
    # a 1 % period error is a ~15 % inertia error
    assert dI_dtau * t.period_mean / t.inertia == pytest.approx(15.36, abs=0.01)
    assert t.inertia_se == pytest.approx(0.00365, abs=1e-5)
    # 1 cm of pivot distance: dI/dr_g = m (g (tau/2pi)^2 - 2 r_g) = 3.08 (0.609348 - 1.06) = -1.388 kg m
    assert t.dI_dr_g == pytest.approx(-1.388, abs=1e-3)
    tr = scale_trailer_inertia()
    assert tr.inertia_se == pytest.approx(0.0211, abs=1e-4)


@pytest.mark.parametrize(
    "kw,name",
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": -1.0}, "mass"),
        ({"mass": math.nan}, "mass"),
        ({"r_g": 0.0}, "r_g"),
        ({"r_g": math.inf}, "r_g"),
        ({"period": -1.57}, "period"),
        ({"period": math.nan}, "period"),
        ({"g": 0.0}, "g"),
    ],
)
def test_bad_inputs(kw, name):
    args = {"mass": 3.08, "r_g": 0.53, "period": 1.57, **kw}
    with pytest.raises(ValueError, match=rf"pendulum_inertia: {name}=.* must be finite and > 0"):
        pendulum_inertia(**args)


def test_too_short_period():
    # a point mass at r_g swings with tau0 = 2 pi sqrt(r_g/g) = 1.4604 s for r_g = 0.53 m;
    # any shorter period implies a negative inertia
    tau0 = TWO_PI * math.sqrt(0.53 / 9.81)
    assert tau0 == pytest.approx(1.46044, abs=1e-5)
    with pytest.raises(ValueError, match=r"too short .*needs tau > 2 pi sqrt\(r_g/g\) = 1\.4604 s"):
        pendulum_inertia(3.08, 0.53, tau0 * (1 - 1e-6))
    with pytest.raises(ValueError, match="too short"):
        pendulum_inertia(3.08, 0.53, 1.0)
    assert pendulum_inertia(3.08, 0.53, tau0 * 1.01) > 0
    # a trial set containing an impossible period is rejected too
    with pytest.raises(ValueError, match="too short"):
        pendulum_inertia_from_trials(3.08, 0.53, [31.3, 31.3, 20.0], 20)


@pytest.mark.parametrize(
    "times,osc",
    [([31.3], 20), ([], 20), ([31.3, 31.4], 0), (np.ones((2, 2)) * 31.3, 20)],
)
def test_bad_trials(times, osc):
    with pytest.raises(ValueError, match="at least two trials and one oscillation"):
        pendulum_inertia_from_trials(3.08, 0.53, times, osc)
