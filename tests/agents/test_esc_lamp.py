"""``StabilityV2(lamp_curve_ay=...)``: the curve-speed target under an ABS lamp (off in ``esc``),
and the published measurement of ``benchmarks/esc_lamp_v3.py``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from bench_scripts import load_script as _script

import trailer_env
from agents.benchmark import regulatory_v2 as reg
from agents.benchmark.evaluation import run_episode
from agents.controllers.esc_v2 import LAMP_CURVE_AY, StabilityV2
from agents.controllers.registry import make_base, make_controller
from trailer_env.physics.params import G

V3 = trailer_env.ids(3, "nonlinear")[0]
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def env():
    return gym.make(V3)


def _bit_case(fault: str) -> tuple[int, dict]:
    test = next(t for t in reg.JACKKNIFE_VALIDATION if t.name == f"jkv_bit_{fault}_mu0.5")
    return test.seed_base, dict(test.runs[0])


def _actions(env, ctrl, seed, options, steps=60):
    obs, _ = env.reset(seed=seed, options=options)
    out = []
    for _ in range(steps):
        a, _ = ctrl.predict(obs, deterministic=True)
        out.append(a)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    return np.array(out)


def test_without_a_lamp_it_is_esc_bit_for_bit(env):
    """With both ABS working no lamp is lit: every action equals esc's, in a bend with a stop."""
    cfg = env.unwrapped.config
    seed, opts = _bit_case("drive_fault")
    opts["abs_state"] = "ok"
    a = _actions(env, StabilityV2(cfg), seed, opts, steps=120)
    b = _actions(env, StabilityV2(cfg, lamp_curve_ay=0.05 * G), seed, opts, steps=120)
    assert a.shape == b.shape and np.array_equal(a, b)


@pytest.mark.parametrize("fault", ["drive_fault", "trailer_fault"])
def test_with_a_lamp_it_slows_for_the_bend_where_esc_does_not(env, fault):
    """A lit lamp (either unit's), a bend ahead: on the straight before it the rule asks an
    automatic deceleration, esc none (its target is 0.2 g; the bend asks about 0.12 g)."""
    cfg = env.unwrapped.config
    j = StabilityV2(cfg).action_index["decel_request"]
    seed, opts = _bit_case(fault)
    a = _actions(env, StabilityV2(cfg), seed, opts, steps=40)  # the driver brakes at 5.4 s
    b = _actions(env, StabilityV2(cfg, lamp_curve_ay=0.05 * G), seed, opts, steps=40)
    assert opts["speed"] ** 2 * abs(opts["curvature"]) < 0.2 * G
    straight = int(30.0 / opts["speed"] / 0.1)  # steps on the 30 m before the bend
    assert np.all(a[:straight, j] == 0.0)
    assert np.all(b[:straight, j] > 0.5)
    assert b[:, j].sum() > 5.0 * a[:, j].sum()


def test_the_rule_stops_in_the_lane_where_esc_jackknifes(env):
    """The validation case of the drive-tandem fault at mu 0.5: esc jackknifes, the rule stops."""
    cfg = env.unwrapped.config
    seed, opts = _bit_case("drive_fault")
    terms = [
        str(run_episode(env, c, seed, options=opts)["infos"][-1]["termination"])
        for c in (StabilityV2(cfg), StabilityV2(cfg, lamp_curve_ay=0.05 * G))
    ]
    assert terms == ["jackknife", "stopped"]


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, 0.3 * G])
def test_bad_targets_name_the_value_and_the_range(env, bad):
    with pytest.raises(ValueError, match=r"lamp_curve_ay=.*must be in \(0, curve_ay"):
        StabilityV2(env.unwrapped.config, lamp_curve_ay=bad)


def test_it_runs_on_v2_whose_observation_has_the_lamps_too():
    cfg = gym.make(trailer_env.ids(2, "nonlinear")[0]).unwrapped.config
    assert StabilityV2(cfg, lamp_curve_ay=0.05 * G).lamp_curve_ay == pytest.approx(0.05 * G)


def test_the_registry_entry_is_the_rule_and_a_residual_base(env):
    cfg = env.unwrapped.config
    ctrl = make_controller("esc_lamp", cfg, V3)
    assert isinstance(ctrl, StabilityV2) and ctrl.lamp_curve_ay == LAMP_CURVE_AY
    assert isinstance(make_base("esc_lamp", cfg, V3), StabilityV2)
    planar = gym.make(trailer_env.ids(1, "nonlinear")[0]).unwrapped.config
    with pytest.raises(ValueError, match="esc_lamp"):
        make_controller("esc_lamp", planar)


