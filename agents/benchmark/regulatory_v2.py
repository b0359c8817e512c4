"""The regulatory and literature suite of the v2 task: each test as published, pass or fail per
controller, in the look of a homologation report.

    python -m agents.benchmark.regulatory_v2 --controllers esc,ppo,abs_only,nobrake,fullbrake,zero \\
        --oracle --jobs 2 --out docs/benchmark/TractorTrailerNonlinear-v2/regulatory

Every test is a set of runs of ``trailer_env/TractorTrailerNonlinear-v2`` fixed by reset options
(seeds ``50_000_000 + k``: only the sensors' noise, the hitch-angle bias and the driver's
unfixed traits differ between the runs of a test) and a pass rule.  The tests and where they
depart from the published procedure (``docs/sources.md``, "Regulatory tests"):

``fmvss121_bic_<abs>``  FMVSS 121 S5.3.6 braking-in-a-curve: 500 ft (152.4 m) radius, wet, peak
    friction 0.5, a full application for the whole stop from 30 mph (13.4 m/s), laden; pass: 3 of
    4 stops in the lane.  Run with the ABS working and with each ABS fault (``trailer_fault``,
    ``drive_fault``, ``none``: the standard's ABS-malfunction cases).  The full application is
    the v2 driver's panic stop for a stopped obstacle 45 m ahead (reaction 0.3 s; the plan to
    stop 16 m short of it asks more than 0.3 g, so the driver stamps): a stop in the lane ends
    well short of it, so the test is about the lane, not the gap.  "30 mph or 75 % of the drive-through speed,
    whichever is less": 30 mph is used (the drive-through speed of the laden truck on that
    radius is far above 40 mph).  The lane: the env's lane limit (the van's edge 0.5 m over the
    line of a 3.65 m lane), a little wider than "inside the 12 ft lane".
``fmvss136_jturn``  FMVSS 136 S7 J-turn: straight entry into a 150 ft (45.7 m) radius curve,
    dry, peak friction 0.9, laden; 8 runs, 4 each direction, at 35 mph (15.6 m/s, 1.3 times a
    27 mph reference speed); pass (6 of 8): speed <= 29 mph 3.0 s and <= 28 mph 4.0 s after the
    start gate (the curve's start), no lane departure, rollover or jackknife before 120 deg of
    the curve.  The driver holds the speed (cruise control): slowing down is the stability
    system's.  The standard's test series over speeds is one speed here.  The steering is the
    agent's (the v2 action space): at most ``steer_cmd_max`` = 0.1 rad of road-wheel angle, less
    than the 150 ft radius needs (wheelbase / radius = 0.12 rad before understeer), so every
    controller leaves the lane in the curve: a limit of the v2 task, reported as such.
``pbs_brake_in_turn``  Swedish PBS proposal (OpenPBS): brake to rest from 80 km/h entering a
    200 m curve on mu 0.35, laden; pass: 3 of 4 stops in the lane.  The driver's plan brakes
    at the road's capacity for a stopped obstacle 110 m ahead.
``mu_split_stop``  a straight stop from 80 km/h on a split road (peak friction 0.8, the left
    wheels 0.2), panic application for an obstacle 80 m ahead; pass: 3 of 4 stops in the lane
    (ECE R13 annex 13's split-road test asks the same of an ABS: no wheel leaves the lane).

A test none of the portfolio's policies can pass (the rollout oracle fails it too) is marked
``infeasible?`` in the table: it says so, and is never hidden.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.benchmark.evaluation import run_episode
from trailer_env._io import atomic_write, json_ready, json_text

__all__ = ["Test", "TESTS", "run_test", "run_suite", "markdown", "main"]

ENV_ID = "trailer_env/TractorTrailerNonlinear-v2"
SEED_BASE = 50_000_000
MPH = 0.44704
LADEN = {"payload_mass": 20_000.0}


@dataclass(frozen=True)
class Test:
    """One test: its runs (reset options), the pass rule and the published criterion."""

    name: str
    criterion: str
    runs: tuple[dict[str, Any], ...]
    need: int  #: runs that must pass
    kind: str = "stop"  #: "stop" (a stop in the lane) or "jturn" (the FMVSS 136 speed gates)
    extra: dict[str, float] = field(default_factory=dict)


def _bic(abs_state: str) -> Test:
    opts = {"curvature": 1.0 / 152.4, "mu": 0.5, "speed": 30 * MPH, "abs_state": abs_state, "gust": None,
            "hazard": ("stopped", 1.0, 45.0, 0.0, 0.3, 16.0), **LADEN}  # fmt: skip
    return Test(f"fmvss121_bic_{abs_state}", "FMVSS 121 S5.3.6: 3 of 4 stops from 30 mph in the lane, "
                "500 ft radius, peak mu 0.5", (opts,) * 4, 3)  # fmt: skip


def _jturn() -> tuple[Test]:
    runs = tuple(
        {"curvature": sign / 45.72, "mu": 0.9, "speed": 35 * MPH, "abs_state": "ok", "gust": None,
         "hazard": None, **LADEN}
        for sign in (1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0)
    )  # fmt: skip
    return (
        Test("fmvss136_jturn", "FMVSS 136 S7: 6 of 8 runs at <= 29 mph 3 s and <= 28 mph 4 s after the "
             "gate, in the lane to 120 deg; 150 ft radius, mu 0.9", runs, 6, "jturn",
             {"gate": 30.0, "arc": 45.72 * np.radians(120.0), "v3": 29 * MPH, "v4": 28 * MPH}),
    )  # fmt: skip


TESTS: tuple[Test, ...] = (
    *(_bic(a) for a in ("ok", "trailer_fault", "drive_fault", "none")),
    *_jturn(),
    Test("pbs_brake_in_turn", "Swedish PBS: brake to rest from 80 km/h in a 200 m curve, mu 0.35; "
         "3 of 4 stops in the lane",
         ({"curvature": 1.0 / 200.0, "mu": 0.35, "speed": 80 / 3.6, "abs_state": "ok", "gust": None,
           "hazard": ("stopped", 1.0, 110.0, 0.0, 0.3, 8.0), **LADEN},) * 4, 3),
    Test("mu_split_stop", "split road 0.8 / 0.2 (left), panic stop from 80 km/h: 3 of 4 stops in the lane",
         ({"curvature": 0.0, "mu": 0.8, "left_friction_share": 0.25, "speed": 80 / 3.6, "abs_state": "ok",
           "gust": None, "hazard": ("stopped", 1.0, 80.0, 0.0, 0.3, 5.0), **LADEN},) * 4, 3),
)  # fmt: skip


def judge(test: Test, rec: dict[str, Any]) -> dict[str, Any]:
    """One run's verdict and the figures it rests on."""
    infos = rec["infos"]
    term = str(infos[-1].get("termination", "none"))
    out: dict[str, Any] = {"termination": term, "return": float(np.sum(rec["rewards"]))}
    if test.kind == "stop":
        out["pass"] = term == "stopped"
        return out
    s = np.array([float(f["state"]["s"]) for f in infos])
    u = np.array([float(f["state"]["u"]) for f in infos])
    t = np.array([float(f["t"]) for f in infos])
    gate, arc = test.extra["gate"], test.extra["arc"]
    i0 = int(np.argmax(s >= gate)) if (s >= gate).any() else None
    if i0 is None:
        out["pass"] = False
        return out
    t0 = t[i0]
    u3 = float(np.interp(t0 + 3.0, t, u)) if t[-1] >= t0 + 3.0 else float(u[-1])
    u4 = float(np.interp(t0 + 4.0, t, u)) if t[-1] >= t0 + 4.0 else float(u[-1])
    reached = bool((s >= gate + arc).any())
    failed = term in ("lane_departure", "rollover", "jackknife", "spin_out", "collision")
    out |= {"speed_3s": u3, "speed_4s": u4, "reached_120deg": reached}
    out["pass"] = bool(u3 <= test.extra["v3"] and u4 <= test.extra["v4"] and (reached or not failed))
    return out


