"""``trailer-env sweep``: training seeds x hyperparameter grids of :class:`agents.training.Args` on Ray Tune.

Every trial is one :func:`agents.training.train` call (the function behind ``train.py``) with
the sweep's base ``Args`` (any ``train.py`` flag), one point of the grid and one seed; its
``out_dir`` is ``<storage>/<name>/trials/<trial id>/``, so the run directory (``model.zip``,
``eval.json``, ...) lands under the sweep directory.  Ray Tune schedules the trials, one CPU
each, on a local Ray (``ray.init(num_cpus=...)``, default: every core of the machine) or on a
running cluster (``--address auto``, ``ray://HOST:10001``, or a GCS address ``HOST:6379``).

The trial id is a hash of the trial's ``Args`` (without ``out_dir``, ``resume``): a trial whose
``result.json`` exists is finished and skipped on a re-run; one that stopped after a checkpoint
continues from it (``Args.resume``, see :mod:`agents.training`); any other starts afresh.  The
results of all trials go to ``sweep.csv`` and ``sweep.json``, and ``sweep.png`` plots each
configuration's eval return per seed and their mean; every file is written atomically.

Ray is an optional dependency (``pip install 'trailer-env[sweep]'``); without it the command
exits with status 2 and says so.  Nothing here imports Ray at module level.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import io
import itertools
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from agents import training
from trailer_env._io import atomic_write

#: the extra that installs Ray Tune
INSTALL_HINT = "pip install 'trailer-env[sweep]'"
#: ``Args`` fields the sweep sets itself (not base flags, not grid keys)
RESERVED = ("seed", "out_dir", "resume")
#: columns of ``sweep.csv`` around the grid keys
CSV_HEAD = ("trial",)
CSV_TAIL = (
    "seed",
    "eval_mean_return",
    "success_rate",
    "jackknife_rate",
    "num_timesteps",
    "wall_time_s",
    "status",
    "run_dir",
)


# ------------------------------------------------------------------------------- the trials
@dataclasses.dataclass(frozen=True)
class Trial:
    """One trial: a grid point (``config``) and a seed, and the full ``Args`` it trains with."""

    trial_id: str
    config: dict[str, Any]
    seed: int
    args: training.Args

    @property
    def trial_dir(self) -> Path:
        return Path(self.args.out_dir)


def parse_seeds(text: str) -> list[int]:
    """``"1,2,3"`` -> ``[1, 2, 3]`` (distinct, each >= 0)."""
    try:
        seeds = [int(s) for s in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad seeds {text!r}: expected e.g. 1,2,3") from None
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"bad seeds {text!r}: distinct integers >= 0")
    return seeds


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``["learning_rate=1e-4,3e-4", "n_steps=128,256"]`` -> ``{name: [typed values]}``.

    Values are split on ``;`` if there is one (``net_arch=64,64;128,128``), else on ``,``, and
    typed like the ``Args`` field (``-`` in a name is read as ``_``).
    """
    fields = {f.name: f for f in dataclasses.fields(training.Args)}
    grid: dict[str, list[Any]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not text.strip():
            raise ValueError(f"--grid {item!r}: expected NAME=V1,V2,... (a field of Args)")
        if key not in fields or key in RESERVED:
            hint = "use --seeds for seeds" if key == "seed" else "a field of agents.training.Args"
            raise ValueError(f"--grid {item!r}: {key!r} cannot be swept ({hint})")
        if key in grid:
            raise ValueError(f"--grid {key} given twice")
        types: dict[str, Callable[[str], Any]] = {"int": int, "float": float, "str": str}
        typ = types.get(str(fields[key].type), training._str2bool)
        parts = [p.strip() for p in text.split(";" if ";" in text else ",")]
        try:
            values = [typ(p) for p in parts]
        except (ValueError, argparse.ArgumentTypeError) as exc:
            raise ValueError(f"--grid {item!r}: {exc}") from None
        if key == "env_kwargs":
            for v in values:
                training.training_env_kwargs(v)
        grid[key] = list(dict.fromkeys(values))
    return grid


def trial_id(args: training.Args) -> str:
    """Stable name of a trial: 12 hex digits of the hash of its ``Args`` (not ``out_dir``, ``resume``)."""
    d = dataclasses.asdict(args)
    for k in ("out_dir", "resume"):
        d.pop(k)
    digest = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]
    return f"{digest}_s{args.seed}"


def make_trials(
    base: training.Args, grid: dict[str, list[Any]], seeds: list[int], sweep_dir: Path
) -> list[Trial]:
    """Every grid point (in the order given) times every seed."""
    trials = []
    keys = list(grid)
    for values in itertools.product(*(grid[k] for k in keys)):
        config = dict(zip(keys, values, strict=True))
        for seed in seeds:
            args = dataclasses.replace(base, **config, seed=seed, out_dir="", resume="")
            tid = trial_id(args)
            args = dataclasses.replace(args, out_dir=str(sweep_dir / "trials" / tid))
            trials.append(Trial(tid, config, seed, args))
    return trials


