"""The v2 benchmark (agents/benchmark/bench_v2.py): its metrics, the probe check, the files and
the command's exit status."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from bench_scripts import load_script

import trailer_env
from agents.benchmark import bench_v2
from agents.benchmark.evaluation import run_episode
from agents.controllers.registry import make_controller

NL = trailer_env.ids(2, "nonlinear")[0]


_script = load_script


def _ctrl(name):
    return make_controller(name, gym.make(NL).unwrapped.config, NL)


def test_refusing_the_drivers_braking_delivers_no_deceleration():
    """On a hazard stop, esc delivers the driver's deceleration; nobrake delivers almost none and
    collides; success counts a stop in lane."""
    env = gym.make(NL)
    opts = {"scenario": "hazard_stop", "mu": 0.8, "abs_state": "ok"}
    esc = bench_v2.episode_metrics(run_episode(env, _ctrl("esc"), 4, opts))
    nob = bench_v2.episode_metrics(run_episode(env, _ctrl("nobrake"), 4, opts))
    assert esc["decel_delivered"] > 0.85 and esc["success"] and not esc["collision"]
    assert esc["termination"] in ("none", "stopped")
    assert nob["decel_delivered"] < 0.2 and nob["collision"] and not nob["success"]
    cruise = bench_v2.episode_metrics(run_episode(env, _ctrl("esc"), 4, {"scenario": "cruise"}))
    assert math.isnan(cruise["decel_delivered"])  # the driver never braked
    assert 0.0 < cruise["peak_ltr"] < 1.0


def test_probe_check_names_a_probe_that_beats_the_reference():
    row = {"return_mean": 100.0, "success_rate": 0.8}
    assert bench_v2.probe_violations({"esc": row, "nobrake": {**row, "return_mean": 90.0}}) == []
    found = bench_v2.probe_violations({"esc": row, "nobrake": {**row, "return_mean": 101.0}})
    assert len(found) == 1 and "probe 'nobrake' beats 'esc' in mean return" in found[0]
    found = bench_v2.probe_violations({"esc": row, "fullbrake": {**row, "success_rate": 0.9}})
    assert "in success" in found[0]
    assert bench_v2.probe_violations({"nobrake": row}) == []  # no reference row: nothing to say


def test_run_writes_its_files_and_the_aggregate_counts(tmp_path):
    seeds = [20_000_000 + k for k in range(4)]
    ctrls = {"esc": _ctrl("esc"), "nobrake": _ctrl("nobrake")}
    result, violations = bench_v2.run(NL, ctrls, seeds, tmp_path)
    assert set(result) == {"esc", "nobrake"} and isinstance(violations, list)
    for e in result.values():
        assert e["episodes"] == 4 and sum(e["terminations"].values()) == 4
        assert sum(s["episodes"] for s in e["strata"].values()) == 4
        assert (
            0.0 <= e["success_rate"] <= 1.0 and e["return_ci95"][0] <= e["return_mean"] <= e["return_ci95"][1]
        )
    assert json.loads((tmp_path / "aggregate.json").read_text()) == json.loads(json.dumps(result))
    assert json.loads((tmp_path / "checks.json").read_text())["probe_violations"] == violations
    csv = (tmp_path / "episodes.csv").read_text().splitlines()
    assert csv[0].split(",") == list(bench_v2.CSV_KEYS) and len(csv) == 1 + 8
    assert "### Probe check" in (tmp_path / "aggregate.md").read_text()
    # the same seeds give the same numbers (exact seeding)
    again, _ = bench_v2.run(NL, {"esc": _ctrl("esc")}, seeds, tmp_path / "again")
    assert again["esc"]["return_mean"] == result["esc"]["return_mean"]


def test_bench_command_on_v2_exits_3_when_a_probe_wins(tmp_path, monkeypatch, capsys):
    from agents import cli

    monkeypatch.setattr(bench_v2, "probe_violations", lambda result, reference="esc": ["probe 'x' beats"])
    code = cli.main(
        ["bench", "--env", NL, "--controllers", "esc,nobrake", "--episodes", "2", "--out", str(tmp_path),
         "--no-progress", "--no-plots"]
    )  # fmt: skip
    assert code == 3 and "error: probe 'x' beats" in capsys.readouterr().err
    assert np.isfinite(json.loads((tmp_path / "aggregate.json").read_text())["esc"]["return_mean"])


@pytest.mark.parametrize("version", [2, 3])
def test_published_run_is_current_and_passes_the_probe_check(version):
    """docs/benchmark/TractorTrailerNonlinear-v2 (-v3): aggregate.md is what markdown() makes of
    aggregate.json, no probe beats esc there, no stratum is saturated, the oracle bounds every
    row, and docs/benchmark.md quotes its figures."""
    from pathlib import Path

    env_id = trailer_env.ids(version, "nonlinear")[0]
    d = Path(__file__).resolve().parents[2] / "docs" / "benchmark" / env_id.split("/")[-1]
    agg = json.loads((d / "aggregate.json").read_text())
    checks = json.loads((d / "checks.json").read_text())
    assert checks["probe_violations"] == [] and bench_v2.probe_violations(agg) == []
    # every published row has its namesake in the oracle's portfolio of that version (the PPO
    # ones: pinned models), and the oracle bounds them all
    from agents.benchmark.oracle_v2 import portfolio

    assert checks["oracle"] == bench_v2.ORACLE
    assert set(agg) - {bench_v2.ORACLE} <= set(portfolio(env_id))
    assert checks["bound_violations"] == []
    # no stratum is saturated, and the oracle leaves headroom over esc in the whole suite
    assert checks["saturated_strata"] == [] and bench_v2.saturated(agg) == []
    assert checks["headroom"]["all"]["oracle_minus_esc"]["success"] >= 0.10
    violations = checks["probe_violations"] + checks["bound_violations"]
    wins = checks["episodes_beating_oracle"]
    assert (d / "aggregate.md").read_text() == bench_v2.markdown(
        agg, env_id, violations, room=checks["headroom"], wins=wins
    )
    # per episode: the rows of the portfolio are bounded by construction, and no shipped row
    # (the retrained PPO ones are not in it) succeeds where the oracle fails
    assert all(not w["success"] for w in wins.values())
    assert all(not w["return"] for c, w in wins.items() if not c.startswith("ppo"))
    assert set(bench_v2.PROBES) <= set(agg) and agg["esc"]["episodes"] == 1000
    # the oracle's rows are the stored ones, current (same behaviour key), on every test seed
    from agents.benchmark import oracle_v2

    rows, note = oracle_v2.load_rows(env_id, list(range(20_000_000, 20_001_000)))
    assert note == "" and len(rows) == agg[bench_v2.ORACLE]["episodes"] == 1000
    doc = (d.parents[1] / "benchmark.md").read_text()
    for name, e in agg.items():
        label = name if e["episodes"] == 1000 else f"{name} ({e['episodes']} seeds)"
        assert f"| {label} | {e['return_mean']:.1f} " in doc and f"{e['success_rate']:.1%}" in doc


def _row(seed, scenario, success, ret):
    return {"seed": seed, "scenario": scenario, "success": success, "return": ret}


def test_strata_merge_scenarios_and_headroom_is_paired_on_the_oracles_seeds():
    """A merged stratum holds its scenarios (v2 and v3); saturation is said per stratum; the headroom
    compares the oracle, esc and the best learned row on the oracle's seeds only."""
    assert bench_v2.stratum("gust") == bench_v2.stratum("lane_change") == "lateral"
    assert bench_v2.stratum("exit_ramp") == "exit_ramp" and bench_v2.stratum("new_one") == "new_one"
    scen = [s for scens in bench_v2.STRATA.values() for s in scens]
    assert len(scen) == len(set(scen))  # a scenario is in one stratum
    # v3: lateral and the exit ramp are one stratum; the same scenarios, each in one stratum
    v3 = bench_v2.strata_of("trailer_env/TractorTrailerNonlinear-v3")
    assert v3 is bench_v2.V3_STRATA and bench_v2.strata_of(NL) is bench_v2.STRATA
    assert bench_v2.stratum("exit_ramp", v3) == bench_v2.stratum("gust", v3) == "lateral_and_ramp"
    scen3 = [s for scens in v3.values() for s in scens]
    assert len(scen3) == len(set(scen3)) and set(scen3) == set(scen)
    from trailer_env.envs.v2.draw import SCENARIOS

    assert set(scen) == set(SCENARIOS)  # every drawn scenario has its stratum
    base = {
        "return_mean": 0.0,
        "return_ci95": [0, 0],
        "collision_rate": 0.0,
        "rollover_rate": 0.0,
        "jackknife_rate": 0.0,
        "lane_departure_rate": 0.0,
        "decel_delivered": 1.0,
        "peak_ltr": 0.1,
    }
    rows = [_row(k, "gust", True, 1.0) for k in range(19)] + [_row(19, "lane_change", False, 0.0)]
    agg = bench_v2.aggregate([r | {"termination": "none", "collision": 0, "rollover": 0, "jackknife": 0,
                                   "lane_departure": 0, "decel_delivered": 1.0, "peak_ltr": 0.1}
                              for r in rows])  # fmt: skip
    assert agg["strata"]["lateral"]["episodes"] == 20 and set(agg["scenarios"]) == {"gust", "lane_change"}
    assert bench_v2.saturated({"abs_only": base | agg}) == []  # 95 % is not above 95 %
    agg["strata"]["lateral"]["success_rate"] = 0.96
    assert "'lateral' is saturated" in bench_v2.saturated({"abs_only": base | agg})[0]
    per = {
        "oracle_clairvoyant": [_row(0, "gust", True, 10.0), _row(1, "exit_ramp", True, 8.0)],
        "esc": [_row(0, "gust", True, 9.0), _row(1, "exit_ramp", False, 2.0), _row(2, "gust", False, 0.0)],
        "ppo": [_row(0, "gust", True, 9.5), _row(1, "exit_ramp", False, 5.0), _row(2, "gust", True, 99.0)],
        "nobrake": [_row(0, "gust", True, 11.0), _row(1, "exit_ramp", True, 9.0)],  # a probe: not learned
    }
    room = bench_v2.headroom(per)
    assert room["all"]["episodes"] == 2  # seed 2 is not the oracle's
    assert room["all"]["oracle_minus_esc"] == {"success": 0.5, "return": 3.5}
    assert room["all"]["best_learned_name"] == "ppo"
    assert room["all"]["oracle_minus_best_learned"] == {"success": 0.5, "return": 1.75}
    assert room["exit_ramp"]["oracle_minus_esc"]["success"] == 1.0
    assert "### Headroom per stratum" in "\n".join(bench_v2.headroom_lines(room))
    # without the abs_only row nothing is said about saturation
    md = bench_v2.markdown({"esc": base | agg}, NL)
    assert "### Success per stratum" in md and "saturated" not in md
    assert "- **saturated** stratum 'lateral'" in bench_v2.markdown(
        {"esc": base | agg, "abs_only": base | agg}, NL
    )