def run_test(test: Test, controller: Any, max_steps: int = 300) -> dict[str, Any]:
    """Every run of ``test`` with ``controller``: the verdicts and the test's pass."""
    env = gym.make(ENV_ID, max_episode_steps=max_steps)
    try:
        runs = [judge(test, run_episode(env, controller, SEED_BASE + k, options=opts))
                for k, opts in enumerate(test.runs)]  # fmt: skip
    finally:
        env.close()
    passed = sum(r["pass"] for r in runs)
    return {"runs": runs, "passed": passed, "of": len(runs), "need": test.need, "pass": passed >= test.need}


_POOL: dict[str, Any] = {}


def _job(name: str, test_name: str) -> tuple[str, str, dict[str, Any]]:
    test = next(t for t in TESTS if t.name == test_name)
    return name, test_name, run_test(test, _POOL[name])


def run_suite(controllers: dict[str, Any], jobs: int = 1) -> dict[str, dict[str, Any]]:
    """``{controller: {test: result}}`` for every test of :data:`TESTS`."""
    tasks = [(c, t.name) for c in controllers for t in TESTS]
    _POOL.clear()
    _POOL.update(controllers)
    if jobs > 1 and "fork" in mp.get_all_start_methods():
        with ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork")) as pool:
            done = list(pool.map(_job, *zip(*tasks, strict=True)))
    else:
        done = [_job(c, t) for c, t in tasks]
    out: dict[str, dict[str, Any]] = {c: {} for c in controllers}
    for c, t, r in done:
        out[c][t] = r
    return out


