"""Nonlinear planar model (:mod:`trailer_env.physics.nonlinear`) against the linear model, statics,
jackknife scenarios, integration accuracy, robustness, purity, validation and early warnings.

Integration: control step ``DT = 0.05 s`` with ``N_SUB = 2`` RK4 sub-steps, the default chosen
with ``benchmarks/integration_accuracy.py`` (smallest ``n_sub`` with articulation error
< 1e-4 rad and lateral-offset error < 1 mm at 5 m/s, see ``docs/nonlinear.md``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from trailer_env.physics import jackknife as jk
from trailer_env.physics import linear
from trailer_env.physics import nonlinear as nl
from trailer_env.physics.jackknife import Event
from trailer_env.physics.linear import LinState
from trailer_env.physics.nonlinear import N_STATE, NLInput, NLState, PIdx, PlantConfig
from trailer_env.physics.params import G
from trailer_env.physics.presets import PRESETS, THESIS_CAR_CHECK, THESIS_MACK, THESIS_SCALE_1_14
from trailer_env.physics.tyres import TyreModel

DT = 0.05  #: [s] control step
N_SUB = 2  #: default RK4 sub-steps per control step (benchmarks/integration_accuracy.py)

LAT = [NLState.V, NLState.R1, NLState.R2, NLState.PSI]  # the linear model's state, in its order
assert [LinState.V1, LinState.R1, LinState.R2, LinState.PSI] == [0, 1, 2, 3]


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------
def jacobian(x, u, P, tyre, cols, rel_step=1e-5):
    """Central-difference Jacobian of ``derivatives`` w.r.t. the state columns ``cols``."""
    J = np.empty((N_STATE, len(cols)))
    for j, k in enumerate(cols):
        h = rel_step * max(1.0, abs(float(x[k])))
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        J[:, j] = (nl.derivatives(xp, u, P, tyre) - nl.derivatives(xm, u, P, tyre)) / (2 * h)
    return J


def simulate(x0, inputs, P, tyre, n_sub=N_SUB):
    """RK4 history at every control step; ``inputs`` has one input row (or batch) per step."""
    out = [np.array(x0, dtype=float)]
    x = out[0]
    for u in inputs:
        x = nl.rk4_step(x, u, P, tyre, DT, n_sub)
        out.append(x)
    return np.array(out)


def single_sine(amplitude, n_steps, t0=1.0, period=2.5):
    """Lane-change steer (one sine period, ISO 14791 single lane change), held per step."""
    t = np.arange(n_steps) * DT
    tau = t - t0
    return np.where((tau >= 0) & (tau < period), amplitude * np.sin(2 * np.pi * tau / period), 0.0)


def kinetic_energy(x, P):
    """Kinetic energy of both bodies [J] (trailer cg velocity from the exact hitch constraint)."""
    m1, I1, d, m2, I2, e = (P[..., k] for k in (PIdx.M1, PIdx.I1, PIdx.D, PIdx.M2, PIdx.I2, PIdx.E))
    psi, U, v, r1, r2 = (x[..., k] for k in (NLState.PSI, NLState.U, NLState.V, NLState.R1, NLState.R2))
    u2 = U * np.cos(psi) + (v - d * r1) * np.sin(psi)
    v2 = -U * np.sin(psi) + (v - d * r1) * np.cos(psi) - e * r2
    return 0.5 * (m1 * (U * U + v * v) + I1 * r1 * r1 + m2 * (u2 * u2 + v2 * v2) + I2 * r2 * r2)


# ---------------------------------------------------------------------------------------------
# (a) linearisation at straight running equals the linear model
# ---------------------------------------------------------------------------------------------
JAC_CASES = (
    [(THESIS_MACK, U) for U in (5.0, 15.0, 19.0, 25.0, 35.0)]
    + [(THESIS_SCALE_1_14, U) for U in (0.5, 1.34, 3.0, 6.0)]
    + [(THESIS_CAR_CHECK, U) for U in (5.0, 15.0, 30.0)]
)


@pytest.mark.parametrize("p,U", JAC_CASES, ids=[f"{p.name}-{U}" for p, U in JAC_CASES])
@pytest.mark.parametrize("hold", [1.0, 0.0])
def test_jacobian_equals_linear_state_space(p, U, hold):
    P = nl.plant_vector(p, PlantConfig(tyre="linear"))
    x = nl.straight_state(U)
    u = nl.make_input(hold=hold)
    np.testing.assert_array_equal(
        nl.derivatives(x, u, P, TyreModel.LINEAR), [U, 0, 0, 0, 0, 0, 0, 0, 0]
    )  # an equilibrium
    J = jacobian(x, u, P, TyreModel.LINEAR, LAT + [NLState.DELTA])
    A, B = linear.state_space(p, U)
    A_nl, B_nl = J[LAT][:, :4], J[LAT][:, 4]
    np.testing.assert_allclose(A_nl, A, rtol=1e-7, atol=1e-7 * np.abs(A).max())
    np.testing.assert_allclose(B_nl, B[:, 0], rtol=1e-7, atol=1e-7 * np.abs(B).max())
    # the speed decouples at straight running, also when it is free
    np.testing.assert_allclose(J[NLState.U], 0.0, atol=1e-9)
    # global kinematics (thesis Eq. 3.3/3.4): Ydot = U theta1 + v
    Jk = jacobian(x, u, P, TyreModel.LINEAR, [NLState.THETA1, NLState.V])
    np.testing.assert_allclose(Jk[NLState.Y], [U, 1.0], rtol=1e-9)
    np.testing.assert_allclose(Jk[NLState.THETA1], [0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("tyre", ["fiala", "magic"])
@pytest.mark.parametrize("U", [10.0, 25.0])
def test_saturating_tyres_linearise_to_the_linear_model(tyre, U):
    """Fiala and Magic have initial slope C, so the straight-running linearisation is the same.

    Fiala's s|s| term makes the central difference O(h): a small step and a looser tolerance.
    """
    p = THESIS_MACK
    cfg = PlantConfig(tyre=tyre)
    P = nl.plant_vector(p, cfg)
    J = jacobian(nl.straight_state(U), nl.make_input(), P, cfg.tyre_id, LAT, rel_step=1e-8)
    A, _ = linear.state_space(p, U)
    np.testing.assert_allclose(J[LAT], A, rtol=1e-5, atol=1e-5 * np.abs(A).max())


def test_steering_actuator_linearisation():
    P = nl.plant_vector(THESIS_MACK, PlantConfig(tyre="linear"))
    x = nl.straight_state(15.0)
    tau = P[PIdx.STEER_TAU]
    J = jacobian(x, nl.make_input(), P, TyreModel.LINEAR, [NLState.DELTA], rel_step=1e-6)
    assert J[NLState.DELTA, 0] == pytest.approx(-1.0 / tau, rel=1e-9)
    d = nl.derivatives(x, nl.make_input(delta_cmd=1e-3), P, TyreModel.LINEAR)
    assert d[NLState.DELTA] == pytest.approx(1e-3 / tau, rel=1e-12)
    # rate limit and steering lock
    d = nl.derivatives(x, nl.make_input(delta_cmd=0.5), P, TyreModel.LINEAR)
    assert d[NLState.DELTA] == pytest.approx(P[PIdx.STEER_RATE])
    x_lock = x.copy()
    x_lock[NLState.DELTA] = P[PIdx.STEER_MAX]
    d = nl.derivatives(x_lock, nl.make_input(delta_cmd=3.0), P, TyreModel.LINEAR)
    assert d[NLState.DELTA] == 0.0


# ---------------------------------------------------------------------------------------------
# (b) small steer: nonlinear and linear responses agree
# ---------------------------------------------------------------------------------------------
def _linear_response(p, U, cmd, tau):
    """Linear model plus the first-order steering lag, solve_ivp over each held-input step."""
    A, B = linear.state_space(p, U)
    Aa = np.zeros((5, 5))
    Aa[:4, :4] = A
    Aa[:4, 4] = B[:, 0]
    Aa[4, 4] = -1.0 / tau
    y = np.zeros(5)
    out = [y]
    for c in cmd:
        sol = solve_ivp(
            lambda _t, z, _c=c: Aa @ z + np.r_[0, 0, 0, 0, _c / tau],
            (0.0, DT),
            y,
            method="DOP853",
            rtol=1e-11,
            atol=1e-14,
        )
        y = sol.y[:, -1]
        out.append(y)
    return np.array(out)


#: relative tolerance: RK4 error and O(alpha^3) terms for linear/Magic; Fiala's brush law has an
#: alpha|alpha| term, a relative deviation z = C |alpha| / (3 mu Fz) ~ 1.5e-3 at this slip
SMALL_STEER_RTOL = {"linear": 1e-4, "fiala": 3e-3, "magic": 1e-4}


@pytest.mark.parametrize("tyre", ["linear", "fiala", "magic"])
def test_small_lane_change_matches_linear_model(tyre):
    p, U, n = THESIS_MACK, 15.0, 160  # 8 s
    cfg = PlantConfig(tyre=tyre)
    P = nl.plant_vector(p, cfg)
    cmd = single_sine(math.radians(0.1), n)
    # the rate limit stays inactive: |cmd - delta| / tau < steer_rate_max
    assert math.radians(0.1) / cfg.steer_tau < cfg.steer_rate_max
    H = simulate(nl.straight_state(U), [nl.make_input(c) for c in cmd], P, cfg.tyre_id)
    L = _linear_response(p, U, cmd, cfg.steer_tau)
    for k_nl, k_lin in (
        (NLState.PSI, LinState.PSI),
        (NLState.R1, LinState.R1),
        (NLState.R2, LinState.R2),
        (NLState.V, LinState.V1),
    ):
        err = np.abs(H[:, k_nl] - L[:, k_lin]).max() / np.abs(L[:, k_lin]).max()
        assert err < SMALL_STEER_RTOL[tyre], (NLState(k_nl).name, err)
    # the actuator lag (-1/tau = -20 1/s, h = 0.025 s) is integrated to ~1e-4 relative
    assert np.abs(H[:, NLState.DELTA] - L[:, 4]).max() < 2e-4 * math.radians(0.1)
    np.testing.assert_allclose(H[:, NLState.U], U)


def test_small_constant_turn_reaches_linear_steady_state():
    p, U, n = THESIS_MACK, 15.0, 600  # 30 s: slowest mode -0.45 1/s has decayed to 1e-6
    cfg = PlantConfig(tyre="linear")
    P = nl.plant_vector(p, cfg)
    delta = 1e-3
    H = simulate(nl.straight_state(U), [nl.make_input(delta)] * n, P, cfg.tyre_id)
    g = linear.steady_state_gains(p, U)
    assert H[-1, NLState.PSI] == pytest.approx(g.articulation_per_steer * delta, rel=1e-3)
    assert H[-1, NLState.R1] == pytest.approx(g.yaw_rate_per_steer * delta, rel=1e-3)
    assert H[-1, NLState.V] == pytest.approx(g.lateral_velocity_per_steer * delta, rel=1e-3)
    np.testing.assert_allclose(H[-1, NLState.R2], H[-1, NLState.R1], rtol=1e-4)


# ---------------------------------------------------------------------------------------------
# (c) static axle loads
# ---------------------------------------------------------------------------------------------
def _check_statics(p):
    front, drive, trailer = p.axle_loads
    fk = p.kingpin_load
    m1g, m2g = p.m1 * G, p.m2 * G
    tol = 1e-12 * (m1g + m2g)
    assert front + drive + trailer == pytest.approx(m1g + m2g, abs=tol)
    # tractor: vertical balance and moments about the front axle (weight at a, kingpin at a + d)
    assert front + drive == pytest.approx(m1g + fk, abs=tol)
    assert drive * (p.a + p.b) == pytest.approx(m1g * p.a + fk * (p.a + p.d), abs=tol * 30)
    # trailer: vertical balance and moments about its axle (kingpin at e + h ahead, cg at h)
    assert fk + trailer == pytest.approx(m2g, abs=tol)
    assert fk * (p.e + p.h) == pytest.approx(m2g * p.h, abs=tol * 30)
    # the trailer about the kingpin, too
    assert trailer * (p.e + p.h) == pytest.approx(m2g * p.e, abs=tol * 30)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_axle_loads_balance_presets(name):
    p = PRESETS[name]
    _check_statics(p)
    P = nl.plant_vector(p, PlantConfig())
    np.testing.assert_array_equal(P[[PIdx.FZF, PIdx.FZR, PIdx.FZT]], p.axle_loads)


@settings(max_examples=100, deadline=None)
@given(
    m1=st.floats(500, 2e4),
    m2=st.floats(0, 5e4),
    a=st.floats(0.5, 6),
    b=st.floats(0.5, 6),
    fd=st.floats(-0.5, 1.5),
    e=st.floats(0.5, 15),
    h=st.floats(-3, 10),
)
def test_axle_loads_balance_property(m1, m2, a, b, fd, e, h):
    d = max(fd * b, 0.0)  # fifth wheel ahead of, over or behind the drive axle
    if e + h <= 0.1:
        h = 0.1 - e + 1.0
    p = THESIS_MACK.replace(m1=m1, m2=m2, a=a, b=b, d=d, e=e, h=h)
    _check_statics(p)


# ---------------------------------------------------------------------------------------------
# (d) jackknife scenarios: drive-axle lock vs trailer-axle lock vs no lock
# ---------------------------------------------------------------------------------------------
JK_MU, JK_STEER, T_LOCK = 0.3, 0.02, 4.0


def _lock_runs(speed, duration, t_lock=T_LOCK, steer=JK_STEER):
    """Batch: no lock, drive axle locked, trailer axle locked at t_lock (propulsion released)."""
    cfg = PlantConfig(tyre="fiala", mu=JK_MU)
    P = nl.plant_vector(THESIS_MACK, cfg)
    n = int(round(duration / DT))
    k_lock = int(round(t_lock / DT))
    rows = [(None, 1.0), (NLInput.BRAKE_DRIVE, 0.0), (NLInput.BRAKE_TRAILER, 0.0)]
    inputs = []
    for k in range(n):
        u = np.tile(nl.make_input(steer), (3, 1))
        if k >= k_lock:
            for i, (axle, hold) in enumerate(rows):
                if axle is not None:
                    u[i, axle] = 1.0
                u[i, NLInput.HOLD] = hold
        inputs.append(u)
    H = simulate(nl.straight_state(speed, (3,)), inputs, P, cfg.tyre_id)
    return H, P, k_lock


def _event(H, P, k_lock):
    """Time from the lock to |psi - psi_ss| > 30 deg (None if never) and the event class.

    The path is the curve the combination was on at the lock: curvature ``kappa = r1 / u`` at
    the lock, path heading ``theta1(lock) + kappa s`` with ``s`` the distance travelled since.
    """
    h = H[k_lock:]
    kappa = h[0, NLState.R1] / h[0, NLState.U]
    psi_ss = float(jk.steady_articulation(P, kappa))
    err = h[:, NLState.PSI] - psi_ss
    speed = np.hypot(h[:, NLState.U], h[:, NLState.V])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * DT)])
    path = h[0, NLState.THETA1] + kappa * s
    hit = np.nonzero(jk.articulation_exceeded(h[:, NLState.PSI], psi_ss))[0]
    end = int(hit[0]) if hit.size else len(h) - 1
    w = slice(0, end + 1)
    event = jk.classify(
        err[w], (h[:, NLState.THETA1] - path)[w], (h[:, NLState.THETA1] + h[:, NLState.PSI] - path)[w]
    )
    return (hit[0] * DT if hit.size else None), event, np.abs(err)


@pytest.fixture(scope="module")
def lock_runs_25():
    return _lock_runs(25.0, 11.5)


@pytest.fixture(scope="module")
def lock_runs_10():
    # 10 m/s, 0.06 rad (radius ~ 88 m, 1.1 m/s^2): steady by 8 s.  At 15 m/s on mu = 0.3 the
    # Fiala degression already makes the turn creep (r1 still rising at 12 s)
    return _lock_runs(10.0, 14.0, t_lock=8.0, steer=0.06)


def test_drive_axle_lock_jackknifes_tractor_25(lock_runs_25):
    H, P, k_lock = lock_runs_25
    t_jk, event, _ = _event(H[:, 1], P, k_lock)
    assert t_jk is not None and 1.0 <= t_jk <= 2.5, t_jk  # measured: 1.60 s (|psi| > 30: 1.50)
    assert event is Event.TRACTOR_JACKKNIFE
    # the tractor yaws into the trailer: its yaw rate grows far beyond the pre-lock value
    k = k_lock + int(round(t_jk / DT))
    assert H[k, 1, NLState.R1] > 2.5 * H[k_lock, 1, NLState.R1]


def test_no_lock_does_not_jackknife_25(lock_runs_25):
    """Without the lock the articulation error stays small over the same time (it is the whole
    combination that diverges at 25 m/s, above thesis-mack's critical speed: a spin-out)."""
    H, P, k_lock = lock_runs_25
    t_jk, _, err = _event(H[:, 0], P, k_lock)
    k_end = int(round(2.5 / DT))
    assert err[: k_end + 1].max() < math.radians(30.0)
    assert np.abs(H[:, 0, NLState.PSI]).max() < math.radians(8.0)  # measured: 6.0 deg
    beta = np.arctan2(H[:, 0, NLState.V], H[:, 0, NLState.U])
    assert jk.spun_out(H[-1, 0, NLState.U], H[-1, 0, NLState.V])
    assert not jk.spun_out(H[k_lock, 0, NLState.U], H[k_lock, 0, NLState.V])
    assert np.all(np.diff(np.abs(beta[k_lock:])) > -1e-3)  # slip keeps growing: divergence


def test_trailer_axle_lock_swings_trailer_25(lock_runs_25):
    H, P, k_lock = lock_runs_25
    t_jk, event, _ = _event(H[:, 2], P, k_lock)
    assert t_jk is not None and t_jk > 2.5, t_jk  # measured: 6.55 s (|psi| > 30: 6.70 s)
    assert event is Event.TRAILER_SWING
    # the trailer swings out of the curve: articulation of the opposite sign to psi_ss
    assert H[k_lock + int(round(t_jk / DT)), 2, NLState.PSI] > 0.0


def test_lock_events_in_a_steady_turn_10(lock_runs_10):
    """Below the critical speed, from a settled curve: the drive lock jackknifes the tractor;
    the trailer lock swings the trailer out (but the truck stops before 30 deg)."""
    H, P, k_lock = lock_runs_10
    assert linear.is_stable(THESIS_MACK, 10.0)
    np.testing.assert_allclose(H[k_lock, 0, NLState.R1], H[k_lock - 40, 0, NLState.R1], rtol=1e-2)
    t_none, _, err_none = _event(H[:, 0], P, k_lock)
    t_drive, ev_drive, _ = _event(H[:, 1], P, k_lock)
    t_trl, ev_trl, err_trl = _event(H[:, 2], P, k_lock)
    assert t_none is None and err_none.max() < math.radians(6.0)  # measured 4.5 deg
    assert t_drive is not None and 1.0 <= t_drive <= 2.5, t_drive  # measured: 1.90 s
    assert ev_drive is Event.TRACTOR_JACKKNIFE
    assert ev_trl is Event.TRAILER_SWING
    assert err_trl.max() > 2 * err_none.max()  # measured 16.8 deg
    assert H[-1, 2, NLState.PSI] > H[k_lock, 2, NLState.PSI] + math.radians(5.0)  # swings out
    assert abs(H[-1, 2, NLState.U]) < 1e-3  # and the braked combination has stopped


# ---------------------------------------------------------------------------------------------
# (e) RK4 (DT, N_SUB) against a tight solve_ivp reference
# ---------------------------------------------------------------------------------------------
#: tolerance per state: positions 1 mm, angles 1e-4 rad, speeds 1e-4 m/s, rates 1e-4 rad/s
RK4_TOL = np.array([1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4])


def _reference(x0, inputs, P, tyre):
    out = [x0]
    x = x0
    for u in inputs:
        sol = solve_ivp(
            lambda _t, y, _u=u: nl.derivatives(y, _u, P, tyre),
            (0.0, DT),
            x,
            method="DOP853",
            rtol=1e-10,
            atol=1e-10,
        )
        assert sol.success
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("speed", [5.0, 30.0])
@pytest.mark.parametrize("manoeuvre", ["lane-change", "constant-turn"])
def test_rk4_against_solve_ivp(speed, manoeuvre):
    cfg = PlantConfig(tyre="fiala")
    P = nl.plant_vector(THESIS_MACK, cfg)
    n = 160  # 8 s
    amp = min((THESIS_MACK.a + THESIS_MACK.b) * 1.5 / speed**2, 0.35)  # 1.5 m/s^2 kinematic
    if manoeuvre == "lane-change":
        cmd = single_sine(amp, n)
    else:
        cmd = np.where(np.arange(n) * DT >= 1.0, amp, 0.0)
    inputs = [nl.make_input(c) for c in cmd]
    x0 = nl.straight_state(speed)
    H = simulate(x0, inputs, P, cfg.tyre_id)
    R = _reference(x0, inputs, P, cfg.tyre_id)
    err = np.abs(H - R).max(axis=0)
    assert np.all(err < RK4_TOL), dict(zip([s.name for s in NLState], err, strict=True))
    # the manoeuvre did something
    assert np.abs(R[:, NLState.PSI]).max() > 1e-3


def test_rk4_fourth_order_on_smooth_motion():
    """Halving the sub-step cuts the error ~16x where no non-smooth limit is active."""
    cfg = PlantConfig(tyre="fiala")
    P = nl.plant_vector(THESIS_MACK, cfg)
    inputs = [nl.make_input(0.01)] * 40  # 2 s; |cmd - delta| / tau < rate limit throughout
    x0 = nl.straight_state(15.0)
    R = _reference(x0, inputs, P, cfg.tyre_id)
    e1 = np.abs(simulate(x0, inputs, P, cfg.tyre_id, 1) - R).max(axis=0)[LAT]
    e2 = np.abs(simulate(x0, inputs, P, cfg.tyre_id, 2) - R).max(axis=0)[LAT]
    assert np.all(e1 / e2 > 10.0), e1 / e2


# ---------------------------------------------------------------------------------------------
# (f) robustness sweep: no NaN / inf, energy never created without propulsion
# ---------------------------------------------------------------------------------------------
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    speed=st.floats(5.0, 35.0),
    load=st.one_of(st.just(0.0), st.just(1.0), st.floats(0.0, 1.0)),
    mu=st.floats(0.1, 1.0),
    steer=st.floats(-1.0, 1.0),
    tyre=st.sampled_from(["linear", "fiala", "magic"]),
    brakes=st.tuples(*[st.sampled_from([0.0, 0.3, 0.8, 1.0])] * 3),
    t_brake=st.floats(0.0, 2.0),
    hold=st.sampled_from([0.0, 1.0]),
    load_dependent=st.booleans(),
)
def test_no_nan_sweep(speed, load, mu, steer, tyre, brakes, t_brake, hold, load_dependent):
    """Trailer mass 0-41846 kg: m2 and I2 scale with the payload fraction ``load`` (cg position
    e/h kept); the trailer cornering stiffness follows its axle load either through the
    load-dependent law (reference: the full-load static loads) or proportionally."""
    base = THESIS_MACK
    I2 = base.I2 * max(load, 1e-9)  # I2 must stay > 0
    if load_dependent:
        p = base.replace(m2=base.m2 * load, I2=I2)
        cfg = PlantConfig(tyre=tyre, mu=mu, load_dependent_stiffness=True, fz_ref=base.axle_loads)
    else:
        p = base.replace(m2=base.m2 * load, I2=I2, C_t=base.C_t * load)
        cfg = PlantConfig(tyre=tyre, mu=mu)
    P = nl.plant_vector(p, cfg)
    cmd = steer * cfg.steer_max  # up to the steering lock
    n = 50  # 2.5 s
    x = nl.straight_state(speed)
    e0 = kinetic_energy(x, P)
    e_prev = e0
    for k in range(n):
        b = brakes if k * DT >= t_brake else (0.0, 0.0, 0.0)
        x_prev = x
        x = nl.rk4_step(x, nl.make_input(cmd, b, hold=hold), P, cfg.tyre_id, DT, N_SUB)
        assert np.all(np.isfinite(x)), (k, x)
        e = kinetic_energy(x, P)
        if hold == 0.0:
            # without propulsion the tyres only dissipate and the hitch does no work.  Checked
            # while the combination moves: near stand-still the V_EPS slip floor makes the
            # model stiff (slip stiffness C / V_EPS) and the fixed-step RK4 chatters
            # (docs/nonlinear.md, "Integration"), a tiny energy compared with e0.
            if min(abs(x_prev[NLState.U]), abs(x[NLState.U])) > 1.0:
                assert e <= e_prev * (1 + 1e-9), (k, e, e_prev)
            assert e <= e0 * (1 + 1e-9), (k, e, e0)
        e_prev = e
    assert abs(x[NLState.DELTA]) <= cfg.steer_max + 1e-12
    if hold == 1.0:
        assert x[NLState.U] == speed


