"""Tests of the corrected linear 3-DOF model (trailer_env.physics.linear) against independent oracles.

The oracles, strongest first:

* an independent *nonlinear* Newton-Euler model of the two bodies written below (six body
  equations, hitch force and drive force as unknowns, exact rotations and slip angles),
  linearised here by central finite differences;
* closed-form results: the 2-DOF bicycle model (car check), the steady-state gains of a
  tractor with the fifth wheel over its drive axle (d = b), the kinematic low-speed limit,
  the critical speed of such a tractor, Routh-Hurwitz conditions at a stability boundary;
* an independent numerical integrator (solve_ivp) for the discretisation.

Sign conventions as in trailer_env/params.py and docs/derivation.md: ISO 8855 axes, delta > 0
steers left, psi = theta2 - theta1, positive cornering stiffnesses with F = -C alpha.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from trailer_env.physics import linear
from trailer_env.physics.params import G
from trailer_env.physics.presets import THESIS_CAR_CHECK, THESIS_MACK, THESIS_SCALE_1_14

CAR = THESIS_CAR_CHECK
MACK = THESIS_MACK
SCALE = THESIS_SCALE_1_14
# fifth wheel 0.3 m ahead of the drive axle (the usual full-scale setting), so d != b
MACK_D_NE_B = MACK.replace(name="mack-d-ne-b", d=MACK.b - 0.3)
SCALE_D_NE_B = SCALE.replace(name="scale-d-ne-b", d=SCALE.b + 0.02)
# an understeering tractor (Cr doubled) pulling a trailer of doubled yaw inertia: loses
# stability by trailer sway (a complex pair crossing), not by divergence
MACK_SWAY = MACK.replace(name="mack-sway", C_r=600000.0, I2=2 * MACK.I2)

S = np.diag([1.0, 1.0, 1.0, -1.0])  # flips the sign of psi only


# =============================================================================================
# (a) car check = 2-DOF bicycle model
# =============================================================================================
def bicycle_eigenvalues(m, I_yaw, a, b, Cf, Cr, U):
    """Roots of s^2 + 2 zeta wn s + wn^2 of the classic 2-DOF bicycle model (closed form).

    trace = -(Cf+Cr)/(mU) - (a^2 Cf + b^2 Cr)/(IU);
    det   = Cf Cr (a+b)^2/(m I U^2) + (b Cr - a Cf)/I   (the (bCr-aCf)^2 terms cancel),
    with ``I`` the yaw inertia (``I_yaw``).
    """
    tr = -(Cf + Cr) / (m * U) - (a * a * Cf + b * b * Cr) / (I_yaw * U)
    det = Cf * Cr * (a + b) ** 2 / (m * I_yaw * U * U) + (b * Cr - a * Cf) / I_yaw
    disc = complex(tr * tr / 4 - det)
    root = np.sqrt(disc)
    return np.array([tr / 2 + root, tr / 2 - root])


def _sort(lam):
    lam = np.asarray(lam, dtype=complex)
    return lam[np.lexsort((-lam.imag, -lam.real))]


@pytest.mark.parametrize("U", [1.0, 4.0, 10.0, 15.0, 25.0, 40.0])
def test_car_check_is_bicycle_model(U):
    p = CAR
    lam = _sort(linear.eigenvalues(p, U))
    # the trailer rows of the car check are neutral: r2dot = 0, psidot = r2 - r1
    zero = lam[np.abs(lam) < 1e-9]
    assert zero.size == 2, lam
    rest = _sort(lam[np.abs(lam) >= 1e-9])
    ref = _sort(bicycle_eigenvalues(p.m1, p.I1, p.a, p.b, p.C_f, p.C_r, U))
    np.testing.assert_allclose(rest, ref, rtol=1e-9)
    # and the 2x2 block of A is the textbook bicycle matrix
    m, I_yaw, a, b, Cf, Cr = p.m1, p.I1, p.a, p.b, p.C_f, p.C_r
    A2 = np.array(
        [
            [-(Cf + Cr) / (m * U), (b * Cr - a * Cf) / (m * U) - U],
            [(b * Cr - a * Cf) / (I_yaw * U), -(a * a * Cf + b * b * Cr) / (I_yaw * U)],
        ]
    )
    A, B = linear.state_space(p, U)
    # d = e = h = 1e-4 m enter only multiplied by C_t = 0 or m2 = 0
    np.testing.assert_allclose(A[:2, :2], A2, rtol=1e-12)
    np.testing.assert_allclose(B[:2, 0], [Cf / m, a * Cf / I_yaw], rtol=1e-12)
    np.testing.assert_array_equal(A[2], 0.0)


def test_car_check_40_mps_numbers():
    """The numbers quoted in docs/errata.md: corrected -4.71 +- 7.44j, printed +4.71 -+ 7.44j."""
    lam = linear.eigenvalues(CAR, 40.0)
    osc = lam[np.abs(lam.imag) > 1e-6]
    np.testing.assert_allclose(sorted(osc.real), [-4.7131, -4.7131], atol=5e-4)
    np.testing.assert_allclose(sorted(osc.imag), [-7.4406, 7.4406], atol=5e-4)
    M, Ap, _ = linear.thesis_printed_matrices(CAR, 40.0)
    lp = np.linalg.eigvals(np.linalg.solve(M, Ap))
    osc = lp[np.abs(lp.imag) > 1e-6]
    np.testing.assert_allclose(sorted(osc.real), [4.7131, 4.7131], atol=5e-4)


# =============================================================================================
# (b) low-speed kinematic limit of the articulation gain
# =============================================================================================
@pytest.mark.parametrize("p", [MACK, SCALE, MACK_D_NE_B, SCALE_D_NE_B], ids=lambda p: p.name)
def test_low_speed_articulation_tends_to_kinematic(p):
    kin = linear.kinematic_articulation_gain(p)
    # hand formula (no-slip geometry): psi/delta -> -(e + h + d - b)/(a + b)
    assert kin == pytest.approx(-(p.e + p.h + p.d - p.b) / (p.a + p.b), rel=1e-15)
    speeds = [0.05, 0.1, 0.2, 0.5]
    err = [abs(linear.steady_state_gains(p, U).articulation_per_steer - kin) for U in speeds]
    assert err[0] < 1e-4 * abs(kin)
    assert all(e1 < e2 for e1, e2 in itertools.pairwise(err))  # monotone approach
    # the departure is O(U^2) (inertia terms m U^2 against stiffness terms C):
    assert err[1] / err[0] == pytest.approx(4.0, rel=0.01)
    assert err[2] / err[1] == pytest.approx(4.0, rel=0.02)


def test_kinematic_gain_numbers():
    # thesis-mack, d = b: -(8.075 + 2.93)/(4.217 + 3.3765) = -11.005/7.5935
    assert linear.kinematic_articulation_gain(MACK) == pytest.approx(-11.005 / 7.5935, rel=1e-12)
    # fifth wheel 0.3 m ahead of the drive axle shortens the effective trailer: -(11.005-0.3)/L
    assert linear.kinematic_articulation_gain(MACK_D_NE_B) == pytest.approx(-10.705 / 7.5935, rel=1e-12)


# =============================================================================================
# (c) independent formulation oracle: nonlinear Newton-Euler, finite-difference Jacobian
# =============================================================================================
def newton_euler_rhs(p, U, x, delta, F_w=0.0, x_p=0.0):
    """(V1dot, r1dot, r2dot, psidot) of the nonlinear two-body model at tractor speed U.

    Tractor and trailer each have three body-axis equations (ISO axes, each in its own frame):

      tractor  m1 (U1dot - V1 r1) = X_d - Fyf sin(delta) + H_x          (U1dot = 0)
               m1 (V1dot + U r1)  = Fyf cos(delta) + Fyr + H_y
               I1 r1dot           = a Fyf cos(delta) - b Fyr - d H_y
      trailer  m2 (U2dot - V2 r2) = T_x
               m2 (V2dot + U2 r2) = Fyt + T_y + F_w
               I2 r2dot           = e T_y - h Fyt - (x_p - e) F_w

    H = (H_x, H_y) is the hitch force on the tractor in tractor axes; the trailer feels -H,
    rotated into its own axes by psi = theta2 - theta1:
      (T_x, T_y) = -(H_x cos psi + H_y sin psi, -H_x sin psi + H_y cos psi).
    X_d is the drive force holding U constant.  The hitch point has one velocity:
      U2 = U cos psi + w sin psi,  V2 = -U sin psi + w cos psi - e r2,  w = V1 - d r1,
    differentiated exactly (U constant, psidot = r2 - r1) to give two acceleration constraints.
    Unknowns [V1dot, r1dot, r2dot, U2dot, V2dot, H_x, H_y, X_d]: 8 linear equations.
    Tyres: linear in the exact slip angle atan(v_lat/v_long), F = -C alpha.
    """
    V1, r1, r2, psi = x
    m1, m2, I1, I2 = p.m1, p.m2, p.I1, p.I2
    a, b, d, e, h = p.a, p.b, p.d, p.e, p.h
    c, s = math.cos(psi), math.sin(psi)
    w = V1 - d * r1
    U2 = U * c + w * s
    V2 = -U * s + w * c - e * r2
    psidot = r2 - r1
    Fyf = -p.C_f * (math.atan2(V1 + a * r1, U) - delta)
    Fyr = -p.C_r * math.atan2(V1 - b * r1, U)
    Fyt = -p.C_t * math.atan2(V2 - h * r2, U2)
    cd, sd = math.cos(delta), math.sin(delta)
    #              V1d     r1d     r2d   U2d  V2d   Hx       Hy      Xd
    K = np.array(
        [
            [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0],  # tractor x
            [m1, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0],  # tractor y
            [0.0, I1, 0.0, 0.0, 0.0, 0.0, d, 0.0],  # tractor yaw
            [0.0, 0.0, 0.0, m2, 0.0, c, s, 0.0],  # trailer x
            [0.0, 0.0, 0.0, 0.0, m2, -s, c, 0.0],  # trailer y
            [0.0, 0.0, I2, 0.0, 0.0, -e * s, e * c, 0.0],  # trailer yaw
            [-s, d * s, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0],  # d/dt U2
            [-c, d * c, e, 0.0, 1.0, 0.0, 0.0, 0.0],  # d/dt V2
        ]
    )
    rhs = np.array(
        [
            -m1 * V1 * r1 + Fyf * sd,
            Fyf * cd + Fyr - m1 * U * r1,
            a * Fyf * cd - b * Fyr,
            m2 * V2 * r2,
            Fyt + F_w - m2 * U2 * r2,
            -h * Fyt - (x_p - e) * F_w,
            (-U * s + w * c) * psidot,
            (-U * c - w * s) * psidot,
        ]
    )
    z = np.linalg.solve(K, rhs)
    return np.array([z[0], z[1], z[2], psidot])


def fd_jacobian(p, U, step=1e-6):
    x0 = np.zeros(4)
    J = np.zeros((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = step
        J[:, j] = (newton_euler_rhs(p, U, x0 + dx, 0.0) - newton_euler_rhs(p, U, x0 - dx, 0.0)) / (2 * step)
    Jb = (newton_euler_rhs(p, U, x0, step) - newton_euler_rhs(p, U, x0, -step)) / (2 * step)
    return J, Jb


def _assert_matrix_close(J, A, rtol):
    # entrywise relative to each column's size (some entries are exact zeros)
    scale = np.abs(A).max(axis=0, keepdims=True)
    assert np.all(np.abs(J - A) <= rtol * np.maximum(np.abs(A), scale)), (J, A)


def test_newton_euler_straight_running_is_equilibrium():
    for p, U in ((MACK, 20.0), (SCALE, 3.0)):
        np.testing.assert_allclose(newton_euler_rhs(p, U, np.zeros(4), 0.0), 0.0, atol=1e-15)


@pytest.mark.parametrize(
    "p,U",
    [
        (MACK, 1.0),
        (MACK, 10.0),
        (MACK, 19.0),
        (MACK, 30.0),
        (MACK_D_NE_B, 15.0),
        (SCALE, 0.5),
        (SCALE, 2.0),
        (SCALE, 6.0),
        (SCALE_D_NE_B, 3.0),
    ],
    ids=lambda v: getattr(v, "name", str(v)),
)
def test_state_space_equals_newton_euler_jacobian(p, U):
    A, B = linear.state_space(p, U)
    J, Jb = fd_jacobian(p, U)
    _assert_matrix_close(J, A, rtol=1e-8)  # FD error is ~1e-11
    np.testing.assert_allclose(Jb, B[:, 0], rtol=1e-8, atol=1e-10 * np.abs(B).max())


@pytest.mark.parametrize("p,U,x_p", [(MACK, 20.0, 6.0), (SCALE, 2.0, 0.4)])
def test_side_force_column_equals_newton_euler(p, U, x_p):
    step = 1e-3  # [N]; the model is exactly linear in F_w at fixed state
    x0 = np.zeros(4)
    fd = (newton_euler_rhs(p, U, x0, 0.0, step, x_p) - newton_euler_rhs(p, U, x0, 0.0, -step, x_p)) / (
        2 * step
    )
    E = np.linalg.solve(linear.mass_matrix(p), linear.disturbance_matrix(p, x_p))[:, 0]
    np.testing.assert_allclose(fd, E, rtol=1e-8, atol=1e-12 * np.abs(E).max())


def test_newton_euler_oracle_is_sensitive_to_sign_errors():
    """The oracle tells the corrected model from the printed one (guards against a vacuous test)."""
    M, Ap, Bp = linear.thesis_printed_matrices(MACK, 10.0)
    J, _ = fd_jacobian(MACK, 10.0)
    assert np.abs(J - np.linalg.solve(M, Ap)).max() > 0.1 * np.abs(J).max()


# =============================================================================================
# (d) erratum regression: the printed Eq. 2.16 / m-file matrices
# =============================================================================================
def mfile_matrices(p, U):
    """Eq. 2.16 / Appendix B m-file typed in again, with the thesis's negative stiffnesses."""
    m1, m2, I1, I2, a, b, d, e, h = p.m1, p.m2, p.I1, p.I2, p.a, p.b, p.d, p.e, p.h
    cf, cr, ct = -p.C_f, -p.C_r, -p.C_t
    M = np.array(
        [
            [m1 + m2, -m2 * d, -m2 * e, 0],
            [-m2 * d, I1 + m2 * d * d, m2 * e * d, 0],
            [-m2 * e, m2 * e * d, I2 + m2 * e * e, 0],
            [0, 0, 0, 1],
        ],
        dtype=float,
    )
    Ap = np.array(
        [
            [-(cf + cr + ct) / U, (m1 + m2) * U + (-a * cf + b * cr + d * ct) / U, (h + e) * ct / U, -ct],
            [
                (-a * cf + b * cr + d * ct) / U,
                -m2 * d * U - (a * a * cf + b * b * cr + d * d * ct) / U,
                -d * (h + e) * ct / U,
                d * ct,
            ],
            [(h + e) * ct / U, -(m2 * e * U) - d * (h + e) * ct / U, -((h + e) ** 2) * ct / U, (h + e) * ct],
            [0, -1, 1, 0],
        ],
        dtype=float,
    )
    Bp = np.array([[-cf], [-a * cf], [0.0], [0.0]])
    return M, Ap, Bp


