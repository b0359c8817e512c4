"""Throughput and memory of the environments, against Gymnasium's classic-control baselines.

Prints a table and writes JSON (``--out``).  Every figure is the median of ``--repeats``
repetitions and, where a peer exists, is given as a ratio to it measured in the same run:

* single-env ``env.step`` through ``gym.make`` of every registered id, with ``CartPole-v1`` and
  ``Pendulum-v1``;
* the native batched vector env at N = 1, 64, 1024, 4096, with random actions (resets included)
  and step only (settings that keep every episode alive in the timing window); the nonlinear
  v0 id also with ``n_substeps=2``; the cost of one compiled right-hand side of the plant;
* the integrator of the v1 nonlinear id (``dt``, ``n_substeps``, ``h = dt / n_substeps``; its
  accuracy: the table of section 8 of ``docs/nonlinear.md``);
* PPO in ``train.py``'s default configuration (``agents.training.args.Args()``) for ``--ppo-steps``
  env steps: env-steps/s and the share of wall time in the env and in a base controller,
  timed inside the SB3 adapter; and the training throughput of the shipped v1 model, from its
  ``agents/models/ppo_v1_nonlinear.eval.json`` (a full run; a short run sees only the untrained
  policy's short episodes, i.e. many resets);
* CPU seconds (``time.process_time``) per episode of the oracle (``agents.controllers.oracle``, default
  horizon 25 and 96 samples) on one core, on the first test seeds (20_000_000 + k);
* peak memory (tracemalloc) of the batched env at N = 4096, and the import time of the package;
* the machine's effective cores (:func:`parallel_capacity`): a CPU-bound loop in one process per
  core at once against one alone, since every "2 cores" target assumes two cores' worth of work.

It ends with the targets, all for ``trailer_env/TractorTrailerNonlinear-v1`` at its defaults
(also stored as ``targets`` in the JSON, with the platform, the integrator and the date):

1. single env ``step`` >= 0.8 x CartPole-v1;
2. vector env, N = 4096, random actions >= 1e6 env-steps/s (on 2 cores);
3. random actions >= 0.7 x step only at N = 4096 (resets compiled or batched);
4. PPO with the ``train.py`` defaults >= 30k env-steps/s, env plus base controller <= 5 % of the
   wall time;
5. the oracle <= 3 s of CPU per episode on one core.

Run: ``python benchmarks/throughput.py [--quick] [--ppo-steps N] [--oracle-episodes N] [--out perf.json]``;
``--ppo-only`` prints the PPO figures alone, ``--capacity-only`` the effective cores,
``--vector-only`` the v1 vector env's rates at N = 64 and 4096 (random actions and step only),
``--package=DIR`` measures the ``trailer_env`` and ``agents`` of another checkout (the README's
before/after rows: the previous release against this one, alternately).

This script holds the command line; the measurements are in ``_throughput_env.py`` (envs and
machine) and ``_throughput_agents.py`` (PPO, the shipped run, the oracle), the targets and the
table in ``_throughput_report.py``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import sys

# --package=DIR: the trailer_env and agents of another checkout (e.g. the previous release)
_PACKAGE = next((a.split("=", 1)[1] for a in sys.argv[1:] if a.startswith("--package=")), None)
sys.path.insert(0, _PACKAGE or os.path.join(os.path.dirname(__file__), ".."))
from _tasks import ids
from _throughput_agents import oracle_cpu_per_episode, ppo_env_share, shipped_run
from _throughput_env import (
    TARGET_ID,
    import_time,
    integrator,
    parallel_capacity,
    rhs_cost_ns,
    single_env_rate,
    take_reset_paths,
    vector_peak_memory,
    vector_rate,
    vector_step_rate,
)
from _throughput_report import (
    _fmt,
    _print_capacity,
    _print_ppo,
    _reset_note,
    _reset_suffix,
    speed_table,
    targets,
)

import trailer_env

BASELINES = ("CartPole-v1", "Pendulum-v1")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="fewer steps (a smoke run)")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    ap.add_argument(
        "--ppo-steps",
        type=int,
        default=None,
        help="env steps of the PPO run (default 163840 = 10 rollouts of 64 x 256; 16384 with --quick)",
    )
    ap.add_argument(
        "--oracle-episodes",
        type=int,
        default=None,
        help="oracle episodes (full 300-step episodes at the default settings; default 3, 1 with --quick)",
    )
    ap.add_argument(
        "--table", metavar="JSON", default=None, help="print the README table of a stored run and exit"
    )
    ap.add_argument("--ppo-only", action="store_true", help="print the PPO figures alone and exit")
    ap.add_argument(
        "--v2-ratio",
        action="store_true",
        help="the v2 plant's batched step cost against v1's at N = 4096 (back-to-back pairs)",
    )
    ap.add_argument(
        "--vector-only",
        action="store_true",
        help="print the v1 nonlinear vector env's random-action and step-only rates (N = 64, 4096), exit",
    )
    ap.add_argument(
        "--capacity-only",
        action="store_true",
        help="print the machine's effective cores (one busy process per core against one alone), exit",
    )
    ap.add_argument(
        "--package", default=None, help="DIR: measure the trailer_env and agents of that checkout"
    )
    args = ap.parse_args(argv)
    if args.table:
        with open(args.table) as fh:
            print(speed_table(json.load(fh)))
        return 0
    steps = 2000 if args.quick else 20000
    rep = 1 if args.quick else args.repeats
    ppo_steps = args.ppo_steps if args.ppo_steps is not None else (16384 if args.quick else 163840)
    oracle_episodes = args.oracle_episodes if args.oracle_episodes is not None else (1 if args.quick else 3)
    # torch before the first threaded kernel, as in train.py (agents.training imports it):
    # loaded after numba's OpenMP threads have started, torch would use numba's libgomp instead
    # of its own, where its two-thread PPO updates run slower than one thread (docs/env.md)
    import torch  # noqa: F401

    if args.capacity_only:
        _print_capacity(parallel_capacity())
        return 0
    if args.ppo_only:
        print(f"trailer_env from {os.path.dirname(os.path.dirname(trailer_env.__file__))}")
        ppo = ppo_env_share(ppo_steps)
        _print_ppo(ppo, take_reset_paths())
        return 0
    if args.v2_ratio:
        v1, v2 = TARGET_ID, ids(2, "nonlinear")[0]
        pairs, pair_resets = [], []
        for _ in range(rep):
            pairs.append((vector_step_rate(v1, 4096, steps * 20), vector_step_rate(v2, 4096, steps * 20)))
            pair_resets.append(take_reset_paths())
        for (a, b), reset in zip(pairs, pair_resets, strict=True):
            print(
                f"N=4096 step only: v1 {a:.0f}, v2 {b:.0f} env-steps/s, v2 / v1 cost {a / b:.2f}"
                + _reset_suffix(reset, "v1 reset")
            )
        ratio = statistics.median(a / b for a, b in pairs)
        print(f"median v2 / v1 cost of a batched step at N = 4096: {ratio:.2f}")
        return 0
    if args.vector_only:
        print(f"trailer_env from {os.path.dirname(os.path.dirname(trailer_env.__file__))}")
        v1 = TARGET_ID
        for n in (64, 4096):
            budget = steps * (20 if n >= 1024 else 2)
            rand = statistics.median(vector_rate(v1, n, budget) for _ in range(rep))
            only = statistics.median(vector_step_rate(v1, n, budget) for _ in range(rep))
            reset = _reset_suffix(take_reset_paths())
            print(f"v1 nonlinear N={n}: random actions {rand:.0f}, step only {only:.0f} env-steps/s "
                  f"(random / step only {rand / only:.2f}), median of {rep}{reset}")  # fmt: skip
        return 0
    from trailer_env._platform import numerics_platform

    res: dict = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "platform": numerics_platform(),
        "machine": {"cpus": os.cpu_count(), "capacity": parallel_capacity()},
        "quick": bool(args.quick),
        "repeats": rep,
        "integrator": integrator(),
        "single": {},
        "vector": {},
        "vector_step_only": {},
    }
    #: the reset paths of each figure's v1 nonlinear measurements (printed, not stored)
    resets: dict[object, frozenset[str]] = {}
    for eid in BASELINES + trailer_env.ENV_IDS:
        res["single"][eid] = statistics.median(single_env_rate(eid, steps) for _ in range(rep))
        resets["single", eid] = take_reset_paths()
    cart = res["single"]["CartPole-v1"]
    # the target ratio from back-to-back pairs: the machine's speed drifts between the blocks above
    pairs = [(single_env_rate("CartPole-v1", steps), single_env_rate(TARGET_ID, steps)) for _ in range(rep)]
    res["single_pairs"] = {"pairs": pairs, "ratio": statistics.median(v / c for c, v in pairs)}
    resets["pairs"] = take_reset_paths()
    vector_ids = (*ids(0), TARGET_ID)
    for eid in vector_ids:
        res["vector"][eid] = {}
        for n in (1, 64, 1024, 4096):
            res["vector"][eid][n] = statistics.median(
                vector_rate(eid, n, steps * (20 if n >= 1024 else 2)) for _ in range(rep)
            )
        resets["vector", eid] = take_reset_paths()
        res["vector_step_only"][eid] = {
            n: statistics.median(
                vector_step_rate(eid, n, steps * (20 if n >= 1024 else 2)) for _ in range(rep)
            )
            for n in (1, 64, 1024, 4096)
        }
        resets["step only", eid] = take_reset_paths()
    (nl,) = ids(0, "nonlinear")
    res["vector_step_only_nsub2"] = {
        4096: statistics.median(vector_step_rate(nl, 4096, steps * 20, n_substeps=2) for _ in range(rep))
    }
    v1 = TARGET_ID
    res["v1_step_only_nsub2_4096"] = statistics.median(
        vector_step_rate(v1, 4096, steps * 20, n_substeps=2) for _ in range(rep)
    )
    resets["nsub2"] = take_reset_paths()
    res["rhs_ns"] = statistics.median(rhs_cost_ns(200_000 if args.quick else 2_000_000) for _ in range(rep))
    res["peak_memory_mib_4096"] = {}
    for eid in trailer_env.ENV_IDS:
        res["peak_memory_mib_4096"][eid] = vector_peak_memory(eid, 4096)
        resets["memory", eid] = take_reset_paths()
    res["ppo"] = ppo_env_share(ppo_steps)
    resets["ppo"] = take_reset_paths()
    res["shipped_run"] = shipped_run()
    res["oracle"] = oracle_cpu_per_episode(oracle_episodes)
    resets["oracle"] = take_reset_paths()
    res["import_s"] = import_time()
    res["targets"] = targets(res)
    res["machine"]["capacity_end"] = parallel_capacity()  # the host's capacity drifts over a run
    print(f"{'single env (gym.make)':42s} {'steps/s':>12s} {'x CartPole':>10s}")
    for eid, v in res["single"].items():
        print(f"{eid:42s} {v:12.0f} {v / cart:10.2f}" + _reset_suffix(resets["single", eid]))
    print(
        f"\n{'vector env (env-steps/s)':42s} "
        + " ".join(f"{'N=' + str(n):>11s}" for n in (1, 64, 1024, 4096))
    )
    for eid, d in res["vector"].items():
        row = " ".join(f"{d[n]:11.0f}" for n in (1, 64, 1024, 4096))
        print(f"{eid:42s} {row}" + _reset_suffix(resets["vector", eid]))
    print("step only (no resets in the window):")
    for eid, d in res["vector_step_only"].items():
        row = " ".join(f"{d[n]:11.0f}" for n in (1, 64, 1024, 4096))
        print(f"{eid:42s} {row}" + _reset_suffix(resets["step only", eid]))
    lin = trailer_env.ENV_IDS[0]
    so = res["vector_step_only"]
    v1 = TARGET_ID
    print(
        f"v1 nonlinear N=4096: random actions {res['vector'][v1][4096]:.0f}, step only {so[v1][4096]:.0f} "
        f"env-steps/s (random / step only {res['vector'][v1][4096] / so[v1][4096]:.2f}; target 0.7); "
        f"single env {res['single_pairs']['ratio']:.2f} x CartPole-v1 back to back (target 0.8)"
        + _reset_suffix(resets["vector", v1] | resets["step only", v1] | resets["pairs"])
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
        f"v1 nonlinear N=4096 step only with n_substeps=2 (h = 0.05 s): "
        f"{res['v1_step_only_nsub2_4096']:.0f} env-steps/s" + _reset_suffix(resets["nsub2"])
    )
    print(
        f"one right-hand side: {res['rhs_ns']:.0f} ns; 21 per control step at n_substeps=5 -> "
        f"ceiling {ceiling:.0f} env-steps/s on {os.cpu_count()} cores (physics alone)"
    )
    memory = []
    for k, v in res["peak_memory_mib_4096"].items():
        note = _reset_note(resets["memory", k])
        memory.append(f"{k}: {v:.1f}" + (f" ({note})" if note else ""))
    print("peak memory at N=4096 [MiB]: " + ", ".join(memory))
    _print_ppo(res["ppo"], resets["ppo"])
    if res["shipped_run"] is not None:
        s = res["shipped_run"]
        print(
            f"shipped run: {s['env_steps_per_s']:.0f} env-steps/s over {s['steps']} steps "
            f"({s['env_id']}, {'the' if s['train_py_defaults'] else 'not the'} train.py defaults; "
            f"from {s['file']}, the machine and load of that run)"
        )
    o = res["oracle"]
    print(
        f"oracle (horizon {o['horizon']}, samples {o['samples']}) on one core: "
        f"{o['cpu_s_per_episode']:.2f} CPU s per episode over {o['episodes']} episode(s) "
        f"(seeds {o['seeds'][0]}..{o['seeds'][-1]}, lengths {', '.join(map(str, o['lengths']))})"
        + _reset_suffix(resets["oracle"])
    )
    print(f"import trailer_env: {res['import_s']:.2f} s")
    ig = res["integrator"]
    print(
        f"\nintegrator of {TARGET_ID}: RK4, dt = {ig['dt']:g} s, n_substeps = {ig['n_substeps']} "
        f"(h = {ig['h']:g} s); accuracy per n_substeps: docs/nonlinear.md, section 8 (Integration)"
    )
    print(f"platform: {res['platform']}; {os.cpu_count()} cpus; {res['date']}")
    _print_capacity(res["machine"]["capacity"], "at the start of the run")
    _print_capacity(res["machine"]["capacity_end"], "at its end")
    print(f"\ntargets ({TARGET_ID.split('/')[-1]} at its defaults)")
    for t in res["targets"]:
        print(
            f"  {t['name']:64s} {_fmt(t['measured'])} {t['unit']:11s} target {t['direction']} "
            f"{_fmt(t['target'])}  ratio {t['ratio']:5.2f}  {'met' if t['met'] else 'missed'}"
        )
    print("\n" + speed_table(res))
    if args.out:
        tmp = args.out + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(res, fh, indent=2)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
