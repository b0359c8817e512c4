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