@pytest.mark.parametrize("p", [MACK, CAR, SCALE], ids=lambda p: p.name)
def test_printed_matrices_reproduce_the_thesis(p):
    for U in (1.0, 10.0, 33.0):
        for got, want in zip(linear.thesis_printed_matrices(p, U), mfile_matrices(p, U), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-14, atol=0)


@pytest.mark.parametrize("p", [MACK, CAR, SCALE], ids=lambda p: p.name)
def test_printed_differs_exactly_by_the_velocity_block(p):
    for U in (1.0, 10.0, 33.0):
        M, Ap, Bp = linear.thesis_printed_matrices(p, U)
        Ac = linear.stiffness_matrix(p, U)
        np.testing.assert_array_equal(M, linear.mass_matrix(p))  # M printed right
        np.testing.assert_allclose(Ap[:3, :3], -Ac[:3, :3], rtol=1e-14, atol=0)  # every entry
        np.testing.assert_array_equal(Ap[:, 3], Ac[:, 3])  # psi column printed right
        np.testing.assert_array_equal(Ap[3], Ac[3])  # psidot = r2 - r1 printed right
        np.testing.assert_array_equal(Bp, linear.input_matrix(p))  # B' printed right
        # hence A_printed = -S A S with S = diag(1, 1, 1, -1): the printed model is the corrected
        # one run backwards in time (with psi -> -psi), spec(A_printed) = -spec(A).
        A, B = linear.state_space(p, U)
        A_pr = np.linalg.solve(M, Ap)
        np.testing.assert_allclose(A_pr, -S @ A @ S, rtol=1e-10, atol=1e-12 * np.abs(A).max())
        np.testing.assert_allclose(np.linalg.solve(M, Bp), B, rtol=1e-14)