@pytest.mark.parametrize("brakes", [(0.0, 0.8, 0.0), (0.5, 0.5, 0.5), (1.0, 1.0, 1.0)])
def test_braking_in_a_straight_line_comes_to_rest(brakes):
    """Braked to stand-still (propulsion released), the combination stops and stays stopped.

    With a rolling (brake < 1) axle the braking force is ``-brake mu Fz sign(vx)``, discontinuous
    at ``vx = 0``; the RK4 stages then straddle ``vx = 0`` and the update settles on a spurious
    fixed point with ``u > 0``: the braked truck creeps on for ever.  The locked axle (brake = 1)
    is regularised below ``V_EPS`` and stops.
    """
    P = nl.plant_vector(THESIS_MACK, PlantConfig(tyre="fiala"))
    u = nl.make_input(0.0, brakes, hold=0.0)
    H = simulate(nl.straight_state(2.0), [u] * 100, P, TyreModel.FIALA)  # 5 s
    decel = PlantConfig().mu * np.dot(brakes, THESIS_MACK.axle_loads) / THESIS_MACK.total_mass
    t_stop = 2.0 / decel
    assert t_stop < 2.0
    k_after = int(round((t_stop + 1.0) / DT))
    assert np.abs(H[k_after:, NLState.U]).max() < 1e-6, H[-3:, NLState.U]
    assert np.ptp(H[k_after:, NLState.X]) < 1e-6  # no creep