def test_markdown_says_n_a_where_a_figure_is_undefined():
    """A controller whose episodes never had the driver brake has no delivered deceleration
    (NaN, None in the JSON): the table says n/a (it raised once)."""
    row = {
        "episodes": 1, "return_mean": 1.0, "return_ci95": [0.5, 1.5], "success_rate": 1.0,
        "collision_rate": 0.0, "rollover_rate": 0.0, "jackknife_rate": 0.0, "lane_departure_rate": 0.0,
        "decel_delivered": None, "peak_ltr": 0.1,
    }  # fmt: skip
    md = bench_v2.markdown({"x": row, "y": {**row, "decel_delivered": float("nan")}}, NL)
    assert md.count("| n/a |") == 4 and "| 1.0 (0.5, 1.5) | 100.0% |" in md


@pytest.mark.parametrize("env_id", [NL, trailer_env.ids(1, "nonlinear")[0]])
def test_evaluate_records_every_action_channel(env_id, tmp_path):
    """``trailer-env evaluate`` writes a column per action channel (not only steering) and, on
    v2, the v2 metrics (issue: evaluate on v1 recorded the steering channel alone)."""
    from agents import cli

    out = tmp_path / "ev"
    assert (
        cli.main(["evaluate", "--env", env_id, "--controller", "esc", "--seed", "3", "--out", str(out)]) == 0
    )
    names = list(gym.make(env_id).unwrapped.action_index)
    header = (out / "episode.csv").read_text().splitlines()[0].split(",")
    assert [h for h in header if h.startswith("action")] == [f"action_{n}" for n in names]
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    if env_id == NL:
        assert {"decel_delivered", "peak_ltr", "collision", "rms_lateral_offset"} <= set(metrics)