def test_printed_model_unstable_everywhere_corrected_car_stable():
    speeds = np.linspace(1.0, 40.0, 40)
    for p in (MACK, CAR):
        for U in speeds:
            M, Ap, _ = linear.thesis_printed_matrices(p, U)
            assert np.linalg.eigvals(np.linalg.solve(M, Ap)).real.max() > 1e-3, (p.name, U)
    for U in speeds:
        assert linear.is_stable(CAR, U), U
        # the oscillatory pair of the car is well damped, not marginal
        assert np.sort(linear.eigenvalues(CAR, U).real)[:2].max() < -1.0
    assert linear.critical_speed(CAR).speed is None


# =============================================================================================
# (e) critical speed and mode classification
# =============================================================================================
def _hurwitz(A):
    """Coefficients of det(sI - A) = s^4 + a1 s^3 + a2 s^2 + a3 s + a4 and Hurwitz Delta_3."""
    _, a1, a2, a3, a4 = np.poly(A)
    return a1, a2, a3, a4, a1 * a2 * a3 - a1 * a1 * a4 - a3 * a3


def test_mack_critical_speed_is_divergent_at_closed_form():
    cs = linear.critical_speed(MACK)
    assert cs.mode == "divergent"
    # with the fifth wheel over the drive axle (d = b) the kingpin force acts at the drive axle
    # and, in a steady turn, the tractor is a bicycle carrying the kingpin load on that axle:
    # it diverges where 1 + K U^2/L = 0, K = (Wf/Cf - Wr/Cr)/g (axle loads incl. kingpin load)
    Wf, Wr, _ = MACK.axle_loads
    L = MACK.a + MACK.b
    u_closed = math.sqrt(G * L / (Wr / MACK.C_r - Wf / MACK.C_f))
    assert cs.speed == pytest.approx(u_closed, rel=1e-9)
    assert cs.speed == pytest.approx(19.2544, abs=1e-4)
    lo, hi = cs.speed * (1 - 1e-6), cs.speed * (1 + 1e-6)
    assert linear.max_real_part(MACK, lo) < 0 < linear.max_real_part(MACK, hi)
    # a real root crosses zero: the constant term a4 = det(A) changes sign, Delta_3 does not vanish
    a4_lo, a4_hi = _hurwitz(linear.state_space(MACK, lo)[0])[3], _hurwitz(linear.state_space(MACK, hi)[0])[3]
    assert a4_lo > 0 > a4_hi
    assert _hurwitz(linear.state_space(MACK, cs.speed)[0])[4] > 0
    assert abs(cs.eigenvalue.imag) == 0.0 and abs(cs.eigenvalue.real) < 1e-5
    kinds = [m.kind for m in linear.modes(MACK, 25.0)]
    assert kinds[0] == "divergent" and kinds.count("oscillatory") == 2
    # and the steady-state gains blow up there and change sign
    g_lo = linear.steady_state_gains(MACK, cs.speed * (1 - 1e-4)).yaw_rate_per_steer
    g_hi = linear.steady_state_gains(MACK, cs.speed * (1 + 1e-4)).yaw_rate_per_steer
    assert g_lo > 1e3 and g_hi < -1e3


