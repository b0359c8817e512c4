"""Roads: curvature on a uniform arc-length grid, random from a generator, and their geometry.

A road is a sequence of straights and constant-curvature arcs joined by clothoid transitions
(curvature linear in arc length), sampled every ``ds`` metres.  Curvature is positive for a
left-hand bend.
"""

from __future__ import annotations

import numpy as np


def random_curvature(
    rng: np.random.Generator,
    length: float,
    ds: float,
    kappa_max: float,
    straight: tuple[float, float] = (40.0, 250.0),
    arc: tuple[float, float] = (60.0, 300.0),
    transition: tuple[float, float] = (20.0, 60.0),
) -> np.ndarray:
    """Curvature samples ``kappa(k ds)`` [1/m], ``k = 0..n`` covering ``length`` metres.

    Alternates straight (length uniform in ``straight``) and bend (curvature magnitude uniform
    in ``[0.3, 1] kappa_max``, random side, arc length uniform in ``arc``), with linear
    transitions; the first 30 m are straight.  All draws come from ``rng``.
    """
    n = int(np.ceil(length / ds)) + 2
    knots_s, knots_k = [0.0, 30.0], [0.0, 0.0]
    # draws in the order and with the bits of ``rng.uniform(lo, hi)`` / ``rng.choice([-1, 1])``
    # (``lo + (hi - lo) * rng.random()`` and ``rng.integers(0, 2)`` are those very draws), cheaper
    rand, integers = rng.random, rng.integers
    s_lo, s_w = straight[0], straight[1] - straight[0]
    a_lo, a_w = arc[0], arc[1] - arc[0]
    t_lo, t_w = transition[0], transition[1] - transition[0]
    s = 30.0
    while s < length + ds:
        s += s_lo + s_w * rand()
        knots_s.append(s)
        knots_k.append(0.0)
        if kappa_max <= 0:
            k = 0.0
        else:
            mag = 0.3 + (1.0 - 0.3) * rand()
            k = mag * kappa_max * (-1.0, 1.0)[int(integers(0, 2))]
        s += t_lo + t_w * rand()
        knots_s.append(s)
        knots_k.append(k)
        s += a_lo + a_w * rand()
        knots_s.append(s)
        knots_k.append(k)
        s += t_lo + t_w * rand()
        knots_s.append(s)
        knots_k.append(0.0)
    grid = np.arange(n) * ds
    return np.interp(grid, knots_s, knots_k)


def constant_curvature(length: float, ds: float, kappa: float, start: float = 0.0) -> np.ndarray:
    """A straight of ``start`` metres followed by a constant bend of curvature ``kappa``."""
    n = int(np.ceil(length / ds)) + 2
    grid = np.arange(n) * ds
    return np.where(grid < start, 0.0, kappa)


def centreline(kappa: np.ndarray, ds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global ``(x, y, heading)`` of the lane centre at the grid points (start at the origin, +x)."""
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
    mid = 0.5 * (heading[1:] + heading[:-1])
    x = np.concatenate([[0.0], np.cumsum(np.cos(mid) * ds)])
    y = np.concatenate([[0.0], np.cumsum(np.sin(mid) * ds)])
    return x, y, heading
