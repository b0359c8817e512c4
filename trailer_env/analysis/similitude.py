"""Dimensionless groups of the linear model and the full-scale / 1:14-scale comparison.

Dividing the rows of thesis Eq. 2.16 by ``m U^2 / L`` (forces), ``m U^2`` (moments) and time by
``L / U`` leaves the linear model a function of the groups returned by
:func:`dimensionless_groups` only (``L = a + b``, the tractor wheelbase, ``m = m1 + m2``): the
length ratios, the mass ratio, the radii of gyration and, per axle, ``C_i L / (m U^2)``.  Two
vehicles with equal groups have the same eigenvalues in units of ``U / L`` and the same
trajectories in units of ``L``.

``C_i L / (m U^2) = (C_i / F_z,i) (F_z,i / (m g)) / Fr`` with the Froude number
``Fr = U^2 / (g L)``: at equal Froude number (speed scaled by ``sqrt(L_s / L_f)``) the stiffness
groups match when each axle's cornering coefficient ``C_i / F_z,i`` and load share match.  The
scale preset's stiffnesses are chosen so that ``C_i / F_z,i`` equal full scale
(:mod:`trailer_env.physics.presets`); its geometry and inertias are those measured (Appendix D), so the
length and inertia groups differ, and :func:`similitude_table` shows by how much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from trailer_env.physics.linear import critical_speed
from trailer_env.physics.params import G, VehicleParams


def _ratio(num: float, den: float) -> float:
    """``num / den``, NaN when ``den == 0`` (e.g. the car check's massless trailer)."""
    return num / den if den != 0.0 else float("nan")


def dimensionless_groups(p: VehicleParams, U: float) -> dict[str, float]:
    """Named dimensionless groups of ``p`` at forward speed ``U`` (insertion-ordered).

    Lengths over ``L = a + b``; ``m2/m1``; inertias as ``I1/(m1 L^2)`` and ``I2/(m2 (e+h)^2)``;
    per axle the cornering coefficient ``C/F_z`` (static loads of
    :attr:`VehicleParams.axle_loads`; per radian) and ``C L/(m U^2)``; the Froude number
    ``U^2/(g L)``.  Groups with a zero denominator are NaN.

    :param p: vehicle parameters
    :param U: forward speed [m/s], > 0
    """
    U = float(U)
    if not (math.isfinite(U) and U > 0):
        raise ValueError(f"forward speed U={U!r} m/s must be finite and > 0")
    L = p.tractor_wheelbase
    l2 = p.trailer_wheelbase
    m = p.total_mass
    fz_f, fz_r, fz_t = p.axle_loads
    groups = {
        "a/L": p.a / L,
        "b/L": p.b / L,
        "d/L": p.d / L,
        "e/L": p.e / L,
        "h/L": p.h / L,
        "(e+h)/L": l2 / L,
        "m2/m1": p.m2 / p.m1,
        "I1/(m1 L^2)": p.I1 / (p.m1 * L * L),
        "I2/(m2 (e+h)^2)": _ratio(p.I2, p.m2 * l2 * l2),
        "C_f/F_zf": _ratio(p.C_f, fz_f),
        "C_r/F_zr": _ratio(p.C_r, fz_r),
        "C_t/F_zt": _ratio(p.C_t, fz_t),
    }
    for axle, c in (("f", p.C_f), ("r", p.C_r), ("t", p.C_t)):
        groups[f"C_{axle} L/(m U^2)"] = c * L / (m * U * U)
    groups["U^2/(g L)"] = U * U / (G * L)
    return groups


def froude_speed(U_full: float, full: VehicleParams, scale: VehicleParams) -> float:
    """Speed of ``scale`` with the Froude number of ``full`` at ``U_full``: ``U sqrt(L_s/L_f)``.

    :param U_full: full-scale speed [m/s], > 0
    :param full: full-scale parameters
    :param scale: scale-model parameters
    """
    return float(U_full) * math.sqrt(scale.tractor_wheelbase / full.tractor_wheelbase)


@dataclass(frozen=True)
class SimilitudeTable:
    """Groups of two vehicles side by side."""

    full_name: str
    scale_name: str
    speed_full: float  #: [m/s]
    speed_scale: float  #: [m/s] Froude-scaled
    rows: tuple[tuple[str, float, float, float], ...]  #: (group, full, scale, scale/full)
    markdown: str  #: the rows as a Markdown table with a short header


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.4g}"


def similitude_table(full: VehicleParams, scale: VehicleParams, U_full: float) -> SimilitudeTable:
    """Compare ``full`` at ``U_full`` with ``scale`` at the Froude-scaled speed.

    Besides the groups of :func:`dimensionless_groups` the table has two model results: the
    critical speed as a Froude number ``U_c^2/(g L)`` and the critical speed ``U_c`` itself [m/s]
    (the latter is not dimensionless; its ratio should be ``sqrt(L_s/L_f)``).

    :param full: full-scale parameters (e.g. ``thesis-mack``)
    :param scale: scale-model parameters (e.g. ``thesis-scale-1-14``)
    :param U_full: full-scale speed [m/s], > 0
    """
    U_s = froude_speed(U_full, full, scale)
    gf, gs = dimensionless_groups(full, U_full), dimensionless_groups(scale, U_s)
    rows = [(k, gf[k], gs[k], _ratio(gs[k], gf[k])) for k in gf]
    cf, cs = critical_speed(full).speed, critical_speed(scale).speed
    nan = float("nan")
    fr_f = nan if cf is None else cf * cf / (G * full.tractor_wheelbase)
    fr_s = nan if cs is None else cs * cs / (G * scale.tractor_wheelbase)
    rows.append(("U_c^2/(g L) (critical speed)", fr_f, fr_s, _ratio(fr_s, fr_f)))
    cf, cs = (nan if c is None else c for c in (cf, cs))
    rows.append(("U_c [m/s] (not dimensionless)", cf, cs, _ratio(cs, cf)))
    lines = [
        f"Dimensionless groups: `{full.name}` at {U_full:g} m/s and `{scale.name}` at the "
        f"Froude-scaled {U_s:.4g} m/s (U_s = U_f sqrt(L_s/L_f), L = a + b = "
        f"{full.tractor_wheelbase:.4g} m / {scale.tractor_wheelbase:.4g} m).",
        "",
        f"| group | {full.name} | {scale.name} | scale/full |",
        "|---|---:|---:|---:|",
        *(f"| {k} | {_fmt(a)} | {_fmt(b)} | {_fmt(r)} |" for k, a, b, r in rows),
        "",
    ]
    return SimilitudeTable(full.name, scale.name, float(U_full), U_s, tuple(rows), "\n".join(lines))
