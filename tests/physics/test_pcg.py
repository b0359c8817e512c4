"""The compiled road generator gives numpy's bits: ``SeedSequence``, ``PCG64``, the draws, the road.

The oracle is numpy itself: ``np.random.PCG64(seed).state`` for the seeding, a numpy
``Generator`` for the draws (in random interleavings of ``random()`` and ``integers(0, 2)``,
whose 32-bit buffer is the easy thing to get wrong), and :func:`random_curvature` with
``np.random.default_rng(seed)`` for the road.  The steady turn compiled for the road's
feasibility check is compared with :func:`steady_turn` on random loads, speeds and bends.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from trailer_env.physics import _pcg, road, steady
from trailer_env.physics import truck as trk
from trailer_env.physics._linjit import coefficients

EDGE_SEEDS = [0, 1, 2, 2**32 - 1, 2**32, 2**32 + 1, 2**62, 2**63 - 2, 2**63 - 1, 2**64 - 1]


@numba.njit(cache=True)
def _state_of(seed):
    st = np.zeros(_pcg.STATE_WORDS, dtype=np.uint64)
    _pcg.seed_state(np.uint64(seed), st)
    return st


@numba.njit(cache=True)
def _draws(seed, pattern):
    st = np.zeros(_pcg.STATE_WORDS, dtype=np.uint64)
    _pcg.seed_state(np.uint64(seed), st)
    out = np.empty(pattern.size)
    for k in range(pattern.size):
        if pattern[k] == 0:
            out[k] = _pcg.next_double(st)
        elif pattern[k] == 1:
            out[k] = float(_pcg.integers01(st))
        else:
            out[k] = float(_pcg.next64(st))
    return out, st


_road = numba.njit(cache=True)(road._seeded_curvature_py)
_steady = numba.njit(cache=True)(steady.steady_turn_compiled)


def _seeds(n: int, seed: int = 5) -> list[int]:
    return EDGE_SEEDS + [int(s) for s in np.random.default_rng(seed).integers(2**63 - 1, size=n)]


def _as_state(st: np.ndarray) -> dict:
    return {
        "state": (int(st[0]) << 64) | int(st[1]),
        "inc": (int(st[2]) << 64) | int(st[3]),
        "has_uint32": int(st[4]),
        "uinteger": int(st[5]),
    }


def test_seeding_is_numpys():
    for s in _seeds(500):
        ref = np.random.PCG64(s).state
        assert _as_state(_state_of(np.uint64(s))) == {**ref["state"], "has_uint32": 0, "uinteger": 0}, s


def test_draws_and_state_after_are_numpys():
    pick = np.random.default_rng(11)
    for s in _seeds(300):
        pattern = pick.integers(0, 3, size=int(pick.integers(1, 80)))
        g = np.random.default_rng(s)
        raw = g.bit_generator.random_raw
        ref = [g.random() if k == 0 else float(g.integers(0, 2)) if k == 1 else float(raw()) for k in pattern]
        got, st = _draws(np.uint64(s), pattern)
        assert got.tolist() == ref, s
        bg = g.bit_generator.state
        assert _as_state(st) == {**bg["state"], "has_uint32": bg["has_uint32"], "uinteger": bg["uinteger"]}


@pytest.mark.parametrize("kappa_max", [0.0, 1e-4, 0.004, 0.02])
def test_compiled_road_is_random_curvature(kappa_max):
    for s in _seeds(150, seed=int(kappa_max * 1e6)):
        for length in (200.0, 1240.0):
            ref = road.random_curvature(np.random.default_rng(s), length, 2.0, kappa_max)
            got = _road(np.uint64(s), length, 2.0, kappa_max, 40.0, 250.0, 60.0, 300.0, 20.0, 60.0)
            assert got.shape == ref.shape
            assert np.array_equal(got, ref), (s, length)


def test_compiled_road_grows_past_its_knot_bound():
    """A segment range of zero length defeats the knot bound; the arrays grow, the road is numpy's."""
    for s in _seeds(20):
        unit = (0.0, 1.0)
        ref = road.random_curvature(np.random.default_rng(s), 300.0, 1.0, 0.01, unit, unit, unit)
        got = _road(np.uint64(s), 300.0, 1.0, 0.01, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0)
        assert np.array_equal(got, ref)


def test_compiled_steady_turn_is_steady_turn():
    truck = trk.US_5AXLE_53FT_VAN
    t = truck.trailer
    rng = np.random.default_rng(7)
    infeasible = 0
    for _ in range(300):
        mass = rng.uniform(0.0, t.max_payload)
        length = rng.uniform(0.5, 6.0)
        cg = rng.uniform(t.deck_front + 0.5 * length, t.deck_rear - 0.5 * length)
        p = trk.loaded_vehicle(truck, trk.Payload(mass, cg, length))
        speed, kappa = rng.uniform(3.0, 30.0), rng.uniform(-0.02, 0.02)
        mu = (None, rng.uniform(0.1, 1.0))[int(rng.integers(2))]
        ref = steady.steady_turn(p, speed, kappa, mu=mu)
        ok, psi, off = _compiled_turn(p, speed, kappa, mu)
        assert ok == ref.feasible
        if ok:
            assert (psi, off) == (ref.articulation, ref.trailer_offset)
        infeasible += not ok
    assert 0 < infeasible < 300  # both branches exercised


def _compiled_turn(p, speed, kappa, mu):
    l_rear = p.d + p.e + p.h
    return _steady(coefficients(p), l_rear, l_rear**2, speed, kappa, 0.0 if mu is None else mu)


def test_compiled_steady_turn_where_pow_is_not_a_product():
    """Python's ``x**2`` is libm's ``pow(x, 2.0)``, which is not ``x * x`` (what numba compiles
    ``x**2`` to) for about one value in 1200; the trailer-axle offset squares ``l_rear``.
    Vehicles whose ``l_rear`` is such a value give the Python offset bit for bit."""
    base = trk.loaded_vehicle(trk.US_5AXLE_53FT_VAN, trk.Payload(10000.0, 7.0, 3.0))
    rng = np.random.default_rng(4)
    found = 0
    while found < 20:
        p = base.replace(d=float(rng.uniform(0.2, 1.5)), e=float(rng.uniform(5.0, 8.0)))
        l_rear = p.d + p.e + p.h
        if l_rear**2 == l_rear * l_rear:
            continue
        found += 1
        for mu in (None, 0.6):
            ref = steady.steady_turn(p, 20.0, 0.004, mu=mu)
            ok, psi, off = _compiled_turn(p, 20.0, 0.004, mu)
            assert ok and (psi, off) == (ref.articulation, ref.trailer_offset)