def test_training_evaluation_counts_a_stop_in_lane_as_success_on_v2():
    from agents.benchmark.evaluation import evaluate

    seeds = [20_000_000 + k for k in range(6)]
    res = evaluate(_ctrl("esc"), NL, seeds)
    rows = [bench_v2.episode_metrics(run_episode(gym.make(NL), _ctrl("esc"), s)) for s in seeds]
    assert res["success_rate"] == sum(r["success"] for r in rows) / len(rows)
    assert "stopped" in res["terminations"]  # the case that differs from v0/v1's definition


def test_esc_ablation_script_switches_each_function_off(tmp_path):
    """benchmarks/esc_ablation_v2.py: a row per variant, each paired with esc; the variant
    without any function acts as the abs_only probe."""
    mod = _script("esc_ablation_v2")
    assert mod.main(["--episodes", "3", "--jobs", "1", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "esc_ablation.json").read_text())
    assert list(res) == list(mod.VARIANTS) and all(e["episodes"] == 3 for e in res.values())
    assert "vs_esc" not in res["esc"] and all("vs_esc" in e for n, e in res.items() if n != "esc")
    env = gym.make(NL)
    cfg = env.unwrapped.config
    none = mod.StabilityV2(cfg, **mod.VARIANTS["none (abs_only)"])
    obs, _ = env.reset(seed=mod.TUNING_SEED_BASE)
    a_none, _ = none.predict(obs)
    a_abs, _ = _ctrl("abs_only").predict(obs)
    assert np.array_equal(a_none, a_abs)


