"""Learning curves of train.py runs (TensorBoard ``rollout/ep_rew_mean``) as one PNG.

Usage: ``python benchmarks/learning_curves.py RUN_DIR [RUN_DIR ...] --out docs/figures/learning_curves.png
[--label NAME ...] [--ref NAME=VALUE ...] [--smooth K] [--ymin Y]`` (reference lines, e.g. the
LQR's mean return; ``--smooth`` plots the moving average over K logged points).
"""

from __future__ import annotations

import argparse
import glob
import os
from pathlib import Path

import numpy as np


def read_curve(run_dir: str) -> tuple[list[int], list[float]]:
    """(steps, mean episode return) from a run directory's TensorBoard events."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(glob.glob(os.path.join(run_dir, "tb", "*", "events*")))
    if not files:
        raise ValueError(f"{run_dir}: no TensorBoard events under tb/")
    steps, vals = [], []
    for f in files:
        ea = EventAccumulator(f)
        ea.Reload()
        if "rollout/ep_rew_mean" in ea.Tags()["scalars"]:
            for e in ea.Scalars("rollout/ep_rew_mean"):
                steps.append(e.step)
                vals.append(e.value)
    return steps, vals


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--label", action="append", default=[])
    ap.add_argument("--ref", action="append", default=[], help="NAME=VALUE horizontal line")
    ap.add_argument("--out", required=True)
    ap.add_argument("--smooth", type=int, default=1, help="moving average over this many logged points")
    ap.add_argument(
        "--ymin", type=float, default=None, help="lower y limit (the first rollouts are far below)"
    )
    args = ap.parse_args(argv)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for k, run in enumerate(args.runs):
        steps, vals = read_curve(run)
        label = args.label[k] if k < len(args.label) else Path(run).name
        if args.smooth > 1 and len(vals) >= args.smooth:
            kern = np.ones(args.smooth) / args.smooth
            vals = np.convolve(vals, kern, mode="valid")
            steps = steps[args.smooth - 1 :]
        ax.plot(steps, vals, label=label, lw=1.2)
    for j, ref in enumerate(args.ref):
        name, value = ref.rsplit("=", 1)
        ax.axhline(float(value), ls="--", lw=1, color=f"C{7 + j}")
        ax.text(
            0.01,
            float(value),
            f" {name}",
            va="bottom" if j % 2 == 0 else "top",
            fontsize=8,
            transform=ax.get_yaxis_transform(),
            color=f"C{7 + j}",
        )
    if args.ymin is not None:
        ax.set_ylim(bottom=args.ymin)
    ylabel = "mean training episode return (with exploration)"
    if args.smooth > 1:
        ylabel += f",\nmoving average of {args.smooth} logs"
    ax.set(xlabel="env steps", ylabel=ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name("." + out.name + ".tmp.png")
    fig.savefig(tmp)
    os.replace(tmp, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
