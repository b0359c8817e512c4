"""Ablation of the v2 stability system (``esc``): each of its functions switched off in turn.

Usage: ``python benchmarks/esc_ablation_v2.py [--episodes 300] [--jobs 2] [--out DIR]``

Rows: ``esc`` (LQR steering, yaw control, roll control, sway damping on the truck's ABS), the
same without yaw stability control (``-ysc``), without roll stability control (``-rsc``),
without sway damping (``-sway``), and with none of them (the LQR's steering on the ABS: the
``abs_only`` probe).  Episodes: the tuning seeds ``1_000_000 + k`` of
``trailer_env/TractorTrailerNonlinear-v2``, the seeds ``esc``'s gains were chosen on (never
the test seeds).  Metrics and strata are the v2 benchmark's (``agents/benchmark/bench_v2.py``);
each row's return is compared with ``esc``'s, paired on the same seeds.  Writes
``esc_ablation.json`` and ``esc_ablation.md`` to ``--out`` (default
``docs/benchmark/TractorTrailerNonlinear-v2``); the published table is in ``docs/benchmark.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import gymnasium as gym

from agents.benchmark import bench_v2
from agents.benchmark.metrics import paired_comparison
from agents.benchmark.scenarios import TUNING_SEED_BASE
from agents.controllers.esc_v2 import StabilityV2
from trailer_env._io import atomic_write, json_ready, json_text

ENV_ID = "trailer_env/TractorTrailerNonlinear-v2"
VARIANTS: dict[str, dict[str, bool]] = {
    "esc": {},
    "-ysc": {"ysc": False},
    "-rsc": {"rsc": False},
    "-sway": {"sway": False},
    "none (abs_only)": {"ysc": False, "rsc": False, "sway": False},
}


def markdown(result: dict[str, Any], episodes: int) -> str:
    """The ablation table and success per stratum."""
    lines = [
        f"## `esc` ablation on {episodes} tuning seeds (`{TUNING_SEED_BASE} + k`)",
        "",
        "| variant | return | vs `esc`, paired | success | collision | rollover | jackknife "
        "| decel delivered |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, e in result.items():
        vs = e.get("vs_esc")
        paired = (
            ""
            if vs is None
            else f"{vs['mean_diff']:+.1f} [{vs['mean_diff_ci95'][0]:+.1f}, {vs['mean_diff_ci95'][1]:+.1f}]"
        )
        lines.append(
            f"| {name} | {e['return_mean']:.1f} | {paired} | {e['success_rate']:.1%} | "
            f"{e['collision_rate']:.1%} | {e['rollover_rate']:.1%} | {e['jackknife_rate']:.1%} | "
            f"{e['decel_delivered']:.3f} |"
        )
    strata = [s for s in bench_v2.STRATA if any(s in e["strata"] for e in result.values())]
    lines += ["", "| stratum | " + " | ".join(result) + " |", "|---|" + "---|" * len(result)]
    for s in strata:
        cells = [
            f"{e['strata'][s]['success_rate']:.0%}" if s in e["strata"] else "-" for e in result.values()
        ]
        lines.append(f"| {s} ({result['esc']['strata'][s]['episodes']}) | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).resolve().parents[1] / "docs" / "benchmark" / "TractorTrailerNonlinear-v2",
    )
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.jobs < 1:
        ap.error("--episodes and --jobs must be >= 1")
    cfg = gym.make(ENV_ID).unwrapped.config
    ctrls = {name: StabilityV2(cfg, **kw) for name, kw in VARIANTS.items()}
    seeds = [TUNING_SEED_BASE + k for k in range(args.episodes)]
    per = bench_v2._run_all(ENV_ID, ctrls, seeds, args.jobs)
    result = {name: bench_v2.aggregate(rows) for name, rows in per.items()}
    ref = [r["return"] for r in per["esc"]]
    for name, rows in per.items():
        if name != "esc":
            result[name]["vs_esc"] = paired_comparison([r["return"] for r in rows], ref)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "esc_ablation.json", json_text(json_ready(result)))
    md = markdown(result, args.episodes)
    atomic_write(args.out / "esc_ablation.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
