"""Re-publish every stored result of a task version (v2, or v3 with ``--task v3``), in
dependency order, after its shipped models, ``esc`` or the env change.

Usage::

    python benchmarks/republish_v2.py --list                  # the steps, their commands and files
    python benchmarks/republish_v2.py --run all --after models --replace-stale
    python benchmarks/republish_v2.py --run bench,leaderboard  # some steps, in the table's order
    python benchmarks/republish_v2.py --run curves --curves-runs RUN1,RUN2,RUN3,RUN4
    python benchmarks/republish_v2.py --task v3 --run all --curves-runs RUN1,RUN2,RUN3,RUN4

The v2 oracle plans over ``esc``, the probes and the first v2 release's PPO policies, pinned
in ``agents/models/oracle_v2/`` (``docs/oracle.md``), and its behaviour key hashes their
actions: a changed ``esc`` or env makes every stored oracle run stale, and through them most of
the tables; a retrained shipped model does not. :data:`STEPS` is the one list of what writes
each stored file, from which files, in what order: the oracle runs first (about 2.2 hours
together on 2 cores), then the tables that read them (about 15 minutes: each of them, run in
place on unchanged models, reproduces its files byte for byte). ``--after models`` (a
retrained model) leaves out the steps no shipped PPO model enters: the oracle runs,
``esc``'s ablation and the next version's suites (rows ``esc`` and the probes only);
``--after esc`` runs them all. ``--replace-stale`` moves an oracle file whose key is not the
current oracle's to ``<name>.stale.json`` before its step (the oracle resumes a current file
and refuses a stale one). Each step runs as its own process from the repository root; the
first that fails stops the run (the linear id's bench exits 3 by design: its probe check
fails, ``docs/benchmark.md``). The learning curves need the four shipped nonlinear runs'
directories with their 0.5M-step checkpoints (``--curves-runs``, in the order ``ppo``,
``ppo_seed2``, ``ppo_seed3``, ``ppo_lagrangian``); without them the step is skipped and says so.
:data:`V3_STEPS` is the same for the v3 task: its oracle (about 57 minutes) plans over
``esc_lamp`` too and copies of the shipped v3 PPO policies, pinned in
``agents/models/oracle_v3/``; its tables take about 20.

What no step does: the numbers quoted in the prose of ``README.md`` and ``docs/`` are edited by
hand afterwards (``tests/agents/test_bench_v2.py`` checks that ``docs/benchmark.md`` quotes
every row of the new table), and retraining the models is ``train.py``'s (``docs/training.md``).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # a checkout's agents, for the oracle's key (stale_oracle)
NL2 = "docs/benchmark/TractorTrailerNonlinear-v2"
NL3 = "docs/benchmark/TractorTrailerNonlinear-v3"
V3 = "trailer_env/TractorTrailerNonlinear-v3"
L2 = "docs/benchmark/TractorTrailer-v2"
NEXT = '{"trailer_offset": "lane", "lane_change_demand_max": 0.9}'
NEXT_FOUR = (
    '{"trailer_offset": "lane", "lane_change_demand_max": 0.9, "steer_cmd_max": 0.15, "forward_sensor": true}'
)
BENCH_ROWS = (
    "esc,abs_only,nobrake,fullbrake,zero,ppo,ppo_seed2,ppo_seed3,ppo_lagrangian,ppo_linear,oracle_clairvoyant"
)
#: v3's rows: v2's and ``esc_lamp`` (a member of v3's oracle portfolio)
BENCH_ROWS_V3 = BENCH_ROWS.replace("esc,", "esc,esc_lamp,", 1)
#: v3's suite rows: the regulatory module's published ones and ``esc_lamp``
REG_ROWS_V3 = "esc,esc_lamp,ppo,ppo_seed2,ppo_seed3,ppo_lagrangian,ppo_linear,abs_only,nobrake,fullbrake,zero"
TABLE = ("aggregate.json", "aggregate.md", "episodes.csv", "checks.json")
CURVE_LABELS = ("ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian")


@dataclass(frozen=True)
class Step:
    """One command of the re-publication: ``argv`` after the interpreter, run from the root."""

    name: str
    argv: tuple[str, ...]
    outputs: tuple[str, ...]
    inputs: tuple[str, ...] = ()
    #: documented or measured wall minutes on 2 cores (0: under a minute)
    minutes: float = 0.0
    #: False: no shipped PPO model enters it (needed after a change of esc or of the env only;
    #: the oracle's portfolio holds pinned models, not the shipped ones)
    models: bool = True
    #: exit codes that count as done
    ok: tuple[int, ...] = (0,)
    #: the oracle's settings where the step writes an oracle file (None: not an oracle step)
    oracle: dict[str, object] | None = None
    every: int = 20
    #: the id whose oracle key an oracle step's file must hold
    env: str = "trailer_env/TractorTrailerNonlinear-v2"


def _oracle(
    name: str,
    out: str,
    *args: str,
    settings: dict[str, object] | None = None,
    every: int = 20,
    minutes: float = 0.0,
    env: str = "trailer_env/TractorTrailerNonlinear-v2",
) -> Step:
    argv = ("-m", "agents.benchmark.oracle_v2", "--env", env, *args, "--jobs", "2", "--out", out)
    # the portfolio's learned policies are pinned (docs/oracle.md): a retrained model leaves it
    return Step(
        name, argv, (out,), minutes=minutes, models=False, oracle=settings or {}, every=every, env=env
    )


def _bench(env_id: str, results: str, minutes: float, rows: str = BENCH_ROWS) -> Step:
    """The benchmark's 1000 test seeds on ``env_id``, the oracle's stored rows reused."""
    argv = ("-m", "agents.cli", "bench", "--env", env_id, "--controllers", rows, "--episodes", "1000",
            "--jobs", "2", "--no-oracle-run", "--no-plots", "--no-progress", "--out", results)  # fmt: skip
    outputs = tuple(f"{results}/{f}" for f in TABLE)
    return Step("bench", argv, outputs, (f"{results}/oracle_clairvoyant.json",), minutes=minutes)


def _leaderboard(results: str, page: str) -> Step:
    """The leaderboard page made from a benchmark's results."""
    argv = ("-m", "agents.benchmark.leaderboard", "--results", results, "--out", page)
    return Step("leaderboard", argv, (page,), (f"{results}/aggregate.json", f"{results}/checks.json"))


