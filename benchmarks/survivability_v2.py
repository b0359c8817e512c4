"""Which v2 test episodes can be survived at all: the lane's demand against the road's friction.

Usage: ``python benchmarks/survivability_v2.py [--episodes 1000] [--out DIR]``

For every test seed (``20_000_000 + k``) of ``trailer_env/TractorTrailerNonlinear-v2``, no
controller involved: the peak lateral acceleration the lane asks of a vehicle on its centre,
``max |kappa| U^2``, in units of the road's ``mu g``, at the episode's speed (``at_speed``) and
at the lowest speed the truck can have at the lane's sharpest point braking at its deceleration
capacity from the start (``braked``, the record's ``decel_capacity``; no reaction time, and the
braking takes none of the friction the bend needs, so it is a lower bound on the demand).  A
``braked`` demand above 1 asks more than the tyres can give whatever a controller does (the
lane limit leaves about 0.9 m of slack to cut the bend, so a little above 1 can still be
survived).  Next to it, each published row's success on the episode (``episodes.csv``).

Writes ``survivability.json`` and ``survivability.md`` to ``--out`` (default
``docs/benchmark/TractorTrailerNonlinear-v2``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import gymnasium as gym
import numpy as np

from agents.benchmark.report import read_episodes
from agents.benchmark.scenarios import TEST_SEED_BASE
from trailer_env._io import atomic_write, json_ready, json_text
from trailer_env.physics.params import G

ENV_ID = "trailer_env/TractorTrailerNonlinear-v2"
PUBLISHED = Path(__file__).resolve().parent.parent / "docs" / "benchmark" / "TractorTrailerNonlinear-v2"
BINS = ((0.0, 0.8), (0.8, 1.0), (1.0, 1.5), (1.5, float("inf")))


def lane_demand(env: Any, seed: int) -> dict[str, Any]:
    """The lane demand of the episode of ``seed`` (module docstring, 1.)."""
    _, info = env.reset(seed=seed)
    d = info["episode_draw"]
    core = env.unwrapped.core
    kappa = np.abs(core.K[0])
    ds = env.unwrapped.config.road_ds
    speed, mu = float(d["speed"]), float(d["mu"])
    k_peak = int(np.argmax(kappa))
    u2 = max(speed * speed - 2.0 * float(d["decel_capacity"]) * k_peak * ds, 0.0)
    peak = float(kappa[k_peak])
    return {
        "seed": seed,
        "scenario": str(d["scenario"]),
        "at_speed": peak * speed * speed / (mu * G),
        "braked": peak * u2 / (mu * G),
    }


def _bin(x: float) -> str:
    for lo, hi in BINS:
        if lo <= x < hi:
            return f"[{lo:g}, {hi:g})"
    return "nan"


def published_success(path: Path) -> dict[str, dict[int, bool]]:
    """``{controller: {seed: success}}`` of the published ``episodes.csv``."""
    stored = read_episodes(path)
    return {c: {s: r["success"] == "True" for s, r in rows.items()} for c, rows in stored.items()}


def markdown(result: dict[str, Any]) -> str:
    rows = result["demand"]
    names = result["controllers"]
    lines = [
        f"## Lane demand on {len(rows)} test seeds",
        "",
        "Peak lateral acceleration the lane asks, in units of `mu g`, at its sharpest point and the "
        "lowest speed the truck can have there, braking at its deceleration capacity from the start "
        "(`braked`: a lower bound on the demand); success % per row.",
        "",
        "| braked demand | episodes | lane changes | " + " | ".join(f"`{n}`" for n in names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for lo, hi in BINS:
        sel = [r for r in rows if lo <= r["braked"] < hi]
        cells = [f"{100 * np.mean([r['success'][n] for r in sel]):.0f}" if sel else "-" for n in names]
        lanes = sum(r["scenario"] == "lane_change" for r in sel)
        lines.append(f"| {_bin(lo)} | {len(sel)} | {lanes} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--out", type=Path, default=PUBLISHED)
    args = ap.parse_args(argv)
    if not 1 <= args.episodes <= 1000:
        ap.error(f"--episodes {args.episodes} must be in [1, 1000] (the published episodes)")
    success = published_success(PUBLISHED / "episodes.csv")
    names = [n for n in success if len(success[n]) >= args.episodes]
    env = gym.make(ENV_ID)
    rows = []
    for k in range(args.episodes):
        r = lane_demand(env, TEST_SEED_BASE + k)
        r["success"] = {n: success[n][r["seed"]] for n in names}
        rows.append(r)
    env.close()
    result: dict[str, Any] = {"env_id": ENV_ID, "controllers": names, "demand": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "survivability.json", json_text(json_ready(result)))
    md = markdown(result)
    atomic_write(args.out / "survivability.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