def test_published_measurement_is_what_its_script_makes_of_its_json():
    """docs/benchmark/TractorTrailerNonlinear-v3/esc_lamp: the table is markdown() of the JSON,
    the chosen level is the best tuning return, and the figures the docs quote are there."""
    mod = _script("esc_lamp_v3")
    d = ROOT / "docs" / "benchmark" / "TractorTrailerNonlinear-v3" / "esc_lamp"
    res = json.loads((d / "esc_lamp.json").read_text())
    assert (d / "esc_lamp.md").read_text() == mod.markdown(res)
    rules = {k: v for k, v in res["choice"].items() if k != "esc"}
    best = max(rules, key=lambda k: rules[k]["return_mean"])
    assert best == f"lamp {res['chosen_level_g']:g} g"
    assert res["chosen_level_g"] * G == LAMP_CURVE_AY  # the registry's esc_lamp is the chosen rule
    assert res["tuning_episodes"] == 300 and res["test_episodes"] == 1000
    published = json.loads((d.parent / "regulatory" / "regulatory.json").read_text())
    esc_runs = [
        x["pass"] for t in sorted(published["esc"]) for x in published["esc"][t]["runs"] if x["feasible"]
    ]
    assert res["report"]["suites"]["passed"]["esc"] == sum(esc_runs)


def test_oracle_candidate_counts_the_runs_a_row_passes_and_an_oracle_fails():
    """benchmarks/oracle_candidate_v3.py's comparison on a hand-made result: infeasible runs do
    not count, and each row's passes over either oracle are counted run by run."""
    mod = _script("oracle_candidate_v3")

    def row(*passes):
        runs = [{"pass": p, "feasible": f} for p, f in passes]
        return {"t": {"runs": runs}}

    result = {
        "oracle_candidate": row((True, True), (False, True), (True, True), (False, False)),
        "mine": row((True, True), (True, True), (False, True), (True, False)),
    }
    published = {"oracle_clairvoyant": row((False, True), (False, True), (True, True), (False, False))}
    c = mod.compare(result, published)
    assert c["runs"] == 3 and c["published_oracle"] == 1
    assert c["mine"] == {"passed": 2, "over_candidate": 1, "over_published": 2}
    assert c["oracle_candidate"] == {"passed": 2, "over_candidate": 0, "over_published": 1}


def test_oracle_candidate_needs_a_member_to_add_and_refuses_a_duplicate(tmp_path):
    mod = _script("oracle_candidate_v3")
    with pytest.raises(SystemExit):
        mod.main(["--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        mod.main(["--add", "esc", "--out", str(tmp_path)])
    assert not any(tmp_path.iterdir())


def test_published_oracle_candidate_is_what_its_script_makes_of_its_json():
    """docs/training/oracle_candidate_v3: the table is markdown() of the
    JSON, the counts are the stored passes', and no added member passes a run the candidate fails;
    its portfolio was the first v3 one (v2's names) with the added members, which the published
    v3 portfolio now holds (esc_lamp by name, the runs as the shipped seeds)."""
    mod = _script("oracle_candidate_v3")
    d = ROOT / "docs" / "training" / "oracle_candidate_v3"
    res = json.loads((d / "oracle_candidate.json").read_text())
    assert (d / "oracle_candidate.md").read_text() == mod.markdown(res)
    cand = res["passes"]["oracle_candidate"]
    for name in res["added"]:
        mine = res["passes"][name]
        assert sum(mine.values()) == res["compare"][name]["passed"]
        assert not any(p and not cand[k] for k, p in mine.items()), name
    from agents.controllers.rollout_oracle import DEFAULT_PORTFOLIO, PORTFOLIOS

    assert res["portfolio"] == [*DEFAULT_PORTFOLIO, *res["added"]]
    assert "esc_lamp" in res["added"] and "esc_lamp" in PORTFOLIOS[3]


def test_oracle_candidate_random_suite_pairs_each_member_with_the_candidate():
    """A planner whose only member is esc drives as esc does: paired with it, esc differs by
    exactly 0 on every validation seed; the candidate is paired with the stored oracle rows."""
    from agents.controllers.rollout_oracle import RolloutOracle

    mod = _script("oracle_candidate_v3")
    cfg = gym.make(V3).unwrapped.config
    res = mod.random_suite(RolloutOracle({"esc": StabilityV2(cfg)}), {"esc": StabilityV2(cfg)}, 2, 1)
    e = res["rows"]["esc"]
    assert e["vs_candidate"]["mean_diff"] == 0.0 and e["success_only_it"] == e["success_only_candidate"] == 0
    assert res["rows"]["oracle_candidate"]["return_mean"] == e["return_mean"]
    assert res["rows"]["oracle_candidate"]["vs_published"]["mean_diff"] < 0.0  # esc is below the oracle


def test_episodes_split_over_workers_are_the_sequential_ones():
    """bench_v2._run_all: each controller's seeds split over two forked workers give every
    episode's row exactly as one process, in the seeds' order."""
    from agents.benchmark import bench_v2

    cfg = gym.make(V3).unwrapped.config
    seeds = [10_000_002, 10_000_000, 10_000_001]
    ctrls = {"esc": StabilityV2(cfg), "esc_lamp": StabilityV2(cfg, lamp_curve_ay=LAMP_CURVE_AY)}
    split, one = bench_v2._run_all(V3, ctrls, seeds, 2), bench_v2._run_all(V3, ctrls, seeds, 1)
    assert [r["seed"] for r in split["esc"]] == seeds
    assert json.dumps(split, sort_keys=True) == json.dumps(one, sort_keys=True)  # NaN-safe: its text
