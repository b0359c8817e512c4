"""Throughput and memory of the environments, against Gymnasium's classic-control baselines.

Prints a table and writes JSON (``--out``).  Every figure is the median of ``--repeats``
repetitions and is given as a ratio to a baseline measured in the same run:

* single-env ``env.step`` through ``gym.make`` of every registered id, with ``CartPole-v1`` and
  ``Pendulum-v1`` (target: nonlinear id >= 0.8 x CartPole-v1);
* the native batched vector env at N = 1, 64, 1024, 4096 (target: >= 1e6 env-steps/s for the
  nonlinear id at N = 4096; the linear id, stepped by an exact matrix exponential, ~10x that);
* the env's share of PPO training wall time in ``train.py``'s default configuration
  (target <= 5 %), timed inside the SB3 adapter;
* peak memory (tracemalloc) of the batched env at N = 4096, and the import time of the package.

Run: ``python benchmarks/throughput.py [--quick] [--out perf.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import tracemalloc

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import trailer_env

BASELINES = ("CartPole-v1", "Pendulum-v1")


def single_env_rate(env_id: str, steps: int) -> float:
    """env.step calls per second through gym.make, random actions drawn beforehand."""
    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(1000)]
    for k in range(200):  # warm-up (and compilation of the kernels)
        _, _, te, tr, _ = env.step(actions[k % 1000])
        if te or tr:
            env.reset()
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, te, tr, _ = env.step(actions[k % 1000])
        if te or tr:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def vector_rate(env_id: str, n: int, env_steps: int) -> float:
    """Env-steps per second of the native vector env with N sub-envs (random actions)."""
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (8, *venv.action_space.shape)).astype(np.float32)
    venv.step(acts[0])
    reps = max(3, env_steps // n)
    t0 = time.perf_counter()
    for k in range(reps):
        venv.step(acts[k % 8])
    return n * reps / (time.perf_counter() - t0)


STEADY = {
    "lane_limit": 5.0,
    "speed_range": (10.0, 12.0),
    "gust_probability": 0.0,
    "brake_probability": 0.0,
    "kappa_max": 0.0,
    "psi0_range": (0.0, 0.0),
}


def vector_step_rate(env_id: str, n: int, env_steps: int, **settings) -> float:
    """Env-steps per second of the vector env when no episode ends in the timing window.

    Settings in :data:`STEADY` keep every episode alive for the 300 steps measured, so this is
    the cost of a step alone (the random-action figure also pays for the resets).
    """
    steady = dict(STEADY)
    if env_id in trailer_env.V1_IDS:  # v1 draws brakes by class: switch the events off, keep the lane wide
        steady.update(speed_range=(15.0, 16.0), lock_probability=0.0, sway_speed_factor_range=(1.0, 1.0))
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **{**steady, **settings})
    venv.reset(seed=0)
    a = np.zeros(venv.action_space.shape, np.float32)
    venv.step(a)
    reps = min(250, max(3, env_steps // n))
    t0 = time.perf_counter()
    for _ in range(reps):
        venv.step(a)
    return n * reps / (time.perf_counter() - t0)


def rhs_cost_ns(evals: int = 2_000_000) -> float:
    """Nanoseconds per compiled right-hand-side evaluation of the nonlinear plant (Fiala tyres),
    one core; a control step at the default ``n_substeps = 5`` costs 21 of them."""
    import numba

    from trailer_env.envs.config import TrailerEnvConfig
    from trailer_env.envs.core import BatchCore
    from trailer_env.physics import sim

    core = BatchCore(TrailerEnvConfig(), 1, 300)
    core.rngs[0] = np.random.default_rng(0)
    core.reset_one(0)
    z = core.nl[0].copy()
    z[[sim.Z.V, sim.Z.R1, sim.Z.R2, sim.Z.DELTA, sim.Z.PSI]] = (0.3, 0.05, 0.04, 0.01, 0.02)
    u = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 1.0])
    rhs = sim.rhs_row

    @numba.njit
    def loop(z, u, p, k, n):
        out = np.empty(12)
        acc = 0.0
        for i in range(n):
            z[sim.Z.EPSI] = 1e-9 * i  # a new argument every call
            rhs(z, u, p, k, 2.0, 1, out)
            acc += out[7]
        return acc

    loop(z, u, core.P[0], core.K[0], 10)
    t0 = time.perf_counter()
    loop(z, u, core.P[0], core.K[0], evals)
    return (time.perf_counter() - t0) / evals * 1e9


def vector_peak_memory(env_id: str, n: int) -> float:
    """Peak traced memory [MiB] of creating, resetting and stepping the vector env."""
    tracemalloc.start()
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    a = np.zeros(venv.action_space.shape, np.float32)
    for _ in range(5):
        venv.step(a)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    del venv
    return peak / 2**20


def ppo_env_share(steps: int) -> dict[str, float]:
    """Share of wall time spent in the env during a default-configuration PPO run."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from agents import training
    from agents.sb3_vec import make_sb3_vec_env

    args = training.Args()
    torch.set_num_threads(1)
    venv = make_sb3_vec_env(
        args.env_id,
        num_envs=args.num_envs,
        trailer_offset_weight=args.trailer_offset_weight,
        **training.training_env_kwargs(args.env_kwargs),
    )
    spent = [0.0]
    inner = venv.step_wait

    def timed():
        t = time.perf_counter()
        out = inner()
        spent[0] += time.perf_counter() - t
        return out

    venv.step_wait = timed
    inner_env = venv
    base_time = [0.0]
    if args.residual != "none":
        from agents.residual import ResidualVecEnv, make_base

        base = make_base(args.residual, gym.make(args.env_id).unwrapped.config)
        predict = base.predict

        def timed_predict(obs, *a, **k):
            t = time.perf_counter()
            out = predict(obs, *a, **k)
            base_time[0] += time.perf_counter() - t
            return out

        base.predict = timed_predict
        inner_env = ResidualVecEnv(venv, base, args.residual_scale)
    env = VecNormalize(inner_env, gamma=args.gamma)
    model = training.make_model(args, env, seed=0, device="cpu")
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    return {
        "steps": model.num_timesteps,
        "wall_s": wall,
        "env_s": spent[0],
        "env_share": spent[0] / wall,
        "base_controller_s": base_time[0],
        "base_controller_share": base_time[0] / wall,
        "env_steps_per_s": model.num_timesteps / wall,
    }