def _curves(results: str, version: int) -> Step:
    """The learning curves of the four shipped nonlinear runs of a task version."""
    curves = (f"docs/training/curves_v{version}.json", f"docs/figures/learning_curves_v{version}.png")
    return Step(
        "curves",
        (
            "benchmarks/checkpoint_curves.py",
            "RUNS",
            *(a for lb in CURVE_LABELS for a in ("--label", lb)),
            "--episodes",
            "200",
            "--levels",
            "esc,abs_only",
            "--oracle",
            f"{results}/oracle_clairvoyant_validation.json",
            "--json",
            curves[0],
            "--out",
            curves[1],
            "--jobs",
            "2",
        ),
        curves,
        (f"{results}/oracle_clairvoyant_validation.json",),
        minutes=8,
    )


STEPS: tuple[Step, ...] = (
    _oracle("oracle_test", f"{NL2}/oracle_clairvoyant.json", "--episodes", "1000", minutes=55),
    _oracle(
        "oracle_next_task",
        f"{NL2}/next_task/oracle_clairvoyant.json",
        "--episodes",
        "1000",
        "--env-kwargs",
        NEXT,
        settings=json.loads(NEXT),
        minutes=29,
    ),
    _oracle(
        "oracle_validation",
        f"{NL2}/oracle_clairvoyant_validation.json",
        "--split",
        "validation",
        "--episodes",
        "200",
        minutes=20,
    ),
    _oracle(
        "oracle_validation_every10",
        f"{NL2}/oracle_clairvoyant_validation_every10.json",
        "--split",
        "validation",
        "--episodes",
        "100",
        "--every",
        "10",
        every=10,
        minutes=15,
    ),
    _oracle(
        "oracle_trailer_offset_lane",
        f"{NL2}/oracle_clairvoyant_trailer_offset_lane.json",
        "--episodes",
        "200",
        "--env-kwargs",
        '{"trailer_offset": "lane"}',
        settings={"trailer_offset": "lane"},
        minutes=12,
    ),
    _bench("trailer_env/TractorTrailerNonlinear-v2", NL2, minutes=3),
    _leaderboard(NL2, "docs/leaderboard.md"),
    Step(
        "survivability",
        ("benchmarks/survivability_v2.py",),
        (f"{NL2}/survivability.json", f"{NL2}/survivability.md"),
        (f"{NL2}/episodes.csv",),
    ),
    Step(
        "trailer_offset",
        ("benchmarks/trailer_offset_v2.py",),
        (f"{NL2}/trailer_offset.json", f"{NL2}/trailer_offset.md"),
        (f"{NL2}/episodes.csv",),
        minutes=2,
    ),
    Step(
        "next_task_bound",
        (
            "benchmarks/oracle_bound_v2.py",
            "--oracle",
            f"{NL2}/next_task/oracle_clairvoyant.json",
            "--out",
            f"{NL2}/next_task/bound",
        ),
        tuple(f"{NL2}/next_task/bound/{f}" for f in TABLE),
        (f"{NL2}/next_task/oracle_clairvoyant.json",),
        minutes=3,
    ),
    Step(
        "regulatory",
        ("-m", "agents.benchmark.regulatory_v2", "--oracle", "--jobs", "2", "--out", f"{NL2}/regulatory"),
        (f"{NL2}/regulatory/regulatory.json", f"{NL2}/regulatory/regulatory.md"),
        minutes=1,
    ),
    Step(
        "bench_linear",
        (
            "-m",
            "agents.cli",
            "bench",
            "--env",
            "trailer_env/TractorTrailer-v2",
            "--controllers",
            "esc,abs_only,nobrake,fullbrake,zero,ppo_linear",
            "--episodes",
            "1000",
            "--jobs",
            "2",
            "--no-plots",
            "--no-progress",
            "--out",
            L2,
        ),
        tuple(f"{L2}/{f}" for f in TABLE),
        minutes=1.5,
        ok=(0, 3),
    ),
    Step(
        "regulatory_next_task",
        (
            "-m",
            "agents.benchmark.regulatory_v2",
            "--controllers",
            "esc,abs_only,nobrake,fullbrake,zero",
            "--env-kwargs",
            NEXT_FOUR,
            "--jobs",
            "2",
            "--out",
            f"{NL2}/next_task",
        ),
        (f"{NL2}/next_task/regulatory.json", f"{NL2}/next_task/regulatory.md"),
        minutes=0.2,
        models=False,
    ),
    Step(
        "esc_ablation",
        ("benchmarks/esc_ablation_v2.py",),
        (f"{NL2}/esc_ablation.json", f"{NL2}/esc_ablation.md"),
        minutes=0.5,
        models=False,
    ),
    _curves(NL2, 2),
)