def test_scale_critical_speed_froude_scales():
    """Similitude (equal C/Fz per axle) makes K equal, so U_c scales with sqrt(g L)."""
    cs_s, cs_m = linear.critical_speed(SCALE), linear.critical_speed(MACK)
    assert cs_s.mode == "divergent"
    ratio = math.sqrt((SCALE.a + SCALE.b) / (MACK.a + MACK.b))
    assert cs_s.speed == pytest.approx(cs_m.speed * ratio, rel=1e-8)
    lo, hi = cs_s.speed * (1 - 1e-6), cs_s.speed * (1 + 1e-6)
    assert linear.max_real_part(SCALE, lo) < 0 < linear.max_real_part(SCALE, hi)


def test_sway_critical_speed_is_oscillatory_hopf():
    p = MACK_SWAY
    cs = linear.critical_speed(p)
    assert cs.mode == "oscillatory"
    lo, hi = cs.speed * (1 - 1e-6), cs.speed * (1 + 1e-6)
    assert linear.max_real_part(p, lo) < 0 < linear.max_real_part(p, hi)
    # Hopf: Delta_3 = a1 a2 a3 - a1^2 a4 - a3^2 changes sign, a4 stays positive, and the crossing
    # frequency is sqrt(a3/a1)
    h_lo, h_hi = _hurwitz(linear.state_space(p, lo)[0]), _hurwitz(linear.state_space(p, hi)[0])
    assert h_lo[4] > 0 > h_hi[4]
    assert h_lo[3] > 0 and h_hi[3] > 0
    a1, _, a3, _, _ = _hurwitz(linear.state_space(p, cs.speed)[0])
    assert abs(cs.eigenvalue.imag) == pytest.approx(math.sqrt(a3 / a1), rel=1e-6)
    crossing = [m for m in linear.modes(p, hi) if m.eigenvalue.real > 0]
    assert len(crossing) == 2 and all(m.kind == "oscillatory" for m in crossing)
    assert all(m.damping_ratio < 0 for m in crossing)
    below = linear.modes(p, lo)
    assert all(m.damping_ratio > 0 for m in below)


