"""Can a compiled v1 reset keep every bit?  Checks, on this platform, that numba reproduces the
numpy calls a reset makes (the README's "Resets" cap; prints counts, asserts nothing).

* ``Generator.random()`` and ``Generator.integers(0, 2)`` inside numba against numpy's, from
  the same seed (the draws and the generator state after them);
* numba's ``np.linalg.solve`` (``dgesv``) and ``np.linalg.lstsq`` (``dgelsd``) on the reset's
  4 x 4 and 7 x 7 matrices against numpy's LAPACK;
* scipy's ``eigvals`` (``dgeev``, the LAPACK numba links to) against numpy's; numba's own
  ``eigvals`` refuses a real matrix with complex eigenvalues, so a compiled reset would call
  ``dgeev`` through ``scipy.linalg.cython_lapack``;
* the tyre-stiffness law (``sin``, ``arctan``) and ``np.interp`` compiled against numpy.

Run: ``python benchmarks/compiled_reset_bits.py [--loads N]`` (needs numba).
"""

from __future__ import annotations

import argparse
import os
import sys

import numba
import numpy as np
import scipy.linalg as sl

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from trailer_env.physics import linear
from trailer_env.physics import truck as trk


@numba.njit
def _draws(g, n):
    out = np.empty(n)
    for i in range(n):
        out[i] = g.random()
    return out


@numba.njit
def _coins(g, n):
    out = np.empty(n, np.int64)
    for i in range(n):
        out[i] = g.integers(0, 2)
    return out


@numba.njit
def _solve(a, b):
    return np.linalg.solve(a, b)


@numba.njit
def _lstsq(a, b, rcond):
    return np.linalg.lstsq(a, b, rcond)[0]


@numba.njit
def _stiffness(p1, fz0, p2, fz):
    out = np.empty(fz.size)
    for i in range(fz.size):
        out[i] = p1 * fz0 * np.sin(2.0 * np.arctan(max(fz[i], 0.0) / (p2 * fz0)))
    return out


@numba.njit
def _interp(x, xp, fp):
    return np.interp(x, xp, fp)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loads", type=int, default=300, help="random rear loads for the LAPACK checks")
    args = ap.parse_args(argv)
    n = 1000
    for name, fn, draw in (
        ("random()", _draws, lambda g: g.random()),
        ("integers(0, 2)", _coins, lambda g: g.integers(0, 2)),
    ):
        g1, g2 = np.random.default_rng(5), np.random.default_rng(5)
        same = int(np.sum(fn(g1, n) == np.array([draw(g2) for _ in range(n)])))
        state = g1.bit_generator.state == g2.bit_generator.state
        print(f"Generator.{name:15s} {same} of {n} draws equal, state after equal: {state}")
    rng = np.random.default_rng(0)
    t = trk.US_5AXLE_53FT_VAN.trailer
    counts = {"solve 4x4 (dgesv)": 0, "lstsq 7x7 (dgelsd)": 0, "scipy eigvals (dgeev)": 0}
    rcond = float(np.finfo(float).eps) * 7
    for _ in range(args.loads):
        p = trk.loaded_vehicle(trk.US_5AXLE_53FT_VAN, trk.Payload(rng.uniform(0, t.max_payload), 13.0, 3.0))
        M, S = linear.mass_matrix(p), linear.stiffness_matrix(p, rng.uniform(1.0, 40.0))
        counts["solve 4x4 (dgesv)"] += bool(np.array_equal(_solve(M, S), np.linalg.solve(M, S)))
        A4 = np.linalg.solve(M, S)
        e1, e2 = np.linalg.eigvals(A4).astype(complex), sl.eigvals(A4)
        counts["scipy eigvals (dgeev)"] += bool(np.array_equal(np.sort_complex(e1), np.sort_complex(e2)))
        A, B = linear.lane_model(p, rng.uniform(8.0, 30.0), 0.1)
        Mx, b = np.column_stack([A[:, 1:], B[:, 0]]), -B[:, 1] * 0.003
        counts["lstsq 7x7 (dgelsd)"] += bool(
            np.array_equal(_lstsq(Mx, b, rcond), np.linalg.lstsq(Mx, b, rcond=None)[0])
        )
    for k, v in counts.items():
        print(f"{k:26s} {v} of {args.loads} reset matrices equal to numpy's")
    tyre = trk.TRUCK_TYRE
    fz = rng.uniform(0.0, 60000.0, 20000)
    same = int(
        np.sum(_stiffness(tyre.p_ky1, tyre.fz0, tyre.p_ky2, fz) == np.array([tyre.stiffness(x) for x in fz]))
    )
    print(f"tyre stiffness (sin, arctan)  {same} of {fz.size} equal")
    xs, ks = np.sort(rng.uniform(0.0, 1000.0, 12)), rng.uniform(-0.01, 0.01, 12)
    grid = np.arange(619) * 2.0
    same_road = np.array_equal(_interp(grid, xs, ks), np.interp(grid, xs, ks))
    print(f"np.interp of a road           equal: {same_road}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
