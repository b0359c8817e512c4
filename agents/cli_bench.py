"""The ``bench`` subcommand of ``trailer-env``: its parser and its handler, which loads the
controllers named on the command line and runs the fixed benchmark (:mod:`agents.benchmark.runner`
on the v0 and v1 ids, :mod:`agents.benchmark.bench_v2` on the v2 ids).

The benchmark and the controllers' loaders are imported when the subcommand runs, not when the
parser is built.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import trailer_env
from agents._cli_args import _add_vecnormalize, _env_id, _episodes, _jobs, _name_list
from agents.controllers.registry import CONTROLLERS
from trailer_env._io import json_text
from trailer_env.tasks import drives_yawroll


def add_bench_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``bench --env ID --controllers zero,pd,lqr[,ppo] --episodes N [--scenarios ...] --out DIR``.

    Also ``--json``, ``--no-plots``, ``--no-progress``.
    """
    p = subparsers.add_parser(
        "bench",
        help="run the fixed benchmark (held-out test seeds + scripted scenarios)",
        description="Run controllers on the documented test seeds (20_000_000 + k) and the named "
        "scenarios; write episodes.csv, aggregate.json, aggregate.md, suite.json and "
        "plots to DIR.",
        epilog="A model zip and a vecnormalize.pkl are pickles: loading one runs whatever code its "
        "author put in it. bench loads the shipped models by name and other files only at the "
        "paths you give; load only models you trust. On the v2 ids, oracle_clairvoyant is read "
        "from its stored results (python -m agents.benchmark.oracle_v2). Submitting a result: "
        "docs/leaderboard.md.",
    )
    p.add_argument("--env", required=True, type=_env_id, help=f"env id: {', '.join(trailer_env.ENV_IDS)}")
    p.add_argument(
        "--controllers",
        default=["zero", "pd", "lqr"],
        type=_name_list,
        help=f"comma-separated: {', '.join(CONTROLLERS)} (agents.controllers.registry), "
        "or paths (LABEL=PATH) to PPO run dirs / model zips",
    )
    p.add_argument(
        "--episodes",
        type=_episodes,
        default=None,
        help="random test episodes (default 100 on the v0 ids, 1000 on the v1 and v2 ids)",
    )
    p.add_argument(
        "--scenarios",
        default=None,
        type=_name_list,
        help="comma-separated scenario names, 'all' (default: all that apply) or 'none'",
    )
    p.add_argument("--out", required=True, type=Path, help="output directory")
    _add_vecnormalize(p)
    p.add_argument(
        "--split",
        choices=("test", "validation"),
        default="test",
        help="random-suite seeds: test (20_000_000 + k, the published tables) or validation "
        "(10_000_000 + k, for model and hyperparameter choice; no jackknife suite)",
    )
    p.add_argument("--json", action="store_true", help="also print aggregate.json alone on stdout")
    p.add_argument(
        "--no-plots",
        action="store_true",
        help="skip the PNG plots (and remove bars.png, returns_box.png of an earlier run in DIR)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument(
        "--jobs",
        type=_jobs,
        default=1,
        help="worker processes, one controller each at a time (default 1; results do not depend on it)",
    )
    p.add_argument(
        "--no-jackknife-suite",
        action="store_true",
        help="skip the scripted jackknife suite (run by default on the nonlinear v1 id)",
    )
    p.add_argument(
        "--no-oracle-run",
        action="store_true",
        help="oracle / oracle_clairvoyant: only reuse stored results (error, naming the command "
        "that regenerates them, when they do not cover every test episode)",
    )
    p.add_argument(
        "--no-oracle-reuse",
        action="store_true",
        help="oracle / oracle_clairvoyant: run every episode, ignoring stored results",
    )
    p.set_defaults(handler=run_bench)
    return p


def default_episodes(env_id: str) -> int:
    """Random test episodes of ``bench`` without ``--episodes``: its task version's
    (:data:`agents.benchmark.suites.SUITES`: 100 on the v0 ids, 1000 on the v1 ids)."""
    from agents.benchmark.suites import suites_of

    return suites_of(env_id).default_episodes