# ---------------------------------------------------------------------------------------------
# (g) purity and batching
# ---------------------------------------------------------------------------------------------
def _random_batch(n, seed=3):
    rng = np.random.default_rng(seed)
    cfg = PlantConfig(tyre="fiala", mu=0.5)
    loads = rng.uniform(0.0, 1.0, n)
    P = np.stack(
        [
            nl.plant_vector(
                THESIS_MACK.replace(m2=THESIS_MACK.m2 * k, I2=THESIS_MACK.I2 * max(k, 1e-6)),
                cfg.replace(mu=float(m)),
            )
            for k, m in zip(loads, rng.uniform(0.1, 1.0, n), strict=True)
        ]
    )
    x = np.zeros((n, N_STATE))
    x[:, NLState.X] = rng.uniform(-100, 100, n)
    x[:, NLState.THETA1] = rng.uniform(-3, 3, n)
    x[:, NLState.PSI] = rng.uniform(-1.2, 1.2, n)
    x[:, NLState.U] = rng.uniform(-2, 35, n)
    x[:, NLState.V] = rng.uniform(-3, 3, n)
    x[:, NLState.R1] = rng.uniform(-1, 1, n)
    x[:, NLState.R2] = rng.uniform(-1, 1, n)
    x[:, NLState.DELTA] = rng.uniform(-0.7, 0.7, n)
    u = np.zeros((n, len(NLInput)))
    u[:, NLInput.DELTA_CMD] = rng.uniform(-1, 1, n)
    u[:, NLInput.BRAKE_FRONT : NLInput.BRAKE_TRAILER + 1] = rng.choice([0.0, 0.4, 1.0], (n, 3))
    u[:, NLInput.WIND] = rng.normal(0.0, 2e4, n)
    u[:, NLInput.HOLD] = rng.choice([0.0, 1.0], n)
    return x, u, P


