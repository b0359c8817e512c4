"""Learning curves from evaluation: every checkpoint of ``train.py`` runs on the validation seeds.

Usage::

    python benchmarks/checkpoint_curves.py RUN_DIR [RUN_DIR ...] --episodes 100 \\
        --json docs/training/curves_v1.json --out docs/figures/learning_curves_v1.png \\
        [--label NAME ...] [--levels lqr,esc] [--oracle FILE] [--jobs 2]

Each checkpoint (``checkpoints/rl_model_<steps>_steps.zip`` with its VecNormalize statistics
and the run's residual composition) drives the deterministic policy on the validation seeds
``10_000_000 + k``, ``k < episodes`` (the seeds of ``eval.json``; never the test seeds), and
the classical controllers named by ``--levels`` run on the same seeds.  ``--oracle FILE`` adds
the oracle's level from a results file of ``python -m agents.benchmark.oracle_results`` that
covers these seeds.

The wall time of a checkpoint is read from the run's TensorBoard events (the wall clock of the
first logged scalar at or after the checkpoint's step, minus that of the first scalar), so it
is the training time the run really took on its machine.  The JSON holds, per run, the curve
(steps, wall seconds, mean return, success and jackknife rates) and the first checkpoint whose
mean return and success rate are both at least ``esc``'s (when ``esc`` is a level).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def checkpoint_steps(run_dir: Path) -> list[int]:
    """Step counts of the run's checkpoints, ascending."""
    steps = []
    for p in (run_dir / "checkpoints").glob("rl_model_*_steps.zip"):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", p.name)
        if m:
            steps.append(int(m.group(1)))
    if not steps:
        raise ValueError(f"{run_dir}: no checkpoints/rl_model_<steps>_steps.zip")
    return sorted(steps)


def wall_clock(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, seconds since the first log)`` of the run's TensorBoard scalars."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    pts: list[tuple[int, float]] = []
    for f in sorted(glob.glob(os.path.join(run_dir, "tb", "*", "events*"))):
        ea = EventAccumulator(f)
        ea.Reload()
        for tag in ea.Tags()["scalars"]:
            pts.extend((e.step, e.wall_time) for e in ea.Scalars(tag))
    if not pts:
        return np.zeros(0, np.int64), np.zeros(0)
    pts.sort()
    steps = np.array([p[0] for p in pts], np.int64)
    wall = np.array([p[1] for p in pts])
    return steps, wall - wall.min()


#: the figures of a v2 evaluation beside the return and the rates (the curves' extra panels)
V2_KEYS = ("decel_delivered", "mean_cost", "collision_rate", "rollover_rate")


def _summary(res: dict[str, Any]) -> dict[str, Any]:
    keys = ("mean_return", "success_rate", "jackknife_rate", "lane_departure_rate")
    keys += tuple(k for k in V2_KEYS if k in res)
    return {k: res[k] for k in keys} | {"returns": res["returns"]}


def _eval_checkpoint(task: tuple[str, int, str, list[int]]) -> dict[str, Any]:
    run, steps, env_id, seeds = task
    from agents.benchmark.evaluation import evaluate
    from agents.loading import load_checkpoint

    return _summary(evaluate(load_checkpoint(run, steps, env_id), env_id, seeds))


def _eval_level(task: tuple[str, str, list[int]]) -> dict[str, Any]:
    name, env_id, seeds = task
    from agents.benchmark.evaluation import evaluate
    from agents.loading import load_controller

    return _summary(evaluate(load_controller(name, env_id), env_id, seeds))


