"""Nonlinear manoeuvres: speed bound, non-finite states, the stability event and its time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trailer_env.analysis import nonlinear_manoeuvres as nm
from trailer_env.analysis.manoeuvres import DivergedError
from trailer_env.physics.presets import get_preset

MACK = get_preset("thesis-mack")


def _readme_jackknife(**kw):
    """The README's example: drive axle locked at 3 s in a 25 m/s turn on mu = 0.3."""
    return nm.run_nonlinear_manoeuvre(
        MACK,
        "constant-turn",
        25.0,
        math.radians(1.0),
        8.0,
        mu=0.3,
        braking=nm.BrakingScenario("drive", 3.0),
        **kw,
    )


def test_readme_example_reports_the_jackknife_and_its_time():
    tr = _readme_jackknife()
    s = tr.summary()
    assert tr.event == s["event"] == "tractor_jackknife"
    assert tr.event_time is not None and 3.5 < tr.event_time < 5.0  # measured 4.29 s
    t15, t30 = s["articulation_15deg_time_s"], s["articulation_30deg_time_s"]
    assert t15 is not None and t30 is not None and 3.0 < t15 < t30 < 5.0
    k = int(np.searchsorted(tr.t, t30))
    assert abs(math.degrees(tr.articulation[k - 1])) < 30.0 <= abs(math.degrees(tr.articulation[k]))


def test_no_event_in_a_gentle_turn():
    tr = nm.run_nonlinear_manoeuvre(MACK, "constant-turn", 15.0, math.radians(2.0), 10.0)
    assert tr.event == "none" and tr.event_time is None
    assert tr.summary()["articulation_30deg_time_s"] is None


@pytest.mark.parametrize("speed", [40.01, 100.0, float("nan"), 0.0])
def test_speed_beyond_the_physical_bound_is_rejected(speed):
    with pytest.raises(ValueError, match=r"speed=.*outside the allowed range \(0, 40\]"):
        nm.run_nonlinear_manoeuvre(MACK, "constant-turn", speed, 0.01, 1.0)


def test_non_finite_state_stops_with_an_error(monkeypatch):
    real = nm.rk4_step

    def blows_up(x, u, P, T, dt, n_sub):
        y = real(x, u, P, T, dt, n_sub)
        return y * np.nan if blows_up.calls > 5 else y  # type: ignore[attr-defined]

    def counting(*a):
        blows_up.calls += 1  # type: ignore[attr-defined]
        return blows_up(*a)

    blows_up.calls = 0  # type: ignore[attr-defined]
    monkeypatch.setattr(nm, "rk4_step", counting)
    with pytest.raises(DivergedError, match=r"non-finite at t = 0\.060 s"):
        nm.run_nonlinear_manoeuvre(MACK, "constant-turn", 20.0, 0.01, 1.0)