def test_published_linear_v2_probe_run_is_current():
    """docs/benchmark/TractorTrailer-v2: aggregate.md is what markdown() makes of aggregate.json,
    and checks.json holds the probe check of that aggregate (on the linear id fullbrake beats esc
    in success: docs/benchmark.md says so)."""
    from pathlib import Path

    d = Path(__file__).resolve().parents[2] / "docs" / "benchmark" / "TractorTrailer-v2"
    agg = json.loads((d / "aggregate.json").read_text())
    checks = json.loads((d / "checks.json").read_text())
    assert checks["probe_violations"] == bench_v2.probe_violations(agg)
    lin = trailer_env.ids(2, "linear")[0]
    md = bench_v2.markdown(agg, lin, checks["probe_violations"], "test", checks.get("headroom"))
    assert (d / "aggregate.md").read_text() == md
    doc = (d.parents[1] / "benchmark.md").read_text()
    for v in checks["probe_violations"]:
        assert v in doc


def _survivability():
    mod = _script("survivability_v2")
    return mod


def test_lane_demand_is_the_closed_form_on_a_single_sine_lane():
    """The lane demand of benchmarks/survivability_v2.py on a lane whose peak lateral
    acceleration is known: 2 pi shift U^2 / span^2 at speed, and at the sharpest point after
    braking at capacity from the start, U^2 - 2 a s."""
    from trailer_env.physics.params import G

    mod = _survivability()
    env = gym.make(NL)
    opts = {"scenario": "cruise", "lane_shift": (20.0, 3.0, 100.0), "speed": 25.0, "mu": 0.3}

    class Fixed:  # reset with options through the script's function
        unwrapped = env.unwrapped

        def reset(self, seed):
            return env.reset(seed=seed, options=opts)

    r = mod.lane_demand(Fixed(), 7)
    d = env.unwrapped.core.episode[0]
    ds = env.unwrapped.config.road_ds
    kappa = np.abs(env.unwrapped.core.K[0])
    k = int(np.argmax(kappa))
    assert kappa[k] == pytest.approx(2 * np.pi * 3.0 / 100.0**2, rel=2e-3)
    assert r["at_speed"] == pytest.approx(kappa[k] * 25.0**2 / (0.3 * G), rel=1e-12)
    u2 = 25.0**2 - 2 * d["decel_capacity"] * k * ds
    assert r["braked"] == pytest.approx(kappa[k] * u2 / (0.3 * G), rel=1e-12)
    assert 0.0 < r["braked"] < r["at_speed"]


def test_published_survivability_is_current():
    """docs/benchmark/TractorTrailerNonlinear-v2/survivability.md is what markdown() makes of
    its JSON; the demand of the first seeds recomputes; its success columns are the published
    episodes'."""
    from pathlib import Path

    mod = _survivability()
    d = Path(__file__).resolve().parents[2] / "docs" / "benchmark" / "TractorTrailerNonlinear-v2"
    res = json.loads((d / "survivability.json").read_text())
    assert (d / "survivability.md").read_text() == mod.markdown(res)
    env = gym.make(NL)
    success = mod.published_success(d / "episodes.csv")
    for row in res["demand"][:15]:
        again = mod.lane_demand(env, row["seed"])
        assert again["at_speed"] == row["at_speed"] and again["braked"] == row["braked"]
        assert row["success"] == {n: success[n][row["seed"]] for n in res["controllers"]}
    assert len(res["demand"]) == 1000 and "oracle_clairvoyant" in res["controllers"]