def _oracle_level(
    path: str, seeds: list[int], ap: argparse.ArgumentParser, env_id: str | None = None
) -> dict[str, Any]:
    """``{mode: level}`` of an oracle results file on ``seeds`` (all of them must be in it); a v2
    oracle's file (it has a behaviour ``key``) must be current for ``env_id``'s oracle."""
    data = json.loads(Path(path).read_text())
    if env_id is not None and "key" in data:
        from agents.benchmark import oracle_v2

        key = oracle_v2.current_key(env_id, data.get("every", 20), data.get("settings"))
        if data["key"] != key:
            ap.error(f"--oracle {path} is stale (key {data['key']}, the oracle's now {key}): regenerate it")
    by_seed = {int(e["seed"]): e for e in data["episodes"]}
    missing = [s for s in seeds if s not in by_seed]
    if missing:
        ap.error(f"--oracle {path} misses {len(missing)} of the seeds (first {missing[0]})")
    eps = [by_seed[s] for s in seeds]
    level = {
        "mean_return": float(np.mean([e["return"] for e in eps])),
        "success_rate": float(np.mean([bool(e["success"]) for e in eps])),
        "jackknife_rate": float(np.mean([e["termination"] == "jackknife" for e in eps])),
    }
    # the v2 oracle's rows (agents.benchmark.oracle_v2) carry the v2 episode metrics too
    if all("decel_delivered" in e and "cost" in e for e in eps):
        dd = np.array([np.nan if e["decel_delivered"] is None else e["decel_delivered"] for e in eps], float)
        level["decel_delivered"] = float(np.nanmean(dd)) if np.isfinite(dd).any() else float("nan")
        level["mean_cost"] = float(np.mean([e["cost"] for e in eps]))
    return {data["mode"]: level}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", type=Path, help="run directories (not with --replot)")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--label", action="append", default=[])
    ap.add_argument("--levels", default="lqr,esc", help="comma-separated classical controllers")
    ap.add_argument(
        "--oracle",
        default=None,
        help="oracle results JSON (python -m agents.benchmark.oracle_results; on v2: "
        "python -m agents.benchmark.oracle_v2 --split validation)",
    )
    ap.add_argument("--json", required=True, type=Path)
    ap.add_argument("--out", default=None, type=Path, help="PNG of the curves")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument(
        "--replot",
        action="store_true",
        help="take the curves and levels from an existing --json file (add --oracle's level) and plot",
    )
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes {args.episodes} must be >= 1")

    import trailer_env  # noqa: F401
    from agents.benchmark.evaluation import eval_seeds

    seeds = eval_seeds(args.episodes)
    if args.replot:
        data = json.loads(args.json.read_text())
        if args.oracle:
            seeds_used = eval_seeds(data["seeds"]["count"])
            data["levels"].update(_oracle_level(args.oracle, seeds_used, ap, data["env_id"]))
            args.json.write_text(json.dumps(data, indent=1) + "\n")
        if args.out is not None:
            plot(data, args.out)
        return 0
    if not args.runs:
        ap.error("give the run directories (or --replot with an existing --json)")
    env_ids = {json.loads((r / "args.json").read_text())["args"]["env_id"] for r in args.runs}
    if len(env_ids) != 1:
        ap.error(f"the runs are on different env ids: {sorted(env_ids)}")
    env_id = env_ids.pop()
    tasks = [(str(r), s, env_id, seeds) for r in args.runs for s in checkpoint_steps(r)]
    level_names = [n for n in args.levels.split(",") if n]
    level_tasks = [(n, env_id, seeds) for n in level_names]
    if args.jobs > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(args.jobs) as pool:
            evals = pool.map(_eval_checkpoint, tasks, chunksize=1)
            levels = dict(zip(level_names, pool.map(_eval_level, level_tasks), strict=True))
    else:
        evals = [_eval_checkpoint(t) for t in tasks]
        levels = {n: _eval_level(t) for n, t in zip(level_names, level_tasks, strict=True)}
    if args.oracle:
        levels.update(_oracle_level(args.oracle, seeds, ap, env_id))
    out: dict[str, Any] = {"env_id": env_id, "seeds": {"first": seeds[0], "count": len(seeds)}}
    out["levels"] = {n: {k: v for k, v in lv.items() if k != "returns"} for n, lv in levels.items()}
    out["runs"] = {}
    k = 0
    for i, run in enumerate(args.runs):
        label = args.label[i] if i < len(args.label) else run.name
        tb_steps, tb_wall = wall_clock(run)
        curve = []
        for s in checkpoint_steps(run):
            ev = evals[k]
            k += 1
            j = int(np.searchsorted(tb_steps, s)) if tb_steps.size else 0
            wall = float(tb_wall[min(j, tb_steps.size - 1)]) if tb_steps.size else None
            curve.append({"steps": s, "wall_seconds": wall} | {a: b for a, b in ev.items() if a != "returns"})
        first = None
        if "esc" in levels:
            esc = levels["esc"]
            for c in curve:
                if c["mean_return"] >= esc["mean_return"] and c["success_rate"] >= esc["success_rate"]:
                    first = {"steps": c["steps"], "wall_seconds": c["wall_seconds"]}
                    break
        out["runs"][label] = {"run_dir": run.name, "curve": curve, "first_at_least_esc": first}
        print(f"{label}:")
        for c in curve:
            print(
                f"  {c['steps']:>10d} steps  {c['wall_seconds'] or 0:7.0f} s  "
                f"return {c['mean_return']:7.2f}  success {c['success_rate']:.0%}  "
                f"jackknife {c['jackknife_rate']:.0%}"
            )
        print(f"  first checkpoint at least esc: {first}")
    for n, lv in levels.items():
        extra = "".join(f"  {k} {lv[k]:.3f}" for k in V2_KEYS if k in lv)
        print(f"{n}: return {lv['mean_return']:.2f}  success {lv['success_rate']:.0%}{extra}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    if args.out is not None:
        plot(out, args.out)
    return 0


def plot(data: dict[str, Any], path: Path) -> None:
    """Mean validation return of every checkpoint, with the levels as dashed lines; on a v2 id
    also the success rate, ``decel_delivered`` and the episode cost, a panel each."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    first = next(iter(data["runs"].values()))["curve"][0]
    panels = [("mean_return", "mean return")]
    if "decel_delivered" in first:
        panels += [("success_rate", "success rate"), ("decel_delivered", "decel_delivered"),
                   ("mean_cost", "cost per episode")]  # fmt: skip
    fig = Figure(figsize=(7.5, 4.2) if len(panels) == 1 else (11.0, 7.5), dpi=110)
    FigureCanvasAgg(fig)
    n = data["seeds"]["count"]
    colors = {"lqr": "C7", "esc": "C3", "abs_only": "C8", "oracle": "k", "oracle_clairvoyant": "0.4"}
    for p, (key, label_y) in enumerate(panels):
        ax = fig.add_subplot(1, 1, 1) if len(panels) == 1 else fig.add_subplot(2, 2, p + 1)
        for label, run in data["runs"].items():
            xs = [c["steps"] / 1e6 for c in run["curve"]]
            ax.plot(xs, [c[key] for c in run["curve"]], marker=".", lw=1.3, label=label)
        for j, (name, lv) in enumerate(data["levels"].items()):
            if key not in lv:
                continue
            ax.axhline(lv[key], ls="--", lw=1, color=colors.get(name, f"C{5 + j}"))
            ax.text(0.995, lv[key], f"{name} {lv[key]:.3g} ", ha="right", va="bottom", fontsize=8,
                    transform=ax.get_yaxis_transform(), color=colors.get(name, f"C{5 + j}"))  # fmt: skip
        ax.set(xlabel="env steps [millions]", ylabel=f"{label_y}, {n} validation seeds")
        ax.grid(True, alpha=0.3)
        if p == 0:
            ax.set_title(data["env_id"], fontsize=9)
            ax.legend(fontsize=8, loc="lower right")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name("." + path.name + ".tmp.png")
    fig.savefig(tmp)
    os.replace(tmp, path)
    print(f"wrote {path}")


if __name__ == "__main__":
    raise SystemExit(main())
