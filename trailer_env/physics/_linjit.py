"""The linear model's matrices written once for compiled code (numba), and a lazy ``njit``.

The reset's compiled solves (:mod:`trailer_env.physics._eigscan`, the steady turn of
:mod:`trailer_env.physics.steady`) fill ``M`` and ``A'`` with the expressions, in the order, of
:func:`~trailer_env.physics.linear.mass_matrix` and
:func:`~trailer_env.physics.linear.stiffness_matrix`, so every entry has their bits.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trailer_env.physics._jitable import jitable


def coefficients(p: Any) -> np.ndarray:
    """``(a, b, d, l2, cf, cr, ct, m1, m2, e, I1, I2)`` of ``p`` (a
    :class:`~trailer_env.physics.params.VehicleParams`; ``l2 = e + h``): :func:`fill_coefficients`."""
    out = np.empty(12)
    fill_coefficients(out, p.a, p.b, p.d, p.e, p.h, p.C_f, p.C_r, p.C_t, p.m1, p.m2, p.I1, p.I2)
    return out


@jitable
def fill_coefficients(out, a, b, d, e, h, cf, cr, ct, m1, m2, I1, I2):
    """The coefficient vector of :func:`coefficients` into ``out`` (Python and compiled code)."""
    out[0], out[1], out[2], out[3], out[4], out[5] = a, b, d, e + h, cf, cr
    out[6], out[7], out[8], out[9], out[10], out[11] = ct, m1, m2, e, I1, I2


@jitable
def fill_mass(M, coef):  # pragma: no cover - compiled by numba
    """``M`` of :func:`~trailer_env.physics.linear.mass_matrix` into the 4 x 4 ``M`` (its
    entries outside the matrix's pattern are left as they are)."""
    d, m1, m2, e, I1, I2 = coef[2], coef[7], coef[8], coef[9], coef[10], coef[11]
    M[0, 0], M[0, 1], M[0, 2] = m1 + m2, -m2 * d, -m2 * e
    M[1, 0], M[1, 1], M[1, 2] = -m2 * d, I1 + m2 * d * d, m2 * e * d
    M[2, 0], M[2, 1], M[2, 2] = -m2 * e, m2 * e * d, I2 + m2 * e * e
    M[3, 3] = 1.0


@jitable
def fill_stiffness(S, coef, U):  # pragma: no cover - compiled by numba
    """``A'`` of :func:`~trailer_env.physics.linear.stiffness_matrix` at speed ``U`` into ``S``."""
    a, b, d, l2, cf, cr, ct, m1, m2, e = (
        coef[0], coef[1], coef[2], coef[3], coef[4], coef[5], coef[6], coef[7], coef[8], coef[9],
    )  # fmt: skip
    m = m1 + m2
    n1 = -a * cf + b * cr + d * ct
    S[0, 0], S[0, 1], S[0, 2], S[0, 3] = -(cf + cr + ct) / U, -m * U + n1 / U, l2 * ct / U, ct
    S[1, 0] = n1 / U
    S[1, 1] = m2 * d * U - (a * a * cf + b * b * cr + d * d * ct) / U
    S[1, 2], S[1, 3] = -d * l2 * ct / U, -d * ct
    S[2, 0], S[2, 1] = l2 * ct / U, m2 * e * U - d * l2 * ct / U
    S[2, 2], S[2, 3] = -l2 * l2 * ct / U, -l2 * ct
    S[3, 0], S[3, 1], S[3, 2], S[3, 3] = 0.0, -1.0, 1.0, 0.0


@jitable
def matmul4(X, Y, out):  # pragma: no cover - compiled by numba
    """``out = X @ Y`` for 4 x 4 matrices, summed in index order."""
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for q in range(4):
                acc += X[i, q] * Y[q, j]
            out[i, j] = acc


def lazy_njit(fn: Any) -> Any:
    """``fn`` compiled by ``numba.njit(cache=True)`` on its first call (or loaded from numba's
    cache), so importing the module neither needs numba nor pays for the compilation."""
    compiled: list[Any] = []

    def call(*args: Any) -> Any:
        if not compiled:
            import numba

            compiled.append(numba.njit(cache=True)(fn))
        return compiled[0](*args)

    call.__doc__ = fn.__doc__
    return call
