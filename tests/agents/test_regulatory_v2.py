"""The v2 regulatory suite (agents/benchmark/regulatory_v2.py): the pass rules and the table."""

from __future__ import annotations

import numpy as np

from agents.benchmark import regulatory_v2 as reg
from agents.controllers.registry import make_controller


def _rec(s, u, t, term="none"):
    infos = [{"state": {"s": a, "u": b}, "t": c} for a, b, c in zip(s, u, t, strict=True)]
    infos[-1]["termination"] = term
    return {"infos": infos, "rewards": np.ones(len(s) - 1)}


def test_jturn_gates_read_the_speed_3_and_4_s_after_the_start_gate():
    (jt,) = [t for t in reg.TESTS if t.kind == "jturn"]
    t = np.arange(0.0, 12.0, 0.1)
    s = 15.0 * t  # the gate (30 m) at 2 s
    slow = np.where(t < 2.0, 15.6, 12.0)
    assert reg.judge(jt, _rec(s, slow, t))["pass"]
    fast = np.where(t < 5.5, 15.6, 12.0)  # still 15.6 m/s 3 s after the gate
    v = reg.judge(jt, _rec(s, fast, t))
    assert not v["pass"] and v["speed_3s"] == 15.6
    # a departure after 120 deg of the curve does not fail the test; one before it does
    assert reg.judge(jt, _rec(s, slow, t, "lane_departure"))["pass"]
    short = t < 5.0
    assert not reg.judge(jt, _rec(s[short], slow[short], t[short], "lane_departure"))["pass"]


def test_a_stop_passes_only_when_it_ends_stopped_in_the_lane():
    bic = reg.TESTS[0]
    assert reg.judge(bic, _rec([0, 1], [1, 0], [0, 0.1], "stopped"))["pass"]
    for term in ("none", "collision", "lane_departure", "jackknife"):
        assert not reg.judge(bic, _rec([0, 1], [1, 0], [0, 0.1], term))["pass"]


def test_esc_passes_braking_in_a_curve_and_the_table_says_so():
    bic = reg.TESTS[0]
    assert bic.name == "fmvss121_bic_ok" and bic.need == 3 and len(bic.runs) == 4
    r = reg.run_test(bic, _esc())
    assert r["pass"] and r["passed"] >= 3
    fake = {"esc": {t.name: {**r, "pass": t is bic} for t in reg.TESTS}}
    md = reg.markdown(fake, oracle="esc")
    assert "| fmvss121_bic_ok |" in md and "(infeasible?)" in md and f"of {len(reg.TESTS)}" in md


def _esc():
    import gymnasium as gym

    return make_controller("esc", gym.make(reg.ENV_ID).unwrapped.config, reg.ENV_ID)
