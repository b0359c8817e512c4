"""benchmarks/targets_v3.py: the PPO issue's targets read off the stored v3 tables."""

from __future__ import annotations

import json
from pathlib import Path

from bench_scripts import load_script

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "benchmark" / "TractorTrailerNonlinear-v3"


def test_published_targets_are_what_the_script_makes_of_the_stored_tables():
    """targets.json is compute() of the stored episodes, aggregate and suites (so it moves with
    them), targets.md is its markdown(), and every verdict is its threshold applied."""
    mod = load_script("targets_v3")
    res = mod.compute(RESULTS)
    stored = json.loads((RESULTS / "targets.json").read_text())
    assert json.loads(json.dumps(res)) == stored
    assert (RESULTS / "targets.md").read_text() == mod.markdown(res)
    esc = res["esc"]
    for name, r in res["rows"].items():
        met = r["met"]
        assert met["return"] == (r["return_vs_esc"][1] > 0), name
        assert met["success"] == (r["success_vs_esc_points"][1] > 0), name
        assert met["rates"] == all(r["rates"][k] <= esc[k] for k in mod.RATES), name
        assert met["rms"] == (r["rms_ratio"] <= mod.RMS_MAX), name
        assert met["gap_closed_random"] == (r["gap_closed_random"] >= mod.GAP_MIN), name


def test_targets_on_a_hand_made_table(tmp_path):
    """A row as good as esc in every episode misses the return and success targets (CI not above
    zero) and closes no gap; the oracle's own episodes close all of it."""
    mod = load_script("targets_v3")
    cols = "controller,seed,scenario,return,length,termination,success"
    lines = [cols + ",decel_delivered,peak_ltr,cost,rms_lane_offset"]
    rows = (("esc", 200.0, False), ("ppo", 200.0, False), ("ppo_seed2", 300.0, True),
            ("oracle_clairvoyant", 300.0, True))  # fmt: skip
    for k in range(4):
        for name, base, always in rows:
            ret, ok = base + k, always or k % 2 == 0
            lines.append(f"{name},{20_000_000 + k},lane_change,{ret},300,none,{ok},0.97,0.2,1.0,0.07")
    (tmp_path / "episodes.csv").write_text("\n".join(lines) + "\n")
    agg_row = {"env_id": "trailer_env/TractorTrailerNonlinear-v3", "collision_rate": 0.0,
               "jackknife_rate": 0.0, "rollover_rate": 0.0, "decel_delivered": 0.97,
               "rms_lane_offset": 0.07}  # fmt: skip
    agg = {
        "esc": {**agg_row, "return_mean": 201.5, "success_rate": 0.5},
        "ppo": {**agg_row, "return_mean": 201.5, "success_rate": 0.5},
        "ppo_seed2": {**agg_row, "return_mean": 301.5, "success_rate": 1.0},
        "oracle_clairvoyant": {**agg_row, "return_mean": 301.5, "success_rate": 1.0},
    }
    (tmp_path / "aggregate.json").write_text(json.dumps(agg))
    run = lambda ok: {"pass": ok, "feasible": True, "termination": "none"}  # noqa: E731
    suites = {n: {"t": {"runs": [run(True), run(n != "esc")]}} for n in ("esc", "ppo", "oracle_clairvoyant")}
    (tmp_path / "regulatory").mkdir()
    (tmp_path / "regulatory" / "regulatory.json").write_text(json.dumps(suites))
    res = mod.compute(tmp_path)
    ppo, best = res["rows"]["ppo"], res["rows"]["ppo_seed2"]
    assert not ppo["met"]["return"] and not ppo["met"]["success"] and ppo["gap_closed_random"] == 0.0
    assert ppo["gap_closed_suites"] == 1.0 and ppo["suites_passed"] == 2
    assert best["met"]["return"] and best["gap_closed_random"] == 1.0
    assert best["gap_closed_suites"] is None and not best["met"]["gap_closed_suites"]  # not in the suites
    assert "(missed)" in mod.markdown(res)