#: the v3 task's stored results (``docs/env_v3.md``): its oracle's portfolio holds ``esc_lamp``
#: and copies of the shipped v3 PPO policies, pinned in ``agents/models/oracle_v3/``
V3_STEPS: tuple[Step, ...] = (
    _oracle("oracle_test", f"{NL3}/oracle_clairvoyant.json", "--episodes", "1000", minutes=47, env=V3),
    _oracle(
        "oracle_validation",
        f"{NL3}/oracle_clairvoyant_validation.json",
        "--split",
        "validation",
        "--episodes",
        "200",
        minutes=9,
        env=V3,
    ),
    _bench(V3, NL3, minutes=11.3, rows=BENCH_ROWS_V3),  # the PPO rows call their networks twice a step
    _leaderboard(NL3, "docs/leaderboard_v3.md"),
    Step(
        "regulatory",
        (
            "-m",
            "agents.benchmark.regulatory_v2",
            "--env",
            V3,
            "--controllers",
            REG_ROWS_V3,
            "--oracle",
            "--jobs",
            "2",
            "--out",
            f"{NL3}/regulatory",
        ),
        (f"{NL3}/regulatory/regulatory.json", f"{NL3}/regulatory/regulatory.md"),
        minutes=4.4,
    ),
    Step(
        "regulatory_validation",
        (
            "-m",
            "agents.benchmark.regulatory_v2",
            "--env",
            V3,
            "--split",
            "validation",
            "--controllers",
            "esc,esc_lamp,ppo,ppo_seed2,ppo_seed3,ppo_lagrangian",
            "--oracle",
            "--jobs",
            "2",
            "--out",
            f"{NL3}/regulatory_validation",
        ),
        (f"{NL3}/regulatory_validation/regulatory.json", f"{NL3}/regulatory_validation/regulatory.md"),
        minutes=2.2,
    ),
    Step(
        "targets",
        ("benchmarks/targets_v3.py",),
        (f"{NL3}/targets.json", f"{NL3}/targets.md"),
        inputs=(f"{NL3}/episodes.csv", f"{NL3}/aggregate.json", f"{NL3}/regulatory/regulatory.json"),
    ),
    Step(
        "esc_lamp",
        ("benchmarks/esc_lamp_v3.py",),
        (f"{NL3}/esc_lamp/esc_lamp.json", f"{NL3}/esc_lamp/esc_lamp.md"),
        inputs=(f"{NL3}/episodes.csv", f"{NL3}/regulatory/regulatory.json"),
        minutes=2.4,
    ),
    Step(
        "nmpc",
        ("benchmarks/nmpc_oracle_v3.py", "--jobs", "2"),
        (f"{NL3}/nmpc/nmpc.json", f"{NL3}/nmpc/nmpc.md"),
        inputs=(f"{NL3}/episodes.csv",),
        minutes=45.0,
        models=False,  # the planner's pinned portfolio and esc
    ),
    _curves(NL3, 3),
)
#: the re-publication of each task version (``--task``)
TASKS = ("v2", "v3")


