"""A cheap, certified stability scan of the linear model over a speed grid (numba).

:func:`trailer_env.physics.linear.critical_speed` needs the first grid speed at which the
largest real part of the eigenvalues of ``A(U)`` reaches the stability tolerance.  LAPACK's
``dgeev`` costs about 4 us per 4 x 4 matrix, so a 320-point grid costs 1.3 ms, most of an env
reset of a rear-loaded trailer.  This module estimates the same quantity for a fraction of that:
``A(U) = M^-1 A'(U)`` by Gauss-Jordan, its characteristic polynomial by Faddeev-LeVerrier, the
roots by Aberth-Ehrlich iteration warm-started from the previous speed's roots.

The estimate is only used where it cannot change the answer: a grid point counts as stable
(or unstable) only when the estimate lies further than :data:`MARGIN` (relative to the largest
root modulus, at least 1) below (above) the tolerance, and the iteration converged.  Every other
point, in practice none or the one next to a crossing, is decided by LAPACK exactly as before,
so the index found is the one of the full LAPACK scan (the estimate agrees with LAPACK to about
1e-12 on the env's vehicles; ``tests/physics/test_critical_speed_scan.py`` measures it and
checks the index against the full scan on thousands of loads).
"""

from __future__ import annotations

import numpy as np

from trailer_env.physics._jitable import HAVE_NUMBA, jitable
from trailer_env.physics._linjit import fill_mass, fill_stiffness, lazy_njit, matmul4

#: decision margin on ``max Re(lambda)``, relative to ``max(1, max |lambda|)``: six orders of
#: magnitude above the measured disagreement with LAPACK
MARGIN = 1e-6

#: the scan's verdicts of one grid point
BELOW, ABOVE, UNSURE = 0, 1, 2


@jitable
def _aberth(c, z, scale, max_iter):  # pragma: no cover - compiled by numba
    """Aberth-Ehrlich iteration on the monic quartic ``c`` from the guesses ``z`` (in place);
    True when the last sweep moved no root by more than ``1e-11 scale``."""
    for _ in range(max_iter):
        worst = 0.0
        for i in range(4):
            zi = z[i]
            pv = 1.0 + 0j
            dv = 0.0 + 0j
            for q in range(1, 5):
                dv = dv * zi + pv
                pv = pv * zi + c[q]
            acc = 0.0 + 0j
            for j in range(4):
                if j != i:
                    acc += 1.0 / (zi - z[j])
            if dv == 0:
                w = 1e-8 * scale + 0j
            else:
                ratio = pv / dv
                den = 1.0 - ratio * acc
                w = ratio if den == 0 else ratio / den
            z[i] = zi - w
            aw = abs(w)
            if aw > worst:
                worst = aw
        if not worst <= 1e-11 * scale:
            continue
        return True
    return False


#: relative size by which a Hurwitz determinant must exceed the sum of its terms' magnitudes
#: (rounding in the shift and the products is about 1e-15 of that sum)
HURWITZ_MARGIN = 1e-8


@jitable
def _hurwitz_below(c, tol, margin):  # pragma: no cover - compiled by numba
    """True when every root of the monic quartic ``c`` (highest power first) has a real part
    below ``tol - margin R``, ``R >= max(1, max |root|)`` (Fujiwara's bound): then the
    Aberth estimate would certify the point stable too (its band is ``margin max(1, max |z|)``).

    The Routh-Hurwitz conditions of ``q(s) = p(s + sigma)``, ``sigma = tol - margin R``
    (Taylor shift by synthetic division), each required to exceed :data:`HURWITZ_MARGIN` times
    the sum of its terms' magnitudes, so that rounding cannot decide it; False otherwise (the
    point then goes to the Aberth estimate and, if need be, to LAPACK)."""
    r = max(abs(c[1]), np.sqrt(abs(c[2])), np.cbrt(abs(c[3])), np.sqrt(np.sqrt(abs(c[4]))))
    sigma = tol - margin * max(1.0, 2.02 * r)
    q0, q1, q2, q3, q4 = c[0], c[1], c[2], c[3], c[4]
    for i in range(4):  # q(s) = p(s + sigma)
        q1 += sigma * q0
        if i < 3:
            q2 += sigma * q1
        if i < 2:
            q3 += sigma * q2
        if i < 1:
            q4 += sigma * q3
    if not (q1 > 0.0 and q3 > 0.0 and q4 > 0.0):
        return False
    d2 = q1 * q2 - q3
    if not d2 > HURWITZ_MARGIN * (abs(q1 * q2) + q3):
        return False
    d3 = q3 * d2 - q1 * q1 * q4
    return d3 > HURWITZ_MARGIN * (q3 * (abs(q1 * q2) + q3) + q1 * q1 * q4)


