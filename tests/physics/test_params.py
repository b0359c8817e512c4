"""Validation of VehicleParams, the thesis presets, static axle loads and similitude."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest

from trailer_env.physics.params import G, VehicleParams
from trailer_env.physics.presets import (
    PRESETS,
    THESIS_CAR_CHECK,
    THESIS_MACK,
    THESIS_SCALE_1_14,
    get_preset,
)

MACK = THESIS_MACK
NAN, INF = float("nan"), float("inf")


# ---------------------------------------------------------------------------------------------
# bad parameters: ValueError naming the field, its value and the allowed range
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "change,pattern",
    [
        ({"m1": -1.0}, r"parameter m1=-1\.0 \[kg\] .*allowed range \(0, 100000\]"),
        ({"m2": -5.0}, r"parameter m2=-5\.0 \[kg\] .*allowed range \[0, 100000\]"),
        ({"m1": 2e5}, r"parameter m1=200000\.0 .*allowed range \(0, 100000\]"),
        ({"a": NAN}, r"parameter a=nan \[m\] .*allowed range \(0, 20\]"),
        ({"e": NAN}, r"parameter e=nan \[m\] .*allowed range \(0, 30\]"),
        ({"C_f": INF}, r"parameter C_f=inf \[N/rad\] .*allowed range \[0, 1e\+07\]"),
        ({"h": -INF}, r"parameter h=-inf \[m\] .*allowed range \[-30, 30\]"),
        ({"I1": 0.0}, r"parameter I1=0\.0 \[kg m\^2\] .*allowed range \(0, 1e\+07\]"),
        ({"I2": 0.0}, r"parameter I2=0\.0 \[kg m\^2\] .*allowed range \(0, 1e\+08\]"),
        ({"I2": -3.0}, r"parameter I2=-3\.0 .*allowed range \(0, 1e\+08\]"),
        ({"C_t": -1.0}, r"parameter C_t=-1\.0 \[N/rad\] .*allowed range \[0, 1e\+07\]"),
        ({"d": -0.1}, r"parameter d=-0\.1 \[m\] .*allowed range \[0, 20\]"),
        ({"track_width": 0.0}, r"parameter track_width=0\.0 \[m\] .*allowed range \(0, 5\]"),
        ({"m1": "heavy"}, r"parameter m1='heavy' \[kg\] .*allowed range"),
    ],
)
def test_bad_parameter_raises_naming_field_and_range(change, pattern):
    with pytest.raises(ValueError, match=pattern):
        MACK.replace(**change)
    # the same through the constructor, with the preset name in the message
    kw = {**dataclasses.asdict(MACK), **change, "name": "custom"}
    with pytest.raises(ValueError, match="^custom: " + pattern):
        VehicleParams(**kw)


@pytest.mark.parametrize("h", [-8.075, -9.0, -29.0])
def test_trailer_wheelbase_must_be_positive(h):
    with pytest.raises(
        ValueError, match=re.escape("trailer wheelbase e + h = ") + r"-?[0-9.]+ m must be > 0"
    ):
        MACK.replace(h=h)


def test_boundary_values_accepted():
    # closed ends are allowed, open ends are not
    MACK.replace(m2=0.0, C_f=0.0, d=0.0, m1=1e5, C_t=1e7)
    MACK.replace(h=-8.0)  # cg behind the trailer axle, wheelbase 0.075 m > 0
    with pytest.raises(ValueError, match=r"parameter a=0\.0"):
        MACK.replace(a=0.0)


# ---------------------------------------------------------------------------------------------
# presets
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_valid_and_in_range(name):
    p = get_preset(name)
    assert p.name == name
    rebuilt = VehicleParams(**dataclasses.asdict(p))  # re-runs the validation
    assert rebuilt == p
    for f in dataclasses.fields(p):
        if "range" in f.metadata:
            lo, hi = f.metadata["range"]
            v = getattr(p, f.name)
            assert math.isfinite(v) and lo <= v <= hi, (name, f.name, v)
    assert p.e + p.h > 0
    assert [row[0] for row in p.describe()] == [f.name for f in dataclasses.fields(p) if f.name != "name"]


def test_presets_carry_the_thesis_numbers():
    # Table A-1 / Appendix B m-file, stiffnesses sign-flipped (thesis cf = -100000 etc.)
    m = MACK
    assert (m.m1, m.I1, m.a, m.b, m.d) == (6417.0, 27521.79, 4.217, 3.3765, 3.3765)
    assert (m.m2, m.I2, m.e, m.h) == (41846.0, 932923.79, 8.075, 2.93)
    assert (m.C_f, m.C_r, m.C_t) == (100000.0, 300000.0, 300000.0)
    c = THESIS_CAR_CHECK
    assert (c.m1, c.I1, c.a, c.b, c.C_f, c.C_r) == (1031.92, 1850.5, 0.9271, 1.5621, 77500.0, 116250.0)
    assert (c.m2, c.C_t, c.I2) == (0.0, 0.0, 1e-7)
    s = THESIS_SCALE_1_14
    assert (s.m1, s.a, s.b, s.d, s.m2, s.e, s.h) == (3.080, 0.217, 0.257, 0.257, 5.21, 0.50, 0.39)
    assert s.I1 == pytest.approx(0.1295, abs=1e-4)  # Eq. 5.1 at the mean period (thesis 0.129)
    assert s.I2 == pytest.approx(0.998, abs=1e-3)  # Eq. 5.1 at the mean period (thesis 0.98)


def test_get_preset_unknown_name_lists_known():
    with pytest.raises(KeyError, match="unknown preset 'no-such-truck'") as info:
        get_preset("no-such-truck")
    for name in ("thesis-mack", "thesis-car-check", "thesis-scale-1-14"):
        assert name in str(info.value)


def test_mack_trailer_inertia_is_uniform_box():
    """m-file I2 = m2 (L^2 + W^2)/12 with L = 2e = 16.15 m (53 ft) and W = 102 in."""
    L = 2 * 8.075
    W = 102 * 0.0254  # 2.5908 m
    box = 41846.0 * (L * L + W * W) / 12.0  # = 932938.2 kg m^2
    assert abs(MACK.I2 - box) / box < 1e-4
    # the m-file number is the same formula with W rounded to 2.59 m
    assert 41846.0 * (L * L + 2.59**2) / 12.0 == pytest.approx(MACK.I2, abs=0.05)


# ---------------------------------------------------------------------------------------------
# static axle loads
# ---------------------------------------------------------------------------------------------
def test_mack_axle_loads_hand_computation():
    m1g = 6417.0 * 9.81  # 62950.77 N
    m2g = 41846.0 * 9.81  # 410509.26 N
    L = 4.217 + 3.3765  # 7.5935 m
    l2 = 8.075 + 2.93  # 11.005 m
    king = m2g * 2.93 / l2  # trailer moments about its axle: 109294.85 N
    front = m1g * 3.3765 / L  # kingpin over the drive axle (d = b): 27991.48 N
    drive = m1g * 4.217 / L + king  # 144254.35 N
    trailer = m2g * 8.075 / l2  # 301214.20 N
    assert MACK.kingpin_load == pytest.approx(king, rel=1e-12)
    assert MACK.axle_loads == pytest.approx((front, drive, trailer), rel=1e-12)
    assert MACK.axle_loads == pytest.approx((27991.48, 144254.35, 301214.20), abs=0.01)


@pytest.mark.parametrize(
    "p",
    [MACK, THESIS_SCALE_1_14, MACK.replace(d=3.0), MACK.replace(d=4.0, h=-1.0), THESIS_CAR_CHECK],
    ids=lambda p: f"{p.name}-d{p.d}-h{p.h}",
)
def test_axle_loads_balance(p):
    front, drive, trailer = p.axle_loads
    king = p.kingpin_load
    # vertical equilibrium of the combination and of each unit
    assert front + drive + trailer == pytest.approx((p.m1 + p.m2) * G, rel=1e-12)
    assert front + drive == pytest.approx(p.m1 * G + king, rel=1e-12)
    assert king + trailer == pytest.approx(p.m2 * G, rel=1e-12, abs=1e-9)
    # pitch moments about the tractor cg: front at +a, drive at -b, kingpin load (down) at -d
    scale = p.m1 * G * (p.a + p.b)
    assert front * p.a - drive * p.b + king * p.d == pytest.approx(0.0, abs=1e-12 * scale)
    # trailer moments about its cg: kingpin support e ahead, axle h behind
    assert king * p.e - trailer * p.h == pytest.approx(0.0, abs=1e-12 * scale)


# ---------------------------------------------------------------------------------------------
# similitude
# ---------------------------------------------------------------------------------------------
def test_scale_stiffness_by_similitude():
    full, scale = MACK.axle_loads, THESIS_SCALE_1_14.axle_loads
    c_full = (MACK.C_f, MACK.C_r, MACK.C_t)
    c_scale = (THESIS_SCALE_1_14.C_f, THESIS_SCALE_1_14.C_r, THESIS_SCALE_1_14.C_t)
    for cf, fz, cs, fzs in zip(c_full, full, c_scale, scale, strict=True):
        assert cs / fzs == pytest.approx(cf / fz, rel=1e-12)
    # full-scale cornering coefficients C/Fz [1/rad]: front 3.57, drive 2.08, trailer 0.996
    assert [c / f for c, f in zip(c_full, full, strict=True)] == pytest.approx(
        [3.5725, 2.0797, 0.99597], rel=1e-4
    )
    # dimensionless group C L /(m U^2) is equal at Froude-equal speeds U^2/(g L)
    L_f, L_s = MACK.a + MACK.b, THESIS_SCALE_1_14.a + THESIS_SCALE_1_14.b
    U_f = 20.0
    U_s = U_f * math.sqrt(L_s / L_f)
    for cf, fz, cs, fzs in zip(c_full, full, c_scale, scale, strict=True):
        pi_full = cf * L_f / ((fz / G) * U_f**2)
        pi_scale = cs * L_s / ((fzs / G) * U_s**2)
        assert pi_scale == pytest.approx(pi_full, rel=1e-12)


def test_derived_properties():
    assert MACK.tractor_wheelbase == pytest.approx(7.5935)
    assert MACK.trailer_wheelbase == pytest.approx(11.005)
    assert MACK.total_mass == 48263.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        MACK.m1 = 1.0  # type: ignore[misc]


def test_numpy_scalars_in_range_are_accepted():
    """Values read from arrays (numpy scalars) are valid numbers; bools are not."""
    import numpy as np

    assert MACK.replace(m1=np.float32(6417.0)).m1 == 6417.0
    assert MACK.replace(m1=np.int64(6417)).m1 == 6417


def test_bool_is_not_a_mass():
    with pytest.raises(ValueError, match="m1"):
        MACK.replace(m1=True)