# =============================================================================================
# (f) steady-state gains
# =============================================================================================
@pytest.mark.parametrize("p", [MACK, SCALE, MACK_D_NE_B, MACK_SWAY], ids=lambda p: p.name)
def test_steady_state_solves_Ax_eq_minus_B(p):
    for U in (0.7, 5.0, 12.0, 30.0):
        g = linear.steady_state_gains(p, U)
        x = np.array([g.lateral_velocity_per_steer, g.yaw_rate_per_steer, np.nan, g.articulation_per_steer])
        x[2] = x[1]  # r2 = r1 in a steady turn (row 4 of A')
        Ap, Bp = linear.stiffness_matrix(p, U), linear.input_matrix(p)
        res = Ap @ x + Bp[:, 0]
        assert np.abs(res).max() < 1e-9 * np.abs(Ap).max() * np.abs(x).max()
        assert g.lateral_acceleration_per_steer == pytest.approx(U * g.yaw_rate_per_steer, rel=1e-14)
        # also the state-space form: A x_ss + B = 0
        A, B = linear.state_space(p, U)
        np.testing.assert_allclose(A @ x, -B[:, 0], atol=1e-9 * np.abs(A).max() * np.abs(x).max())


@pytest.mark.parametrize("U", [1.0, 10.0, 25.0, 40.0])
def test_car_check_steady_state_is_bicycle(U):
    p = CAR
    m, a, b, Cf, Cr = p.m1, p.a, p.b, p.C_f, p.C_r
    L = a + b
    # delta = L/R + K a_y  with  K = m (b Cr - a Cf)/(L Cf Cr)  [rad s^2/m]  (> 0: understeer)
    K = m * (b * Cr - a * Cf) / (L * Cf * Cr)
    assert K > 0
    g = linear.steady_state_gains(p, U)
    assert g.yaw_rate_per_steer == pytest.approx(U / (L + K * U * U), rel=1e-10)
    # rear-axle slip gives V1 = b r1 + U alpha_r, alpha_r = -m a U r1/(L Cr)
    assert g.lateral_velocity_per_steer == pytest.approx(
        U / (L + K * U * U) * (b - m * a * U * U / (L * Cr)), rel=1e-10
    )
    assert math.isnan(g.articulation_per_steer)


