"""Axle tyre models behind one interface, vectorised over numpy arrays.

Every model maps the slip state of one *axle* (all its tyres lumped, as in the thesis's
bicycle model) to the force in the axle's wheel frame:

    fx, fy = axle_force(model, vx, vy, fz, C, mu, brake)

``vx, vy``  wheel-centre velocity in the wheel frame [m/s] (``vx > 0`` rolling forward),
``fz``      vertical axle load [N],  ``C`` cornering stiffness [N/rad] (> 0),
``mu``      tyre-road friction coefficient [-],
``brake``   braking demand in ``[0, 1]``: the fraction of the available friction ``mu fz``
            asked for as a longitudinal (braking) force; ``brake >= 1`` locks the axle.

Lateral force of a free-rolling axle as a function of the slip angle ``alpha = atan(vy / vx)``:

* ``LINEAR`` (the thesis, Eq. 2.9-2.11): ``fy = -C alpha``; unbounded, ignores ``mu``.
* ``FIALA`` (brush model with parabolic pressure, Fiala 1954; Pacejka, *Tyre and Vehicle
  Dynamics*, 3rd ed. 2012, Sec. 3.2.2, Eq. 3.20): with ``s = tan(alpha)`` and
  ``z = C |s| / (3 mu fz)``, ``fy = -3 mu fz z (1 - z + z^2/3) sign(s)`` for ``z < 1`` and
  ``-mu fz sign(s)`` beyond (full sliding).  Initial slope ``C``, saturation ``mu fz``.
* ``MAGIC`` (simplified Magic Formula, Pacejka 2012 Sec. 4.3.2, Eq. 4.49):
  ``fy = -D sin(Cm atan(B alpha - E (B alpha - atan(B alpha))))`` with ``D = mu fz``,
  shape factor ``Cm = 1.3`` (the lateral value of Pacejka 2012 Sec. 4.3.2), curvature
  ``E = -0.5`` (a flat post-peak as truck tyres show) and ``B = C / (Cm D)`` so that the
  initial slope equals the axle's cornering stiffness by construction.  Representative
  coefficients, not a fit to one tyre.

Combined slip under braking (friction ellipse, e.g. Wong, *Theory of Ground Vehicles*, 4th ed.,
Sec. 1.4.4): the braking force is ``fx = -brake mu fz`` (opposing the rolling direction) and
the lateral force is computed with the reduced friction ``mu sqrt(1 - brake^2)``, so that
``(fx/(mu fz))^2 + (fy/(mu fz))^2 <= 1``.  A locked axle (``brake >= 1``) slides: the force
is ``-mu fz`` along the sliding velocity, ``(fx, fy) = -mu fz (vx, vy) / |v|``.  This is what
lets a locked drive axle jackknife a tractor and a locked trailer axle swing the trailer.
The linear model has no friction limit; braking with it applies ``fx`` and keeps ``fy`` linear.

All functions are pure and branch-free (``np.where``), valid for scalars and arrays.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from trailer_env.physics._jitable import jitable
from trailer_env.physics.mathfn import atan, select

MAGIC_SHAPE_C = 1.3  # [-] Pacejka 2012 Sec. 4.3.2, lateral shape factor
MAGIC_CURVATURE_E = -0.5  # [-] representative truck-tyre curvature (flat after the peak)
V_EPS = 0.1  # [m/s] velocity floor that keeps slip finite at stand-still / sideways sliding


class TyreModel(IntEnum):
    """Available axle tyre models."""

    LINEAR = 0
    FIALA = 1
    MAGIC = 2


_LINEAR, _FIALA, _MAGIC = 0, 1, 2  # plain ints for compiled code
TYRE_NAMES = {"linear": TyreModel.LINEAR, "fiala": TyreModel.FIALA, "magic": TyreModel.MAGIC}


def tyre_model(name: str | int | TyreModel) -> TyreModel:
    """Parse a tyre model name (``linear``, ``fiala``, ``magic``) or id."""
    if isinstance(name, str):
        try:
            return TYRE_NAMES[name.lower()]
        except KeyError:
            raise ValueError(f"unknown tyre model {name!r}; choose one of {sorted(TYRE_NAMES)}") from None
    return TyreModel(int(name))


@jitable
def fiala_lateral(tan_alpha, fz, C, mu):
    """Fiala brush-model lateral force [N] (see module docstring)."""
    fmax = mu * fz
    z = C * np.abs(tan_alpha) / np.maximum(3.0 * fmax, 1e-9)
    zc = np.minimum(z, 1.0)
    mag = 3.0 * fmax * zc * (1.0 - zc + zc * zc / 3.0)  # equals fmax at z >= 1
    return -np.sign(tan_alpha) * mag


@jitable
def magic_lateral(alpha, fz, C, mu):
    """Simplified Magic Formula lateral force [N] with initial slope ``C`` (module docstring)."""
    D = np.maximum(mu * fz, 1e-9)
    B = C / (MAGIC_SHAPE_C * D)
    Ba = B * alpha
    return -D * np.sin(MAGIC_SHAPE_C * atan(Ba - MAGIC_CURVATURE_E * (Ba - atan(Ba))))


@jitable
def linear_lateral(alpha, C):
    """Linear (thesis) lateral force [N]."""
    return -C * alpha


@jitable
def free_rolling_lateral(model: TyreModel, vx, vy, fz, C, mu):
    """Lateral force of a rolling axle for the given model, exact slip angle from ``(vx, vy)``."""
    vxa = np.maximum(np.abs(vx), V_EPS)
    tan_alpha = vy / vxa
    if model == _FIALA:
        return fiala_lateral(tan_alpha, fz, C, mu)
    if model == _MAGIC:
        return magic_lateral(atan(tan_alpha), fz, C, mu)
    return linear_lateral(atan(tan_alpha), C)  # _LINEAR


@jitable
def axle_force(model: TyreModel, vx, vy, fz, C, mu, brake):
    """Axle force ``(fx, fy)`` in the wheel frame [N] with braking and locking (module docstring)."""
    brake_c = np.minimum(np.maximum(brake, 0.0), 1.0)
    locked = brake_c >= 1.0
    fmax = mu * fz
    # rolling, possibly braked: friction ellipse shares mu fz between fx and fy
    mu_lat = mu * np.sqrt(np.maximum(1.0 - brake_c * brake_c, 0.0))
    fy_roll = free_rolling_lateral(model, vx, vy, fz, C, mu_lat)
    fx_roll = -brake_c * fmax * vx / np.maximum(np.abs(vx), V_EPS)  # continuous through vx = 0
    # locked: pure sliding friction opposite to the contact velocity
    speed = np.maximum(np.sqrt(vx * vx + vy * vy), V_EPS)
    fx = select(locked, -fmax * vx / speed, fx_roll)
    fy = select(locked, -fmax * vy / speed, fy_roll)
    return fx, fy


@jitable
def load_dependent_stiffness(C_ref, fz, fz_ref, p_ky2: float = 2.0):
    """Cornering stiffness at load ``fz`` given ``C_ref`` at ``fz_ref``.

    Magic Formula law ``C(Fz) = p_Ky1 Fz0 sin(2 atan(Fz / (p_Ky2 Fz0)))`` (Pacejka 2012,
    Eq. 4.E25, camber and pressure terms omitted), normalised so that ``C(fz_ref) = C_ref``;
    ``p_Ky2 = 2`` puts the stiffness peak at twice the reference load (degressive growth).
    """
    shape = np.sin(2.0 * np.arctan(fz / (p_ky2 * fz_ref)))
    return C_ref * shape / np.sin(2.0 * np.arctan(1.0 / p_ky2))
