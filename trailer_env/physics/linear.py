"""The thesis's linear 3-DOF yaw-plane model of a tractor-semitrailer, with corrected signs.

State ``x = [V1, r1, r2, psi]`` (:class:`LinState`), input the front road-wheel angle ``delta``,
constant forward speed ``U``:

    M xdot = A' x + B' delta + E' F_w            (thesis Eq. 2.15/2.16, corrected)
    xdot  = A x + B delta,   A = M^-1 A',  B = M^-1 B'          (thesis Eq. 3.1/3.2)

derived in ``docs/derivation.md`` by Newton-Euler on both bodies with the fifth-wheel constraint
``V2 = V1 - d r1 - e r2 - U psi`` (linearised).  The mass matrix is as printed in Eq. 2.16; ``A'``
and ``B'`` differ from the printed Eq. 2.16 in the signs listed in ``docs/errata.md``
(:func:`thesis_printed_matrices` reproduces the printed ones for the erratum test).

Assumptions (thesis Ch. 2): constant forward speed, small articulation angle and slip angles
(``sin psi = psi``, ``cos psi = 1``), linear tyres, no longitudinal hitch force at the
operating point, no roll, no aerodynamics.  ``F_w`` is an optional lateral force on the trailer
(side wind) at a point ``x_p`` behind the fifth wheel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.linalg import _umath_linalg as _ufl  # the gufuncs behind np.linalg.solve / eigvals
from scipy import optimize

from trailer_env.physics import _eigscan, _linjit
from trailer_env.physics.params import VehicleParams


class LinState(IntEnum):
    """Indices of the linear model's state vector."""

    V1 = 0  #: tractor lateral velocity at its cg, body axes [m/s], + left
    R1 = 1  #: tractor yaw rate [rad/s], + counter-clockwise
    R2 = 2  #: trailer yaw rate [rad/s], + counter-clockwise
    PSI = 3  #: articulation angle theta_2 - theta_1 [rad]


def _check_speed(U: float) -> float:
    U = float(U)
    if not (math.isfinite(U) and U > 0):
        raise ValueError(f"forward speed U={U!r} m/s must be finite and > 0 (the model has 1/U terms)")
    return U