@pytest.mark.parametrize("p", [MACK, SCALE], ids=lambda p: p.name)
def test_steady_state_closed_form_for_d_equal_b(p):
    """d = b: r/delta = U/(L + K U^2), K = (Wf/Cf - Wr/Cr)/g, and the trailer follows from its
    own axle slip: psi = alpha_r - alpha_t - (e + h) r/U with alpha = -W a_y/(g C)."""
    assert p.d == p.b
    Wf, Wr, Wt = p.axle_loads
    L = p.a + p.b
    K = (Wf / p.C_f - Wr / p.C_r) / G
    for U in (0.5, 2.0, 8.0, 15.0, 30.0):
        g = linear.steady_state_gains(p, U)
        r = U / (L + K * U * U)
        assert g.yaw_rate_per_steer == pytest.approx(r, rel=1e-10)
        psi = r * (U * (Wt / p.C_t - Wr / p.C_r) / G - (p.e + p.h) / U)
        assert g.articulation_per_steer == pytest.approx(psi, rel=1e-10)
        assert g.lateral_velocity_per_steer == pytest.approx(r * (p.b - U * U * Wr / (G * p.C_r)), rel=1e-10)


# =============================================================================================
# (g) discretisation
# =============================================================================================
@pytest.mark.parametrize(
    "p,U", [(MACK, 15.0), (MACK, 25.0), (SCALE, 2.0), (CAR, 30.0)], ids=lambda v: getattr(v, "name", str(v))
)
def test_discretize_matches_integration(p, U):
    A, B = linear.state_space(p, U)
    dt = 0.05
    Ad, Bd = linear.discretize(A, B, dt)
    x0 = np.array([0.2, -0.05, 0.03, 0.01]) * (U / 20.0 if p is SCALE else 1.0)
    delta = 0.02
    sol = solve_ivp(
        lambda t, x: A @ x + B[:, 0] * delta, (0.0, dt), x0, method="DOP853", rtol=1e-12, atol=1e-14
    )
    np.testing.assert_allclose(Ad @ x0 + Bd[:, 0] * delta, sol.y[:, -1], rtol=1e-9, atol=1e-12)
    # exact ZOH independently: Ad = expm(A dt), Bd = int_0^dt expm(A s) ds B (Simpson, 2001 pts)
    np.testing.assert_allclose(Ad, expm(A * dt), rtol=1e-12, atol=1e-14)
    s = np.linspace(0.0, dt, 2001)
    vals = np.array([expm(A * si) @ B[:, 0] for si in s])
    wts = np.ones_like(s)
    wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
    Bd_ref = (dt / (3 * (s.size - 1))) * (wts[:, None] * vals).sum(axis=0)
    np.testing.assert_allclose(Bd[:, 0], Bd_ref, rtol=1e-10, atol=1e-14)
    # and the semigroup property over many steps
    Ad2, Bd2 = linear.discretize(A, B, 2 * dt)
    np.testing.assert_allclose(Ad2, Ad @ Ad, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(Bd2, Ad @ Bd + Bd, rtol=1e-10, atol=1e-13)


def test_speed_must_be_positive():
    for U in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="forward speed U"):
            linear.state_space(MACK, U)