@jitable
def _scan_py(coef, speeds, tol, margin, start, record):  # pragma: no cover - compiled by numba
    """First index ``k >= start`` of ``speeds`` not certified stable, and its verdict.

    ``coef``: :func:`~trailer_env.physics._linjit.coefficients` of the vehicle.  Returns ``(k, verdict)``;
    ``k = len(speeds)`` when every point from ``start`` on is certified stable.  With a
    ``record`` of ``len(speeds)`` rows the scan does not stop: it writes every point's
    ``(estimate of max Re(lambda), decision band, verdict)`` there and returns ``(n, BELOW)``.
    """
    # M^-1 (the mass matrix does not depend on the speed): Gauss-Jordan with partial pivoting
    Mm = np.zeros((4, 8))
    fill_mass(Mm, coef)
    for i in range(4):
        Mm[i, 4 + i] = 1.0
    for col in range(4):
        piv = col
        for r in range(col + 1, 4):
            if abs(Mm[r, col]) > abs(Mm[piv, col]):
                piv = r
        if piv != col:
            for j in range(8):
                Mm[col, j], Mm[piv, j] = Mm[piv, j], Mm[col, j]
        s = Mm[col, col]
        for j in range(8):
            Mm[col, j] /= s
        for r in range(4):
            if r != col:
                f = Mm[r, col]
                for j in range(8):
                    Mm[r, j] -= f * Mm[col, j]
    Minv = Mm[:, 4:]
    S = np.zeros((4, 4))
    A = np.zeros((4, 4))
    Bk = np.zeros((4, 4))
    T = np.zeros((4, 4))
    z = np.zeros(4, dtype=np.complex128)
    c = np.zeros(5)
    z1 = np.zeros(4, dtype=np.complex128)
    z2 = np.zeros(4, dtype=np.complex128)
    n_roots = 0
    n = speeds.size
    recording = record.shape[0] > 0
    for k in range(start, n):
        U = speeds[k]
        fill_stiffness(S, coef, U)
        matmul4(Minv, S, A)
        # Faddeev-LeVerrier: p(s) = s^4 + c1 s^3 + c2 s^2 + c3 s + c4
        c[0] = 1.0
        for i in range(4):
            for j in range(4):
                Bk[i, j] = A[i, j]
        for deg in range(1, 5):
            tr = 0.0
            for i in range(4):
                tr += Bk[i, i]
            c[deg] = -tr / deg
            if deg == 4:
                break
            for i in range(4):
                Bk[i, i] += c[deg]
            matmul4(A, Bk, T)
            for i in range(4):
                for j in range(4):
                    Bk[i, j] = T[i, j]
        if not recording and _hurwitz_below(c, tol, margin):
            n_roots = 0  # the predictor needs the roots of the last two speeds
            continue
        # Aberth-Ehrlich, warm-started from the previous speed's roots
        scale = 0.0
        for i in range(1, 5):
            r = abs(c[i]) ** (1.0 / i)
            if r > scale:
                scale = r
        scale = max(scale, 1e-3)
        if n_roots == 0:
            for i in range(4):
                z[i] = scale * np.exp(1j * (0.4 + 2.0 * np.pi * i / 4.0))
        else:
            if n_roots >= 2:  # linear predictor from the last two speeds
                for i in range(4):
                    z[i] = 2.0 * z1[i] - z2[i]
            else:
                for i in range(4):
                    z[i] = z1[i]
            for i in range(4):  # separate coincident guesses (a double root)
                for j in range(i):
                    if abs(z[i] - z[j]) <= 1e-9 * scale:
                        z[i] += 1e-6 * scale * np.exp(1j * (0.7 + 2.0 * np.pi * i / 4.0))
            for i in range(4):  # off the real axis, where real guesses of a complex pair would stay
                z[i] += 1e-7j * scale * (1.0 if i % 2 == 0 else -1.0)
        converged = _aberth(c, z, scale, 50)
        if not converged:  # restart from the circle (the predictor missed, e.g. a new complex pair)
            for i in range(4):
                z[i] = scale * np.exp(1j * (0.4 + 2.0 * np.pi * i / 4.0))
            converged = _aberth(c, z, scale, 300)
        if converged:
            for i in range(4):
                z2[i] = z1[i]
                z1[i] = z[i]
            n_roots += 1
        else:
            n_roots = 0
        g = -np.inf
        zmax = 1.0
        for i in range(4):
            if z[i].real > g:
                g = z[i].real
            if abs(z[i]) > zmax:
                zmax = abs(z[i])
        band = margin * zmax
        if not (converged and np.isfinite(g)):
            verdict = UNSURE
        elif g < tol - band:
            verdict = BELOW
        elif g >= tol + band:
            verdict = ABOVE
        else:
            verdict = UNSURE
        if record.shape[0] > 0:
            record[k, 0], record[k, 1], record[k, 2] = g, band, verdict
        elif verdict != BELOW:
            return k, verdict
    return n, BELOW


