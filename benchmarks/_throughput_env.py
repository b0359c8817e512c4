"""The measurements of :mod:`throughput` that time the environments and the machine: the single
env's and the native vector env's rates (with random actions, and with settings under which no
episode ends), one compiled right-hand side of the plant, the vector env's peak memory, the
integrator of the v1 id, the import time of the package and the machine's effective cores.

Every measurement of the v1 nonlinear id notes which reset its env ran (the core's
``_compiled_reset``: the compiled reset, or the Python path it falls back to), so that a figure
is never read as the compiled reset's when it is not; :func:`take_reset_paths` hands them over.

Import this after the script has put the measured checkout on ``sys.path`` (``--package=DIR``).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
import tracemalloc
from typing import Any

import gymnasium as gym
import numpy as np
from _tasks import ids, task_version

#: the id every target is stated for (at its defaults)
TARGET_ID = ids(1, "nonlinear")[0]

#: the reset paths of the envs of :data:`TARGET_ID` built since the last :func:`take_reset_paths`
_RESET_PATHS: set[str] = set()


def reset_path(env: Any) -> str:
    """The reset an env's core runs: ``"compiled"`` (``core._compiled_reset`` is true),
    ``"python"``, or ``"unknown"`` for a checkout (``--package``) whose core has no such flag."""
    core = getattr(getattr(env, "unwrapped", env), "core", None)
    flag = getattr(core, "_compiled_reset", None)
    return "unknown" if flag is None else "compiled" if flag else "python"


def note_reset_path(env_id: str, env: Any) -> None:
    """Note the reset path of ``env`` if it is of :data:`TARGET_ID`, the v1 nonlinear id."""
    if env_id == TARGET_ID:
        _RESET_PATHS.add(reset_path(env))


def take_reset_paths() -> frozenset[str]:
    """The reset paths noted since the last call (empty: no env of the v1 nonlinear id), and
    forget them."""
    paths = frozenset(_RESET_PATHS)
    _RESET_PATHS.clear()
    return paths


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
    note_reset_path(env_id, env)
    env.close()
    return rate


def vector_rate(env_id: str, n: int, env_steps: int) -> float:
    """Env-steps per second of the native vector env with N sub-envs (random actions)."""
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    note_reset_path(env_id, venv)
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
#: per task version, on top of :data:`STEADY` (v1 draws brakes by class: no events, a wide lane;
#: v2 draws only its "cruise" scenario: no hazard, no gust)
STEADY_BY_VERSION: dict[int, dict[str, Any]] = {
    1: {"speed_range": (15.0, 16.0), "lock_probability": 0.0, "sway_speed_factor_range": (1.0, 1.0)},
    2: {"scenario_probs": (1.0,) + (0.0,) * 9},
}


def vector_step_rate(env_id: str, n: int, env_steps: int, **settings) -> float:
    """Env-steps per second of the vector env when no episode ends in the timing window.

    Settings in :data:`STEADY` keep every episode alive for the 300 steps measured, so this is
    the cost of a step alone (the random-action figure also pays for the resets).
    """
    steady = {**STEADY, **STEADY_BY_VERSION.get(task_version(env_id), {})}
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **{**steady, **settings})
    venv.reset(seed=0)
    note_reset_path(env_id, venv)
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
    core.rngs = (np.random.default_rng(0),)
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
    note_reset_path(env_id, venv)
    del venv
    return peak / 2**20


#: the CPU-bound loop of :func:`parallel_capacity`: pins itself to core argv[2] where the
#: platform allows, waits for a start time (argv[1]) so that the processes of one round run
#: side by side, then prints its own loop's seconds
_CAPACITY_LOOP = """
import os, sys, time
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {int(sys.argv[2])})
while time.time() < float(sys.argv[1]):
    pass
t = time.perf_counter()
acc = 0
for i in range(4_000_000):
    acc += i * i
print(time.perf_counter() - t)
"""


def parallel_capacity(repeats: int = 3) -> dict[str, float]:
    """How many cores' worth of work the machine gives a run: the same CPU-bound Python loop
    timed in one process alone, then in one process per core at once (each pinned to its core
    where the platform allows).  ``effective_cores = cpus * alone / together``: ``cpus`` on a
    machine whose cores are its own, less where they share a physical core (SMT siblings of a
    virtual machine) or are busy with other work.  Best of ``repeats`` rounds each."""
    # the cores this process may run on (where the platform says), else all of them
    cores = (
        sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else range(os.cpu_count() or 1)
    )
    cpus = len(cores)

    def round_(k: int) -> float:
        start = time.time() + 0.5  # after every process of the round has started
        cmd = [sys.executable, "-c", _CAPACITY_LOOP, repr(start)]
        procs = [subprocess.Popen([*cmd, str(c)], stdout=subprocess.PIPE, text=True) for c in cores[:k]]
        return max(float(proc.communicate()[0]) for proc in procs)

    alone = min(round_(1) for _ in range(repeats))
    together = min(round_(cpus) for _ in range(repeats))
    return {
        "cpus": cpus,
        "alone_s": alone,
        "together_s": together,
        "effective_cores": cpus * alone / together,
    }


def integrator(env_id: str = TARGET_ID) -> dict[str, float]:
    """The nonlinear plant's integration step of ``env_id`` at its defaults (RK4 sub-steps)."""
    env = gym.make(env_id)
    cfg = env.unwrapped.config
    env.close()
    return {"dt": cfg.dt, "n_substeps": cfg.n_substeps, "h": cfg.dt / cfg.n_substeps}


def import_time() -> float:
    """Seconds to ``import trailer_env`` in a fresh interpreter (median of 3)."""
    code = "import time; t=time.perf_counter(); import trailer_env; print(time.perf_counter()-t)"
    vals = [
        float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
        for _ in range(3)
    ]
    return statistics.median(vals)
