"""Roads: curvature on a uniform arc-length grid, random from a generator, and their geometry.

A road is a sequence of straights and constant-curvature arcs joined by clothoid transitions
(curvature linear in arc length), sampled every ``ds`` metres.  Curvature is positive for a
left-hand bend.
"""

from __future__ import annotations

import numpy as np

from trailer_env.physics import _pcg
from trailer_env.physics._jitable import jitable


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


@jitable
def _seeded_curvature_py(seed, length, ds, kappa_max, s_lo, s_hi, a_lo, a_hi, t_lo, t_hi):  # pragma: no cover
    """:func:`random_curvature` from ``np.random.default_rng(seed)`` in compiled code: the same
    draws (:mod:`trailer_env.physics._pcg`), the same sums in the same order, numba's
    ``np.interp`` (numpy's bits: ``tests/physics/test_pcg.py``)."""
    st = np.zeros(_pcg.STATE_WORDS, dtype=np.uint64)
    _pcg.seed_state(np.uint64(seed), st)
    n = int(np.ceil(length / ds)) + 2
    s_w, a_w, t_w = s_hi - s_lo, a_hi - a_lo, t_hi - t_lo
    # every bend adds at least s_lo + a_lo + 2 t_lo metres (four knots); the arrays grow if not
    per = s_lo + a_lo + 2.0 * t_lo
    cap = 2 + 4 * (min(int((length + ds) / per), 4096) + 2 if per > 0.0 else 16)
    ks_s, ks_k = np.zeros(cap), np.zeros(cap)
    ks_s[1] = 30.0
    m = 2
    s = 30.0
    while s < length + ds:
        if m + 4 > cap:  # more bends than the bound (a non-positive segment range)
            new_s, new_k = np.zeros(2 * cap), np.zeros(2 * cap)
            new_s[:m], new_k[:m] = ks_s[:m], ks_k[:m]
            ks_s, ks_k, cap = new_s, new_k, 2 * cap
        s += s_lo + s_w * _pcg.next_double(st)
        ks_s[m], ks_k[m] = s, 0.0
        if kappa_max <= 0:
            k = 0.0
        else:
            mag = 0.3 + (1.0 - 0.3) * _pcg.next_double(st)
            k = mag * kappa_max * (-1.0 if _pcg.integers01(st) == 0 else 1.0)
        s += t_lo + t_w * _pcg.next_double(st)
        ks_s[m + 1], ks_k[m + 1] = s, k
        s += a_lo + a_w * _pcg.next_double(st)
        ks_s[m + 2], ks_k[m + 2] = s, k
        s += t_lo + t_w * _pcg.next_double(st)
        ks_s[m + 3], ks_k[m + 3] = s, 0.0
        m += 4
    grid = np.arange(n) * ds
    return np.interp(grid, ks_s[:m], ks_k[:m])


def constant_curvature(length: float, ds: float, kappa: float, start: float = 0.0) -> np.ndarray:
    """A straight of ``start`` metres followed by a constant bend of curvature ``kappa``."""
    n = int(np.ceil(length / ds)) + 2
    grid = np.arange(n) * ds
    return np.where(grid < start, 0.0, kappa)


def single_sine_lane_change(length: float, ds: float, start: float, shift: float, span: float) -> np.ndarray:
    """A straight road whose lane centre moves sideways by ``shift`` [m] (+ left) over ``span``
    [m] from ``start`` [m], with the curvature of one sine period: at a constant speed ``U`` the
    lateral acceleration of a vehicle on it is one period of a sine (ISO 14791's single lane
    change) of peak ``2 pi shift U^2 / span^2``, and heading and lateral speed are zero again at
    the end.  The lateral position is ``shift / (2 pi) (2 pi x - sin 2 pi x)``, ``x = (s - start)
    / span``; its second derivative is the curvature ``2 pi shift / span^2 sin(2 pi x)``.  Sampled
    on a grid whose spacing does not divide ``span``, the sine leaves a small net heading (1.3e-4
    rad for 1.46 m over 61.1 m on a 2 m grid, 0.3 % of the peak heading): the lane then runs on
    at that angle, which the vehicle follows like any other lane."""
    n = int(np.ceil(length / ds)) + 2
    x = (np.arange(n) * ds - start) / span
    inside = (x >= 0.0) & (x <= 1.0)
    return np.where(inside, 2.0 * np.pi * shift / span**2 * np.sin(2.0 * np.pi * x), 0.0)


def centreline(kappa: np.ndarray, ds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global ``(x, y, heading)`` of the lane centre at the grid points (start at the origin, +x)."""
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
    mid = 0.5 * (heading[1:] + heading[:-1])
    x = np.concatenate([[0.0], np.cumsum(np.cos(mid) * ds)])
    y = np.concatenate([[0.0], np.cumsum(np.sin(mid) * ds)])
    return x, y, heading
