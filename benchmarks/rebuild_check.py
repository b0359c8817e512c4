"""Does a ``train.py`` run rebuild a shipped model?  Weights, VecNormalize statistics, eval returns.

Usage: ``python benchmarks/rebuild_check.py RUN_DIR [--shipped ppo_v1_nonlinear | --against RUN_DIR2]``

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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--shipped", default="ppo_v1_nonlinear", help="stem under agents/models/")
    ap.add_argument("--against", type=Path, default=None, help="another run directory instead")
    args = ap.parse_args(argv)
    run = args.run_dir
    if args.against is not None:
        other = args.against
        files = (other / "model.zip", other / "vecnormalize.pkl", other / "eval.json")
        target = other.name
    else:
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
