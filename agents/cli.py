"""The ``trailer-env`` console script (:func:`main`).

Its subcommands: the physics ones of :mod:`trailer_env.cli` (analyze, simulate, figures,
inertia, pbs, compile) and those of this module: ``bench`` (the fixed benchmark), ``evaluate``
(one-episode reports), ``train`` (PPO training, ``train.py``'s arguments) and ``sweep``.  The
parsers read the controller names from :data:`agents.controllers.registry.CONTROLLERS`; the
benchmark, the training and stable-baselines3 are imported by the subcommands that use them.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import trailer_env
from agents.benchmark.scenarios import TEST_SEED_BASE
from agents.controllers.registry import CONTROLLERS, make_controller
from trailer_env import cli as physics_cli
from trailer_env._io import json_text
from trailer_env.envs import warmup
from trailer_env.tasks import ids, task_version


def _env_id(text: str) -> str:
    if text in trailer_env.ENV_IDS:
        return text
    for full in trailer_env.ENV_IDS:  # also accept the id without the namespace
        if full.split("/")[-1] == text:
            return full
    raise argparse.ArgumentTypeError(
        f"unknown env id {text!r}; choose one of {', '.join(trailer_env.ENV_IDS)}"
    )


def _name_list(text: str) -> list[str]:
    items = [s.strip() for s in text.split(",")]
    if not text.strip() or any(not s for s in items):
        raise argparse.ArgumentTypeError(
            f"bad list {text!r}: expected comma-separated names, e.g. zero,pd,lqr"
        )
    return items


def _episodes(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"episodes {text!r} is not an integer") from None
    if not 0 <= n <= 1_000_000:
        raise argparse.ArgumentTypeError(f"episodes {text!r} is out of range: allowed [0, 1000000]")
    return n


def _seed(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed {text!r} is not an integer") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"seed {text!r} must be >= 0")
    return n


# ---------------------------------------------------------------------------------------------
# bench
# ---------------------------------------------------------------------------------------------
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


def _vecnormalize(text: str) -> str:
    """``--vecnormalize``: ``none`` or an existing statistics file."""
    if text.strip().lower() == "none":
        return "none"
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(
            f"{text!r} does not exist (give the model's VecNormalize statistics file, or none)"
        )
    return text


def _add_vecnormalize(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vecnormalize",
        type=_vecnormalize,
        default=None,
        metavar="PATH|none",
        help="VecNormalize statistics of the model path(s), or none for a model trained on raw "
        "observations (default: found beside the model: <stem>.vecnormalize.pkl, vecnormalize.pkl, "
        "vec_normalize.pkl, the RL Zoo's <stem>/vecnormalize.pkl; a model without them is refused)",
    )


def _gif_path(text: str) -> Path:
    """``--gif``: a path ending in .gif (the file is written as a GIF whatever its name)."""
    if Path(text).suffix.lower() != ".gif":
        raise argparse.ArgumentTypeError(
            f"--gif {text!r} must end in .gif (it is written as an animated GIF)"
        )
    return Path(text)


def default_episodes(env_id: str) -> int:
    """Random test episodes of ``bench`` without ``--episodes``: its task version's
    (:data:`agents.benchmark.suites.SUITES`: 100 on the v0 ids, 1000 on the v1 ids)."""
    from agents.benchmark.suites import suites_of

    return suites_of(env_id).default_episodes


def _jobs(text: str) -> int:
    """``--jobs``: a whole number of worker processes, at least 1."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--jobs {text!r} is not a whole number") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"--jobs {n} is out of range: allowed [1, cores]")
    return n


