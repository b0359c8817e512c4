"""Trailer payload model: mass, fore-aft position and extent of the load -> trailer parameters.

The trailer is a tare body plus a payload block, both uniform rectangular slabs of the deck's
width ``W`` (thesis Ch. 4: 102 in); positions are measured rearward from the kingpin along the
deck of length ``L``:

* tare: mass ``TARE_MASS`` spread uniformly over ``[0, L]`` (cg at ``L/2``);
* payload: mass ``m_p`` spread uniformly over ``[front, front + length]``.

Then ``m2 = m_t + m_p``, the kingpin-to-cg distance ``e`` is the mass-weighted mean position,
``h = (e + h)_ref - e`` keeps the trailer wheelbase, and the yaw inertia adds each slab's own
``m (l^2 + W^2) / 12`` and its parallel-axis term.  For the full uniform load
(``m_p = m2_ref - TARE_MASS`` over the whole deck) this reproduces the thesis's trailer:
``m2 = 41846 kg``, ``e = L/2 = 8.075 m`` and ``I2 = m2 (L^2 + W^2)/12 = 932,937 kg m^2``
(the m-file's 932,923.79 to 1.5e-5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from trailer_env.physics.params import VehicleParams

#: [kg] tare of a 53 ft dry-van semitrailer (15,000 lb; typical range 13,500-16,000 lb)
TARE_MASS = 15000 * 0.45359237


@dataclass(frozen=True)
class Payload:
    """A payload block on the deck (distances rearward from the kingpin)."""

    mass: float  #: [kg]
    front: float  #: [m] front edge of the load
    length: float  #: [m] fore-aft extent of the load


def max_payload(full: VehicleParams) -> float:
    """Largest payload [kg]: the thesis's loaded trailer mass minus the tare."""
    return full.m2 - TARE_MASS


def full_uniform_payload(full: VehicleParams) -> Payload:
    """The thesis's case: the largest payload spread over the whole deck."""
    return Payload(max_payload(full), 0.0, full.trailer_length)


def trailer_with_payload(full: VehicleParams, load: Payload) -> VehicleParams:
    """Vehicle parameters with the trailer carrying ``load`` (validated; see module docstring).

    :param full: the fully loaded reference vehicle (``thesis-mack``): supplies the deck
        length, width, trailer wheelbase and the maximum mass.
    """
    L, W = full.trailer_length, full.trailer_width
    m_max = max_payload(full)
    if not (math.isfinite(load.mass) and 0.0 <= load.mass <= m_max * (1 + 1e-12)):
        raise ValueError(f"payload mass {load.mass!r} kg outside [0, {m_max:.1f}]")
    if not (math.isfinite(load.length) and 0.0 < load.length <= L * (1 + 1e-12)):
        raise ValueError(f"payload length {load.length!r} m outside (0, {L:g}]")
    if not (
        math.isfinite(load.front) and -1e-12 <= load.front and load.front + load.length <= L * (1 + 1e-12)
    ):
        raise ValueError(
            f"payload front {load.front!r} m with length {load.length:g} m must lie on the deck [0, {L:g}] m"
        )
    mt, mp = TARE_MASS, load.mass
    xt, xp = 0.5 * L, load.front + 0.5 * load.length
    m2 = mt + mp
    e = (mt * xt + mp * xp) / m2
    I2 = (
        mt * (L * L + W * W) / 12.0
        + mt * (xt - e) ** 2
        + mp * (load.length**2 + W * W) / 12.0
        + mp * (xp - e) ** 2
    )
    wheelbase = full.e + full.h
    return full.replace(m2=m2, I2=I2, e=e, h=wheelbase - e)
