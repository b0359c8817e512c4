"""The reset's fast linear-model paths give the bits of the plain numpy ones.

An env reset solves the linear model several times (the critical speed of rear loads, the
steady turn of the sharpest bend, the steady articulation coefficient).  Those solves now skip
numpy's wrapper checks, decide most of the critical-speed grid with a compiled estimate
(:mod:`trailer_env.physics._eigscan`) and copy parameters without re-validating them.  Every one
of them must return exactly what the plain code returns, since the episodes, the golden values
and the stored oracle results depend on those bits.  The oracle here is the plain code itself,
kept in this file as it was: ``np.linalg`` calls, the full 320-point LAPACK scan, validated
``replace``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import optimize

from trailer_env.physics import _eigscan, _linjit, linear, steady
from trailer_env.physics import truck as trk
from trailer_env.physics.linear import _STABILITY_TOL, LaneInput, LaneState
from trailer_env.physics.presets import THESIS_MACK, THESIS_SCALE_1_14

needs_numba = pytest.mark.skipif(not _eigscan.available, reason="the compiled scan needs numba")


# ------------------------------------------------------------------------------ plain oracles
def plain_max_real_part(p, U):
    M = linear.mass_matrix(p)
    A = np.linalg.solve(M, linear.stiffness_matrix(p, U))
    lam = np.linalg.eigvals(A)
    return float(lam[np.lexsort((-lam.imag, -lam.real))].real.max())


def plain_critical_speed(p, u_min=0.5, u_max=80.0, n_grid=320):
    """``linear.critical_speed`` as it was: every grid point through LAPACK, then Brent."""
    speeds = np.linspace(u_min, u_max, n_grid)
    above = np.nonzero(linear.max_real_parts(p, speeds) >= _STABILITY_TOL)[0]
    if above.size == 0:
        return linear.CriticalSpeed(None, None, None)
    k = int(above[0])
    if k == 0:
        u_c = float(speeds[0])
    else:
        u_c = float(
            optimize.brentq(lambda U: plain_max_real_part(p, U), speeds[k - 1], speeds[k], xtol=1e-10)
        )
    lam = np.linalg.eigvals(
        np.linalg.solve(linear.mass_matrix(p), linear.stiffness_matrix(p, u_c * (1 + 1e-7)))
    )
    root = complex(lam[np.lexsort((-lam.imag, -lam.real))][0])
    return linear.CriticalSpeed(u_c, "oscillatory" if abs(root.imag) > 1e-6 else "divergent", root)


def plain_steady_turn(p, speed, curvature, mu=None):
    """``steady.steady_turn`` as it was (validated replace, column_stack, np.linalg.lstsq)."""
    ay = speed * speed * curvature
    q = p
    if mu is not None:
        rho = abs(ay) / (mu * 9.81)
        f = steady.fiala_secant_factor(rho)
        q = p.replace(C_f=p.C_f * f, C_r=p.C_r * f, C_t=p.C_t * f)
    M4 = linear.mass_matrix(q)
    A4 = np.linalg.solve(M4, linear.stiffness_matrix(q, speed))
    B4 = np.linalg.solve(M4, linear.input_matrix(q))
    A = np.zeros((7, 7))
    B = np.zeros((7, 3))
    A[LaneState.EY, LaneState.V1] = 1.0
    A[LaneState.EY, LaneState.EPSI] = speed
    A[LaneState.EPSI, LaneState.R1] = 1.0
    B[LaneState.EPSI, LaneInput.KAPPA] = -speed
    A[2:6, 2:6] = A4
    A[2:6, LaneState.DELTA] = B4[:, 0]
    A[LaneState.DELTA, LaneState.DELTA] = -1.0 / steady._TAU
    B[LaneState.DELTA, LaneInput.DELTA_CMD] = 1.0 / steady._TAU
    cols = [k for k in range(7) if k != LaneState.EY]
    M = np.column_stack([A[:, cols], B[:, LaneInput.DELTA_CMD]])
    sol = np.linalg.lstsq(M, -B[:, LaneInput.KAPPA] * curvature, rcond=None)[0]
    x = np.zeros(7)
    x[cols] = sol[:-1]
    l_rear = p.d + p.e + p.h
    offset = -l_rear * x[LaneState.EPSI] - (p.e + p.h) * x[LaneState.PSI] - 0.5 * curvature * l_rear**2
    return float(x[LaneState.PSI]), float(x[LaneState.DELTA]), float(offset)


# ------------------------------------------------------------------------------ loads
def _loads(n, seed):
    """``n`` loaded 5-axle vans, payloads over the whole deck (a third of them rear loads)."""
    truck = trk.US_5AXLE_53FT_VAN
    t = truck.trailer
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        mass = rng.uniform(0.0, t.max_payload)
        lo = 12.5 if i % 3 == 0 else t.deck_front + 0.6
        cg = rng.uniform(lo, t.deck_rear - 0.6)
        room = 2.0 * min(cg - t.deck_front, t.deck_rear - cg)
        out.append(trk.loaded_vehicle(truck, trk.Payload(mass, cg, rng.uniform(0.5, room))))
    return out


LOADS = _loads(300, 7)
EXTRA = [THESIS_MACK, THESIS_SCALE_1_14, trk.nominal(trk.US_5AXLE_53FT_VAN)]


# ------------------------------------------------------------------------------ critical speed
@pytest.mark.parametrize("u_max", [30.0 / 1.05, 80.0])
def test_critical_speed_is_the_full_lapack_scan_bit_for_bit(u_max):
    found = 0
    for p in LOADS + EXTRA:
        fast, plain = linear.critical_speed(p, u_max=u_max), plain_critical_speed(p, u_max=u_max)
        assert fast == plain, p
        found += fast.speed is not None
    assert found >= 40  # the set reaches unstable loads, not only stable ones


@needs_numba
def test_compiled_search_decides_without_falling_back():
    """The compiled search (scan, LAPACK at unsure points, scipy's Brent steps, the root) answers
    every load itself: the bit-for-bit test above then checks that compiled path, not the fallback."""
    speeds = np.linspace(0.5, 80.0, 320)
    statuses = [_eigscan.critical(_linjit.coefficients(p), speeds, _STABILITY_TOL)[0] for p in LOADS + EXTRA]
    assert _eigscan.FALLBACK not in statuses
    assert statuses.count(_eigscan.FOUND) >= 40


def test_critical_speed_without_numba_is_the_same(monkeypatch):
    ps = LOADS[::10] + EXTRA
    with_scan = [linear.critical_speed(p) for p in ps]
    monkeypatch.setattr(_eigscan, "available", False)
    assert [linear.critical_speed(p) for p in ps] == with_scan


@needs_numba
def test_scan_estimate_agrees_with_lapack_far_inside_its_margin():
    """Where the estimate decides, it is within 1e-9 of LAPACK's largest real part (its margin
    is 1e-6 of the largest root modulus): the decision has three orders of magnitude to spare."""
    speeds = np.linspace(0.5, 80.0, 320)
    worst, decided = 0.0, 0
    for p in LOADS[::3] + EXTRA:
        rec = _eigscan.estimates(_linjit.coefficients(p), speeds, _STABILITY_TOL)
        exact = linear.max_real_parts(p, speeds)
        sure = rec[:, 2] != _eigscan.UNSURE
        decided += int(sure.sum())
        # every decision is LAPACK's
        assert np.array_equal(rec[sure, 2] == _eigscan.ABOVE, exact[sure] >= _STABILITY_TOL)
        err = np.abs(rec[sure, 0] - exact[sure]) / np.maximum(1.0, np.abs(exact[sure]))
        worst = max(worst, float(err.max()))
        assert np.all(np.abs(rec[sure, 0] - exact[sure]) < 1e-3 * rec[sure, 1])
    assert decided > 0.99 * len(LOADS[::3] + EXTRA) * speeds.size
    assert worst < 1e-9


@needs_numba
def test_hurwitz_prefilter_certifies_only_stable_points():
    """The scan's cheap test (Routh-Hurwitz of the characteristic polynomial shifted by the
    decision band) says "stable" only where every root is below the band: on quartics with
    known roots (10**-1 to 10**2 in size, some within the band) and on the env's vehicles over
    the speed grid (LAPACK's eigenvalues), and it does say so for most stable points."""
    import numba

    below = numba.njit(_eigscan._hurwitz_below)
    tol, margin = _STABILITY_TOL, _eigscan.MARGIN
    rng = np.random.default_rng(0)
    said = 0
    for _ in range(5000):
        re, im = rng.uniform(-3.0, 0.2, 2), rng.uniform(0.0, 3.0, 2) * (rng.random(2) < 0.5)
        roots = np.array([re[0] + 1j * im[0], re[0] - 1j * im[0], re[1] + 1j * im[1], re[1] - 1j * im[1]])
        roots *= 10 ** rng.uniform(-1.0, 2.0)
        if rng.random() < 0.2:  # a root just inside the band
            roots[0] = roots[1] = tol - margin * rng.uniform(0.0, 2.0) * max(1.0, np.abs(roots).max())
        if below(np.real(np.poly(roots)), tol, margin):
            said += 1
            assert roots.real.max() < tol - margin * max(1.0, np.abs(roots).max())
    assert said > 3000
    speeds = np.linspace(0.5, 80.0, 320)
    stable = certified = 0
    for p in LOADS[::10] + EXTRA:
        M = linear.mass_matrix(p)
        for U in speeds:
            lam = np.linalg.eigvals(np.linalg.solve(M, linear.stiffness_matrix(p, U)))
            ok = below(np.real(np.poly(lam)), tol, margin)
            assert not ok or lam.real.max() < tol - margin * max(1.0, np.abs(lam).max())
            stable += lam.real.max() < tol
            certified += ok
    assert certified > 0.95 * stable


@needs_numba
def test_unsure_points_are_handed_to_lapack(monkeypatch):
    """A point within the margin of the tolerance is not decided by the estimate: with the
    tolerance moved onto the exact value of the highest of the first 200 grid points, that
    point is UNSURE, and the scan's index is still LAPACK's (that very point)."""
    speeds = np.linspace(0.5, 80.0, 320)
    for p in LOADS[:30:3]:
        exact = linear.max_real_parts(p, speeds)
        k = int(np.argmax(exact[:200]))
        tol = float(exact[k])
        rec = _eigscan.estimates(_linjit.coefficients(p), speeds, tol)
        assert rec[k, 2] == _eigscan.UNSURE
        assert _eigscan.scan(_linjit.coefficients(p), speeds, tol) == (k, _eigscan.UNSURE)
        monkeypatch.setattr(linear, "_STABILITY_TOL", tol)
        assert linear._first_unstable(p, speeds) == k == int(np.nonzero(exact >= tol)[0][0])


# ------------------------------------------------------------------------------ solves
def test_gufunc_solve_and_lstsq_are_numpys_bits():
    rng = np.random.default_rng(3)
    for p in LOADS[:50]:
        M = linear.mass_matrix(p)
        S = linear.stiffness_matrix(p, float(rng.uniform(3.0, 40.0)))
        assert np.array_equal(linear._solve(M, S), np.linalg.solve(M, S))
        A = rng.standard_normal((7, 7))
        b = rng.standard_normal(7)
        assert np.array_equal(linear._lstsq(A, b), np.linalg.lstsq(A, b, rcond=None)[0])
    singular = np.zeros((7, 7))
    assert np.array_equal(linear._lstsq(singular, np.ones(7)), np.zeros(7))  # rank 0: minimum norm


@pytest.mark.filterwarnings("ignore:invalid value encountered in lstsq:RuntimeWarning")
def test_lstsq_failure_gets_numpys_error():
    """A failed solve warns (numpy's floating-point warning) and raises the wrapper's error."""
    bad = np.full((7, 7), np.nan)
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.lstsq(bad, np.ones(7), rcond=None)
    with pytest.raises(np.linalg.LinAlgError):
        linear._lstsq(bad, np.ones(7))


def test_lane_model_is_the_plain_assembly():
    for p in LOADS[:20] + EXTRA:
        A, B = linear.lane_model(p, 22.0, 0.1)
        M = linear.mass_matrix(p)
        assert np.array_equal(A[2:6, 2:6], np.linalg.solve(M, linear.stiffness_matrix(p, 22.0)))
        assert np.array_equal(A[2:6, LaneState.DELTA], np.linalg.solve(M, linear.input_matrix(p))[:, 0])
        wind = np.linalg.solve(M, linear.disturbance_matrix(p, 0.5 * p.trailer_length))[:, 0]
        assert np.array_equal(B[2:6, LaneInput.WIND], wind)


@pytest.mark.parametrize("mu", [None, 0.8, 0.25])
def test_steady_turn_is_the_plain_solve_bit_for_bit(mu):
    rng = np.random.default_rng(11)
    for p in LOADS[:60] + EXTRA:
        U = float(rng.uniform(8.0, 30.0))
        kappa = float(rng.uniform(-1.0, 1.0)) * (0.05 if mu is None else 0.8 * mu * 9.81 / U**2)
        s = steady.steady_turn(p, U, kappa, mu=mu)
        assert (s.articulation, s.steer, s.trailer_offset) == plain_steady_turn(p, U, kappa, mu)


def test_scaled_stiffness_copy_is_the_validated_replace():
    p = LOADS[5]
    for f in (1.0, 0.7, 1.0 / 3.0):
        q = steady._scaled_stiffness(p, f)
        assert q == p.replace(C_f=p.C_f * f, C_r=p.C_r * f, C_t=p.C_t * f)
        assert q is not p and p.C_f == LOADS[5].C_f  # a copy; p untouched
    with pytest.raises(dataclasses.FrozenInstanceError):
        q.C_f = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="C_f"):
        steady._scaled_stiffness(p, -1.0)  # outside (0, 1]: the validated path, which refuses


def test_steady_turn_without_numba_is_the_same(monkeypatch):
    """The compiled steady state (numba's LAPACK, which is scipy's) and the numpy one agree bit
    for bit, so the episodes do not depend on whether numba is installed."""
    cases = [(p, 8.0 + 0.1 * i, (-1) ** i * 2e-3) for i, p in enumerate(LOADS[:40] + EXTRA)]
    fast = [steady.steady_turn(p, U, k, mu=0.5) for p, U, k in cases] + [
        steady.steady_turn(p, U, k) for p, U, k in cases
    ]
    monkeypatch.setattr(steady, "HAVE_NUMBA", False)
    plain = [steady.steady_turn(p, U, k, mu=0.5) for p, U, k in cases] + [
        steady.steady_turn(p, U, k) for p, U, k in cases
    ]
    assert fast == plain