def run_bench(args: argparse.Namespace) -> int:
    """Handler of ``bench``."""
    from agents.benchmark.runner import run_benchmark
    from agents.benchmark.scenarios import scenario_names
    from agents.loading import load_controller

    scen = args.scenarios
    if task_version(args.env) == 2 and scen not in (None, ["none"]):
        raise ValueError(
            f"the v2 ids have no scripted scenarios (--scenarios {','.join(scen)}); their draws are the suite"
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
        if task_version(args.env) == 2 and name.lower() == "oracle_clairvoyant":
            controllers["oracle_clairvoyant"] = (
                None  # its stored rows (agents.benchmark.oracle_v2), by that name
            )
            continue
        vn = args.vecnormalize if name in paths or path else None
        controllers[label] = load_controller(name, args.env, vecnormalize=vn)
    episodes = default_episodes(args.env) if args.episodes is None else args.episodes
    if task_version(args.env) == 2:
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
            f"the v2 ids have no scripted scenarios (--scenarios {scen}); their draws are the suite"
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


# ---------------------------------------------------------------------------------------------
# evaluate
# ---------------------------------------------------------------------------------------------
def add_evaluate_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``evaluate --env ID --controller NAME|PATH --seed S --out DIR [--scenario NAME]
    [--options JSON] [--gif PATH [--gif-every K]]``."""
    p = subparsers.add_parser(
        "evaluate",
        help="one episode of a controller: time series, trajectory, episode.csv",
        description="Run one episode (reset(seed=S), or a named scenario) and write episode.csv, "
        "metrics.json, timeseries.png and trajectory.png to DIR (and an animated GIF with --gif).",
    )
    p.add_argument("--env", required=True, type=_env_id)
    p.add_argument(
        "--controller", required=True, help=f"{', '.join(CONTROLLERS)}, or a PPO run dir / model zip"
    )
    p.add_argument(
        "--seed",
        type=_seed,
        default=None,
        help=f"reset seed (default: the scenario's seed with --scenario, as bench runs it; else "
        f"{TEST_SEED_BASE}, the first test seed)",
    )
    p.add_argument("--scenario", default=None, help="a benchmark scenario name (uses its options)")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--json", action="store_true", help="print the episode metrics as JSON")
    p.add_argument(
        "--options",
        default=None,
        help='reset options as a JSON object, e.g. \'{"speed": 22, "brake": [5, 4, "drive", 1.0]}\' '
        "(over a scenario's options)",
    )
    _add_vecnormalize(p)
    p.add_argument("--gif", type=_gif_path, default=None, help="also write an animated GIF (PATH.gif)")
    p.add_argument(
        "--gif-every", type=int, default=None, help="a GIF frame every K steps (default 2; with --gif)"
    )
    p.set_defaults(handler=run_evaluate)
    return p


def run_evaluate(args: argparse.Namespace) -> int:
    """Handler of ``evaluate``."""
    import gymnasium as gym

    from agents.benchmark.episode_report import write_report
    from agents.benchmark.evaluation import measure, run_episode, unwrapped
    from agents.benchmark.gif import FrameRecorder, parse_options, write_gif
    from agents.benchmark.scenarios import check_scenario
    from agents.loading import load_controller

    sc = None if args.scenario is None else check_scenario(args.scenario, args.env)
    user_options = None if args.options is None else parse_options(args.options)
    if args.gif_every is not None and args.gif is None:
        raise ValueError(f"--gif-every {args.gif_every} needs --gif PATH.gif (no GIF is written without it)")
    gif_every = 2 if args.gif_every is None else args.gif_every
    if gif_every < 1:
        raise ValueError(f"--gif-every {gif_every} must be a positive integer")
    ctrl = load_controller(args.controller, args.env, vecnormalize=args.vecnormalize)
    env = gym.make(args.env, render_mode=None if args.gif is None else "rgb_array")
    if args.gif is not None:
        env = FrameRecorder(env, gif_every)
    u = unwrapped(env)
    options = None
    seed = args.seed if args.seed is not None else sc.seed if sc is not None else TEST_SEED_BASE
    if sc is not None:
        options = sc.options(u.config)
    if user_options is not None:
        options = {**(options or {}), **user_options}
    rec = run_episode(env, ctrl, seed, options)
    metrics = measure(env, rec)
    out: Path = args.out
    meta = {
        "env_id": args.env,
        "controller": args.controller,
        "seed": seed,
        "scenario": args.scenario,
        "options": None if args.options is None else json.loads(args.options),
    }
    title = f"{args.env} | {args.controller} | " + (args.scenario or f"seed {seed}")
    write_report(env, rec, metrics, out, title, meta)
    if args.json:
        sys.stdout.write(json_text(metrics))
    else:
        print(
            f"{metrics['termination']} after {metrics['length']} steps, return {metrics['return']:.2f}, "
            f"RMS offset {metrics['rms_lateral_offset']:.3f} m, peak articulation "
            f"{metrics['peak_articulation_deg']:.2f} deg"
        )
        print(f"wrote {out / 'episode.csv'}, metrics.json, timeseries.png, trajectory.png")
    if isinstance(env, FrameRecorder):
        write_gif(args.gif, env.frames, gif_every * u.config.dt)
        if not args.json:
            print(f"wrote {args.gif} ({len(env.frames)} frames)")
    env.close()
    return 0


# ---------------------------------------------------------------------------------------------
# train
# ---------------------------------------------------------------------------------------------
def add_train_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``train ...``: listed in the help; :func:`main` hands its arguments to :func:`run_train`."""
    p = subparsers.add_parser(
        "train", help="train PPO (train.py; see trailer-env train --help)", add_help=False
    )
    p.set_defaults(handler=lambda args: run_train([]))
    return p


def run_train(rest: Sequence[str]) -> int:
    """``trailer-env train ARGS``: ``train.py``'s arguments (:func:`agents.training.args.parse_args`).

    :return: the exit code (argparse's for ``--help`` and bad flags, 130 on Ctrl-C, else 0)
    """
    from agents.training.args import parse_args

    try:
        try:
            args = parse_args(list(rest), prog=f"{physics_cli.PROG} train")
            from agents.training import run
        except ImportError as exc:  # the core install: no stable-baselines3 or torch
            print(f"{physics_cli.PROG} train: {exc.name or exc} is not installed; training needs the "
                  "rl extra: pip install 'trailer-env[rl]'", file=sys.stderr)  # fmt: skip
            return 2
        run.train(args)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    return 0


# ---------------------------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------------------------
#: the subcommands of this module, after the physics ones of :data:`trailer_env.cli.SUBCOMMANDS`
SUBCOMMANDS: list[tuple[str, physics_cli.AddParser]] = [
    ("bench", add_bench_parser),
    ("evaluate", add_evaluate_parser),
    ("train", add_train_parser),
]


# sweep (agents/training/sweep.py): seeds x hyperparameter grids on Ray Tune, each trial a training run
def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    from agents.training.sweep import add_sweep_parser as add

    return add(subparsers)


SUBCOMMANDS.append(("sweep", add_sweep_parser))


def _compile_controllers() -> None:
    """The compiled steering of the LQR (the ESC's, hence the oracle's base policy's) on a
    batch of v1 observations, float32 as the envs give them and float64."""
    import gymnasium as gym

    from trailer_env.envs.env import TractorTrailerVectorEnv

    spec = gym.spec(ids(1, "nonlinear")[0])  # any id would do: the LQR compiles per dtype
    venv = TractorTrailerVectorEnv(2, **spec.kwargs)
    obs, _ = venv.reset(seed=0)
    ctrl = make_controller("lqr", venv.config)
    ctrl.predict(obs, deterministic=True)  # one signature per observation dtype, not per id
    ctrl.predict(obs.astype(np.float64), deterministic=True)
    venv.close()


warmup.register_part("agents: LQR steering (ESC, oracle base policy)", _compile_controllers)


def subcommands() -> list[tuple[str, physics_cli.AddParser]]:
    """Every subcommand of ``trailer-env``: the physics ones (as registered now), then these."""
    return [*physics_cli.SUBCOMMANDS, *SUBCOMMANDS]


def build_parser() -> argparse.ArgumentParser:
    """The ``trailer-env`` parser with every subcommand."""
    return physics_cli.build_parser(subcommands())


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``trailer-env``; return the exit code (2 for bad input, 1 if output cannot be written).

    :param argv: arguments without the program name (default: ``sys.argv[1:]``)
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["train"]:  # train owns its arguments (one dataclass, see trailer-env train --help)
        return run_train(argv[1:])
    return physics_cli.main(argv, subcommands())


if __name__ == "__main__":
    sys.exit(main())