_NO_RECORD = np.zeros((0, 3))
_scan = lazy_njit(_scan_py)

# ------------------------------------------------------------------------------ critical speed
#: statuses of :func:`critical`: no unstable grid point; a critical speed; something the
#: compiled search does not handle (a LAPACK error, Brent's method failing): the caller falls
#: back to the Python search, which reports it as before
STABLE, FOUND, FALLBACK = 0, 1, 2

if HAVE_NUMBA:  # LAPACK's dgeev as numba's own eigvals calls it (scipy's, workspace queried)
    from numba import types as _nb_types
    from numba.np.linalg import _LAPACK

    _rgeev = _LAPACK().numba_ez_rgeev(_nb_types.float64)
_KIND_D, _JOB_N = ord("d"), ord("N")


@jitable
def _eig(M, coef, U, S, a, wr, wi, v):  # pragma: no cover - compiled by numba
    """LAPACK's eigenvalues ``(wr, wi)`` of ``A(U) = M^-1 A'(U)``, as numpy's ``eigvals``
    computes them (``dgesv``, then ``dgeev`` on the column-major ``A``); the LAPACK status."""
    fill_stiffness(S, coef, U)
    A = np.linalg.solve(M, S)
    for i in range(4):
        for j in range(4):
            a[j, i] = A[i, j]  # column-major A in a C-ordered buffer
    return _rgeev(_KIND_D, _JOB_N, _JOB_N, 4, a.ctypes, 4, wr.ctypes, wi.ctypes, v.ctypes, 1, v.ctypes, 1)


@jitable
def _brentq(M, coef, xa, xb, xtol, rtol, maxiter, S, a, wr, wi, v):  # pragma: no cover - numba
    """scipy's ``brentq`` (``scipy/optimize/Zeros/brentq.c``, the same steps and expressions)
    on ``U -> max Re(lambda(A(U)))``.  Returns ``(root, ok)``; ``ok`` False where scipy would
    raise (no sign change, a non-finite value, no convergence in ``maxiter``) or LAPACK fails."""
    xpre, xcur = xa, xb
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    if _eig(M, coef, xpre, S, a, wr, wi, v) != 0:
        return 0.0, False
    fpre = wr.max()
    if _eig(M, coef, xcur, S, a, wr, wi, v) != 0:
        return 0.0, False
    fcur = wr.max()
    if not (np.isfinite(fpre) and np.isfinite(fcur)) or fpre * fcur > 0:
        return 0.0, False
    if fpre == 0:
        return xpre, True
    if fcur == 0:
        return xcur, True
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and ((fpre < 0) != (fcur < 0)):
            xblk = xpre
            fblk = fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre = xcur
            xcur = xblk
            xblk = xpre
            fpre = fcur
            fcur = fblk
            fblk = fpre
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur, True
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            lim = abs(spre) if abs(spre) < 3 * abs(sbis) - delta else 3 * abs(sbis) - delta
            if 2 * abs(stry) < lim:  # good short step
                spre = scur
                scur = stry
            else:  # bisect
                spre = sbis
                scur = sbis
        else:  # bisect
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        if _eig(M, coef, xcur, S, a, wr, wi, v) != 0:
            return 0.0, False
        fcur = wr.max()
        if not np.isfinite(fcur):
            return 0.0, False
    return xcur, False


