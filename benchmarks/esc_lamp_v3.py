"""A classical reference for the ABS lamp on v3: ``esc`` whose curve-speed control slows for
bends while an ABS malfunction lamp is lit (``StabilityV2(lamp_curve_ay=...)``, its module
docstring, (e)).

Usage: ``python benchmarks/esc_lamp_v3.py [--tuning-episodes 300] [--test-episodes 1000]
[--jobs 2] [--out DIR]`` (2 min on 2 cores).

Why: on the v3 suites ``fullbrake`` passes more feasible runs than ``esc``, and in the
jackknife suite's brake-in-a-turn cells with a faulty ABS group ``esc`` jackknifes where a
slower bend entry stops in the lane.  Whether a simple rule recovers that, and how much of the
learned rows' lead over ``esc`` it recovers on the random suite, is a question about the
task and its baseline, answered here with a rule chosen without a test seed or a test case:

1. **Choice** (tuning seeds ``1_000_000 + k`` of the random suite, and the jackknife suite's
   validation brake-in-a-turn cases): the target ``lamp_curve_ay`` over :data:`LEVELS` (shares of
   ``g``); the chosen one is the best mean return on the tuning seeds (its validation cases are
   reported beside it, not used to choose).
2. **Report** on the v3 test seeds ``20_000_000 + k`` and the test suites: the chosen rule
   against ``esc`` and against the stored rows of the published v3 benchmark
   (``docs/benchmark/TractorTrailerNonlinear-v3/episodes.csv``, ``regulatory/regulatory.json``:
   the PPO rows and the oracle), paired on the same seeds and runs.  ``esc`` is re-run too and
   must reproduce its stored rows exactly (else the stored tables are stale and the script
   stops), and so must the chosen rule where the table holds an ``esc_lamp`` row.  The rule is a
   member of v3's oracle portfolio (``docs/oracle.md``), so the oracle bounds it episode by
   episode; the paired CI and the episodes the rule succeeds in and the oracle fails are
   reported all the same.

Writes ``esc_lamp.json`` and ``esc_lamp.md`` to ``--out`` (default
``docs/benchmark/TractorTrailerNonlinear-v3/esc_lamp``).  Nothing here changes ``esc``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import gymnasium as gym
import numpy as np

from agents.benchmark import bench_v2
from agents.benchmark import regulatory_v2 as reg
from agents.benchmark.metrics import gap_closed, paired_comparison
from agents.benchmark.report import read_episodes
from agents.benchmark.scenarios import TEST_SEED_BASE, TUNING_SEED_BASE
from agents.controllers.esc_v2 import StabilityV2
from trailer_env._io import atomic_write, json_ready, json_text
from trailer_env.physics.params import G

ENV_ID = "trailer_env/TractorTrailerNonlinear-v3"
ROOT = Path(__file__).resolve().parents[1]
STORED = ROOT / "docs" / "benchmark" / "TractorTrailerNonlinear-v3"
#: the curve-speed targets tried while a lamp is lit [share of g] (``esc``'s ``curve_ay``: 0.2)
LEVELS = (0.15, 0.1, 0.05, 0.03)
#: the published rows compared with the chosen rule
ROWS = ("esc", "ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian", "fullbrake", "oracle_clairvoyant")


def _brief(a: dict[str, Any]) -> dict[str, Any]:
    keys = (
        "return_mean",
        "success_rate",
        "collision_rate",
        "jackknife_rate",
        "rollover_rate",
        "decel_delivered",
    )
    out = {k: a[k] for k in keys}
    out["strata_success"] = {s: v["success_rate"] for s, v in a["strata"].items()}
    return out


def run(tuning: int, test: int, jobs: int) -> dict[str, Any]:
    cfg = gym.make(ENV_ID).unwrapped.config
    rules = {f"lamp {lv:g} g": StabilityV2(cfg, lamp_curve_ay=lv * G) for lv in LEVELS}
    t0 = time.perf_counter()
    seeds = [TUNING_SEED_BASE + k for k in range(tuning)]
    per = bench_v2._run_all(ENV_ID, {"esc": StabilityV2(cfg), **rules}, seeds, jobs)
    strata = bench_v2.strata_of(ENV_ID)
    ref = [r["return"] for r in per["esc"]]
    choice: dict[str, Any] = {}
    for name, rows in per.items():
        choice[name] = _brief(bench_v2.aggregate(rows, strata))
        if name != "esc":
            choice[name]["vs_esc"] = paired_comparison([r["return"] for r in rows], ref)
    val_tests = tuple(t for t in reg.JACKKNIFE_VALIDATION if "_bit_" in t.name)
    val = reg.run_suite({"esc": StabilityV2(cfg), **rules}, jobs, val_tests, None, ENV_ID)
    for name in choice:
        p = reg.feasible_passes(val[name])
        choice[name]["validation_bit_passed"] = [sum(p.values()), len(p)]
    best = max(rules, key=lambda n: choice[n]["return_mean"])
    level = LEVELS[list(rules).index(best)]

    # the report on the test seeds and the test suites
    chosen = StabilityV2(cfg, lamp_curve_ay=level * G)
    seeds = [TEST_SEED_BASE + k for k in range(test)]
    per = bench_v2._run_all(ENV_ID, {"esc": StabilityV2(cfg), "esc_lamp": chosen}, seeds, jobs)
    stored = read_episodes(STORED / "episodes.csv")
    for name in ("esc", "esc_lamp"):
        if name not in stored:  # a table made before esc_lamp was a row
            continue
        for k, r in enumerate(per[name]):
            old = stored[name][seeds[k]]
            if float(old["return"]) != r["return"] or old["termination"] != r["termination"]:
                raise SystemExit(
                    f"{name} on seed {seeds[k]} does not reproduce the stored row ({r['return']!r} "
                    f"against {old['return']}): the stored v3 tables are stale; re-make them first"
                )
    mine = per["esc_lamp"]
    report: dict[str, Any] = {"esc_lamp": _brief(bench_v2.aggregate(mine, strata))}
    report["esc_lamp"]["rms_lane_offset"] = float(np.mean([r["rms_lane_offset"] for r in mine]))
    report["esc_lamp"]["termination"] = {
        t: sum(r["termination"] == t for r in mine) for t in sorted({r["termination"] for r in mine})
    }
    report["paired"] = {}
    for name in ROWS:
        other = [float(stored[name][s]["return"]) for s in seeds]
        cmp = paired_comparison([r["return"] for r in mine], other)
        ok = [stored[name][s]["success"] == "True" for s in seeds]
        mine_ok = [bool(r["success"]) for r in mine]
        cmp["other_return_mean"] = float(np.mean(other))
        cmp["other_success_rate"] = float(np.mean(ok))
        cmp["success_only_esc_lamp"] = int(sum(a and not b for a, b in zip(mine_ok, ok, strict=True)))
        cmp["success_only_other"] = int(sum(b and not a for a, b in zip(mine_ok, ok, strict=True)))
        report["paired"][name] = cmp
    e, o = (
        report["paired"]["esc"]["other_return_mean"],
        report["paired"]["oracle_clairvoyant"]["other_return_mean"],
    )
    report["gap_closed_random"] = gap_closed(report["esc_lamp"]["return_mean"], e, o)
    suites = reg.run_suite({"esc_lamp": chosen}, jobs, reg.SPLITS["test"], None, ENV_ID)["esc_lamp"]
    published = json.loads((STORED / "regulatory" / "regulatory.json").read_text())
    mine_p = reg.feasible_passes(suites)
    oracle_p = reg.feasible_passes(published["oracle_clairvoyant"])
    report["suites"] = {
        "feasible_runs": len(mine_p),
        "passed": {
            "esc_lamp": sum(mine_p.values()),
            **{n: sum(reg.feasible_passes(published[n]).values()) for n in ROWS},
        },
        "tests_passed": {t: bool(r["pass"]) for t, r in suites.items() if not t.startswith("jk")},
        "cells": {t: [r["passed"], r["of"]] for t, r in suites.items() if t.startswith("jk_bit")},
        "only_esc_lamp_vs_oracle": sum(p and not oracle_p[k] for k, p in mine_p.items()),
    }
    pe, po = report["suites"]["passed"]["esc"], report["suites"]["passed"]["oracle_clairvoyant"]
    report["suites"]["gap_closed"] = gap_closed(sum(mine_p.values()), pe, po)
    return {
        "env_id": ENV_ID,
        "levels_g": list(LEVELS),
        "tuning_episodes": tuning,
        "test_episodes": test,
        "choice": choice,
        "chosen_level_g": level,
        "report": report,
        "seconds": time.perf_counter() - t0,
    }


def _ci(c: dict[str, Any]) -> str:
    lo, hi = c["mean_diff_ci95"]
    return f"{c['mean_diff']:+.1f} [{lo:+.1f}, {hi:+.1f}]"


def markdown(res: dict[str, Any]) -> str:
    """The choice table, the report against the published rows and the suites."""
    ch, rep = res["choice"], res["report"]
    lines = [
        f"## `esc` with a curve-speed target under an ABS lamp ({res['env_id']})",
        "",
        f"Choice on {res['tuning_episodes']} tuning seeds (`{TUNING_SEED_BASE} + k`) and the jackknife "
        "suite's validation brake-in-a-turn cases (all with a faulty ABS group):",
        "",
        "| rule | return | vs `esc`, paired | success | decel delivered | validation cases passed |",
        "|---|---|---|---|---|---|",
    ]
    for name, c in ch.items():
        vs = _ci(c["vs_esc"]) if "vs_esc" in c else ""
        p, n = c["validation_bit_passed"]
        lines.append(
            f"| {name} | {c['return_mean']:.1f} | {vs} | {c['success_rate']:.1%} | "
            f"{c['decel_delivered']:.3f} | {p} of {n} |"
        )
    me = rep["esc_lamp"]
    lines += [
        "",
        f"Chosen (best tuning return): {res['chosen_level_g']:g} g.  On the first {res['test_episodes']} "
        f"test seeds: return {me['return_mean']:.1f}, success {me['success_rate']:.1%}, collision "
        f"{me['collision_rate']:.1%}, jackknife {me['jackknife_rate']:.1%}, "
        f"rollover {me['rollover_rate']:.1%}, "
        f"decel delivered {me['decel_delivered']:.3f}, RMS offset {me['rms_lane_offset']:.3f} m; "
        f"`gap_closed` {rep['gap_closed_random']:.2f} of the oracle's lead over `esc`.",
        "",
        "| against | its return | its success | `esc_lamp` - it, paired "
        "| successes only `esc_lamp` / only it |",
        "|---|---|---|---|---|",
    ]
    for name, c in rep["paired"].items():
        lines.append(
            f"| `{name}` | {c['other_return_mean']:.1f} | {c['other_success_rate']:.1%} | {_ci(c)} | "
            f"{c['success_only_esc_lamp']} / {c['success_only_other']} |"
        )
    s = rep["suites"]
    lines += [
        "",
        f"Test suites: feasible runs passed of {s['feasible_runs']}: "
        + ", ".join(f"`{n}` {k}" for n, k in s["passed"].items())
        + f"; `gap_closed` {s['gap_closed']:.2f}; runs `esc_lamp` passes and the oracle fails: "
        f"{s['only_esc_lamp_vs_oracle']}.  Regulatory tests passed: "
        f"{sum(s['tests_passed'].values())} of {len(s['tests_passed'])}.  Brake-in-a-turn cells: "
        + ", ".join(f"{t.removeprefix('jk_bit_')} {p}/{n}" for t, (p, n) in s["cells"].items())
        + ".",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--tuning-episodes", type=int, default=300)
    ap.add_argument("--test-episodes", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=STORED / "esc_lamp")
    args = ap.parse_args(argv)
    if args.tuning_episodes < 1 or args.jobs < 1 or not 1 <= args.test_episodes <= 1000:
        ap.error("--tuning-episodes and --jobs must be >= 1, --test-episodes in [1, 1000] (the stored rows)")
    res = run(args.tuning_episodes, args.test_episodes, args.jobs)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "esc_lamp.json", json_text(json_ready(res)))
    md = markdown(res)
    atomic_write(args.out / "esc_lamp.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