@pytest.mark.parametrize("tyre", list(TyreModel))
def test_derivatives_pure_and_batched_equals_rows(tyre):
    x, u, P = _random_batch(48)
    x0, u0, P0 = x.copy(), u.copy(), P.copy()
    out = nl.derivatives(x, u, P, tyre)
    np.testing.assert_array_equal(x, x0)
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(P, P0)
    assert out.shape == x.shape and np.all(np.isfinite(out))
    rows = np.array([nl.derivatives(x[i], u[i], P[i], tyre) for i in range(len(x))])
    np.testing.assert_array_equal(out, rows)  # exactly
    for i in range(len(x)):  # the 1-D calls did not write either
        np.testing.assert_array_equal(x[i], x0[i])
    # one vehicle broadcast over a batch of states and inputs
    out1 = nl.derivatives(x, u, P[0], tyre)
    np.testing.assert_array_equal(
        out1, np.array([nl.derivatives(x[i], u[i], P[0], tyre) for i in range(len(x))])
    )
    np.testing.assert_array_equal(P, P0)


def test_rk4_step_pure_and_batched():
    x, u, P = _random_batch(16, seed=5)
    x0, u0, P0 = x.copy(), u.copy(), P.copy()
    xb = nl.rk4_step(x, u, P, TyreModel.MAGIC, DT, N_SUB)
    np.testing.assert_array_equal(x, x0)
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(P, P0)
    rows = np.array([nl.rk4_step(x[i], u[i], P[i], TyreModel.MAGIC, DT, N_SUB) for i in range(len(x))])
    np.testing.assert_array_equal(xb, rows)