def import_time() -> float:
    """Seconds to ``import trailer_env`` in a fresh interpreter (median of 3)."""
    code = "import time; t=time.perf_counter(); import trailer_env; print(time.perf_counter()-t)"
    vals = [
        float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
        for _ in range(3)
    ]
    return statistics.median(vals)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="fewer steps (a smoke run)")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)
    steps = 2000 if args.quick else 20000
    rep = 1 if args.quick else args.repeats
    res: dict = {"single": {}, "vector": {}, "vector_step_only": {}, "machine": {"cpus": os.cpu_count()}}
    for eid in BASELINES + trailer_env.ENV_IDS:
        res["single"][eid] = statistics.median(single_env_rate(eid, steps) for _ in range(rep))
    cart = res["single"]["CartPole-v1"]
    vector_ids = (*trailer_env.V0_IDS, trailer_env.V1_IDS[1])
    for eid in vector_ids:
        res["vector"][eid] = {}
        for n in (1, 64, 1024, 4096):
            res["vector"][eid][n] = statistics.median(
                vector_rate(eid, n, steps * (20 if n >= 1024 else 2)) for _ in range(rep)
            )
        res["vector_step_only"][eid] = {
            n: statistics.median(
                vector_step_rate(eid, n, steps * (20 if n >= 1024 else 2)) for _ in range(rep)
            )
            for n in (1, 64, 1024, 4096)
        }
    nl = trailer_env.V0_IDS[1]
    res["vector_step_only_nsub2"] = {
        4096: statistics.median(vector_step_rate(nl, 4096, steps * 20, n_substeps=2) for _ in range(rep))
    }
    res["rhs_ns"] = statistics.median(rhs_cost_ns(200_000 if args.quick else 2_000_000) for _ in range(rep))
    res["peak_memory_mib_4096"] = {eid: vector_peak_memory(eid, 4096) for eid in trailer_env.ENV_IDS}
    res["ppo"] = ppo_env_share(4096 if args.quick else 32768)
    res["import_s"] = import_time()
    print(f"{'single env (gym.make)':42s} {'steps/s':>12s} {'x CartPole':>10s}")
    for eid, v in res["single"].items():
        print(f"{eid:42s} {v:12.0f} {v / cart:10.2f}")
    print(
        f"\n{'vector env (env-steps/s)':42s} "
        + " ".join(f"{'N=' + str(n):>11s}" for n in (1, 64, 1024, 4096))
    )
    for eid, d in res["vector"].items():
        print(f"{eid:42s} " + " ".join(f"{d[n]:11.0f}" for n in (1, 64, 1024, 4096)))
    print("step only (no resets in the window):")
    for eid, d in res["vector_step_only"].items():
        print(f"{eid:42s} " + " ".join(f"{d[n]:11.0f}" for n in (1, 64, 1024, 4096)))
    lin = trailer_env.ENV_IDS[0]
    so = res["vector_step_only"]
    v1 = trailer_env.V1_IDS[1]
    print(
        f"v1 nonlinear N=4096: random actions {res['vector'][v1][4096]:.0f}, step only {so[v1][4096]:.0f} "
        f"env-steps/s (random / step only {res['vector'][v1][4096] / so[v1][4096]:.2f}; target 0.7); "
        f"single env {res['single'][v1] / cart:.2f} x CartPole-v1 (target 0.8)"
    )
    print(
        f"step only, linear / nonlinear at N=4096: {so[lin][4096] / so[nl][4096]:.1f}x; "
        f"nonlinear N=4096 / 1e6 target: {so[nl][4096] / 1e6:.2f} (random actions: "
        f"{res['vector'][nl][4096] / 1e6:.2f})"
    )
    ceiling = (os.cpu_count() or 1) / (21 * res["rhs_ns"] * 1e-9)
    print(
        f"nonlinear N=4096 step only with n_substeps=2 (h = 0.05 s): "
        f"{res['vector_step_only_nsub2'][4096]:.0f} env-steps/s"
    )
    print(
        f"one right-hand side: {res['rhs_ns']:.0f} ns; 21 per control step at n_substeps=5 -> "
        f"ceiling {ceiling:.0f} env-steps/s on {os.cpu_count()} cores (physics alone)"
    )
    print(
        "peak memory at N=4096 [MiB]: "
        + ", ".join(f"{k}: {v:.1f}" for k, v in res["peak_memory_mib_4096"].items())
    )
    p = res["ppo"]
    print(
        f"PPO default config: {p['env_steps_per_s']:.0f} env-steps/s, env share {100 * p['env_share']:.1f} % "
        f"(+ LQR base controller {100 * p['base_controller_share']:.1f} %) of {p['wall_s']:.1f} s"
    )
    print(f"import trailer_env: {res['import_s']:.2f} s")
    if args.out:
        tmp = args.out + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(res, fh, indent=2)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
