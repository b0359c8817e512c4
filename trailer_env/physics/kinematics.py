"""Global (earth-fixed) kinematics of the tractor-semitrailer, thesis Eq. 3.3-3.8.

The linear model (:mod:`trailer_env.physics.linear`) works in body axes; this module maps its outputs to
a global frame seen from above (thesis Ch. 3, Figs 3-2/3-3): ``X`` east/forward at ``t = 0``,
``Y`` to the left, headings counter-clockwise positive (ISO 8855, as :mod:`trailer_env.physics.params`).

Names: the thesis calls the tractor heading ``psi_1`` and the trailer heading ``psi_2``; here
they are ``theta1`` and ``theta2`` because ``psi`` is the articulation angle,

    theta1 = integral of r1 dt,        theta2 = theta1 + psi          (psi = theta2 - theta1)

All functions are pure and vectorised: they accept floats or equally shaped (broadcastable)
NumPy arrays and return new arrays (never writing into their inputs).  Positions are of the
tractor cg ``(X, Y)`` unless stated otherwise; distances come from :class:`VehicleParams`
(``a`` front axle ahead of the tractor cg, ``b`` drive axle and ``d`` fifth wheel behind it,
``e`` trailer cg behind the fifth wheel, ``h`` trailer axle behind the trailer cg).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from trailer_env.physics.params import VehicleParams

Point = tuple[np.ndarray, np.ndarray]  #: ``(X, Y)`` global coordinates [m]


def _offset(X: ArrayLike, Y: ArrayLike, heading: ArrayLike, distance: float) -> Point:
    """The point ``distance`` *behind* ``(X, Y)`` along ``heading`` (negative: ahead)."""
    th = np.asarray(heading, dtype=float)
    return (
        np.asarray(X, dtype=float) - distance * np.cos(th),
        np.asarray(Y, dtype=float) - distance * np.sin(th),
    )


def trailer_heading(theta1: ArrayLike, psi: ArrayLike) -> np.ndarray:
    """Trailer heading ``theta2 = theta1 + psi`` [rad] (definition of ``psi``, thesis Eq. 2.1).

    :param theta1: tractor heading [rad], counter-clockwise from the global X axis
    :param psi: articulation angle ``theta2 - theta1`` [rad]
    """
    return np.asarray(theta1, dtype=float) + np.asarray(psi, dtype=float)


def planar_velocity(U: ArrayLike, V1: ArrayLike, theta1: ArrayLike) -> Point:
    """Global velocity of the tractor cg ``(Xdot, Ydot)`` [m/s] (thesis Eq. 3.3/3.4).

    ``Xdot = U cos(theta1) - V1 sin(theta1)`` and ``Ydot = U sin(theta1) + V1 cos(theta1)``:
    the body-axis velocity ``(U, V1)`` rotated by the heading.  Integrating it from zero gives
    ``X_truck`` and ``Y_truck`` of Eq. 3.3/3.4.

    :param U: forward speed of the tractor cg in body axes [m/s]
    :param V1: lateral speed of the tractor cg in body axes [m/s], + left
    :param theta1: tractor heading [rad]
    """
    U = np.asarray(U, dtype=float)
    V1 = np.asarray(V1, dtype=float)
    c, s = np.cos(theta1), np.sin(theta1)
    x_dot = U * c - V1 * s  # Eq. 3.3 (integrand)
    y_dot = U * s + V1 * c  # Eq. 3.4 (integrand)
    return x_dot, y_dot


def hitch_position(X: ArrayLike, Y: ArrayLike, theta1: ArrayLike, p: VehicleParams) -> Point:
    """Fifth wheel ``(X_h, Y_h)`` [m], ``d`` behind the tractor cg (thesis Eq. 3.5/3.6).

    :param X: global X of the tractor cg [m]
    :param Y: global Y of the tractor cg [m]
    :param theta1: tractor heading [rad]
    :param p: vehicle parameters (uses ``d``)
    """
    return _offset(X, Y, theta1, p.d)  # X_h = X - d cos th1 (3.5), Y_h = Y - d sin th1 (3.6)


def trailer_position(
    X: ArrayLike, Y: ArrayLike, theta1: ArrayLike, psi: ArrayLike, p: VehicleParams
) -> Point:
    """Trailer cg ``(X_t, Y_t)`` [m], ``e`` behind the fifth wheel (thesis Eq. 3.7/3.8).

    :param X: global X of the tractor cg [m]
    :param Y: global Y of the tractor cg [m]
    :param theta1: tractor heading [rad]
    :param psi: articulation angle ``theta2 - theta1`` [rad]
    :param p: vehicle parameters (uses ``d`` and ``e``)
    """
    xh, yh = hitch_position(X, Y, theta1, p)
    return _offset(xh, yh, trailer_heading(theta1, psi), p.e)  # Eq. 3.7/3.8


def trailer_axle_position(
    X: ArrayLike, Y: ArrayLike, theta1: ArrayLike, psi: ArrayLike, p: VehicleParams
) -> Point:
    """Centre of the trailer axle [m], ``e + h`` behind the fifth wheel (Eq. 3.7/3.8 extended).

    :param X: global X of the tractor cg [m]
    :param Y: global Y of the tractor cg [m]
    :param theta1: tractor heading [rad]
    :param psi: articulation angle [rad]
    :param p: vehicle parameters (uses ``d``, ``e`` and ``h``)
    """
    xh, yh = hitch_position(X, Y, theta1, p)
    return _offset(xh, yh, trailer_heading(theta1, psi), p.e + p.h)


def front_axle_position(X: ArrayLike, Y: ArrayLike, theta1: ArrayLike, p: VehicleParams) -> Point:
    """Centre of the tractor's front (steered) axle [m], ``a`` ahead of the tractor cg.

    :param X: global X of the tractor cg [m]
    :param Y: global Y of the tractor cg [m]
    :param theta1: tractor heading [rad]
    :param p: vehicle parameters (uses ``a``)
    """
    return _offset(X, Y, theta1, -p.a)


def rear_axle_position(X: ArrayLike, Y: ArrayLike, theta1: ArrayLike, p: VehicleParams) -> Point:
    """Centre of the tractor's rear (drive) axle [m], ``b`` behind the tractor cg.

    :param X: global X of the tractor cg [m]
    :param Y: global Y of the tractor cg [m]
    :param theta1: tractor heading [rad]
    :param p: vehicle parameters (uses ``b``)
    """
    return _offset(X, Y, theta1, p.b)


def body_points(
    X: ArrayLike, Y: ArrayLike, theta1: ArrayLike, psi: ArrayLike, p: VehicleParams
) -> dict[str, Point]:
    """All characteristic points, front to rear, for drawing the combination.

    Keys: ``front_axle``, ``tractor_cg``, ``rear_axle``, ``hitch``, ``trailer_cg``,
    ``trailer_axle``; each value is an ``(X, Y)`` pair of arrays shaped like the inputs.

    :param X: global X of the tractor cg [m]
    :param Y: global Y of the tractor cg [m]
    :param theta1: tractor heading [rad]
    :param psi: articulation angle [rad]
    :param p: vehicle parameters
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    return {
        "front_axle": front_axle_position(X, Y, theta1, p),
        "tractor_cg": (X.copy(), Y.copy()),
        "rear_axle": rear_axle_position(X, Y, theta1, p),
        "hitch": hitch_position(X, Y, theta1, p),
        "trailer_cg": trailer_position(X, Y, theta1, psi, p),
        "trailer_axle": trailer_axle_position(X, Y, theta1, psi, p),
    }