def _run_dirs(trial_dir: Path) -> list[Path]:
    return sorted(p for p in trial_dir.glob("*") if p.is_dir()) if trial_dir.is_dir() else []


def resumable_run(trial_dir: Path) -> Path | None:
    """The newest run directory in ``trial_dir`` that has a checkpoint, or ``None``."""
    runs = [p for p in _run_dirs(trial_dir) if list((p / "checkpoints").glob("rl_model_*_steps.zip"))]
    return runs[-1] if runs else None


def run_trial(args_dict: dict[str, Any]) -> dict[str, Any]:
    """Train one trial (:func:`agents.training.train`), write ``result.json`` to its directory.

    :param args_dict: the trial's ``Args`` as a dict (``out_dir`` = the trial directory)
    :return: the content of ``result.json`` (``eval`` is the run's ``eval.json``)
    """
    args = training.Args(**args_dict)
    trial_dir = Path(args.out_dir)
    before = set(_run_dirs(trial_dir))
    resumed = resumable_run(trial_dir)
    if resumed is not None:
        args = dataclasses.replace(args, resume=str(resumed))
    t0 = time.time()
    evals = training.train(args)
    wall = time.time() - t0
    if resumed is not None:
        run_dir = resumed
    else:
        (run_dir,) = set(_run_dirs(trial_dir)) - before
    node = ""
    try:
        import ray

        if ray.is_initialized():
            node = ray.get_runtime_context().get_node_id()
    except ImportError:  # pragma: no cover - run_trial called without Ray
        pass
    result = {
        "trial": trial_dir.name,
        "args": dataclasses.asdict(args),
        "run_dir": str(run_dir),
        "resumed": resumed is not None,
        "wall_time_s": wall,
        "node_id": node,
        "eval": evals,
    }
    atomic_write(trial_dir / "result.json", json.dumps(result, indent=2))
    return result


def _tune_trainable(config: dict[str, Any]) -> None:
    """The Ray Tune function trainable: one :func:`run_trial`, its result reported once."""
    from ray import tune

    result = run_trial(config["args"])
    ppo = result["eval"]["controllers"]["ppo"]
    tune.report(
        {
            "eval_mean_return": ppo["mean_return"],
            "success_rate": ppo["success_rate"],
            "result_json": json.dumps(result),
        }
    )


def _tune_trial_name(trial: Any) -> str:
    """Tune's name (and directory name) of a trial: the sweep's trial id."""
    return Path(trial.config["args"]["out_dir"]).name


def load_result(trial: Trial) -> dict[str, Any] | None:
    """The trial's ``result.json``, or ``None`` if it has not finished."""
    path = trial.trial_dir / "result.json"
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return None


# ------------------------------------------------------------------------------- Ray
def ray_or_exit() -> Any:
    """The ``ray`` module; without it, one line naming the extra on stderr and exit status 2."""
    try:
        import ray
        from ray import tune  # noqa: F401
    except ImportError:
        print(f"trailer-env sweep: error: Ray Tune is not installed; {INSTALL_HINT}", file=sys.stderr)
        raise SystemExit(2) from None
    return ray


def run_with_tune(
    trials: list[Trial],
    sweep_dir: Path,
    *,
    address: str | None = None,
    num_cpus: int | None = None,
    cpus_per_trial: float = 1.0,
    verbose: int = 1,
) -> list[str]:
    """Run ``trials`` on Ray Tune; return the errors of the trials that failed.

    Starts a local Ray (``num_cpus``, default every core) or connects to ``address``, unless
    Ray is already initialised; shuts down what it started.
    """
    ray = ray_or_exit()
    from ray import tune

    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, log_to_driver=verbose > 0)
        else:
            ray.init(
                num_cpus=num_cpus or os.cpu_count() or 1,
                include_dashboard=False,
                log_to_driver=verbose > 0,
            )
    try:
        tuner = tune.Tuner(
            tune.with_resources(_tune_trainable, {"cpu": cpus_per_trial}),
            param_space={"args": tune.grid_search([dataclasses.asdict(t.args) for t in trials])},
            tune_config=tune.TuneConfig(
                trial_name_creator=_tune_trial_name, trial_dirname_creator=_tune_trial_name
            ),
            run_config=tune.RunConfig(
                name="tune",
                storage_path=str(sweep_dir.resolve()),
                verbose=verbose,
                failure_config=tune.FailureConfig(max_failures=0),
            ),
        )
        grid = tuner.fit()
        errors = []
        for i in range(len(grid)):
            res = grid[i]
            if res.error is not None:
                errors.append(f"{res.config['args']['out_dir'] if res.config else '?'}: {res.error}")
                continue
            text = (res.metrics or {}).get("result_json")
            if text:  # the driver's copy (the storage may not be shared with the worker)
                result = json.loads(text)
                path = Path(result["args"]["out_dir"]) / "result.json"
                if not path.exists():
                    atomic_write(path, json.dumps(result, indent=2))
        return errors
    finally:
        if started:
            ray.shutdown()


