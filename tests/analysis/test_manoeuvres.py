"""Kinematics (thesis Eq. 3.3-3.8), steer profiles, linear manoeuvres, CSV output, similitude."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trailer_env.analysis.manoeuvres import (
    CSV_COLUMNS,
    Trajectory,
    crossing_time,
    run_linear_manoeuvre,
    single_sine_steer,
    step_steer,
    trajectory_to_csv,
)
from trailer_env.analysis.similitude import dimensionless_groups, froude_speed, similitude_table
from trailer_env.physics import kinematics, linear
from trailer_env.physics.linear import LinState
from trailer_env.physics.presets import get_preset

MACK = get_preset("thesis-mack")
SCALE = get_preset("thesis-scale-1-14")


# --- kinematics ---------------------------------------------------------------------------------
def test_planar_velocity_rotates_body_velocity():
    xd, yd = kinematics.planar_velocity(10.0, 1.0, 0.0)
    assert (xd, yd) == (10.0, 1.0)
    xd, yd = kinematics.planar_velocity(10.0, 1.0, math.pi / 2)  # heading +Y: forward is +Y
    assert xd == pytest.approx(-1.0) and yd == pytest.approx(10.0)
    th = np.linspace(-3, 3, 7)
    xd, yd = kinematics.planar_velocity(3.0, -4.0, th)
    np.testing.assert_allclose(np.hypot(xd, yd), 5.0)


def test_hitch_and_trailer_positions_closed_form():
    X, Y, th1, psi = (
        np.array([1.0, 2.0]),
        np.array([3.0, -1.0]),
        np.array([0.3, math.pi / 2]),
        np.array([-0.2, 0.1]),
    )
    inputs = [a.copy() for a in (X, Y, th1, psi)]
    xh, yh = kinematics.hitch_position(X, Y, th1, MACK)
    np.testing.assert_allclose(xh, X - MACK.d * np.cos(th1))  # Eq. 3.5
    np.testing.assert_allclose(yh, Y - MACK.d * np.sin(th1))  # Eq. 3.6
    xt, yt = kinematics.trailer_position(X, Y, th1, psi, MACK)
    np.testing.assert_allclose(xt, xh - MACK.e * np.cos(th1 + psi))  # Eq. 3.7
    np.testing.assert_allclose(yt, yh - MACK.e * np.sin(th1 + psi))  # Eq. 3.8
    xa, ya = kinematics.trailer_axle_position(X, Y, th1, psi, MACK)
    np.testing.assert_allclose(np.hypot(xa - xh, ya - yh), MACK.e + MACK.h)
    xf, yf = kinematics.front_axle_position(X, Y, th1, MACK)
    xr, yr = kinematics.rear_axle_position(X, Y, th1, MACK)
    np.testing.assert_allclose(np.hypot(xf - xr, yf - yr), MACK.a + MACK.b)
    np.testing.assert_allclose(xf, X + MACK.a * np.cos(th1))
    for before, after in zip(inputs, (X, Y, th1, psi), strict=True):  # pure: inputs untouched
        np.testing.assert_array_equal(before, after)
    pts = kinematics.body_points(X, Y, th1, psi, MACK)
    assert list(pts) == ["front_axle", "tractor_cg", "rear_axle", "hitch", "trailer_cg", "trailer_axle"]


# --- steer profiles ----------------------------------------------------------------------------
def test_single_sine_steer_profile():
    A, T, t0 = 0.1, 2.5, 0.5
    assert single_sine_steer(0.2, A) == 0.0
    assert single_sine_steer(t0 + T / 4, A) == pytest.approx(A)
    assert single_sine_steer(t0 + 3 * T / 4, A) == pytest.approx(-A)
    assert single_sine_steer(t0 + T + 1e-6, A) == 0.0
    t = np.linspace(0, 10, 10001)
    d = single_sine_steer(t, A, period=T, t0=t0)
    assert isinstance(d, np.ndarray) and d.shape == t.shape
    assert np.trapezoid(d, t) == pytest.approx(0.0, abs=1e-6)  # one full period: zero net steer
    with pytest.raises(ValueError, match="period"):
        single_sine_steer(1.0, A, period=0.0)


def test_step_steer_profile():
    assert step_steer(-1.0, 0.1) == 0.0
    assert step_steer(0.0, 0.1) == 0.1  # a pure step acts from t0 on
    assert step_steer(0.49, 0.1, t0=0.5) == 0.0
    assert step_steer(1.0, 0.1, t0=0.5, ramp=1.0) == pytest.approx(0.05)
    assert step_steer(5.0, 0.1, t0=0.5, ramp=1.0) == pytest.approx(0.1)
    with pytest.raises(ValueError, match="ramp"):
        step_steer(1.0, 0.1, ramp=-1.0)


# --- linear manoeuvres -------------------------------------------------------------------------
def test_zero_steer_is_a_straight_line():
    U = 12.0
    tr = run_linear_manoeuvre(MACK, "lane-change", U, 0.0, 5.0, dt=0.05)
    np.testing.assert_allclose(tr.X, U * tr.t, atol=1e-9)
    np.testing.assert_allclose(tr.Y, 0.0, atol=1e-12)
    np.testing.assert_allclose(tr.x_hitch, tr.X - MACK.d, atol=1e-9)  # exactly d behind
    np.testing.assert_allclose(tr.x_trailer, tr.X - MACK.d - MACK.e, atol=1e-9)
    np.testing.assert_allclose(tr.states, 0.0, atol=1e-12)
    assert tr.t[-1] == pytest.approx(5.0) and tr.t.size == 101


def test_body_states_match_exact_zero_order_hold_solution():
    # A step steer from t = 0 is a constant input: x(t) = Bd(t) delta exactly (matrix exponential).
    U, delta = 10.0, math.radians(2.0)
    tr = run_linear_manoeuvre(MACK, "constant-turn", U, delta, 6.0, dt=0.1)
    A, B = linear.state_space(MACK, U)
    for k in (10, 35, 60):
        _, Bd = linear.discretize(A, B, tr.t[k])
        np.testing.assert_allclose(tr.states[k], Bd[:, 0] * delta, rtol=1e-7, atol=1e-10)


def test_constant_turn_reaches_steady_state_gains_at_low_speed():
    U, delta = 4.0, math.radians(3.0)
    tr = run_linear_manoeuvre(MACK, "constant-turn", U, delta, 40.0, dt=0.05)
    g = linear.steady_state_gains(MACK, U)
    assert tr.states[-1, LinState.R1] / delta == pytest.approx(g.yaw_rate_per_steer, rel=1e-4)
    assert tr.articulation[-1] / delta == pytest.approx(g.articulation_per_steer, rel=1e-4)
    assert tr.articulation[-1] < 0  # left turn, low speed: trailer angled to the outside
    # the tractor cg ends on a circle of radius |v| / r1 (positions from Eq. 3.3/3.4 integrated)
    last = tr.t > 30.0
    v = math.hypot(U, tr.states[-1, LinState.V1])
    R = v / tr.states[-1, LinState.R1]
    cx = tr.X[last] - R * np.cos(tr.theta1[last] + math.atan2(tr.states[-1, 0], U) - math.pi / 2)
    cy = tr.Y[last] - R * np.sin(tr.theta1[last] + math.atan2(tr.states[-1, 0], U) - math.pi / 2)
    assert np.ptp(cx) < 1e-3 and np.ptp(cy) < 1e-3  # a fixed centre: a circle
    # low speed: trailer cg on a smaller circle than the tractor cg (tracks to the inside)
    r_tractor = np.hypot(tr.X[last] - cx.mean(), tr.Y[last] - cy.mean())
    r_trailer = np.hypot(tr.x_trailer[last] - cx.mean(), tr.y_trailer[last] - cy.mean())
    assert np.all(r_trailer < r_tractor - 0.2)  # R = 138.8 m, offtracking about 0.33 m


def test_lane_change_returns_steer_to_zero_and_heading_back():
    A, T, t0 = math.radians(7.0), 2.5, 0.5
    tr = run_linear_manoeuvre(MACK, "lane-change", 4.0, A, 12.0)
    after = tr.t > t0 + T
    assert np.all(tr.steer[after] == 0.0)
    assert tr.steer.max() == pytest.approx(A, rel=1e-3) and tr.steer.min() == pytest.approx(-A, rel=1e-3)
    assert abs(math.degrees(tr.theta1[-1])) < 0.05
    assert abs(math.degrees(tr.articulation[-1])) < 0.2
    assert tr.Y[-1] > 0.1  # displaced to the left (first half of the steer is left)
    assert abs(tr.y_trailer[-1] - tr.Y[-1]) < 0.05  # trailer back in line behind the tractor
    mirror = run_linear_manoeuvre(MACK, "lane-change", 4.0, -A, 12.0)  # linear: odd in the steer
    np.testing.assert_allclose(mirror.Y, -tr.Y, atol=1e-9)
    np.testing.assert_allclose(mirror.articulation, -tr.articulation, atol=1e-12)


def test_lane_change_above_critical_speed_diverges():
    U = 25.0
    assert U > linear.critical_speed(MACK).speed
    tr = run_linear_manoeuvre(MACK, "lane-change", U, math.radians(0.5), 10.0, dt=0.01)
    assert abs(math.degrees(tr.theta1[-1])) > 10.0  # heading does not come back
    lam = linear.eigenvalues(MACK, U)[0].real
    r = tr.states[:, LinState.R1]
    i9, i10 = np.searchsorted(tr.t, 9.0), tr.t.size - 1
    assert math.log(r[i10] / r[i9]) == pytest.approx(lam, rel=0.05)  # growth at the unstable root


def test_trajectory_is_read_only_and_checks_shapes():
    tr = run_linear_manoeuvre(MACK, "lane-change", 10.0, 0.01, 1.0, dt=0.1)
    with pytest.raises(ValueError):
        tr.X[0] = 1.0
    assert np.all(tr.speed == 10.0) and tr.preset == "thesis-mack" and tr.model == "linear"
    with pytest.raises(ValueError, match="states"):
        Trajectory(
            tr.t,
            tr.states[:, :3],
            tr.steer,
            tr.X,
            tr.Y,
            tr.theta1,
            tr.x_hitch,
            tr.y_hitch,
            tr.x_trailer,
            tr.y_trailer,
            tr.articulation,
            tr.speed,
            "p",
            "m",
            "lane-change",
        )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(manoeuvre="slalom"), "slalom.*constant-turn, lane-change"),
        (dict(speed=0.0), "speed=0.0.*\\(0, 100\\]"),
        (dict(speed=float("nan")), "speed"),
        (dict(steer_rad=2.0), "steer"),
        (dict(duration=-1.0), "duration"),
        (dict(period=2.0, manoeuvre="constant-turn"), "period.*allowed: t0, ramp"),
    ],
)
def test_run_linear_manoeuvre_rejects_bad_input(kwargs, match):
    args = dict(params=MACK, manoeuvre="lane-change", speed=10.0, steer_rad=0.01, duration=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        run_linear_manoeuvre(**args)


def test_trajectory_csv(tmp_path):
    tr = run_linear_manoeuvre(MACK, "lane-change", 15.0, 0.01, 2.0, dt=0.1)
    path = trajectory_to_csv(tr, tmp_path / "traj.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "t,x_tractor,y_tractor,x_hitch,y_hitch,x_trailer,y_trailer,articulation"
    assert tuple(lines[0].split(",")) == CSV_COLUMNS
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (21, 8)
    np.testing.assert_allclose(data[:, 6], tr.y_trailer, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(data[:, 7], tr.articulation, rtol=1e-10, atol=1e-14)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["traj.csv"]  # no temporary file left


# --- similitude --------------------------------------------------------------------------------
def test_scale_preset_matches_full_scale_cornering_coefficients():
    U = 15.0
    table = similitude_table(MACK, SCALE, U)
    rows = {name: (full, scale) for name, full, scale, _ in table.rows}
    for key in ("C_f/F_zf", "C_r/F_zr", "C_t/F_zt", "U^2/(g L)"):
        assert rows[key][1] == pytest.approx(rows[key][0], rel=1e-12)
    assert rows["a/L"][1] != pytest.approx(rows["a/L"][0], rel=0.05)  # geometry is not scaled
    # divergence depends on the axles' C/F_z only (as for a car): the same critical Froude number
    assert rows["U_c^2/(g L) (critical speed)"][1] == pytest.approx(
        rows["U_c^2/(g L) (critical speed)"][0], rel=1e-4
    )
    assert table.speed_scale == pytest.approx(froude_speed(U, MACK, SCALE))
    assert table.speed_scale == pytest.approx(U * math.sqrt(0.474 / 7.5935), rel=1e-6)
    assert "| C_f/F_zf | 3.573 | 3.573 | 1 |" in table.markdown


def test_dimensionless_groups_values_and_nan():
    g = dimensionless_groups(MACK, 10.0)
    L = MACK.a + MACK.b
    assert list(g)[:6] == ["a/L", "b/L", "d/L", "e/L", "h/L", "(e+h)/L"]
    assert g["(e+h)/L"] == pytest.approx((MACK.e + MACK.h) / L)
    assert g["C_r L/(m U^2)"] == pytest.approx(MACK.C_r * L / ((MACK.m1 + MACK.m2) * 100.0))
    car = dimensionless_groups(get_preset("thesis-car-check"), 10.0)
    assert math.isnan(car["C_t/F_zt"]) and math.isnan(car["I2/(m2 (e+h)^2)"])
    with pytest.raises(ValueError, match="U="):
        dimensionless_groups(MACK, 0.0)


# --- validity bound of the linear model --------------------------------------------------------
def test_linear_model_stops_at_its_validity_bound_above_the_critical_speed():
    """30 m/s is above thesis-mack's critical speed: the run diverges and once hung solve_ivp."""
    tr = run_linear_manoeuvre(MACK, "constant-turn", 30.0, math.radians(1.0), 30.0)
    assert tr.t[-1] < 10.0
    assert "not valid beyond" in tr.stop_reason and "body slip angle reached 30 deg" in tr.stop_reason
    slip = np.degrees(np.arctan(np.abs(tr.states[:, LinState.V1]) / 30.0))
    assert slip.max() == pytest.approx(30.0)
    assert tr.summary()["peak_articulation_deg"] <= 30.0


