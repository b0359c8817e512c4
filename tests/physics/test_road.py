"""Road geometry (trailer_env/physics/road.py) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trailer_env.physics.road import centreline, single_sine_lane_change


@pytest.mark.parametrize("shift", [1.46, -3.65])
def test_single_sine_lane_change_shifts_the_lane_and_ends_straight(shift):
    """ISO 14791's single lane change: the centreline (integrated exactly, not by small angles)
    ends ``shift`` to the side with its heading back to zero, and the lateral acceleration at
    88 km/h is one sine period of peak ``2 pi shift U^2 / span^2`` (1.47 m/s^2 for 1.46 m over
    61.1 m, the SAE J2179 figure)."""
    ds, start, span = 0.05, 100.0, 61.1
    kappa = single_sine_lane_change(400.0, ds, start, shift, span)
    x, y, heading = centreline(kappa, ds)
    assert abs(heading[-1]) < 1e-9
    assert y[-1] == pytest.approx(shift, rel=2e-3)
    assert np.all(kappa[: int(start / ds)] == 0.0) and np.all(kappa[int((start + span) / ds) + 2 :] == 0.0)
    s = np.arange(kappa.size) * ds
    inside = (s >= start) & (s <= start + span)
    want = 2 * math.pi * shift / span**2 * np.sin(2 * math.pi * (s[inside] - start) / span)
    assert np.allclose(kappa[inside], want, rtol=0, atol=1e-15)
    u = 88 / 3.6
    peak = np.abs(kappa).max() * u**2
    assert peak == pytest.approx(2 * math.pi * abs(shift) * u**2 / span**2, rel=1e-4)
    if shift == 1.46:
        assert peak == pytest.approx(1.47, abs=0.005)
    # the midpoint: half the shift (the path is antisymmetric about it)
    mid = int(round((start + 0.5 * span) / ds))
    assert y[mid] == pytest.approx(0.5 * shift, rel=5e-3)