def run_bench(args: argparse.Namespace) -> int:
    """Handler of ``bench``."""
    from agents.benchmark.runner import run_benchmark
    from agents.benchmark.scenarios import scenario_names
    from agents.loading import load_controller

    scen = args.scenarios
    if drives_yawroll(args.env) and scen not in (None, ["none"]):
        raise ValueError(
            "the v2 and later ids have no scripted scenarios"
            f" (--scenarios {','.join(scen)}); their draws are the suite"
        )
    if scen is not None and scen == ["all"]:
        scen = scenario_names(args.env)
    elif scen is not None and scen == ["none"]:
        scen = []
    names = list(dict.fromkeys(args.controllers))
    controllers: dict[str, Any] = {}
    paths = [n for n in names if "=" in n or n.lower() not in CONTROLLERS]
    if args.vecnormalize is not None and not paths:
        raise ValueError(
            f"--vecnormalize {args.vecnormalize!r} applies to model paths; --controllers has none"
        )
    if args.vecnormalize not in (None, "none") and len(paths) > 1:
        raise ValueError(
            f"--vecnormalize {args.vecnormalize!r} is one model's statistics; --controllers has "
            f"{len(paths)} model paths (put each model's statistics beside it)"
        )
    for name in names:
        label, _, path = name.partition("=")  # LABEL=PATH names a run directory or model
        if "=" in name and not (label and path):
            raise ValueError(f"--controllers entry {name!r}: LABEL=PATH needs both a label and a path")
        if path:
            name = path
        elif name.lower() in CONTROLLERS:
            label = name
        else:
            label = Path(name).stem
            if label == "model":
                label = Path(name).resolve().parent.name
        if label.lower() in (c.lower() for c in controllers):
            raise ValueError(f"--controllers names {label!r} twice (labels are case-insensitive): {names}")
        if drives_yawroll(args.env) and name.lower() == "oracle_clairvoyant":
            controllers["oracle_clairvoyant"] = (
                None  # its stored rows (agents.benchmark.oracle_v2), by that name
            )
            continue
        vn = args.vecnormalize if name in paths or path else None
        controllers[label] = load_controller(name, args.env, vecnormalize=vn)
    episodes = default_episodes(args.env) if args.episodes is None else args.episodes
    if drives_yawroll(args.env):
        return _run_bench_v2(args, controllers, episodes, scen)
    result = run_benchmark(
        args.env,
        controllers,
        episodes,
        scen,
        args.out,
        progress=not args.no_progress,
        plots=not args.no_plots,
        jackknife_suite=False if args.no_jackknife_suite else None,
        jobs=max(1, args.jobs),
        oracle_reuse=not args.no_oracle_reuse,
        oracle_run=not args.no_oracle_run,
        split=args.split,
    )
    if args.json:
        sys.stdout.write(json_text(result))
    else:
        print((args.out / "aggregate.md").read_text(encoding="utf-8"))
        print(_wrote(args.out, ["aggregate.json", "aggregate.md", "episodes.csv", "suite.json"]))
    return 0


def _wrote(out: Path, first: list[str]) -> str:
    """``wrote DIR/FIRST, ...``: the files of ``first``, then every other file the run left in
    ``out`` (the runner removes what it did not write this time: the jackknife suite, plots)."""
    from agents.benchmark import bench_v1
    from agents.benchmark.report import PLOT_FILES

    others = ["jackknife_suite.json", "jackknife_suite.md", *PLOT_FILES, *bench_v1.V1_PLOT_FILES]
    names = [*first, *(n for n in dict.fromkeys(others) if n not in first and (out / n).is_file())]
    return f"wrote {out / names[0]}, " + ", ".join(names[1:])


def _run_bench_v2(args: argparse.Namespace, controllers: dict[str, Any], episodes: int, scen: Any) -> int:
    """``bench`` on a v2 id (:mod:`agents.benchmark.bench_v2`); exit status 3 if a probe beats
    ``esc`` (the task would reward a hack)."""
    from agents.benchmark import bench_v2
    from agents.benchmark.scenarios import test_seeds

    if scen:
        raise ValueError(
            f"the v2 and later ids have no scripted scenarios (--scenarios {scen}); their draws are the suite"
        )
    seeds = test_seeds(args.env, episodes, args.split)
    stored = {}
    if controllers.pop(bench_v2.ORACLE, "absent") is None:  # the rollout oracle's stored rows
        from agents.benchmark import oracle_v2

        path = oracle_v2.stored_path(args.env)
        if args.split != "test":
            path = path.with_name(f"{oracle_v2.MODE}_{args.split}.json")
        rows, note = oracle_v2.load_rows(args.env, seeds, path=path)
        if note and (not rows or args.no_oracle_run):
            raise ValueError(note)
        if note:
            print(f"note: {note}", file=sys.stderr)
        stored[bench_v2.ORACLE] = rows
    result, violations = bench_v2.run(
        args.env, controllers, seeds, args.out, jobs=max(1, args.jobs), stored=stored, split=args.split
    )
    if args.json:
        sys.stdout.write(json_text(result))
    else:
        print((args.out / "aggregate.md").read_text(encoding="utf-8"))
        print(f"wrote {args.out / 'aggregate.json'}, aggregate.md, episodes.csv, checks.json")
    for v in violations:
        print(f"error: {v}", file=sys.stderr)
    return 3 if violations else 0