@jitable
def _critical_py(coef, speeds, tol, margin, xtol, rtol, maxiter):  # pragma: no cover - numba
    """:func:`~trailer_env.physics.linear.critical_speed` in one compiled call: the certified
    scan with LAPACK at its unsure points (the index of the full LAPACK scan), Brent's method
    between the last stable and the first unstable grid speed, and the root with the largest
    real part (then imaginary part) just above the critical speed.  Returns
    ``(status, speed, root.real, root.imag)`` (:data:`STABLE`, :data:`FOUND`, :data:`FALLBACK`)."""
    M = np.zeros((4, 4))
    fill_mass(M, coef)
    S = np.zeros((4, 4))
    a = np.zeros((4, 4))
    wr, wi, v = np.zeros(4), np.zeros(4), np.zeros(1)
    no_record = np.zeros((0, 3))
    n = speeds.size
    k = 0
    while True:
        k, verdict = _scan_py(coef, speeds, tol, margin, k, no_record)
        if k == n:
            return STABLE, 0.0, 0.0, 0.0
        if verdict == ABOVE:
            break
        if _eig(M, coef, speeds[k], S, a, wr, wi, v) != 0:
            return FALLBACK, 0.0, 0.0, 0.0
        if wr.max() >= tol:
            break
        k += 1
    if k == 0:
        u_c = speeds[0]
    else:
        u_c, ok = _brentq(M, coef, speeds[k - 1], speeds[k], xtol, rtol, maxiter, S, a, wr, wi, v)
        if not ok:
            return FALLBACK, 0.0, 0.0, 0.0
    if _eig(M, coef, u_c * (1 + 1e-7), S, a, wr, wi, v) != 0:
        return FALLBACK, 0.0, 0.0, 0.0
    best = 0
    for i in range(1, 4):  # numpy's lexsort((-imag, -real))[0]: largest real, then imaginary part
        if wr[i] > wr[best] or (wr[i] == wr[best] and wi[i] > wi[best]):
            best = i
    im = wi[best]
    if not (wi != 0.0).any():
        im = 0.0  # numpy returns the real eigenvalues as a real array: complex(x) has +0j
    return FOUND, u_c, wr[best], im


_critical = lazy_njit(_critical_py)
_RTOL = 4 * float(np.finfo(float).eps)  # scipy.optimize.brentq's default rtol
BRENT_XTOL = 1e-10  #: [m/s] brentq's ``xtol`` in :func:`~trailer_env.physics.linear.critical_speed`
BRENT_MAXITER = 100  #: brentq's default ``maxiter``


def critical(coef: np.ndarray, speeds: np.ndarray, tol: float) -> tuple[int, float, float, float]:
    """``(status, critical speed, root.real, root.imag)`` of :func:`_critical_py` with scipy's
    ``brentq`` settings of :func:`~trailer_env.physics.linear.critical_speed` (``xtol=1e-10``,
    ``rtol=4 eps``, 100 iterations).  Needs numba."""
    status, u_c, re, im = _critical(coef, speeds, tol, MARGIN, BRENT_XTOL, _RTOL, BRENT_MAXITER)
    return int(status), float(u_c), float(re), float(im)


def scan(coef: np.ndarray, speeds: np.ndarray, tol: float, start: int = 0) -> tuple[int, int]:
    """``(k, verdict)``: the first grid index from ``start`` on that the estimate does not
    certify stable (``len(speeds)`` if none), and whether it is certified unstable
    (:data:`ABOVE`) or must be decided exactly (:data:`UNSURE`).  Needs numba."""
    k, verdict = _scan(coef, speeds, tol, MARGIN, start, _NO_RECORD)
    return int(k), int(verdict)


def estimates(coef: np.ndarray, speeds: np.ndarray, tol: float) -> np.ndarray:
    """Every grid point's ``(estimate of max Re(lambda), decision band, verdict)``, shape
    ``(len(speeds), 3)`` (for the tests that measure the estimate against LAPACK).  Needs numba."""
    record = np.zeros((speeds.size, 3))
    _scan(coef, speeds, tol, MARGIN, 0, record)
    return record


#: the scan needs numba; without it :func:`~trailer_env.physics.linear.critical_speed` scans
#: the whole grid with LAPACK (the same answer, slower)
available = HAVE_NUMBA
