"""Where the v1 env's time goes: the profile behind the missed speed targets.

Times the parts of the native vector env of ``TractorTrailerNonlinear-v1`` directly (wall
clock around each part, no profiler overhead), in one process:

* one ``step`` call at N = 64 (the PPO baseline's batch) and N = 4096, with random actions and
  with the neutral action, split into the compiled kernel, the sensor-noise draws, the infos
  and the resets of the episodes that ended (the rest: action checks and bookkeeping);
* one reset, split into its stages: the compiled reset's draws (generators, load, vehicle), the
  critical-speed search of rear loads (one compiled call: certified scan, Brent's method, the
  root), its finish (the road stage, the plant, the first observation) and the episode records
  built when the infos read them; for older checkouts the Python reset's stages (the compiled
  road stage, the steady-turn and road rows of the Python path, the loaded vehicle, the plant
  vector, the first observation);
* the single env's ``step`` through ``gym.make`` against CartPole-v1's, in the same run;
* the floor of a bit-exact reset: the numerical calls it makes, timed one by one, and the
  single env's kernel call alone; the batch step kernel alone at N = 64, serial and threaded,
  and the sensor noise of a step at N = 64 and 4096.

Run: ``python benchmarks/profile_env.py [--steps N] [--out profile.json]``;
``--resets-only`` prints :func:`reset_costs` alone, ``--batch-only`` :func:`batch_costs`
alone, ``--threads-only`` :func:`thread_scaling` alone (why the threaded reset gains little),
``--first-use`` :func:`first_use` alone (``NUMBA_CACHE_DIR=$(mktemp -d)``: the cold
compilation), ``--package=DIR`` times the ``trailer_env`` of another checkout (the README's
before/after figures: the previous release against this one).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict
from typing import Any

import gymnasium as gym
import numpy as np

# --package=DIR: time the trailer_env of another checkout (e.g. the previous release) instead
_PACKAGE = next((a.split("=", 1)[1] for a in sys.argv[1:] if a.startswith("--package=")), None)
sys.path.insert(0, _PACKAGE or os.path.join(os.path.dirname(__file__), ".."))
from _tasks import ids

import trailer_env
from trailer_env.envs import core as core_mod
from trailer_env.envs import episode as episode_mod
from trailer_env.envs import kernels
from trailer_env.physics import steady
from trailer_env.physics import truck as trk

V1 = ids(1, "nonlinear")[0]
SPENT: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)


def _timed(name: str, fn: Any) -> Any:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            SPENT[name] += time.perf_counter() - t
            CALLS[name] += 1

    return wrapper


def _best_us(fn: Any, calls: int, repeats: int = 5, warm: int = 1) -> float:
    """Microseconds per call of ``fn``: the best of ``repeats`` runs of ``calls`` calls, after
    ``warm`` untimed ones."""
    for _ in range(warm):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t) / calls)
    return 1e6 * min(times)


def _instrument() -> None:
    """Wrap every timed part (the env's modules look them up as attributes at call time)."""
    episode_mod.critical_speed = _timed(
        "reset: critical-speed search (rear loads)", episode_mod.critical_speed
    )
    steady.steady_turn = _timed("reset: steady-turn solves (Python)", steady.steady_turn)
    episode_mod.random_curvature = _timed("reset: random road (Python)", episode_mod.random_curvature)
    if hasattr(episode_mod, "_road_stage"):  # compiled: road, feasibility, reference turn
        episode_mod._road_stage = _timed(
            "reset: road stage (compiled, 2 steady turns)", episode_mod._road_stage
        )
    trk.loaded_vehicle = _timed("reset: loaded vehicle", trk.loaded_vehicle)
    # the Python reset's module (trailer_env.envs.reset; in older checkouts the core itself)
    python_reset = sys.modules.get("trailer_env.envs.reset", core_mod)
    python_reset.plant_vector = _timed("reset: plant vector", python_reset.plant_vector)
    kernels.observe = _timed("reset: first observation", kernels.observe)
    if hasattr(core_mod.BatchCore, "reset_many"):  # the vector env's resets: one call per step
        many = core_mod.BatchCore.reset_many

        def reset_many(self: Any, idx: Any) -> None:
            t = time.perf_counter()
            try:
                many(self, idx)
            finally:
                SPENT["reset (all)"] += time.perf_counter() - t
                CALLS["reset (all)"] += len(idx)

        core_mod.BatchCore.reset_many = reset_many
        reset_mod = sys.modules.get("trailer_env.envs.compiled.reset")
        kernels_mod = reset_mod
        if reset_mod is None:  # older checkouts: the record in _reset, the calls in _reset_kernels
            reset_mod = sys.modules["trailer_env.envs._reset"]
            kernels_mod = sys.modules.get("trailer_env.envs._reset_kernels", reset_mod)
        kernels_mod.draws = _timed("reset: compiled draws (generators, load, vehicle)", kernels_mod.draws)
        kernels_mod.finish = _timed(
            "reset: compiled finish (road stage, plant, first observation)", kernels_mod.finish
        )
        reset_mod.record = _timed("reset: records, built in the infos", reset_mod.record)
        reset_mod.columns = _timed("reset: records, built in the infos", reset_mod.columns)
    else:  # an older checkout: one reset_one per sub-env
        core_mod.BatchCore.reset_one = _timed("reset (all)", core_mod.BatchCore.reset_one)
    core_mod.BatchCore._draw_noise_all = _timed("step: sensor noise", core_mod.BatchCore._draw_noise_all)
    env_mod = sys.modules["trailer_env.envs.env"]
    env_mod.TractorTrailerVectorEnv._infos = _timed("step: infos", env_mod.TractorTrailerVectorEnv._infos)


def vector_profile(n: int, policy: str, steps: int) -> dict[str, Any]:
    """Per ``step`` call of the vector env at ``n``: milliseconds of each part."""
    venv = gym.make_vec(V1, num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    shape = venv.action_space.shape
    kern = venv.core._kern

    def timed_kernel(*a: Any) -> None:
        t = time.perf_counter()
        kern(*a)
        SPENT["step: compiled kernel"] += time.perf_counter() - t

    venv.core._kern = timed_kernel
    draw = (lambda: rng.uniform(-1, 1, shape)) if policy == "random" else (lambda: np.zeros(shape))
    acts = [draw().astype(np.float32) for _ in range(8)]
    for k in range(5):
        venv.step(acts[k % 8])
    SPENT.clear()
    CALLS.clear()
    ends = 0
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, term, trunc, _ = venv.step(acts[k % 8])
        ends += int(np.count_nonzero(term | trunc))
    wall = time.perf_counter() - t0
    parts = {k: 1e3 * v / steps for k, v in SPENT.items()}
    named = sum(v for k, v in parts.items() if k.startswith("step:")) + parts.get("reset (all)", 0.0)
    resets = CALLS.get("reset (all)", 0)
    per_reset = {k: 1e3 * v / max(resets, 1) for k, v in SPENT.items() if k.startswith("reset")}
    return {
        "num_envs": n,
        "policy": policy,
        "step_ms": 1e3 * wall / steps,
        "env_steps_per_s": n * steps / wall,
        "episodes_ended_per_step": ends / steps,
        "parts_ms_per_step": {**parts, "step: rest (checks, bookkeeping)": 1e3 * wall / steps - named},
        "resets": resets,
        "reset_ms": per_reset,
    }


def exact_floor() -> dict[str, float]:
    """Microseconds of the numerical calls a bit-exact reset makes, one by one (the compiled
    steady state twice, the certified critical-speed scan and about ten LAPACK eigenvalue
    problems for Brent's method on rear loads), the full LAPACK scan they replace, and the
    single env's compiled kernel call (N = 1), each timed alone."""
    from numpy.linalg import _umath_linalg as ufl

    from trailer_env.physics import _eigscan, _linjit, linear

    rng = np.random.default_rng(0)
    scan = rng.standard_normal((320, 4, 4))
    truck = trk.US_5AXLE_53FT_VAN
    rear = trk.loaded_vehicle(truck, trk.Payload(12000.0, 13.0, 3.0))
    speeds = np.linspace(0.5, 80.0, 320)
    coef = _linjit.coefficients(rear)
    a4 = linear.state_space(rear, 20.0)[0]
    env = gym.make(V1)
    env.reset(seed=0)
    core = env.unwrapped.core

    def us(fn: Any, n: int) -> float:
        fn()
        t = time.perf_counter()
        for _ in range(n):
            fn()
        return 1e6 * (time.perf_counter() - t) / n

    out = {
        "full LAPACK scan: eigvals of 320 4x4": us(lambda: np.linalg.eigvals(scan), 300),
        "one 4x4 eigenvalue problem (LAPACK gufunc)": us(lambda: ufl.eigvals(a4, signature="d->D"), 5000),
        "steady state, compiled (2 per reset)": us(
            lambda: steady._compiled_steady(coef, 20.0, 1e-3, steady._TAU, steady._RCOND), 5000
        ),
        "single env kernel call (N = 1)": us(lambda: core._kern(*core._args), 20000),
    }
    if _eigscan.available:
        k, _ = _eigscan.scan(coef, speeds, 1e-9)
        out[f"certified scan, rear load ({k} of 320 points)"] = us(
            lambda: _eigscan.scan(coef, speeds, 1e-9), 1000
        )
        if hasattr(_eigscan, "critical"):
            out["critical speed, compiled (scan, Brent, root)"] = us(
                lambda: _eigscan.critical(coef, speeds, 1e-9), 1000
            )
    return out


def batch_costs() -> dict[str, float]:
    """Microseconds, best of 5 runs: the vector env's step kernel alone at N = 64, serial and
    threaded, on the arrays of a batch after 30 random steps, and the sensor noise of one step
    (``BatchCore._draw_noise_all``) at N = 64 and 4096."""
    kerns = kernels._compiled()

    out = {}
    for n in (64, 4096):
        venv = gym.make_vec(V1, num_envs=n, vectorization_mode="vector_entry_point").unwrapped
        venv.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(30):
            venv.step(rng.uniform(-0.3, 0.3, venv.action_space.shape).astype(np.float32))
        core = venv.core
        if n == 64:
            for name in ("serial", "parallel"):
                out[f"step kernel alone, N = 64, {name}"] = _best_us(
                    lambda k=kerns[name], a=core._args: k(*a), 200
                )
        out[f"sensor noise of a step, N = {n}"] = _best_us(
            lambda c=core: c._draw_noise_all(None), 200 if n == 64 else 20
        )
        venv.close()
    return out


def reset_costs(repeats: int = 5, n: int = 400) -> dict[str, float]:
    """Microseconds, best of ``repeats`` runs of ``n`` calls: one v1 reset of the single env's
    core on the Python path (``BatchCore._reset_v1``) and compiled (``BatchCore.reset_many``,
    for one env and per env of a batch of 256, when the checkout has it), the critical speed of
    a rear load and the steady turn on a bend (with and without friction).  Only public calls
    of the package, so that ``--package=DIR`` times an older checkout the same way."""
    from trailer_env.physics import linear

    env = gym.make(V1)
    env.reset(seed=0)
    core = env.unwrapped.core
    rear = trk.loaded_vehicle(trk.US_5AXLE_53FT_VAN, trk.Payload(15000.0, 13.5, 3.0))

    def best(fn: Any, calls: int = n) -> float:
        return _best_us(fn, calls, repeats, warm=min(20, calls))

    out = {"one v1 reset (BatchCore._reset_v1)": best(lambda: core._reset_v1(0, {}))}
    if hasattr(core, "reset_many"):  # the compiled reset: one env, then per env of a batch of 256
        out["one v1 reset, compiled (reset_many)"] = best(lambda: core.reset_many(np.zeros(1, np.int64)))
        batch = gym.make_vec(V1, num_envs=256, vectorization_mode="vector_entry_point").unwrapped.core
        batch.rngs = [np.random.default_rng(s) for s in range(256)]
        all_envs = np.arange(256)
        out["v1 reset, compiled, per env of 256"] = best(lambda: batch.reset_many(all_envs), 8) / 256
    return {
        **out,
        "critical speed of a rear load (to 28.6 m/s)": best(
            lambda: linear.critical_speed(rear, u_max=30 / 1.05)
        ),
        "steady turn, mu 0.5": best(lambda: steady.steady_turn(rear, 20.0, 0.003, mu=0.5)),
        "steady turn, linear tyres": best(lambda: steady.steady_turn(rear, 20.0, 0.001)),
    }


def thread_scaling(repeats: int = 5) -> dict[str, tuple[float, float]]:
    """Microseconds per row (best of ``repeats``) on one numba thread and on two, part by part:
    the step kernel at N = 4096 (arithmetic on independent rows, no LAPACK), the compiled reset
    of 256 sub-envs (serial, then threaded), and the two LAPACK calls of its steady turns, each
    alone in a parallel loop over 4000 rows of its own: numba's ``np.linalg.lstsq`` of a 7 x 7
    system (``dgelsd``, most of a reset's time) and ``np.linalg.solve`` of a 4 x 4 (``dgesv``)."""
    import numba

    @numba.njit(parallel=True)
    def lstsq_rows(m: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
        for i in numba.prange(m.shape[0]):
            out[i] = np.linalg.lstsq(m[i], b, 1e-15)[0][0]

    @numba.njit(parallel=True)
    def solve_rows(m: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
        for i in numba.prange(m.shape[0]):
            out[i] = np.linalg.solve(m[i][:4, :4], b[:4])[0]

    def best(fn: Any, rows: int, calls: int) -> float:
        return _best_us(fn, calls, repeats) / rows

    rng = np.random.default_rng(0)
    m = rng.standard_normal((4000, 7, 7)) + 4.0 * np.eye(7)
    b, out = rng.standard_normal(7), np.zeros(4000)
    res: dict[str, tuple[float, float]] = {}
    kerns = kernels._compiled()
    venv = gym.make_vec(V1, num_envs=4096, vectorization_mode="vector_entry_point").unwrapped
    venv.reset(seed=0)
    a = venv.core._args
    res["step kernel, N = 4096"] = (
        best(lambda: kerns["serial"](*a), 4096, 5),
        best(lambda: kerns["parallel"](*a), 4096, 5),
    )
    batch = gym.make_vec(V1, num_envs=256, vectorization_mode="vector_entry_point").unwrapped.core
    if hasattr(batch, "_threaded_reset"):
        all_envs = np.arange(256)
        times = []
        for threaded in (False, True):
            batch._threaded_reset = threaded
            times.append(best(lambda: batch.reset_many(all_envs), 256, 8))
        res["compiled reset, 256 sub-envs"] = (times[0], times[1])
    for name, fn in (("lstsq 7 x 7 (dgelsd)", lstsq_rows), ("solve 4 x 4 (dgesv)", solve_rows)):
        times = []
        for threads in (1, 2):
            numba.set_num_threads(threads)
            times.append(best(lambda f=fn: f(m, b, out), 4000, 5))
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        res[name] = (times[0], times[1])
    return res


def first_use() -> dict[str, float]:
    """Seconds of the first reset and step of a v1 vector env at N = 64, then at N = 600 (the
    threaded variants) in the same process: numba's compilation when its cache is empty (run
    with ``NUMBA_CACHE_DIR`` set to an empty directory), its cache loads otherwise."""
    out = {}
    for n in (64, 600):
        t = time.perf_counter()
        venv = gym.make_vec(V1, num_envs=n, vectorization_mode="vector_entry_point")
        venv.reset(seed=0)
        venv.step(np.zeros(venv.action_space.shape, np.float32))
        out[f"first reset and step, N = {n}"] = time.perf_counter() - t
        venv.close()
    return out


def single_vs_cartpole(steps: int) -> dict[str, float]:
    sys.path.insert(0, os.path.dirname(__file__))
    from throughput import single_env_rate

    return {"CartPole-v1": single_env_rate("CartPole-v1", steps), V1: single_env_rate(V1, steps)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200, help="step calls per vector configuration")
    ap.add_argument("--out", default=None)
    ap.add_argument("--resets-only", action="store_true", help="print reset_costs() and stop")
    ap.add_argument("--batch-only", action="store_true", help="print batch_costs() and stop")
    ap.add_argument("--first-use", action="store_true", help="print first_use() and stop")
    ap.add_argument("--threads-only", action="store_true", help="print thread_scaling() and stop")
    ap.add_argument("--package", default=None, help="DIR: profile the trailer_env of that checkout")
    args = ap.parse_args(argv)
    print(f"trailer_env from {os.path.dirname(os.path.dirname(trailer_env.__file__))}")
    if args.first_use:
        for k, v in first_use().items():
            print(f"{k:42s} {v:9.1f} s")
        return 0
    if args.threads_only:
        for k, (one, two) in thread_scaling().items():
            print(f"{k:34s} {one:8.2f} us per row on 1 thread, {two:8.2f} on 2: {one / two:4.2f} x")
        return 0
    if args.batch_only:
        for k, v in batch_costs().items():
            print(f"{k:42s} {v:9.1f} us (best of 5)")
        return 0
    resets = reset_costs()
    for k, v in resets.items():
        print(f"{k:42s} {v:9.1f} us (best of 5 x 400)")
    if args.resets_only:
        return 0
    single = single_vs_cartpole(20000)
    floor = {**exact_floor(), **batch_costs()}
    _instrument()
    runs = [vector_profile(n, pol, args.steps if n <= 64 else max(20, args.steps // 8))
            for n in (64, 4096) for pol in ("random", "neutral")]  # fmt: skip
    print(f"single env step: {single[V1]:.0f} steps/s, CartPole-v1 {single['CartPole-v1']:.0f} "
          f"({single[V1] / single['CartPole-v1']:.2f} x)")  # fmt: skip
    for k, v in floor.items():
        print(f"{k:42s} {v:9.1f} us")
    for r in runs:
        print(f"\nvector env N={r['num_envs']}, {r['policy']} actions: {r['step_ms']:.2f} ms per step call, "
              f"{r['env_steps_per_s']:.0f} env-steps/s, "
              f"{r['episodes_ended_per_step']:.1f} episodes end per step")  # fmt: skip
        for k, v in sorted(r["parts_ms_per_step"].items(), key=lambda kv: -kv[1]):
            if k.startswith("step") or k == "reset (all)":
                print(f"  {k:42s} {v:8.3f} ms  {100 * v / r['step_ms']:5.1f} %")
        if r["resets"]:
            total = r["reset_ms"]["reset (all)"]
            print(f"  one reset: {total:.3f} ms ({r['resets']} resets)")
            for k, v in sorted(r["reset_ms"].items(), key=lambda kv: -kv[1]):
                if k != "reset (all)":
                    print(f"    {k[7:]:40s} {v:8.3f} ms  {100 * v / total:5.1f} %")
    if args.out:
        tmp = args.out + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(
                {"single": single, "resets_us": resets, "floor_us": floor, "vector": runs}, fh, indent=2
            )
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