def test_esc_decel_script_adds_deceleration_only_while_the_driver_brakes(capsys):
    """benchmarks/esc_decel_v2.py: the deceleration control is esc where the driver does not
    brake, asks more where the truck decelerates less than the pedal asks, and the script prints
    both tables with a row per variant."""
    mod = _script("esc_decel_v2")
    env = gym.make(NL)
    cfg = env.unwrapped.config
    esc, dc = mod.StabilityV2(cfg), mod.DecelControl(cfg, gain=2.0)
    obs, _ = env.reset(seed=mod.TUNING_SEED_BASE)
    col, i = dc.action_index["decel_request"], dc.idx
    assert np.array_equal(dc.predict(obs)[0], esc.predict(obs)[0])  # the driver does not brake
    braking = obs.copy()
    braking[i["driver_decel"]], braking[i["ax"]] = 2.0, -1.5  # 0.5 m/s^2 short
    want = (2.0 + 2.0 * 0.5) / cfg.auto_decel_max
    assert np.isclose(dc.predict(braking)[0][col], max(want, esc.predict(braking)[0][col]), atol=1e-6)
    with pytest.raises(ValueError, match="finite and >= 0"):
        mod.DecelControl(cfg, gain=-1.0)
    assert mod.main(["--episodes", "2", "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert "lost in the first second" in out
    assert all(f"| {name} |" in out for name in ["esc", *mod.VARIANTS])


def test_lane_change_demand_script_caps_the_demand(capsys):
    """benchmarks/lane_change_demand_v2.py: one row per share; under a share the peak demand at
    speed is at most that share, and bad shares are a usage error."""
    mod = _script("lane_change_demand_v2")
    assert mod.main(["--episodes", "12", "--shares", "0,0.9"]) == 0
    out = capsys.readouterr().out
    assert "lane changes among the first 12 test seeds" in out and "| 0 (v2) |" in out
    row = next(line for line in out.splitlines() if line.startswith("| 0.9 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert float(cells[1]) <= 0.9 and cells[3] == "0"  # peak at speed; braked > 1
    with pytest.raises(SystemExit):
        mod.main(["--shares", "half"])


def test_trailer_offset_script_pairs_the_published_rows(tmp_path):
    """benchmarks/trailer_offset_v2.py: the tangent side is the published episodes, the lane
    side a run with trailer_offset="lane"; the published file is the markdown of its json."""
    mod = _script("trailer_offset_v2")
    assert mod.main(["--episodes", "6", "--rows", "esc", "--jobs", "1", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "trailer_offset.json").read_text())
    pub = mod.published(mod.PUBLISHED / "episodes.csv", ("esc",), 6)["esc"]
    assert res["esc"]["success_tangent"] == np.mean([r["success"] for r in pub])
    assert sum(e["episodes"] for e in res["esc"]["strata"].values()) == 6
    with pytest.raises(SystemExit):
        mod.main(["--rows", "mine"])
    stored = mod.PUBLISHED / "trailer_offset.json"
    want = mod.markdown(json.loads(stored.read_text()), 1000)
    assert (mod.PUBLISHED / "trailer_offset.md").read_text() == want


def test_next_task_script_runs_esc_and_the_probes_with_its_settings(capsys):
    """benchmarks/next_task_v2.py: a row per probe and esc under the settings, the checks line,
    and a usage error naming a bad setting."""
    mod = _script("next_task_v2")
    assert mod.main(["--episodes", "3", "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert '"trailer_offset": "lane"' in out and "Checks:" in out
    assert all(f"| {n} |" in out for n in mod.ROWS)
    with pytest.raises(SystemExit):
        mod.main(["--env-kwargs", '{"steer_cmd_max": 5}'])
    assert "steer_cmd_max" in capsys.readouterr().err


def _oracle_file(tmp_path, ret, success, key="k" * 16, settings=None):
    seeds = (20_000_000, 20_000_001)
    rows = [
        {"controller": "oracle_clairvoyant", "seed": s, "scenario": sc, "return": ret, "length": 300,
         "termination": "none" if success else "lane_departure", "success": success, "collision": False,
         "rollover": False, "jackknife": False, "lane_departure": not success, "decel_delivered": 1.0,
         "peak_ltr": 0.1, "cost": 0.0, "rms_lane_offset": 0.01, "decisions": [[0, "esc"]]}
        for s, sc in zip(seeds, ("hazard_in_bend", "lane_change"), strict=True)
    ]  # fmt: skip
    path = tmp_path / "oracle.json"
    data = {"key": key, "env_id": NL, "mode": "oracle_clairvoyant", "every": 20, "episodes": rows}
    path.write_text(json.dumps(data | {"settings": settings or {"trailer_offset": "lane"}}))
    return path


def test_episode_wins_name_the_episodes_a_row_does_better_than_the_oracle():
    """Per episode: a success the oracle lacks, and a higher return at equal success, are
    named by seed; ties, losses and seeds the oracle does not cover are not."""
    o = [
        {"seed": s, "success": ok, "return": r}
        for s, ok, r in ((1, True, 10.0), (2, False, 5.0), (3, True, 8.0))
    ]
    per = {
        bench_v2.ORACLE: o,
        "a": [
            {"seed": 1, "success": True, "return": 10.0},  # a tie
            {"seed": 2, "success": True, "return": 1.0},  # succeeds where the oracle fails
            {"seed": 3, "success": True, "return": 9.0},  # a higher return at equal success
            {"seed": 4, "success": True, "return": 99.0},  # not covered by the oracle
        ],
        "b": [{"seed": 1, "success": False, "return": 50.0}, {"seed": 3, "success": True, "return": 7.0}],
    }
    wins = bench_v2.episode_wins(per)
    assert wins == {
        "a": {"success": [2], "return": [3], "episodes": 3},
        "b": {"success": [], "return": [], "episodes": 2},
    }
    (line,) = bench_v2.episode_win_lines(wins)
    assert "`a` (not in the oracle's portfolio): succeeds where `oracle_clairvoyant` fails in 1 of 3" in line
    assert line.endswith("(2); a higher return at equal success in 1")
    assert "no controller" in bench_v2.episode_win_lines({"b": wins["b"]})[0]
    assert bench_v2.episode_wins({"a": per["a"]}) == {}


def test_oracle_bound_script_checks_the_key_and_the_bound(tmp_path, monkeypatch, capsys):
    mod = _script("oracle_bound_v2")
    seen = []

    def key(oracle, env_id, env_kwargs=None):
        seen.append(env_kwargs)
        return "k" * 16

    monkeypatch.setattr(mod.oracle_v2, "behaviour_key", key)
    monkeypatch.setattr(mod.oracle_v2, "build", lambda env_id, every=20: None)
    argv = ["--rows", "esc,still=zero", "--jobs", "1"]  # a LABEL=WHAT row: the label names it
    # an oracle above every row: the bound holds, its failures and gap_closed are reported
    assert (
        mod.main(["--oracle", str(_oracle_file(tmp_path, 1e4, True)), "--out", str(tmp_path / "a"), *argv])
        == 0
    )
    assert seen == [{"trailer_offset": "lane"}]
    text = (tmp_path / "a" / "aggregate.md").read_text()
    assert 'with {"trailer_offset": "lane"}: 2 test seeds' in text
    assert "no controller beats `oracle_clairvoyant`" in text and "none of 2" in text
    assert "\n| still | " in text and "\n| zero | " not in text
    # an oracle below the rows: the script says so and exits 3
    assert (
        mod.main(["--oracle", str(_oracle_file(tmp_path, -1e4, False)), "--out", str(tmp_path / "b"), *argv])
        == 3
    )
    text = (tmp_path / "b" / "aggregate.md").read_text()
    assert "beats the oracle" in text and "2 of 2: hazard_in_bend 1, lane_change 1" in text
    # a stale key is refused before anything runs
    with pytest.raises(SystemExit):
        mod.main(
            [
                "--oracle",
                str(_oracle_file(tmp_path, 1e4, True, key="0" * 16)),
                "--out",
                str(tmp_path / "c"),
                *argv,
            ]
        )
    assert "stale" in capsys.readouterr().err and not (tmp_path / "c").exists()


def test_published_next_task_bound_is_current():
    """docs/.../next_task/: the oracle under trailer_offset="lane" and lane_change_demand_max=0.9
    on every test seed (current key, the settings recorded) and benchmarks/oracle_bound_v2.py's
    output beside it: no probe above esc, no row above the oracle, aggregate.md made from
    aggregate.json, and esc's first episodes replay under the settings."""
    import csv

    from agents.benchmark import oracle_v2
    from agents.loading import load_controller

    d = oracle_v2.stored_path(NL).parent / "next_task"
    data = json.loads((d / "oracle_clairvoyant.json").read_text())
    settings = {"trailer_offset": "lane", "lane_change_demand_max": 0.9}
    assert data["settings"] == settings
    assert data["key"] == oracle_v2.behaviour_key(oracle_v2.build(NL), NL, settings)
    assert sorted(int(r["seed"]) for r in data["episodes"]) == list(range(20_000_000, 20_001_000))
    agg = json.loads((d / "bound" / "aggregate.json").read_text())
    checks = json.loads((d / "bound" / "checks.json").read_text())
    assert checks["probe_violations"] == [] and checks["bound_violations"] == []
    assert bench_v2.probe_violations(agg) == []
    mod = _script("oracle_bound_v2")
    assert all(not w["success"] for w in checks["episodes_beating_oracle"].values())
    md = bench_v2.markdown(
        agg, NL, [], room=checks["headroom"], env_kwargs=settings, wins=checks["episodes_beating_oracle"]
    )
    md = md.rstrip("\n") + "\n" + "\n".join(mod.extra_lines(agg, data["episodes"])) + "\n"
    assert (d / "bound" / "aggregate.md").read_text() == md
    with (d / "bound" / "episodes.csv").open() as f:
        esc = [r for r in csv.DictReader(f) if r["controller"] == "esc"][:3]
    env = gym.make(NL, **settings)
    ctrl = load_controller("esc", NL, env_kwargs=settings)
    for r in esc:
        rec = run_episode(env, ctrl, int(r["seed"]))
        assert sum(rec["rewards"].tolist()) == pytest.approx(float(r["return"]), rel=0, abs=1e-9)


def test_curves_oracle_level_reads_the_v2_rows(tmp_path):
    """checkpoint_curves' --oracle level on a v2 oracle file: return, success and jackknife as on
    v1, plus decel_delivered (episodes without braking, null, left out) and the cost; a seed the
    file lacks is an error naming the file."""
    import argparse

    mod = _script("checkpoint_curves")
    rows = [
        {"seed": 10_000_000, "return": 200.0, "success": True, "termination": "none",
         "decel_delivered": 0.9, "cost": 2.0},
        {"seed": 10_000_001, "return": 100.0, "success": False, "termination": "jackknife",
         "decel_delivered": None, "cost": 6.0},
    ]  # fmt: skip
    path = tmp_path / "o.json"
    path.write_text(json.dumps({"mode": "oracle_clairvoyant", "episodes": rows}))
    level = mod._oracle_level(str(path), [10_000_000, 10_000_001], argparse.ArgumentParser())
    assert level == {
        "oracle_clairvoyant": {"mean_return": 150.0, "success_rate": 0.5, "jackknife_rate": 0.5,
                               "decel_delivered": 0.9, "mean_cost": 4.0}
    }  # fmt: skip
    with pytest.raises(SystemExit):
        mod._oracle_level(str(path), [10_000_002], argparse.ArgumentParser())
    # a v2 oracle's file is checked against the oracle's key: the stored one is current, a
    # changed key is refused
    from agents.benchmark import oracle_v2

    stored = oracle_v2.stored_path(NL).with_name("oracle_clairvoyant_validation.json")
    level = mod._oracle_level(str(stored), [10_000_000], argparse.ArgumentParser(), NL)
    assert set(level) == {"oracle_clairvoyant"}
    data = json.loads(stored.read_text())
    path.write_text(json.dumps({**data, "key": "0" * 16}))
    with pytest.raises(SystemExit):
        mod._oracle_level(str(path), [10_000_000], argparse.ArgumentParser(), NL)


@pytest.mark.parametrize("task", ["v2", "v3"])
def test_republish_steps_cover_every_stored_file_in_dependency_order(task):
    """benchmarks/republish_v2.py: every stored result of the task version (v2: both ids'
    directories; v3: the nonlinear id's; the leaderboard, the learning curves) is written by
    exactly one step; a step reads only files that no step writes or that an earlier step wrote;
    an oracle step keys its file on the version's id; every script and module it names exists."""
    import importlib.util
    from pathlib import Path

    mod = _script("republish_v2")
    root = Path(mod.ROOT)
    dirs, page = (
        ((mod.NL2, mod.L2), "docs/leaderboard.md") if task == "v2" else ((mod.NL3,), "docs/leaderboard_v3.md")
    )
    stored = {
        str(p.relative_to(root))
        for d in dirs
        for p in (root / d).rglob("*")
        if p.is_file() and not p.name.endswith(".stale.json")
    }
    stored |= {page, f"docs/training/curves_{task}.json", f"docs/figures/learning_curves_{task}.png"}
    steps = mod.steps_of(task)
    written = [o for s in steps for o in s.outputs]
    assert len(written) == len(set(written)), "a file written by two steps"
    assert stored == set(written), (sorted(stored - set(written)), sorted(set(written) - stored))
    for s in steps:
        if s.oracle is not None:
            assert s.env == f"trailer_env/TractorTrailerNonlinear-{task}" and s.env in s.argv, s.name
    done: set[str] = set()
    for s in steps:
        assert all(i in done or i not in written for i in s.inputs), s.name
        done |= set(s.outputs)
        target = s.argv[1] if s.argv[0] == "-m" else s.argv[0]
        assert (
            (importlib.util.find_spec(target) is not None) if s.argv[0] == "-m" else (root / target).is_file()
        )


def test_republish_selects_runs_in_order_and_stops_at_a_failure(monkeypatch, capsys):
    """--run all after a model change leaves out the steps without a shipped PPO model (the
    oracle runs among them); names run in the
    table's order; an unknown name is an error naming the steps; the first failing step stops
    the run, an allowed exit code does not; --dry-run runs nothing."""
    mod = _script("republish_v2")
    names = [s.name for s in mod.select("all", "models")]
    assert "esc_ablation" not in names and "regulatory_next_task" not in names
    assert not any(s.oracle is not None for s in mod.select("all", "models"))  # pinned portfolio
    assert [s.name for s in mod.select("all", "esc")] == [s.name for s in mod.STEPS]
    assert [s.name for s in mod.select("leaderboard,bench", "models")] == ["bench", "leaderboard"]
    assert [s.name for s in mod.select("all", "models", "v3")] == [
        "bench",
        "leaderboard",
        "regulatory",
        "regulatory_validation",
        "targets",
        "esc_lamp",
        "curves",
    ]
    assert mod.select("oracle_test", "models", "v3")[0].env == "trailer_env/TractorTrailerNonlinear-v3"
    with pytest.raises(ValueError, match="unknown step.*'nope'.*oracle_test"):
        mod.select("bench,nope", "models")
    ran = []
    steps = (
        mod.Step("a", ("-c", "import sys; sys.exit(3)"), ("x",), ok=(0, 3)),
        mod.Step("b", ("-c", "import sys; sys.exit(1)"), ("y",)),
        mod.Step("c", ("-c", "pass"), ("z",)),
    )
    monkeypatch.setattr(mod, "STEPS", steps)
    real = mod.subprocess.run

    def spy(cmd, **kw):
        ran.append(cmd[-1])
        return real(cmd, **kw)

    monkeypatch.setattr(mod.subprocess, "run", spy)
    assert mod.main(["--run", "all", "--dry-run"]) == 0 and ran == []
    assert mod.main(["--run", "all"]) == 1
    assert len(ran) == 2 and "b failed (exit 1)" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        mod.main(["--run", "a", "--curves-runs", "one,two"])
    assert "needs 4 run directories" in capsys.readouterr().err
    assert mod.main(["--list"]) == 0 and "about" in capsys.readouterr().out


def test_republish_finds_a_stale_oracle_file(tmp_path):
    """republish_v2.stale_oracle: the stored validation run is current for its step; the same file
    with another key is stale; a step without an oracle, or a missing file, is not."""
    mod = _script("republish_v2")
    step = next(s for s in mod.STEPS if s.name == "oracle_validation")
    assert not mod.stale_oracle(step)
    data = json.loads((mod.ROOT / step.outputs[0]).read_text())
    copy = tmp_path / "o.json"
    copy.write_text(json.dumps({**data, "key": "0" * 16}))
    assert mod.stale_oracle(mod.Step("o", step.argv, (str(copy),), oracle={}, every=20))
    assert not mod.stale_oracle(mod.Step("o", step.argv, (str(tmp_path / "none.json"),), oracle={}))
    assert not mod.stale_oracle(next(s for s in mod.STEPS if s.name == "bench"))


def test_published_learned_rows_replay():
    """The stored tables were made with the shipped models as they are: every learned row's first
    test episode of the v2 and v3 tables and of the linear v2 id's table, and every learned row's
    runs of the ISO 14791 lane change in the v2 and v3 regulatory suites, replay to the stored
    return (1e-6 relative) and end. (The oracle's key covers the models for the files it reads;
    these do not read it.)"""
    import csv
    from pathlib import Path

    from agents.benchmark import regulatory_v2 as reg
    from agents.benchmark.metrics_v2 import episode_metrics
    from agents.loading import load_controller

    docs = Path(__file__).resolve().parents[2] / "docs" / "benchmark"
    learned = ("ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian", "ppo_linear")
    tables = (
        (NL, "TractorTrailerNonlinear-v2", learned),
        (trailer_env.ids(2, "linear")[0], "TractorTrailer-v2", ("ppo_linear",)),
        (trailer_env.ids(3, "nonlinear")[0], "TractorTrailerNonlinear-v3", learned),
    )
    for env_id, folder, names in tables:
        rows = {
            (r["controller"], int(r["seed"])): r
            for r in csv.DictReader((docs / folder / "episodes.csv").open())
        }
        env = gym.make(env_id)
        for name in names:
            stored = rows[(name, 20_000_000)]
            got = episode_metrics(run_episode(env, load_controller(name, env_id), 20_000_000))
            assert got["termination"] == stored["termination"], (folder, name)
            assert got["return"] == pytest.approx(float(stored["return"]), rel=1e-6), (folder, name)
    test = next(t for t in reg.TESTS if t.name == "iso14791_lane_change")
    for env_id in (NL, trailer_env.ids(3, "nonlinear")[0]):
        folder = env_id.split("/")[-1]
        published = json.loads((docs / folder / "regulatory" / "regulatory.json").read_text())
        for name in learned:
            got = reg.run_test(test, load_controller(name, env_id), env_id=env_id)
            want = published[name][test.name]["runs"]
            assert [r["termination"] for r in got["runs"]] == [r["termination"] for r in want], name
            assert [r["return"] for r in got["runs"]] == pytest.approx(
                [r["return"] for r in want], rel=1e-6
            ), (folder, name)


def test_checkpoint_suites_counts_feasible_runs_and_needs_checkpoints(tmp_path, capsys):
    """benchmarks/checkpoint_suites.py: a suite result's passes count only its feasible runs
    (an infeasible case is never in the rate), jackknifes and spin-outs among them; a run
    directory without checkpoints is refused before anything runs."""
    mod = _script("checkpoint_suites")
    run = lambda ok, term, feasible=True: {"pass": ok, "termination": term, "feasible": feasible}  # noqa: E731
    result = {
        "jk": {"runs": [run(True, "stopped"), run(False, "jackknife"), run(True, "stopped", False)]},
        "iso": {"runs": [run(False, "spin_out"), run(True, "time_limit")]},
    }
    assert mod.passes(result) == (2, 4, 2)
    (tmp_path / "checkpoints").mkdir()
    for split in ("test", "validation"):
        with pytest.raises(SystemExit):
            mod.main([str(tmp_path), "--label", "x", "--split", split])
        assert "no checkpoints" in capsys.readouterr().err


@pytest.mark.parametrize("split", ["test", "validation"])
def test_checkpoint_suites_levels_are_the_published_runs_of_their_split(split):
    """Each split's levels file holds ``esc`` and the oracle on exactly that split's tests (the
    validation cases never on the test suites' levels, nor the other way round)."""
    from agents.benchmark.regulatory_v2 import SPLITS

    mod = _script("checkpoint_suites")
    levels = json.loads(mod.levels_path("trailer_env/TractorTrailerNonlinear-v3", split).read_text())
    want = {t.name for t in SPLITS[split]}
    for row in ("esc", "oracle_clairvoyant"):
        assert set(levels[row]) == want, (split, row)
    esc, oracle = mod.passes(levels["esc"])[0], mod.passes(levels["oracle_clairvoyant"])[0]
    assert esc < oracle  # room for a gap to close