def test_diagnostics_pure_and_batched():
    x, u, P = _random_batch(12, seed=9)
    x0 = x.copy()
    d = nl.diagnostics(x, u, P, TyreModel.FIALA)
    np.testing.assert_array_equal(x, x0)
    assert d.friction_use.shape == (12, 3) and d.hitch_force.shape == (12, 2)
    for i in range(len(x)):
        di = nl.diagnostics(x[i], u[i], P[i], TyreModel.FIALA)
        np.testing.assert_array_equal(di.friction_use, d.friction_use[i])
        np.testing.assert_array_equal(di.hitch_force, d.hitch_force[i])
    assert np.all(d.friction_use <= 1.0 + 1e-12)


def test_diagnostics_at_straight_running():
    p = THESIS_MACK
    P = nl.plant_vector(p, PlantConfig(tyre="fiala"))
    d = nl.diagnostics(nl.straight_state(20.0), nl.make_input(), P, TyreModel.FIALA)
    np.testing.assert_array_equal(d.slip_angles, 0.0)
    np.testing.assert_array_equal(d.friction_use, 0.0)
    assert d.ay_tractor == 0.0 and d.ay_trailer == 0.0
    np.testing.assert_allclose(d.hitch_force, 0.0, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# (h) validation
# ---------------------------------------------------------------------------------------------
CFG_BAD = [
    ("mu", 0.0),
    ("mu", 2.0),
    ("mu", float("nan")),
    ("steer_max", 0.0),
    ("steer_max", 1.5),
    ("steer_rate_max", 0.0),
    ("steer_rate_max", float("inf")),
    ("steer_tau", 0.0),
    ("steer_tau", 2.0),
    ("mu", "0.8"),
]


@pytest.mark.parametrize("field,value", CFG_BAD)
def test_plant_config_errors_name_the_field(field, value):
    with pytest.raises(ValueError, match=rf"PlantConfig\.{field}="):
        PlantConfig(**{field: value})
    with pytest.raises(ValueError, match=rf"PlantConfig\.{field}="):
        PlantConfig().replace(**{field: value})


@pytest.mark.parametrize("fz_ref", [(1.0, 2.0), (1.0, -2.0, 3.0), (0.0, 1.0, 1.0)])
def test_plant_config_fz_ref(fz_ref):
    with pytest.raises(ValueError, match=r"PlantConfig\.fz_ref"):
        PlantConfig(fz_ref=fz_ref)


def test_plant_config_defaults_valid():
    cfg = PlantConfig()
    assert cfg.tyre_id is TyreModel.FIALA
    assert cfg.steer_max == pytest.approx(math.radians(40.0))
    P = nl.plant_vector(THESIS_MACK, cfg)
    assert P.shape == (len(PIdx),) and np.all(np.isfinite(P))
    assert P[PIdx.MU] == 0.8 and nl.plant_vector(THESIS_MACK, cfg, mu=0.2)[PIdx.MU] == 0.2
    assert P[PIdx.XW] == pytest.approx(0.5 * THESIS_MACK.trailer_length)


@pytest.mark.parametrize(
    "changes,axle",
    [
        ({"d": 15.0}, "front"),  # fifth wheel far behind the drive axle lifts the front axle
        ({"h": -2.0}, "drive"),  # trailer cg behind its axle pulls the kingpin up
    ],
)
def test_plant_vector_rejects_tipping_vehicle(changes, axle):
    p = THESIS_MACK.replace(**changes)
    assert min(p.axle_loads) < 0
    with pytest.raises(ValueError, match=rf"{axle} axle load"):
        nl.plant_vector(p, PlantConfig())


def test_plant_vector_load_dependent_stiffness():
    p = THESIS_MACK
    cfg = PlantConfig(load_dependent_stiffness=True)
    P = nl.plant_vector(p, cfg)  # reference = own loads: unchanged
    np.testing.assert_allclose(P[[PIdx.CF, PIdx.CR, PIdx.CT]], [p.C_f, p.C_r, p.C_t], rtol=1e-14)
    empty = p.replace(m2=0.2 * p.m2, I2=0.2 * p.I2)
    P_e = nl.plant_vector(empty, cfg.replace(fz_ref=p.axle_loads))
    assert P_e[PIdx.CT] < p.C_t and P_e[PIdx.CR] < p.C_r
    assert P_e[PIdx.CF] == pytest.approx(p.C_f, rel=0.2)


# ---------------------------------------------------------------------------------------------
# (i) early warnings: Bernard-Mikulcik local-linearisation criterion
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("tyre", list(TyreModel))
def test_bernard_mikulcik_at_straight_running(tyre):
    P = nl.plant_vector(THESIS_MACK, PlantConfig(tyre=tyre.name.lower()))
    fast = jk.early_warnings(nl.straight_state(25.0), nl.make_input(), P, tyre)
    slow = jk.early_warnings(nl.straight_state(10.0), nl.make_input(), P, tyre)
    assert fast.locally_unstable and fast.max_real_eigenvalue > 0
    assert not slow.locally_unstable and slow.max_real_eigenvalue < 0
    assert fast.articulation_rate == 0.0 and fast.drive_axle_friction_use == 0.0


def _linear_real_unstable(p, U):
    lam = linear.eigenvalues(p, U)
    real = lam[np.abs(lam.imag) < 1e-9].real
    return bool(real.size and real.max() > 0), (float(real.max()) if real.size else -math.inf)


@pytest.mark.parametrize(
    "p,speeds",
    [
        (THESIS_MACK, [3.0, 8.0, 14.0, 18.5, 20.0, 24.0, 30.0, 35.0]),
        (THESIS_SCALE_1_14, [0.5, 2.0, 4.3, 5.3, 8.0]),
    ],
)
def test_early_warning_equals_linear_stability(p, speeds):
    P = nl.plant_vector(p, PlantConfig(tyre="linear"))
    u_c = linear.critical_speed(p).speed
    for U in speeds:
        assert abs(U - u_c) > 0.4  # not on the boundary
        w = jk.early_warnings(nl.straight_state(U), nl.make_input(), P, TyreModel.LINEAR)
        unstable, lam = _linear_real_unstable(p, U)
        assert w.locally_unstable == unstable == (not linear.is_stable(p, U)) == (U > u_c), U
        assert w.max_real_eigenvalue == pytest.approx(lam, rel=1e-5, abs=1e-7)


# ---------------------------------------------------------------------------------------------
# classification on hand-built histories
# ---------------------------------------------------------------------------------------------
def _ramp_history(n=60):
    """A monotonic divergence after sub-degree wobbles (the v0 seed 20_000_042 shape)."""
    t = np.arange(200) * 0.1
    wobble = np.radians(0.8) * np.sin(2 * np.pi * 0.3 * t)  # 0.8 deg, below the sway floor
    err = wobble.copy()
    err[-n:] = np.radians(np.linspace(0.5, -35.0, n)) ** 1  # one-way growth to the limit
    tractor = np.zeros_like(err)
    tractor[-n:] = np.linspace(0.0, np.radians(20.0), n)  # the tractor rotates away
    trailer = tractor + err
    return err, tractor, trailer


def test_subdegree_wobbles_are_not_sway():
    err, tractor, trailer = _ramp_history()
    assert jk.classify(err, tractor, trailer) is Event.TRACTOR_JACKKNIFE


def test_growing_oscillation_above_the_floor_is_sway():
    t = np.arange(200) * 0.1
    err = np.radians(1.0) * np.exp(0.2 * t) * np.sin(2 * np.pi * 0.25 * t)  # 1 deg -> 30 deg
    assert jk.classify(err, np.zeros_like(err), err) is Event.SWAY
    # the same growth with its peaks scaled under the floor is not
    small = err * (np.radians(1.5) / np.abs(err).max())
    assert jk.classify(small, np.zeros_like(err), small) is not Event.SWAY


def test_lock_triggered_events_are_labelled_by_the_locked_axle():
    err, tractor, trailer = _ramp_history()
    # headings alone would say tractor; a locked trailer axle says trailer swing
    assert jk.classify(err, tractor, trailer, locked_axle="trailer") is Event.TRAILER_SWING
    assert jk.classify(err, trailer, tractor, locked_axle="drive") is Event.TRACTOR_JACKKNIFE
    assert jk.classify(err, trailer, tractor) is Event.TRAILER_SWING


def test_yaw_moment_input_linearises_to_the_linear_models_column():
    """Finite-difference input Jacobian of the nonlinear plant w.r.t. the tractor yaw moment
    equals the linear model's yaw-moment column (straight running, any tyre: a pure moment
    does not depend on the slip)."""
    from trailer_env.physics import linear

    for tyre in (TyreModel.LINEAR, TyreModel.FIALA):
        P = nl.plant_vector(THESIS_MACK, nl.PlantConfig(tyre=tyre.name.lower()))
        x = nl.straight_state(20.0)
        h = 1e3  # N m: the response is linear in the moment
        up, um = nl.make_input(yaw_moment=h), nl.make_input(yaw_moment=-h)
        col = (nl.derivatives(x, up, P, tyre) - nl.derivatives(x, um, P, tyre)) / (2 * h)
        idx = [NLState.V, NLState.R1, NLState.R2, NLState.PSI]
        _, B = linear.lane_model(THESIS_MACK, 20.0, 0.05, yaw_moment=True)
        want = B[2:6, linear.LaneInput.YAW_MOMENT]
        np.testing.assert_allclose(col[idx], want, rtol=1e-9, atol=1e-15)
        assert col[NLState.U] == 0.0  # speed held: no longitudinal effect of a pure moment