def test_expm_small_matches_scipy():
    from scipy.linalg import expm

    from trailer_env.physics.linear import expm_small, lane_model

    rng = np.random.default_rng(0)
    for scale in (1e-3, 0.3, 3.0, 40.0):
        M = rng.standard_normal((10, 10)) * scale
        ref = expm(M)
        assert np.allclose(expm_small(M), ref, rtol=1e-11, atol=1e-13 * np.abs(ref).max())
    A, B = lane_model(MACK, 25.0, 0.05)
    blk = np.zeros((10, 10))
    blk[:7, :7], blk[:7, 7:] = A * 0.1, B * 0.1
    assert np.allclose(expm_small(blk), expm(blk), rtol=1e-12, atol=1e-14)


def test_yaw_moment_input_is_a_pure_moment_on_the_tractor():
    """The differential-braking column: the other columns unchanged bit for bit; a yaw moment
    adds no lateral force (M row 0 times the response is 0) and no trailer yaw moment, and
    turns the tractor left (r1dot > 0) when positive."""
    p = THESIS_MACK
    A, B = linear.lane_model(p, 20.0, 0.05)
    A2, B2 = linear.lane_model(p, 20.0, 0.05, yaw_moment=True)
    assert np.array_equal(A, A2) and np.array_equal(B, B2[:, :3]) and B2.shape == (7, 4)
    col = B2[2:6, linear.LaneInput.YAW_MOMENT]
    M = linear.mass_matrix(p)
    np.testing.assert_allclose(M @ col, [0.0, 1.0, 0.0, 0.0], atol=1e-15)
    assert col[linear.LinState.R1] > 0


def test_batched_max_real_parts_equal_the_one_by_one_values():
    from trailer_env.physics import truck

    speeds = np.linspace(0.5, 80.0, 320)
    for p in (THESIS_MACK, THESIS_SCALE_1_14, truck.nominal(truck.US_5AXLE_53FT_VAN)):
        one = np.array([linear.max_real_part(p, U) for U in speeds])
        assert np.array_equal(linear.max_real_parts(p, speeds), one)