def steps_of(task: str) -> tuple[Step, ...]:
    """The steps of ``--task`` (looked up when called, so that a test can replace a table)."""
    return STEPS if task == "v2" else V3_STEPS


def command(step: Step, curves_runs: tuple[str, ...] = ()) -> list[str]:
    """The step's command line (``RUNS`` replaced by the curves' run directories)."""
    argv: list[str] = []
    for a in step.argv:
        argv.extend(curves_runs if a == "RUNS" else (a,))
    return [sys.executable, *argv]


def select(names: str, after: str, task: str = "v2") -> list[Step]:
    """The steps of ``task`` named (comma-separated, or ``all``), in the table's order;
    ``after="models"`` drops the steps no PPO model enters from ``all``."""
    table = steps_of(task)
    known = {s.name for s in table}
    if names == "all":
        return [s for s in table if s.models or after == "esc"]
    want = [n for n in names.split(",") if n]
    unknown = sorted(set(want) - known)
    if unknown or not want:
        raise ValueError(
            f"unknown step(s) {unknown or names!r}; the {task} steps: {', '.join(s.name for s in table)}"
        )
    return [s for s in table if s.name in want]


def stale_oracle(step: Step) -> bool:
    """The step's oracle file exists and its key is not the current oracle's."""
    path = ROOT / step.outputs[0]
    if step.oracle is None or not path.exists():
        return False
    from agents.benchmark import oracle_v2

    key = oracle_v2.current_key(step.env, step.every, step.oracle)
    return json.loads(path.read_text()).get("key") != key


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument(
        "--task",
        choices=TASKS,
        default="v2",
        help="the task version whose stored results to re-make (default v2)",
    )
    ap.add_argument("--list", action="store_true", help="print the steps and exit")
    ap.add_argument("--run", default=None, metavar="STEPS", help="comma-separated step names, or all")
    ap.add_argument(
        "--after",
        choices=("models", "esc"),
        default="models",
        help="what changed: the models (default; --run all skips the oracle runs and the "
        "esc-only steps), or esc or the env",
    )
    ap.add_argument(
        "--replace-stale",
        action="store_true",
        help="move a stale oracle file aside (<name>.stale.json) before its step",
    )
    ap.add_argument(
        "--curves-runs",
        default="",
        metavar="DIRS",
        help="the four run directories of the curves, comma-separated",
    )
    ap.add_argument("--dry-run", action="store_true", help="print the commands of --run, run nothing")
    args = ap.parse_args(argv)
    runs = tuple(r for r in args.curves_runs.split(",") if r)
    if runs and len(runs) != len(CURVE_LABELS):
        ap.error(
            f"--curves-runs needs {len(CURVE_LABELS)} run directories "
            f"({', '.join(CURVE_LABELS)}), got {len(runs)}"
        )
    table = steps_of(args.task)
    if args.list or args.run is None:
        total = 0.0
        for s in table:
            total += s.minutes
            needs = f"  reads: {', '.join(s.inputs)}\n" if s.inputs else ""
            when = "" if s.models else " (after a change of esc or the env only)"
            print(
                f"{s.name}{when}, ~{s.minutes:g} min\n"
                f"  python {shlex.join(command(s, runs or ('RUNS',))[1:])}\n"
                f"  writes: {', '.join(s.outputs)}\n{needs}"
            )
        after_models = sum(s.minutes for s in table if s.models)
        print(
            f"about {total:g} min on 2 cores in all; "
            f"{after_models:g} min after a retrained model (--after models)"
        )
        return 0
    try:
        steps = select(args.run, args.after, args.task)
    except ValueError as exc:
        ap.error(str(exc))
    for s in steps:
        if s.name == "curves" and not runs:
            print(f"[republish] {s.name}: skipped (give --curves-runs)", flush=True)
            continue
        cmd = command(s, runs)
        print(f"[republish] {s.name}: python {shlex.join(cmd[1:])}", flush=True)
        if args.dry_run:
            continue
        if s.oracle is not None and stale_oracle(s):
            if not args.replace_stale:
                print(
                    f"[republish] {s.outputs[0]} is stale: give --replace-stale to move it aside",
                    file=sys.stderr,
                )
                return 1
            old = ROOT / s.outputs[0]
            old.replace(old.with_name(old.stem + ".stale.json"))
        t0 = time.time()
        rc = subprocess.run(cmd, cwd=ROOT).returncode
        if rc not in s.ok:
            print(f"[republish] {s.name} failed (exit {rc}); the steps after it did not run", file=sys.stderr)
            return 1
        print(f"[republish] {s.name}: done in {(time.time() - t0) / 60:.1f} min", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
