"""Brake actuation (physics/brakes.py) against closed forms, the tyre model and numba."""

import math

import numpy as np
import pytest

from trailer_env.physics import brakes
from trailer_env.physics._jitable import HAVE_NUMBA
from trailer_env.physics.tyres import TyreModel, axle_force

FZF, FZR, MU, TRACK = 52e3, 150e3, 0.5, 2.41


def test_lag_reaches_lock_up_in_tau_ln6():
    alpha = brakes.lag_factor(0.01)
    p, t = 0.0, 0.0
    while p < 1.0:
        p = brakes.lag(p, brakes.LOCK_PRESSURE, alpha)
        t += 0.01
    assert t == pytest.approx(brakes.BRAKE_TAU * math.log(6.0), abs=0.011)
    # exact discretisation: one step of dt equals many small ones
    one = brakes.lag(0.0, 1.0, brakes.lag_factor(0.1))
    many = 0.0
    for _ in range(10):
        many = brakes.lag(many, 1.0, brakes.lag_factor(0.01))
    assert one == pytest.approx(many, rel=1e-12)
    with pytest.raises(ValueError, match="dt"):
        brakes.lag_factor(0.0)


def test_differential_braking_moment_sign_size_and_cost():
    b_f, b_r, b_t, mz = brakes.actuation(0.0, 0.0, 0.0, 1.0, FZF, FZR, MU, TRACK)
    # full share: half of each axle's capacity on the left wheels, lever half the track
    assert mz == pytest.approx(0.5 * TRACK * MU * 0.5 * (FZF + FZR), rel=1e-12)
    assert b_f == pytest.approx(0.5) and b_r == pytest.approx(0.5) and b_t == 0.0
    assert brakes.actuation(0.0, 0.0, 0.0, -0.4, FZF, FZR, MU, TRACK)[3] == pytest.approx(-0.4 * mz)
    assert brakes.actuation(0.0, 0.0, 0.0, 0.0, FZF, FZR, MU, TRACK) == (0.0, 0.0, 0.0, 0.0)


def test_a_locked_axle_has_no_capacity_for_differential_braking():
    b_f, b_r, _, mz = brakes.actuation(0.0, 1.1, 0.0, 1.0, FZF, FZR, MU, TRACK)
    assert b_r == 1.0  # locked
    assert mz == pytest.approx(0.5 * TRACK * MU * 0.5 * FZF)  # front axle only
    # the more symmetric braking, the less moment is left
    m1 = brakes.actuation(0.3, 0.3, 0.0, 1.0, FZF, FZR, MU, TRACK)[3]
    m2 = brakes.actuation(0.8, 0.8, 0.0, 1.0, FZF, FZR, MU, TRACK)[3]
    assert 0.0 < m2 < m1


def test_braked_axles_obey_the_friction_ellipse():
    """The demand the actuation hands the plant keeps (Fx, Fy) inside mu Fz; a fully braked
    axle has no side force left; a locked one slides."""
    for p in (0.0, 0.4, 0.9, 0.999):
        for share in (0.0, 0.5, 1.0):
            b, _ = brakes.tractor_axle_demand(p, share)
            fx, fy = axle_force(TyreModel.FIALA, 20.0, -2.0, FZR, 900e3, MU, b)
            assert math.hypot(fx, fy) <= MU * FZR * (1 + 1e-12)
            assert -fx == pytest.approx(b * MU * FZR, rel=1e-12)
    fx, fy = axle_force(TyreModel.FIALA, 20.0, -2.0, FZR, 900e3, MU, 1.0 - 1e-12)
    assert abs(fy) < 1e-3 * MU * FZR  # braked to the limit: no side force left
    fx, fy = axle_force(TyreModel.FIALA, 20.0, -2.0, FZR, 900e3, MU, 1.0)  # locked: slides
    assert math.hypot(fx, fy) == pytest.approx(MU * FZR) and fy > 0


def test_release_below_lock_up_keeps_the_axle_rolling():
    b, _ = brakes.tractor_axle_demand(0.95 * brakes.LOCK_PRESSURE * 0.8, 0.0)
    assert b < 1.0
    b, _ = brakes.tractor_axle_demand(brakes.LOCK_PRESSURE, 0.0)
    assert b == 1.0


@pytest.mark.skipif(not HAVE_NUMBA, reason="compares the numba-compiled form with the Python one")
def test_compiled_actuation_is_bit_identical():
    import numba

    f = numba.njit(brakes.actuation.py_func if hasattr(brakes.actuation, "py_func") else brakes.actuation)
    rng = np.random.default_rng(0)
    for _ in range(200):
        args = (*rng.uniform(0, 1.3, 3), rng.uniform(-1, 1), FZF, FZR, rng.uniform(0.1, 1), TRACK)
        assert f(*args) == brakes.actuation(*args)
