"""Does a ``train.py`` run rebuild a shipped model?  Weights, VecNormalize statistics, eval returns.

Usage: ``python benchmarks/rebuild_check.py RUN_DIR [--shipped STEM | --against RUN_DIR2]``

Without either, the shipped model is the one the run's ``args.json`` names: its env id's
version, the linear or nonlinear model, PPO-Lagrangian when it had a cost limit, else its seed
(1: ``ppo``, 2: ``ppo_seed2``, 3: ``ppo_seed3``). So after ``make run``,
``python benchmarks/rebuild_check.py runs/<run>`` checks it against ``ppo_v2_nonlinear``.

Compares the run's ``model.zip`` (every policy tensor), ``vecnormalize.pkl`` (observation mean
and variance, return variance, counts) and ``eval.json`` (every controller's per-episode
returns) with ``agents/models/<shipped>.*``.  Prints, per part, ``identical`` or the largest
absolute difference, and exits 0 only when all three are identical.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def weights_diff(a: Path, b: Path) -> float:
    """Largest absolute difference over the policy tensors of two SB3 model files."""
    from stable_baselines3 import PPO

    sa = PPO.load(str(a), device="cpu").policy.state_dict()
    sb = PPO.load(str(b), device="cpu").policy.state_dict()
    if sa.keys() != sb.keys():
        return float("inf")
    return max(float((sa[k] - sb[k]).abs().max()) if sa[k].shape == sb[k].shape else float("inf") for k in sa)


def vecnorm_diff(a: Path, b: Path) -> float:
    """Largest absolute difference of the running statistics of two VecNormalize pickles."""
    with open(a, "rb") as fa, open(b, "rb") as fb:
        va, vb = pickle.load(fa), pickle.load(fb)  # noqa: S301 (our own files)
    parts = []
    for name in ("obs_rms", "ret_rms"):
        ra, rb = getattr(va, name), getattr(vb, name)
        for field in ("mean", "var", "count"):
            x, y = np.asarray(getattr(ra, field)), np.asarray(getattr(rb, field))
            parts.append(float(np.max(np.abs(x - y))) if x.shape == y.shape else float("inf"))
    return max(parts)


def eval_diff(a: Path, b: Path) -> float:
    """Largest absolute difference of the per-episode returns of two eval.json files."""
    ea, eb = json.loads(a.read_text())["controllers"], json.loads(b.read_text())["controllers"]
    if ea.keys() != eb.keys():
        return float("inf")
    return max(
        float(np.max(np.abs(np.subtract(ea[c]["returns"], eb[c]["returns"]))))
        if len(ea[c]["returns"]) == len(eb[c]["returns"])
        else float("inf")
        for c in ea
    )


def shipped_name(args: dict) -> str | None:
    """The shipped model's name (``ppo``, ``ppo_seed2``, ...) a run's ``args.json`` stands for,
    or ``None`` when it stands for none (another seed, or a linear run with a cost limit)."""
    from trailer_env.tasks import task

    linear = task(str(args["env_id"])).model == "linear"
    if float(args.get("cost_limit", -1.0)) >= 0.0:
        return None if linear else "ppo_lagrangian"
    if linear:
        return "ppo_linear" if int(args["seed"]) == 1 else None
    return {1: "ppo", 2: "ppo_seed2", 3: "ppo_seed3"}.get(int(args["seed"]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument(
        "--shipped", default=None, help="stem under agents/models/ (default: the one its args.json names)"
    )
    ap.add_argument("--against", type=Path, default=None, help="another run directory instead")
    args = ap.parse_args(argv)
    run = args.run_dir
    if args.against is not None:
        other = args.against
        files = (other / "model.zip", other / "vecnormalize.pkl", other / "eval.json")
        target = other.name
    else:
        if args.shipped is None:
            from agents.controllers.ppo import shipped_model_stem

            path = run / "args.json"
            if not path.is_file():
                ap.error(f"{run} has no args.json to name its shipped model; pass --shipped STEM")
            recorded = json.loads(path.read_text()).get("args", {})
            name = shipped_name(recorded)
            if name is None:
                ap.error(f"{run}: no shipped model was trained with its arguments; pass --shipped STEM")
            try:
                args.shipped = shipped_model_stem(name, str(recorded["env_id"]))
            except ValueError as exc:
                ap.error(f"{run}: {exc}; pass --shipped STEM")
        stem = ROOT / "agents" / "models" / args.shipped
        files = (stem.with_suffix(".zip"), Path(f"{stem}.vecnormalize.pkl"), Path(f"{stem}.eval.json"))
        target = f"agents/models/{args.shipped}"
    missing = [p for p in (run / "model.zip", run / "vecnormalize.pkl", run / "eval.json") if not p.exists()]
    if missing:
        ap.error(f"{run} is not a finished run directory (missing {', '.join(p.name for p in missing)})")
    rows = {
        "policy weights": weights_diff(run / "model.zip", files[0]),
        "VecNormalize statistics": vecnorm_diff(run / "vecnormalize.pkl", files[1]),
        "eval.json returns": eval_diff(run / "eval.json", files[2]),
    }
    for name, d in rows.items():
        print(f"{name:26s} {'identical' if d == 0.0 else f'max abs difference {d:.3g}'}")
    same = all(d == 0.0 for d in rows.values())
    print(f"{run.name} {'rebuilds' if same else 'does not rebuild'} {target} bit for bit")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
