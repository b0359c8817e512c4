"""The v2 benchmark with the trailer axle's lane offset measured on the lane behind the tractor.

Usage: ``python benchmarks/trailer_offset_v2.py [--episodes 1000] [--jobs 2] [--out DIR]``

The v2 task ends an episode as a lane departure when the worse of the tractor cg's and the
trailer axle's offsets leaves the lane.  It measures the trailer axle's offset with the lane's
curvature at the tractor taken for the whole length behind it (``trailer_offset="tangent"``):
exact on a constant bend, wrong by up to 1.4 m where the curvature changes within the
combination's length (a bend's start and end, a lane change;
``tests/physics/test_lane_offset.py``).  ``trailer_offset="lane"`` integrates the lane's own
curvature behind the tractor.  This script runs the published v2 rows on the test seeds
(``20_000_000 + k``) with ``trailer_offset="lane"`` and compares them, paired, with the
published episodes (``docs/benchmark/TractorTrailerNonlinear-v2/episodes.csv``, the tangent
rule): success, return and lane departures per row, success per stratum.  Writes
``trailer_offset.json`` and ``trailer_offset.md`` to ``--out`` (default: the published
directory).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

import trailer_env  # noqa: F401
from agents.benchmark import bench_v2
from agents.benchmark.metrics import paired_comparison
from agents.benchmark.report import read_episodes
from agents.benchmark.scenarios import TEST_SEED_BASE
from agents.loading import load_controller
from trailer_env._io import atomic_write, json_ready, json_text

ENV_ID = "trailer_env/TractorTrailerNonlinear-v2"
PUBLISHED = Path(__file__).resolve().parent.parent / "docs" / "benchmark" / "TractorTrailerNonlinear-v2"
ROWS = ("esc", "abs_only", "nobrake", "fullbrake", "zero", "ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian")


def published(path: Path, names: tuple[str, ...], episodes: int) -> dict[str, list[dict[str, Any]]]:
    """The published rows of ``names`` on the first ``episodes`` test seeds, in seed order."""
    stored = read_episodes(path)
    out: dict[str, list[dict[str, Any]]] = {}
    for n in names:
        rows = stored.get(n, {})
        out[n] = [
            {
                "scenario": r["scenario"],
                "return": float(r["return"]),
                "termination": r["termination"],
                "success": r["success"] == "True",
            }
            for s, r in sorted(rows.items())
            if s < TEST_SEED_BASE + episodes
        ]
    return out


def compare(tangent: list[dict[str, Any]], lane: list[dict[str, Any]]) -> dict[str, Any]:
    """One row's figures under both rules, paired on the seeds."""
    vs = paired_comparison([r["return"] for r in lane], [r["return"] for r in tangent])
    strata: dict[str, list[tuple[bool, bool]]] = {}
    for t, x in zip(tangent, lane, strict=True):
        strata.setdefault(bench_v2.stratum(t["scenario"]), []).append((t["success"], x["success"]))
    return {
        "success_tangent": float(np.mean([r["success"] for r in tangent])),
        "success_lane": float(np.mean([r["success"] for r in lane])),
        "return_tangent": float(np.mean([r["return"] for r in tangent])),
        "return_lane": float(np.mean([r["return"] for r in lane])),
        "return_diff": vs["mean_diff"],
        "return_diff_ci95": vs["mean_diff_ci95"],
        "departures_tangent": sum(r["termination"] == "lane_departure" for r in tangent),
        "departures_lane": sum(r["termination"] == "lane_departure" for r in lane),
        "strata": {
            s: {
                "episodes": len(v),
                "tangent": float(np.mean([a for a, _ in v])),
                "lane": float(np.mean([b for _, b in v])),
            }
            for s, v in sorted(strata.items())
        },
    }


def markdown(result: dict[str, Any], episodes: int) -> str:
    lines = [
        f'## v2 with `trailer_offset="lane"` on {episodes} test seeds, '
        "against the published rows (tangent rule)",
        "",
        "| row | success, tangent -> lane | return, tangent -> lane | paired return change "
        "| lane departures |",
        "|---|---|---|---|---|",
    ]
    for name, e in result.items():
        lo, hi = e["return_diff_ci95"]
        lines.append(
            f"| {name} | {e['success_tangent']:.1%} -> {e['success_lane']:.1%} | "
            f"{e['return_tangent']:.1f} -> {e['return_lane']:.1f} | "
            f"{e['return_diff']:+.1f} [{lo:+.1f}, {hi:+.1f}] | "
            f"{e['departures_tangent']} -> {e['departures_lane']} |"
        )
    strata = list(next(iter(result.values()))["strata"])
    lines += ["", "Success per stratum, tangent -> lane:", "", "| stratum | " + " | ".join(result) + " |"]
    lines.append("|---|" + "---|" * len(result))
    for s in strata:
        cells = [f"{e['strata'][s]['tangent']:.0%} -> {e['strata'][s]['lane']:.0%}" for e in result.values()]
        lines.append(
            f"| {s} ({result[next(iter(result))]['strata'][s]['episodes']}) | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--rows", default=",".join(ROWS), help="comma-separated published rows")
    ap.add_argument("--out", type=Path, default=PUBLISHED)
    args = ap.parse_args(argv)
    if not 1 <= args.episodes <= 1000 or args.jobs < 1:
        ap.error("--episodes must be in [1, 1000] (the published episodes) and --jobs >= 1")
    names = tuple(n.strip() for n in args.rows.split(",") if n.strip())
    unknown = sorted(set(names) - set(ROWS))
    if unknown:
        ap.error(f"--rows {unknown}: not published rows; choose from {', '.join(ROWS)}")
    tangent = published(PUBLISHED / "episodes.csv", names, args.episodes)
    seeds = [TEST_SEED_BASE + k for k in range(args.episodes)]
    ctrls = {n: load_controller(n, ENV_ID) for n in names}
    lane = bench_v2._run_all(ENV_ID, ctrls, seeds, args.jobs, env_kwargs={"trailer_offset": "lane"})
    result = {n: compare(tangent[n], lane[n]) for n in names}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "trailer_offset.json", json_text(json_ready(result)))
    md = markdown(result, args.episodes)
    atomic_write(args.out / "trailer_offset.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
