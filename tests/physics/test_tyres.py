"""Axle tyre models (:mod:`trailer_env.physics.tyres`): symmetry, initial slope, saturation, combined
slip (friction ellipse), locked sliding, load-dependent stiffness and name parsing.

Conventions: positive cornering stiffness ``C``, ``fy = -C alpha`` for small slip, slip angle
``alpha = atan(vy / vx)`` of the wheel-centre velocity in the wheel frame.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trailer_env.physics import tyres
from trailer_env.physics.nonlinear import PlantConfig
from trailer_env.physics.tyres import (
    MAGIC_SHAPE_C,
    V_EPS,
    TyreModel,
    axle_force,
    fiala_lateral,
    free_rolling_lateral,
    load_dependent_stiffness,
    magic_lateral,
    tyre_model,
)

ALL_MODELS = (TyreModel.LINEAR, TyreModel.FIALA, TyreModel.MAGIC)
SATURATING = (TyreModel.FIALA, TyreModel.MAGIC)

# a representative heavy axle: thesis-mack drive axle (C_r = 300 kN/rad, static load ~144 kN)
C_AX = 300_000.0
FZ_AX = 144_254.0
MU = 0.8
VX = 20.0

HYP = settings(max_examples=200, deadline=None)

vx_st = st.floats(0.2, 40.0)
vy_st = st.floats(-40.0, 40.0)
fz_st = st.floats(100.0, 3.0e5)
c_st = st.floats(1.0e3, 1.0e6)
mu_st = st.floats(0.05, 1.5)
brake_st = st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 0.5, 0.999999, 1.0, 1.7]))
model_st = st.sampled_from(ALL_MODELS)
sat_model_st = st.sampled_from(SATURATING)


def _lat(model, alpha, fz=FZ_AX, C=C_AX, mu=MU, vx=VX):
    """Lateral force of a free-rolling axle at slip angle ``alpha`` (|alpha| < pi/2)."""
    return free_rolling_lateral(model, vx, vx * np.tan(alpha), fz, C, mu)


# ---------------------------------------------------------------------------------------------
# symmetry and initial slope
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", ALL_MODELS)
def test_odd_symmetry_in_slip_grid(model):
    vy = np.linspace(-30.0, 30.0, 1201)
    fy = free_rolling_lateral(model, VX, vy, FZ_AX, C_AX, MU)
    fy_neg = free_rolling_lateral(model, VX, -vy, FZ_AX, C_AX, MU)
    np.testing.assert_allclose(fy_neg, -fy, rtol=1e-14, atol=1e-9)
    # the force opposes the slip (fy vy <= 0) and vanishes at zero slip
    assert np.all(fy * vy <= 0.0)
    assert free_rolling_lateral(model, VX, 0.0, FZ_AX, C_AX, MU) == 0.0


@HYP
@given(model=model_st, vx=vx_st, vy=vy_st, fz=fz_st, C=c_st, mu=mu_st, brake=brake_st)
def test_odd_symmetry_property(model, vx, vy, fz, C, mu, brake):
    """fy(-vy) = -fy(vy) and fx(-vy) = fx(vy), rolling, braked or locked."""
    fx_p, fy_p = axle_force(model, vx, vy, fz, C, mu, brake)
    fx_m, fy_m = axle_force(model, vx, -vy, fz, C, mu, brake)
    scale = max(mu * fz, C * 1e-6)
    assert abs(fy_m + fy_p) <= 1e-12 * scale
    assert abs(fx_m - fx_p) <= 1e-12 * scale
    assert fy_p * vy <= 0.0  # lateral force opposes the lateral slip velocity
    assert fx_p * vx <= 0.0  # longitudinal force never propels


@pytest.mark.parametrize("model", ALL_MODELS)
@pytest.mark.parametrize(
    "fz,C,mu", [(FZ_AX, C_AX, MU), (28_000.0, 100_000.0, 0.3), (20.0, 150.0, 1.0), (3.0e5, 3.0e5, 0.1)]
)
def test_initial_slope_is_cornering_stiffness(model, fz, C, mu):
    # Fiala has an s|s| term (fy = -C s + C^2 s|s| / (3 mu fz) - ...): keep h well below the
    # sliding angle so that the O(h) term of the difference quotient stays < 1e-7 relative
    h = 1e-7 * min(1.0, 3.0 * mu * fz / C)  # [rad]
    slope = (_lat(model, h, fz, C, mu) - _lat(model, -h, fz, C, mu)) / (2 * h)
    assert slope == pytest.approx(-C, rel=1e-6)


@pytest.mark.parametrize("model", SATURATING)
@pytest.mark.parametrize("brake", [0.3, 0.8])
def test_initial_slope_kept_under_braking(model, brake):
    """The friction ellipse scales the friction, not the cornering stiffness (B = C / (Cm D))."""
    h = 1e-7
    fy = lambda a: axle_force(model, VX, VX * math.tan(a), FZ_AX, C_AX, MU, brake)[1]  # noqa: E731
    assert (fy(h) - fy(-h)) / (2 * h) == pytest.approx(-C_AX, rel=1e-5)


def test_linear_model_is_unbounded_and_ignores_mu():
    a = np.radians([1.0, 5.0, 20.0])
    fy1 = _lat(TyreModel.LINEAR, a, mu=0.1)
    fy2 = _lat(TyreModel.LINEAR, a, mu=1.0)
    np.testing.assert_allclose(fy1, -C_AX * a, rtol=1e-12)
    np.testing.assert_array_equal(fy1, fy2)
    assert abs(fy1[-1]) > 0.1 * FZ_AX  # far beyond what mu = 0.1 allows


# ---------------------------------------------------------------------------------------------
# saturation
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("fz,C,mu", [(FZ_AX, C_AX, MU), (28_000.0, 100_000.0, 0.3), (3.0e5, 3.0e5, 0.1)])
def test_fiala_saturates_exactly_at_mu_fz(fz, C, mu):
    s_sl = 3.0 * mu * fz / C  # tan(alpha) at which the whole contact patch slides
    s = np.concatenate([np.linspace(0.0, s_sl, 500), s_sl * np.linspace(1.0, 50.0, 500)])
    fy = fiala_lateral(s, fz, C, mu)
    assert np.all(np.abs(fy) <= mu * fz * (1 + 1e-14))
    np.testing.assert_allclose(np.abs(fy[s >= s_sl]), mu * fz, rtol=1e-14)
    assert np.all(np.abs(fy[s < s_sl]) < mu * fz)
    assert np.all(np.diff(np.abs(fy)) >= -1e-9 * mu * fz)  # |fy| non-decreasing in |slip|


@pytest.mark.parametrize("fz,C,mu", [(FZ_AX, C_AX, MU), (28_000.0, 100_000.0, 0.3)])
def test_fiala_smooth_at_sliding_angle(fz, C, mu):
    """Value, slope and curvature are continuous where full sliding starts (C2 join)."""
    s_sl = 3.0 * mu * fz / C
    f = lambda s: fiala_lateral(s, fz, C, mu)  # noqa: E731
    eps = 1e-6 * s_sl
    # value
    assert abs(f(s_sl - eps) - f(s_sl + eps)) <= 1e-12 * mu * fz
    assert f(s_sl) == pytest.approx(-mu * fz, rel=1e-14)
    # slope from below -> 0 like (1 - z)^2, slope above is exactly 0
    h = 1e-4 * s_sl
    below = (f(s_sl - h) - f(s_sl - 2 * h)) / h
    above = (f(s_sl + 2 * h) - f(s_sl + h)) / h
    assert abs(below) < 1e-6 * C
    assert above == 0.0
    # analytic slope 3 mu fz (1 - z)^2 dz/ds = C (1 - z)^2: check at z = 0.5
    z = 0.5
    s_half = z * s_sl
    hh = 1e-7 * s_sl
    slope = (f(s_half + hh) - f(s_half - hh)) / (2 * hh)
    assert slope == pytest.approx(-C * (1 - z) ** 2, rel=1e-6)


@pytest.mark.parametrize("fz,C,mu", [(FZ_AX, C_AX, MU), (28_000.0, 100_000.0, 0.3), (3.0e5, 3.0e5, 0.1)])
def test_magic_peak_is_mu_fz(fz, C, mu):
    alpha = np.linspace(0.0, math.radians(89.0), 200_001)
    fy = np.abs(magic_lateral(alpha, fz, C, mu))
    D = mu * fz
    assert fy.max() <= D * (1 + 1e-12)
    assert fy.max() == pytest.approx(D, rel=1e-6)
    # post-peak: flat (E < 0, as for truck tyres), never below the asymptote D sin(Cm pi / 2)
    k_peak = int(np.argmax(fy))
    assert np.all(np.diff(fy[k_peak:]) <= 1e-9 * D)
    assert fy[-1] >= D * math.sin(MAGIC_SHAPE_C * math.pi / 2) * (1 - 1e-12)
    assert fy[-1] > 0.85 * D


@pytest.mark.parametrize("model", SATURATING)
def test_saturating_models_bounded_through_axle_force(model):
    vy = np.linspace(-3 * VX, 3 * VX, 2001)
    fx, fy = axle_force(model, VX, vy, FZ_AX, C_AX, MU, 0.0)
    assert np.all(fx == 0.0)
    assert np.all(np.abs(fy) <= MU * FZ_AX * (1 + 1e-12))
    assert np.abs(fy).max() == pytest.approx(MU * FZ_AX, rel=1e-4)


# ---------------------------------------------------------------------------------------------
# combined slip: friction ellipse, locked axle
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", SATURATING)
@pytest.mark.parametrize(
    "fz,C,mu", [(FZ_AX, C_AX, MU), (28_000.0, 100_000.0, 0.3), (3.0e5, 3.0e5, 0.1), (20.0, 150.0, 1.0)]
)
def test_friction_ellipse_grid(model, fz, C, mu):
    tan_a = np.linspace(-3.0, 3.0, 301)
    brake = np.concatenate([np.linspace(0.0, 1.0, 101), [0.9999, 1.0 - 1e-12, 1.2]])
    T, Bk = np.meshgrid(tan_a, brake)
    fx, fy = axle_force(model, VX, VX * T, fz, C, mu, Bk)
    fmax = mu * fz
    assert np.all(fx * fx + fy * fy <= fmax * fmax * (1 + 1e-12))
    # rolling (not locked): braking force is exactly the demanded fraction of mu fz
    rolling = Bk < 1.0
    np.testing.assert_allclose(fx[rolling], -Bk[rolling] * fmax, rtol=1e-14)
    # the ellipse is reached at large slip for every demand
    big = np.abs(T) >= 2.5
    use = np.hypot(fx, fy) / fmax
    assert np.all(use[big & rolling] > 0.85)


@HYP
@given(model=sat_model_st, vx=vx_st, vy=vy_st, fz=fz_st, C=c_st, mu=mu_st, brake=brake_st)
def test_friction_ellipse_property(model, vx, vy, fz, C, mu, brake):
    fx, fy = axle_force(model, vx, vy, fz, C, mu, brake)
    fmax = mu * fz
    assert fx * fx + fy * fy <= fmax * fmax * (1 + 1e-12)
    if brake < 1.0:
        assert fx == pytest.approx(-brake * fmax, rel=1e-14, abs=1e-12 * fmax)


@pytest.mark.parametrize("model", ALL_MODELS)
@pytest.mark.parametrize("brake", [1.0, 1.5])
def test_locked_axle_slides_at_mu_fz_against_velocity(model, brake):
    ang = np.linspace(-math.pi, math.pi, 73)
    speed = np.array([V_EPS, 0.5, 5.0, 30.0])
    A, Sp = np.meshgrid(ang, speed)
    vx, vy = Sp * np.cos(A), Sp * np.sin(A)
    fx, fy = axle_force(model, vx, vy, FZ_AX, C_AX, MU, brake)
    fmax = MU * FZ_AX
    np.testing.assert_allclose(np.hypot(fx, fy), fmax, rtol=1e-12)
    # antiparallel to the sliding velocity: F . v = -|F| |v| and F x v = 0
    np.testing.assert_allclose(fx * vx + fy * vy, -fmax * Sp, rtol=1e-12)
    np.testing.assert_allclose(fx * vy - fy * vx, 0.0, atol=1e-9 * fmax * Sp.max())


def test_locked_axle_below_velocity_floor_is_viscous():
    """Below V_EPS the sliding force falls linearly to zero (no chatter at stand-still)."""
    fx, fy = axle_force(TyreModel.FIALA, 0.5 * V_EPS, 0.0, FZ_AX, C_AX, MU, 1.0)
    assert fx == pytest.approx(-0.5 * MU * FZ_AX)
    assert fy == 0.0
    assert axle_force(TyreModel.FIALA, 0.0, 0.0, FZ_AX, C_AX, MU, 1.0) == (0.0, 0.0)


def test_braked_rolling_axle_continuous_through_standstill():
    """The braking force of a rolling axle must not jump at vx = 0.

    The locked axle is regularised below V_EPS (previous test); a partly braked axle needs the
    same, otherwise an explicit integrator cannot bring a braked vehicle to rest (see
    tests/test_nonlinear.py::test_braking_in_a_straight_line_comes_to_rest).
    """
    eps = 1e-6 * V_EPS
    for model in ALL_MODELS:
        for brake in (0.3, 0.8, 0.999):
            # away from stand-still the demanded fraction of mu Fz opposes the rolling
            for vx in (V_EPS, 1.0, 20.0, -5.0):
                fx, _ = axle_force(model, vx, 0.0, FZ_AX, C_AX, MU, brake)
                assert fx == pytest.approx(-math.copysign(brake * MU * FZ_AX, vx), rel=1e-12)
            fx_p, _ = axle_force(model, eps, 0.0, FZ_AX, C_AX, MU, brake)
            fx_m, _ = axle_force(model, -eps, 0.0, FZ_AX, C_AX, MU, brake)
            assert abs(fx_p - fx_m) <= 1e-3 * MU * FZ_AX, (model, brake, fx_p, fx_m)


def test_axle_force_vectorised_equals_scalar():
    rng = np.random.default_rng(7)
    n = 50
    vx, vy = rng.uniform(-5, 40, n), rng.uniform(-20, 20, n)
    fz, C = rng.uniform(1e3, 2e5, n), rng.uniform(1e4, 5e5, n)
    mu, brake = rng.uniform(0.1, 1.2, n), rng.choice([0.0, 0.4, 1.0], n)
    for model in ALL_MODELS:
        fx, fy = axle_force(model, vx, vy, fz, C, mu, brake)
        for i in range(n):
            fxi, fyi = axle_force(model, vx[i], vy[i], fz[i], C[i], mu[i], brake[i])
            assert fxi == fx[i] and fyi == fy[i]


# ---------------------------------------------------------------------------------------------
# load-dependent stiffness
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("p_ky2", [1.0, 2.0, 3.0])
def test_load_dependent_stiffness(p_ky2):
    C_ref, fz_ref = 300_000.0, 100_000.0
    assert load_dependent_stiffness(C_ref, fz_ref, fz_ref, p_ky2) == pytest.approx(C_ref, rel=1e-14)
    assert load_dependent_stiffness(C_ref, 0.0, fz_ref, p_ky2) == 0.0
    fz = np.linspace(0.0, 0.999 * p_ky2 * fz_ref, 1000)  # below the peak at p_ky2 fz_ref
    c = load_dependent_stiffness(C_ref, fz, fz_ref, p_ky2)
    assert np.all(np.diff(c) > 0)
    # degressive: the cornering coefficient C / Fz falls with load
    coef = c[1:] / fz[1:]
    assert np.all(np.diff(coef) < 0)
    # peak at p_ky2 fz_ref, falling beyond it
    peak = load_dependent_stiffness(C_ref, p_ky2 * fz_ref, fz_ref, p_ky2)
    assert peak >= c.max()
    assert load_dependent_stiffness(C_ref, 1.5 * p_ky2 * fz_ref, fz_ref, p_ky2) < peak


def test_load_dependent_stiffness_vectorised():
    C_ref = np.array([1e5, 3e5, 3e5])
    fz_ref = np.array([2.8e4, 1.44e5, 3.0e5])
    np.testing.assert_allclose(load_dependent_stiffness(C_ref, fz_ref, fz_ref), C_ref, rtol=1e-14)


# ---------------------------------------------------------------------------------------------
# names
# ---------------------------------------------------------------------------------------------
def test_tyre_model_names():
    assert tyre_model("linear") is TyreModel.LINEAR
    assert tyre_model("Fiala") is TyreModel.FIALA
    assert tyre_model("MAGIC") is TyreModel.MAGIC
    assert tyre_model(1) is TyreModel.FIALA
    assert tyre_model(TyreModel.MAGIC) is TyreModel.MAGIC
    assert set(tyres.TYRE_NAMES) == {"linear", "fiala", "magic"}


@pytest.mark.parametrize("bad", ["pacejka", "", "fiala "])
def test_bad_tyre_name_lists_choices(bad):
    with pytest.raises(ValueError) as exc:
        tyre_model(bad)
    msg = str(exc.value)
    assert repr(bad) in msg
    for name in ("linear", "fiala", "magic"):
        assert name in msg
    with pytest.raises(ValueError, match="fiala.*linear.*magic"):
        PlantConfig(tyre=bad)