def test_linear_model_reports_articulation_crossings_and_stops_at_30_deg():
    tr = run_linear_manoeuvre(MACK, "constant-turn", 28.0, math.radians(5.0), 30.0)
    s = tr.summary()
    assert "|articulation| reached 30 deg" in s["stop_reason"]
    assert s["articulation_30deg_time_s"] == pytest.approx(tr.t[-1])
    assert s["peak_articulation_deg"] == pytest.approx(30.0)
    assert 0.0 < s["articulation_15deg_time_s"] < s["articulation_30deg_time_s"]
    psi = np.degrees(np.abs(tr.articulation))
    k = int(np.searchsorted(tr.t, s["articulation_15deg_time_s"]))
    assert psi[k - 1] < 15.0 <= psi[k]


def test_linear_model_below_the_critical_speed_runs_to_the_end():
    s = run_linear_manoeuvre(MACK, "constant-turn", 15.0, math.radians(1.0), 30.0).summary()
    assert s["duration_s"] == pytest.approx(30.0) and s["stop_reason"] == ""
    assert s["articulation_15deg_time_s"] is None and s["articulation_30deg_time_s"] is None


def test_crossing_time_interpolates():
    assert crossing_time([0.0, 1.0, 2.0], [0.0, 1.0, 3.0], 2.0) == pytest.approx(1.5)
    assert crossing_time([0.0, 1.0], [0.0, 1.0], 2.0) is None
    assert crossing_time([0.0, 1.0], [5.0, 6.0], 2.0) == 0.0
