"""Steady turning: articulation, steer and trailer-axle offtracking on a bend of constant curvature.

The steady state of the lane-keeping plant (:func:`trailer_env.physics.linear.lane_model`) on a
bend of curvature ``kappa`` at speed ``U`` solves ``A x + B_delta delta + B_kappa kappa = 0``
with the tractor cg on the lane centre (``e_y = 0``).  It gives the steady articulation
``psi_ss(U, kappa)`` (at low speed the kinematic ``-(e + h + d - b) kappa``; at speed the tyre
slip angles move it), the steady road-wheel angle and the lateral offset of the trailer axle,
``c' x - kappa l_rear^2 / 2`` with the env's definition of the trailer-axle offset
(``ey - d sin(epsi) - (e+h) sin(epsi + psi) - kappa l_rear^2 / 2`` linearised).

**Saturating tyres.**  In a steady turn every axle of the single-track model carries the side
force ``Fz_i a_y / g`` (the moment balance of each unit is that of its static loads), so every
axle uses the same share ``rho = a_y / (mu g)`` of its friction.  With the Fiala brush model
(``docs/nonlinear.md``) that force needs the slip ``tan(alpha) = 3 mu Fz z / C`` with
``1 - (1 - z)^3 = rho``; the *secant* stiffness ``C_sec = Fz (a_y/g) / tan(alpha)`` makes the
linear steady state reproduce those slip angles (to first order in the angles), which is how
:func:`steady_turn` accounts for friction.  ``rho >= 1`` has no steady state: the bend cannot
be driven at that speed on that road.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from trailer_env.physics._jitable import HAVE_NUMBA, jitable
from trailer_env.physics._linjit import coefficients, fill_mass, fill_stiffness, lazy_njit
from trailer_env.physics.linear import LaneInput, LaneState, _lstsq, lane_model
from trailer_env.physics.params import G, VehicleParams

#: [s] actuator lag used for the steady state (it does not change it; any positive value)
_TAU = 0.1
#: the lane plant's state columns but e_y (the steady state's unknowns, with the steer command)
_NOT_EY = np.array([k for k in range(len(LaneState)) if k != LaneState.EY])
_EPSI, _PSI = int(LaneState.EPSI), int(LaneState.PSI)


@dataclass(frozen=True)
class SteadyTurn:
    """The steady state of a constant bend (tractor cg on the lane centre)."""

    speed: float  #: [m/s]
    curvature: float  #: [1/m]
    lateral_acceleration: float  #: [m/s^2] U^2 kappa
    friction_use: float  #: [-] a_y / (mu g) of every axle (0 when mu is not given)
    articulation: float  #: [rad] psi_ss
    steer: float  #: [rad] road-wheel angle
    trailer_offset: float  #: [m] trailer-axle offset from the lane centre, + left
    feasible: bool  #: a steady state exists (friction use below 1)


def fiala_secant_factor(rho: float) -> float:
    """``C_sec / C`` of a Fiala tyre at friction use ``rho`` in [0, 1): ``rho / (3 z)``."""
    if not 0.0 <= rho < 1.0:
        raise ValueError(f"friction use {rho!r} must be in [0, 1)")
    return _secant_factor(rho)


@jitable
def _secant_factor(rho):  # pragma: no cover - also compiled by numba
    """:func:`fiala_secant_factor` for a checked ``rho`` (Python and compiled code)."""
    if rho < 1e-9:
        return 1.0
    z = 1.0 - (1.0 - rho) ** (1.0 / 3.0)
    return rho / (3.0 * z)


@jitable
def _trailer_offset(l_rear, l_rear_sq, l2, x, curvature):  # pragma: no cover - also compiled
    """Steady trailer-axle offset of the lane state ``x``: ``-l_rear e_psi - l2 psi - kappa
    l_rear^2 / 2`` (``l2 = e + h``).  ``l_rear_sq = l_rear**2`` comes from Python: Python's
    ``x**2`` is libm's ``pow(x, 2.0)``, which differs from the ``x * x`` numba compiles ``x**2``
    to in about one value in 1200 (``tests/physics/test_pcg.py``)."""
    return -l_rear * x[_EPSI] - l2 * x[_PSI] - 0.5 * curvature * l_rear_sq


def _scaled_stiffness(p: VehicleParams, f: float) -> VehicleParams:
    """``p.replace(C_f=p.C_f * f, C_r=p.C_r * f, C_t=p.C_t * f)`` for ``0 < f <= 1`` without
    the validation (a smaller non-negative stiffness stays in range): a quarter of the cost."""
    if not 0.0 < f <= 1.0:
        return p.replace(C_f=p.C_f * f, C_r=p.C_r * f, C_t=p.C_t * f)
    q = copy.copy(p)
    object.__setattr__(q, "C_f", p.C_f * f)
    object.__setattr__(q, "C_r", p.C_r * f)
    object.__setattr__(q, "C_t", p.C_t * f)
    return q


def _steady_state(q: VehicleParams, speed: float, curvature: float) -> np.ndarray:
    """The lane plant's steady state (``e_y = 0``): ``A x + B_delta delta + B_kappa kappa = 0``
    solved for the other six states and the steer command by least squares."""
    if HAVE_NUMBA:
        return _compiled_steady(coefficients(q), speed, curvature, _TAU, _RCOND)
    A, B = lane_model(q, speed, _TAU)
    # unknowns: x without ey (6) and delta_cmd; equations: xdot = 0 (7)
    n = A.shape[0]
    M = np.empty((n, n))
    M[:, : n - 1] = A[:, _NOT_EY]
    M[:, n - 1] = B[:, LaneInput.DELTA_CMD]
    sol = _lstsq(M, -B[:, LaneInput.KAPPA] * curvature)
    x = np.zeros(n)
    x[_NOT_EY] = sol[:-1]
    return x


#: numpy's default ``rcond`` of a 7 x 7 least-squares problem
_RCOND = float(np.finfo(float).eps) * 7


@jitable
def _steady_state_py(coef, U, curvature, tau, rcond):  # pragma: no cover - numba
    """:func:`_steady_state` compiled: every matrix entry by the expressions (and in the order)
    of :func:`~trailer_env.physics.linear.mass_matrix`, ``stiffness_matrix``, ``input_matrix``
    and ``lane_model``, then LAPACK's ``dgesv`` and ``dgelsd`` as numpy calls them (numba's
    LAPACK is scipy's; ``tests/physics/test_fast_linear.py`` checks the bits against numpy's)."""
    M = np.zeros((4, 4))
    fill_mass(M, coef)
    S = np.zeros((4, 4))
    fill_stiffness(S, coef, U)
    Bp = np.zeros((4, 1))
    cf = coef[4]
    Bp[0, 0], Bp[1, 0] = cf, coef[0] * cf
    A4 = np.linalg.solve(M, S)
    B4 = np.linalg.solve(M, Bp)
    # the columns of lane_model's A but e_y, then its steer-command column
    Mx = np.zeros((7, 7))
    Mx[0, 0] = U  # e_ydot = V1 + U e_psi
    Mx[0, 1] = 1.0
    Mx[1, 2] = 1.0  # e_psidot = r1 - U kappa
    Mx[2:6, 1:5] = A4
    Mx[2:6, 5] = B4[:, 0]
    Mx[6, 5] = -1.0 / tau
    Mx[6, 6] = 1.0 / tau
    bk = np.zeros(7)
    bk[1] = -U
    sol = np.linalg.lstsq(Mx, -bk * curvature, rcond)[0]
    x = np.zeros(7)
    x[1:] = sol[:-1]
    return x


_compiled_steady = lazy_njit(_steady_state_py)


@jitable
def articulation_coefficient(articulation, speed, curvature, l_eff):
    """``q`` of the linear model's steady articulation ``psi_ss = (-l_eff + q U^2) kappa`` from
    the ``articulation`` [rad] of one steady turn at ``speed`` [m/s] and ``curvature`` [1/m]
    (exactly quadratic in the speed: the slip angles grow with ``U^2 kappa``)."""
    return (articulation / curvature + l_eff) / (speed * speed)


@jitable
def steady_turn_compiled(coef, l_rear, l_rear_sq, speed, curvature, mu):  # pragma: no cover - numba
    """:func:`steady_turn` inside compiled code, for checked arguments: ``coef`` of
    :func:`~trailer_env.physics._linjit.coefficients`, ``l_rear = (d + e) + h``, ``l_rear_sq =
    l_rear**2`` computed in Python (:func:`_trailer_offset`), ``mu <= 0`` for linear tyres.
    Returns ``(feasible, articulation, trailer_offset)`` with the bits of :func:`steady_turn`
    (the same expressions in the same order)."""
    ay = speed * speed * curvature
    q = coef
    if mu > 0.0:
        rho = abs(ay) / (mu * G)
        if rho >= 1.0:
            return False, 0.0, 0.0
        f = _secant_factor(rho)
        q = coef.copy()
        q[4], q[5], q[6] = coef[4] * f, coef[5] * f, coef[6] * f
    x = _steady_state_py(q, speed, curvature, _TAU, _RCOND)
    return True, x[_PSI], _trailer_offset(l_rear, l_rear_sq, coef[3], x, curvature)


def steady_turn(p: VehicleParams, speed: float, curvature: float, mu: float | None = None) -> SteadyTurn:
    """Steady state of ``p`` at ``speed`` [m/s] on a bend of ``curvature`` [1/m].

    :param mu: road friction; ``None``: linear tyres (the thesis model); a number: Fiala tyres
        through their secant stiffness at the friction use of the bend (module docstring).
    """
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed {speed!r} m/s must be finite and > 0")
    if not math.isfinite(curvature):
        raise ValueError(f"curvature {curvature!r} 1/m must be finite")
    ay = speed * speed * curvature
    rho = 0.0
    q = p
    if mu is not None:
        if not (math.isfinite(mu) and mu > 0):
            raise ValueError(f"mu {mu!r} must be finite and > 0")
        rho = abs(ay) / (mu * G)
        if rho >= 1.0:
            inf = math.copysign(math.inf, curvature)
            return SteadyTurn(speed, curvature, ay, rho, -inf, inf, inf, False)
        f = fiala_secant_factor(rho)
        q = _scaled_stiffness(p, f)
    x = _steady_state(q, speed, curvature)
    l_rear = p.d + p.e + p.h
    offset = _trailer_offset(l_rear, l_rear**2, p.e + p.h, x, curvature)
    return SteadyTurn(
        speed, curvature, ay, rho, float(x[LaneState.PSI]), float(x[LaneState.DELTA]), float(offset), True
    )