def mass_matrix(p: VehicleParams) -> np.ndarray:
    """``M`` of Eq. 2.16 (printed correctly in the thesis)."""
    m1, m2, d, e = p.m1, p.m2, p.d, p.e
    return np.array(
        [
            [m1 + m2, -m2 * d, -m2 * e, 0.0],
            [-m2 * d, p.I1 + m2 * d * d, m2 * e * d, 0.0],
            [-m2 * e, m2 * e * d, p.I2 + m2 * e * e, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def stiffness_matrix(p: VehicleParams, U: float) -> np.ndarray:
    """``A'`` of Eq. 2.16, corrected (positive cornering stiffnesses, ``F = -C alpha``).

    Rows: combined lateral force (Eq. 2.12), tractor yaw moment with the hitch force eliminated
    (Eq. 2.13), trailer yaw moment (Eq. 2.14), ``psidot = r2 - r1`` (Eq. 2.1).
    """
    U = _check_speed(U)
    a, b, d, l2 = p.a, p.b, p.d, p.e + p.h
    cf, cr, ct = p.C_f, p.C_r, p.C_t
    m = p.m1 + p.m2
    n1 = -a * cf + b * cr + d * ct  # first moment of the stiffnesses about the tractor cg
    return np.array(
        [
            [-(cf + cr + ct) / U, -m * U + n1 / U, l2 * ct / U, ct],
            [n1 / U, p.m2 * d * U - (a * a * cf + b * b * cr + d * d * ct) / U, -d * l2 * ct / U, -d * ct],
            [l2 * ct / U, p.m2 * p.e * U - d * l2 * ct / U, -l2 * l2 * ct / U, -l2 * ct],
            [0.0, -1.0, 1.0, 0.0],
        ]
    )


def input_matrix(p: VehicleParams) -> np.ndarray:
    """``B'`` (column for the front road-wheel angle), corrected: ``[C_f, a C_f, 0, 0]``."""
    return np.array([[p.C_f], [p.a * p.C_f], [0.0], [0.0]])


def disturbance_matrix(p: VehicleParams, x_p: float) -> np.ndarray:
    """``E'``: a lateral force on the trailer at ``x_p`` behind the fifth wheel (side wind)."""
    return np.array([[1.0], [-p.d], [-float(x_p)], [0.0]])


def yaw_moment_matrix() -> np.ndarray:
    """``E'`` of a yaw moment on the tractor (differential braking): it enters the tractor's
    yaw-moment row only, a pure moment adding no lateral force (``docs/derivation.md``)."""
    return np.array([[0.0], [1.0], [0.0], [0.0]])


_EPS = float(np.finfo(float).eps)


def _solve(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(M, b)`` for a mass matrix ``M`` (:func:`mass_matrix`) and 2-D ``b``:
    the same LAPACK gufunc, so the same bits, without the wrapper's ~8 us of checks.  ``M`` is
    positive definite (every mass and inertia of :class:`VehicleParams` is > 0), so never
    singular."""
    return _ufl.solve(M, b, signature="dd->d")


def _lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.lstsq(a, b, rcond=None)[0]`` for float64 ``a`` and 1-D ``b``: the same LAPACK
    gufunc (the same bits) without the wrapper's checks; a failure gets the wrapper's error."""
    rcond = _EPS * max(a.shape)
    x = _ufl.lstsq(a, b[:, np.newaxis], rcond, signature="ddd->ddid")[0]
    if not np.isfinite(x).all():
        return np.linalg.lstsq(a, b, rcond=None)[0]
    return x[:, 0]


def _max_re(A: np.ndarray) -> float:
    """``eigenvalues(A).real.max()`` through the LAPACK gufunc of ``np.linalg.eigvals`` (the
    same bits: the largest real part does not depend on the order)."""
    if not np.isfinite(A).all():
        np.linalg.eigvals(A)  # raises the wrapper's error
    return float(_ufl.eigvals(A, signature="d->D").real.max())


def state_space(p: VehicleParams, U: float) -> tuple[np.ndarray, np.ndarray]:
    """``A = M^-1 A'`` and ``B = M^-1 B'`` (thesis Eq. 3.1/3.2)."""
    return _state_space(p, U, mass_matrix(p))


def _state_space(p: VehicleParams, U: float, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`state_space` with ``M = mass_matrix(p)`` given (callers that need ``M`` too)."""
    return _solve(M, stiffness_matrix(p, U)), _solve(M, input_matrix(p))


def thesis_printed_matrices(p: VehicleParams, U: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(M, A', B')`` exactly as printed in Eq. 2.16 and the Appendix B m-file.

    The thesis's negative cornering stiffnesses are restored (``c = -C``) before they are put
    into the printed expressions.  The m-file breaks off after ``Aj``; the last two entries of
    the third row are taken from Eq. 2.16.  Kept only to document the erratum: this ``A'`` is
    unstable at every speed (see ``tests/test_linear.py`` and ``docs/errata.md``).
    """
    U = _check_speed(U)
    a, b, d, l2 = p.a, p.b, p.d, p.e + p.h
    cf, cr, ct = -p.C_f, -p.C_r, -p.C_t
    m1, m2, e = p.m1, p.m2, p.e
    Aa = -(cf + cr + ct) / U
    Ab = (m1 + m2) * U + (-a * cf + b * cr + d * ct) / U
    Ac = l2 * ct / U
    Ad = -ct
    Ae = (-a * cf + b * cr + d * ct) / U
    Af = -m2 * d * U - (a * a * cf + b * b * cr + d * d * ct) / U
    Ag = -d * l2 * ct / U
    Ah = d * ct
    Ai = l2 * ct / U
    Aj = -(m2 * e * U) - d * l2 * ct / U
    Ak = -(l2**2) * ct / U  # Eq. 2.16 (not in the m-file excerpt)
    Al = l2 * ct  # Eq. 2.16
    A_printed = np.array([[Aa, Ab, Ac, Ad], [Ae, Af, Ag, Ah], [Ai, Aj, Ak, Al], [0.0, -1.0, 1.0, 0.0]])
    B_printed = np.array([[-cf], [-a * cf], [0.0], [0.0]])
    return mass_matrix(p), A_printed, B_printed


# ---------------------------------------------------------------------------------------------
# Analyses
# ---------------------------------------------------------------------------------------------
_STABILITY_TOL = 1e-9  # [1/s] eigenvalues with Re below this count as not unstable
OSCILLATORY_IMAG = 1e-6  #: [rad/s] a critical root with a larger imaginary part is an oscillatory mode


def eigenvalues(p: VehicleParams, U: float) -> np.ndarray:
    """Eigenvalues of ``A``, sorted by descending real part then imaginary part."""
    lam = np.linalg.eigvals(state_space(p, U)[0])
    return lam[np.lexsort((-lam.imag, -lam.real))]


def is_stable(p: VehicleParams, U: float) -> bool:
    """No eigenvalue with a positive real part (neutral zero eigenvalues allowed)."""
    return bool(eigenvalues(p, U).real.max() < _STABILITY_TOL)


@dataclass(frozen=True)
class Mode:
    """One eigen-mode of ``A``."""

    eigenvalue: complex  #: [1/s]
    vector: np.ndarray  #: eigenvector, scaled so that its largest entry is 1
    natural_frequency: float  #: |lambda| [rad/s]
    damping_ratio: float  #: -Re(lambda)/|lambda| (1 for a real stable root, < 0 if unstable)
    kind: str  #: "oscillatory", "divergent" (real > 0), "real" (real <= 0) or "neutral"


def modes(p: VehicleParams, U: float) -> list[Mode]:
    """Eigenvalues and eigenvectors of ``A`` with frequency, damping and kind."""
    lam, vec = np.linalg.eig(state_space(p, U)[0])
    order = np.lexsort((-lam.imag, -lam.real))
    out = []
    for k in order:
        ev = complex(lam[k])
        v = vec[:, k] / vec[np.argmax(np.abs(vec[:, k])), k]
        wn = abs(ev)
        if wn < _STABILITY_TOL:
            kind, zeta = "neutral", float("nan")
        else:
            zeta = -ev.real / wn
            if abs(ev.imag) > 1e-9 * max(1.0, wn):
                kind = "oscillatory"
            else:
                kind = "divergent" if ev.real > 0 else "real"
        out.append(Mode(ev, v, wn, zeta, kind))
    return out


def max_real_part(p: VehicleParams, U: float) -> float:
    """Largest real part of the eigenvalues of ``A`` at speed ``U``."""
    return float(eigenvalues(p, U).real.max())


def max_real_parts(p: VehicleParams, speeds: np.ndarray) -> np.ndarray:
    """:func:`max_real_part` at every speed of ``speeds`` in one batched eigenvalue call (the
    same arithmetic element by element, so the same numbers, about 30x faster)."""
    U = np.asarray(speeds, dtype=float)
    if not np.all(np.isfinite(U) & (U > 0)):
        raise ValueError("speeds must be finite and > 0 (the model has 1/U terms)")
    a, b, d, l2 = p.a, p.b, p.d, p.e + p.h
    cf, cr, ct = p.C_f, p.C_r, p.C_t
    m = p.m1 + p.m2
    n1 = -a * cf + b * cr + d * ct
    S = np.zeros((U.size, 4, 4))
    S[:, 0, 0] = -(cf + cr + ct) / U
    S[:, 0, 1] = -m * U + n1 / U
    S[:, 0, 2] = l2 * ct / U
    S[:, 0, 3] = ct
    S[:, 1, 0] = n1 / U
    S[:, 1, 1] = p.m2 * d * U - (a * a * cf + b * b * cr + d * d * ct) / U
    S[:, 1, 2] = -d * l2 * ct / U
    S[:, 1, 3] = -d * ct
    S[:, 2, 0] = l2 * ct / U
    S[:, 2, 1] = p.m2 * p.e * U - d * l2 * ct / U
    S[:, 2, 2] = -l2 * l2 * ct / U
    S[:, 2, 3] = -l2 * ct
    S[:, 3, 1] = -1.0
    S[:, 3, 2] = 1.0
    A = np.linalg.solve(np.broadcast_to(mass_matrix(p), S.shape), S)
    return np.linalg.eigvals(A).real.max(axis=1)


@dataclass(frozen=True)
class CriticalSpeed:
    """Lowest speed at which the model loses stability, and how."""

    speed: float | None  #: [m/s], None if stable over the whole searched range
    mode: str | None  #: "oscillatory" (trailer sway, Hopf) or "divergent" (static), or None
    eigenvalue: complex | None  #: the root crossing the imaginary axis


def _first_unstable(p: VehicleParams, speeds: np.ndarray) -> int | None:
    """Index of the first grid speed with ``max Re(lambda) >= tol`` (None: none), the index of
    the full LAPACK scan :func:`max_real_parts`.  With numba, a certified estimate
    (:mod:`trailer_env.physics._eigscan`) decides every point it is sure of and LAPACK the rest."""
    if not _eigscan.available:
        above = np.nonzero(max_real_parts(p, speeds) >= _STABILITY_TOL)[0]
        return int(above[0]) if above.size else None
    coef = _linjit.coefficients(p)
    k = 0
    while True:
        k, verdict = _eigscan.scan(coef, speeds, _STABILITY_TOL, k)
        if k == speeds.size:
            return None
        if verdict == _eigscan.ABOVE or max_real_parts(p, speeds[k : k + 1])[0] >= _STABILITY_TOL:
            return int(k)
        k += 1


def critical_speed(
    p: VehicleParams, u_min: float = 0.5, u_max: float = 80.0, n_grid: int = 320
) -> CriticalSpeed:
    """First speed in ``[u_min, u_max]`` where ``max Re(lambda)`` crosses zero (grid, then Brent)."""
    speeds = np.linspace(u_min, u_max, n_grid)
    if _eigscan.available:  # the whole search compiled, with the bits of the code below
        status, u_c, re, im = _eigscan.critical(_linjit.coefficients(p), speeds, _STABILITY_TOL)
        if status == _eigscan.STABLE:
            return CriticalSpeed(None, None, None)
        if status == _eigscan.FOUND:
            mode = "oscillatory" if abs(im) > OSCILLATORY_IMAG else "divergent"
            return CriticalSpeed(u_c, mode, complex(re, im))
    k = _first_unstable(p, speeds)
    if k is None:
        return CriticalSpeed(None, None, None)
    if k == 0:
        u_c = float(speeds[0])
    else:
        M = mass_matrix(p)
        u_c = float(
            optimize.brentq(
                lambda U: _max_re(_solve(M, stiffness_matrix(p, U))),
                speeds[k - 1],
                speeds[k],
                xtol=_eigscan.BRENT_XTOL,
            )
        )
    lam = eigenvalues(p, u_c * (1 + 1e-7))
    root = complex(lam[0])
    mode = "oscillatory" if abs(root.imag) > OSCILLATORY_IMAG else "divergent"
    return CriticalSpeed(u_c, mode, root)


@dataclass(frozen=True)
class SteadyStateGains:
    """Steady response per unit front road-wheel angle (``x_ss = -A^-1 B``)."""

    articulation_per_steer: float  #: psi/delta [rad/rad] (negative: trailer angles to the outside)
    yaw_rate_per_steer: float  #: r1/delta [1/s]
    lateral_acceleration_per_steer: float  #: U r1/delta [m/s^2/rad]
    lateral_velocity_per_steer: float  #: V1/delta [m/s/rad]


def steady_state_gains(p: VehicleParams, U: float) -> SteadyStateGains:
    """Steady-state gains; NaN where the steady state does not exist (singular ``A``).

    With a negligible trailer (``m2 = 0`` and ``C_t = 0``, the car check) the trailer rows are
    decoupled and neutral: the gains of the tractor's 2-DOF block are returned and the
    articulation gain is NaN.
    """
    Ap, Bp = stiffness_matrix(p, U), input_matrix(p)
    if p.m2 == 0.0 and p.C_t == 0.0:
        x = np.linalg.solve(Ap[:2, :2], -Bp[:2, 0])
        x = np.array([x[0], x[1], np.nan, np.nan])
    else:
        try:
            x = np.linalg.solve(Ap, -Bp[:, 0])
        except np.linalg.LinAlgError:
            x = np.full(4, np.nan)
    return SteadyStateGains(
        articulation_per_steer=float(x[LinState.PSI]),
        yaw_rate_per_steer=float(x[LinState.R1]),
        lateral_acceleration_per_steer=float(U * x[LinState.R1]),
        lateral_velocity_per_steer=float(x[LinState.V1]),
    )


def kinematic_articulation_gain(p: VehicleParams) -> float:
    """Low-speed limit of psi/delta: ``-(e + h + d - b) / (a + b)`` (``-(e+h)/(a+b)`` for d = b)."""
    return -(p.e + p.h + p.d - p.b) / (p.a + p.b)


def root_locus(p: VehicleParams, speeds: np.ndarray) -> np.ndarray:
    """Eigenvalues at each speed, shape ``(len(speeds), 4)`` (thesis Fig. 3-1)."""
    return np.array([eigenvalues(p, float(U)) for U in np.asarray(speeds, dtype=float)])


def expm_small(M: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small dense matrix: scaling and squaring with a Taylor series.

    The matrix is scaled by ``2^-k`` until its 1-norm is at most 0.25, the series is summed to
    degree 18 (truncation below ``0.25^19 / 19! ~ 1e-28`` relative) and squared back ``k``
    times.  For the env's 10 x 10 blocks this is ~30x faster than ``scipy.linalg.expm`` and
    agrees with it to ~1e-14 (``tests/test_linear.py``).
    """
    M = np.asarray(M, dtype=float)
    norm = float(np.abs(M).sum(axis=0).max()) if M.size else 0.0
    k = max(0, int(np.ceil(np.log2(norm / 0.25)))) if norm > 0.25 else 0
    X = M / 2.0**k
    term = np.eye(M.shape[0])
    out = term.copy()
    for j in range(1, 19):
        term = term @ X / j
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(Ad, Bd)`` via one matrix exponential."""
    n, m = A.shape[0], B.shape[1]
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = A
    blk[:n, n:] = B
    e = expm_small(blk * float(dt))
    return e[:n, :n], e[:n, n:]


# ---------------------------------------------------------------------------------------------
# Lane-keeping plant: the linear model plus lane-error kinematics and the steering actuator
# ---------------------------------------------------------------------------------------------
class LaneState(IntEnum):
    """Indices of the linear lane-keeping plant's state (used by the env and the LQR)."""

    EY = 0  #: lateral offset of the tractor cg from the lane centre [m], + left
    EPSI = 1  #: tractor heading minus lane heading [rad]
    V1 = 2
    R1 = 3
    R2 = 4
    PSI = 5
    DELTA = 6  #: road-wheel angle (first-order actuator) [rad]


class LaneInput(IntEnum):
    """Inputs of the linear lane-keeping plant."""

    DELTA_CMD = 0  #: commanded road-wheel angle [rad]
    KAPPA = 1  #: lane curvature [1/m]
    WIND = 2  #: lateral force on the trailer at its centre of pressure [N]
    YAW_MOMENT = 3  #: yaw moment on the tractor [N m] (differential braking; ``yaw_moment=True``)


# plain ints of the indices lane_model writes (an IntEnum index costs a conversion each time)
_EY, _EPSI, _V1, _R1, _DELTA = (
    int(k) for k in (LaneState.EY, LaneState.EPSI, LaneState.V1, LaneState.R1, LaneState.DELTA)
)
_DELTA_CMD, _KAPPA, _WIND = (int(k) for k in (LaneInput.DELTA_CMD, LaneInput.KAPPA, LaneInput.WIND))


def lane_model(
    p: VehicleParams,
    U: float,
    steer_tau: float,
    x_wind: float | None = None,
    yaw_moment: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``(A, B)`` of the lane-keeping plant, state :class:`LaneState`.

    ``e_ydot = V1 + U e_psi`` and ``e_psidot = r1 - U kappa`` (small-angle Frenet kinematics),
    the 3-DOF model driven by the actuator state ``delta`` with ``deltadot = (delta_cmd -
    delta)/tau``, and a side force on the trailer at ``x_wind`` behind the fifth wheel
    (default half the trailer length).  ``yaw_moment=True`` appends the input column of a yaw
    moment on the tractor (:data:`LaneInput.YAW_MOMENT`); the first three columns are the same.
    """
    U = _check_speed(U)
    if not (math.isfinite(steer_tau) and steer_tau > 0):
        raise ValueError(f"steer_tau={steer_tau!r} s must be > 0")
    xw = 0.5 * p.trailer_length if x_wind is None else float(x_wind)
    M = mass_matrix(p)
    A4, B4 = _state_space(p, U, M)
    E4 = _solve(M, disturbance_matrix(p, xw))
    A = np.zeros((7, 7))
    B = np.zeros((7, 3))
    A[_EY, _V1] = 1.0
    A[_EY, _EPSI] = U
    A[_EPSI, _R1] = 1.0
    B[_EPSI, _KAPPA] = -U
    A[2:6, 2:6] = A4
    A[2:6, _DELTA] = B4[:, 0]
    B[2:6, _WIND] = E4[:, 0]
    A[_DELTA, _DELTA] = -1.0 / steer_tau
    B[_DELTA, _DELTA_CMD] = 1.0 / steer_tau
    if yaw_moment:
        B = np.column_stack([B, np.zeros(7)])
        B[2:6, LaneInput.YAW_MOMENT] = _solve(M, yaw_moment_matrix())[:, 0]
    return A, B