def markdown(result: dict[str, dict[str, Any]], oracle: str | None = None) -> str:
    """The pass/fail table: a row per test, a column per controller (passed runs of all)."""
    names = list(result)
    lines = ["| test | criterion | " + " | ".join(f"`{n}`" for n in names) + " |",
             "|---|---|" + "---|" * len(names)]  # fmt: skip
    for t in TESTS:
        cells = []
        for n in names:
            r = result[n][t.name]
            cells.append(f"{'**PASS**' if r['pass'] else 'fail'} {r['passed']}/{r['of']}")
        label = t.name
        if oracle is not None and oracle in result and not result[oracle][t.name]["pass"]:
            label += " (infeasible?)"
        lines.append(f"| {label} | {t.criterion} | " + " | ".join(cells) + " |")
    totals = [sum(result[n][t.name]["pass"] for t in TESTS) for n in names]
    lines.append(f"| **tests passed** | of {len(TESTS)} | " + " | ".join(f"**{k}**" for k in totals) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    doc = (__doc__ or "").splitlines()[0]
    ap = argparse.ArgumentParser(prog="python -m agents.benchmark.regulatory_v2", description=doc)
    ap.add_argument("--controllers", default="esc,ppo,abs_only,nobrake,fullbrake,zero")
    ap.add_argument("--oracle", action="store_true", help="also the rollout oracle (a few minutes)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs} must be >= 1")
    from agents.loading import load_controller

    controllers: dict[str, Any] = {}
    for item in args.controllers.split(","):
        label, _, path = item.partition("=")
        controllers[label] = load_controller(path or label, ENV_ID)
    oracle = None
    if args.oracle:
        from agents.benchmark.oracle_v2 import build

        oracle = "oracle_clairvoyant"
        controllers[oracle] = build(ENV_ID)
    result = run_suite(controllers, args.jobs)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "regulatory.json", json_text(json_ready(result)))
    md = markdown(result, oracle)
    atomic_write(args.out / "regulatory.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