# ------------------------------------------------------------------------------- results
def _row(trial: Trial, result: dict[str, Any] | None) -> dict[str, Any]:
    row: dict[str, Any] = {"trial": trial.trial_id, **trial.config, "seed": trial.seed}
    if result is None:
        row.update({k: None for k in CSV_TAIL[1:]})
        row["status"] = "failed"
        return row
    ppo = result["eval"]["controllers"]["ppo"]
    row.update(
        {
            "eval_mean_return": ppo["mean_return"],
            "success_rate": ppo["success_rate"],
            "jackknife_rate": ppo["jackknife_rate"],
            "num_timesteps": result["eval"]["num_timesteps"],
            "wall_time_s": result["wall_time_s"],
            "status": "done",
            "run_dir": result["run_dir"],
        }
    )
    return row


def _csv(rows: list[dict[str, Any]], columns: list[str]) -> str:
    import csv

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: "" if r.get(k) is None else r[k] for k in columns})
    return buf.getvalue()


def config_label(config: dict[str, Any]) -> str:
    return " ".join(f"{k}={v}" for k, v in config.items()) or "base"


def plot_sweep(trials: list[Trial], rows: list[dict[str, Any]], path: Path, title: str) -> None:
    """``sweep.png``: per configuration, the eval return of each seed (dots) and their mean (bar)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(config_label(t.config) for t in trials))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(labels) + 2), 4.5))
    for i, label in enumerate(labels):
        pts = [
            (r["seed"], r["eval_mean_return"])
            for t, r in zip(trials, rows, strict=True)
            if config_label(t.config) == label and r["eval_mean_return"] is not None
        ]
        if not pts:
            continue
        ys = [y for _, y in pts]
        xs = [i + 0.3 * (k / max(len(pts) - 1, 1) - 0.5) for k in range(len(pts))]  # seeds side by side
        ax.hlines(
            sum(ys) / len(ys),
            i - 0.3,
            i + 0.3,
            color="k",
            lw=2,
            label="mean over seeds" if i == 0 else "_nolegend_",
        )
        ax.scatter(xs, ys, color="C1", zorder=3, label="one seed" if i == 0 else "_nolegend_")
        for x, (s, y) in zip(xs, pts, strict=True):
            ax.annotate(f"seed {s}", (x, y), xytext=(4, 2), textcoords="offset points", fontsize=7)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.set_xticks(range(len(labels)))
    ax.set_xticklabels([lab.replace(" ", "\n") for lab in labels], fontsize=8)
    ax.set_ylabel("PPO eval mean return (held-out seeds)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def write_results(
    trials: list[Trial], grid: dict[str, list[Any]], sweep_dir: Path, meta: dict[str, Any]
) -> list[dict[str, Any]]:
    """``sweep.csv``, ``sweep.json`` and ``sweep.png`` from the trials' ``result.json``; the rows."""
    results = [load_result(t) for t in trials]
    rows = [_row(t, r) for t, r in zip(trials, results, strict=True)]
    columns = [*CSV_HEAD, *grid, *CSV_TAIL]
    atomic_write(sweep_dir / "sweep.csv", _csv(rows, columns))
    doc = {
        **meta,
        "grid": grid,
        "trials": [
            {**row, "config": t.config, "args": dataclasses.asdict(t.args)}
            for t, row in zip(trials, rows, strict=True)
        ],
    }
    atomic_write(sweep_dir / "sweep.json", json.dumps(doc, indent=2))
    plot_sweep(
        trials, rows, sweep_dir / "sweep.png", f"sweep {sweep_dir.name}: {meta['base_args']['env_id']}"
    )
    return rows


def run_sweep(
    base: training.Args,
    grid: dict[str, list[Any]],
    seeds: list[int],
    sweep_dir: Path,
    *,
    address: str | None = None,
    num_cpus: int | None = None,
    cpus_per_trial: float = 1.0,
    rerun: bool = False,
    verbose: int = 1,
) -> list[dict[str, Any]]:
    """The whole sweep: the trials not finished yet on Ray Tune, then the result files.

    :param rerun: train finished trials again (default: keep their results)
    :return: the rows of ``sweep.csv`` (``status`` "done" or "failed")
    """
    sweep_dir = sweep_dir.resolve()
    trials = make_trials(base, grid, seeds, sweep_dir)
    if rerun:
        for t in trials:
            (t.trial_dir / "result.json").unlink(missing_ok=True)
    todo = [t for t in trials if load_result(t) is None]
    print(f"[sweep] {len(trials)} trials, {len(trials) - len(todo)} finished before, {len(todo)} to run")
    errors: list[str] = []
    if todo:
        errors = run_with_tune(
            todo,
            sweep_dir,
            address=address,
            num_cpus=num_cpus,
            cpus_per_trial=cpus_per_trial,
            verbose=verbose,
        )
    meta = {
        "seeds": seeds,
        "address": address or "local",
        "base_args": dataclasses.asdict(base),
        "errors": errors,
    }
    rows = write_results(trials, grid, sweep_dir, meta)
    for e in errors:
        print(f"[sweep] trial failed: {e}", file=sys.stderr)
    return rows


# ------------------------------------------------------------------------------- command line
def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``sweep --seeds 1,2,3 --grid NAME=V1,V2 ... [--address A] [--storage PATH] [train.py flags]``."""
    p = subparsers.add_parser(
        "sweep",
        help="sweep training seeds x hyperparameter grids on Ray Tune (local or a cluster)",
        description="Train one run (agents.training.train, as train.py) per grid point and seed on "
        "Ray Tune; write sweep.csv, sweep.json and sweep.png to STORAGE/NAME. Any train.py "
        f"flag (but --seed, --out-dir, --resume) sets the base Args. Needs Ray: {INSTALL_HINT}.",
    )
    p.add_argument(
        "--seeds", type=parse_seeds, default=[1], help="comma-separated training seeds (default 1)"
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=V1,V2",
        help="an Args field and its values (repeatable; separate by ';' if a value has commas)",
    )
    p.add_argument(
        "--storage",
        type=Path,
        default=Path("runs/sweeps"),
        help="storage directory (shared by all nodes on a cluster)",
    )
    p.add_argument("--name", default="sweep", help="sweep name: the results go to STORAGE/NAME")
    p.add_argument(
        "--address", default=None, help="Ray cluster: auto, HOST:6379 or ray://HOST:10001 (default: local)"
    )
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all cores)")
    p.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs reserved per trial (default 1)")
    p.add_argument("--rerun", action="store_true", help="train finished trials again")
    p.add_argument("--quiet", action="store_true", help="no Tune progress table, no trial logs")
    train_flags = p.add_argument_group("base Args (train.py flags)")
    for action in training.build_parser()._actions:
        name = action.dest
        if not action.option_strings or name == "help" or name in RESERVED:
            continue
        train_flags.add_argument(
            *action.option_strings,
            dest=f"train__{name}",
            type=action.type,
            nargs=action.nargs,
            const=action.const,
            default=argparse.SUPPRESS,
            metavar=action.metavar or name.upper(),
            help=action.help,
        )
    p.set_defaults(handler=run_sweep_command)
    return p


def _train_argv(ns: argparse.Namespace) -> list[str]:
    """The base ``train.py`` flags given to ``sweep``, as ``train.py`` arguments."""
    argv = []
    for key, value in vars(ns).items():
        if key.startswith("train__"):
            text = (
                str(value).lower()
                if isinstance(value, bool)
                else repr(value)
                if isinstance(value, float)
                else str(value)
            )
            argv += ["--" + key[len("train__") :].replace("_", "-"), text]
    return argv


def run_sweep_command(ns: argparse.Namespace) -> int:
    """Handler of ``sweep``: exit 0, 1 if a trial failed, 2 for bad input or without Ray."""
    grid = parse_grid(ns.grid)
    base = training.parse_args(_train_argv(ns))
    try:
        ray_or_exit()
    except SystemExit as exc:
        return int(exc.code or 0)
    if ns.num_cpus is not None and ns.num_cpus < 1:
        raise ValueError("--num-cpus must be >= 1")
    sweep_dir = ns.storage / ns.name
    rows = run_sweep(
        base,
        grid,
        ns.seeds,
        sweep_dir,
        address=ns.address,
        num_cpus=ns.num_cpus,
        cpus_per_trial=ns.cpus_per_trial,
        rerun=ns.rerun,
        verbose=0 if ns.quiet else 1,
    )
    _print_table(rows, list(grid))
    print(f"[sweep] wrote {sweep_dir.resolve() / 'sweep.csv'}, sweep.json, sweep.png")
    return 1 if any(r["status"] != "done" for r in rows) else 0


def _print_table(rows: list[dict[str, Any]], keys: list[str]) -> None:
    cols = [*keys, "seed", "eval_mean_return", "success_rate", "wall_time_s", "status"]
    print("  ".join(cols))
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c)
            cells.append("-" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v))
        print("  ".join(cells))
