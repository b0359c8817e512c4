"""The v2 regulatory suite (agents/benchmark/regulatory_v2.py): the pass rules and the table."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_jackknife_cases_are_valid_resets_and_infeasible_bends_are_marked():
    """Every case of the v2 jackknife suite resets the env as asked; a bend beyond mu g is
    infeasible; the driver's plan for the obstacle is a panic (above 0.3 g)."""
    import gymnasium as gym

    env = gym.make(reg.ENV_ID)
    names = [t.name for t in reg.JACKKNIFE]
    assert len(names) == len(set(names)) and len({t.seed_base for t in reg.JACKKNIFE}) == len(names)
    n_cases = 0
    for t in reg.JACKKNIFE:
        for k, opts in enumerate(t.runs):
            _, info = env.reset(seed=t.seed_base + k, options=opts)
            draw = info["episode_draw"]
            assert draw["abs_state"] == opts.get("abs_state", draw["abs_state"])
            if "curvature" in opts:
                assert np.isclose(draw["bend_radius"], 1.0 / abs(opts["curvature"]))
                gap, speed, margin = opts["hazard"][2], opts["speed"], opts["hazard"][5]
                plan = speed**2 / (2.0 * (gap - 0.3 * speed - margin))
                assert plan > 0.3 * 9.81
            n_cases += 1
    assert n_cases == 2 * 3 * 12 + 3 * 4
    assert not reg.feasible({"curvature": 1 / 200, "speed": 25.0, "mu": 0.25})
    assert reg.feasible({"curvature": -1 / 400, "speed": 15.0, "mu": 0.25})
    assert reg.feasible({"scenario": "sway"})


def test_jackknife_table_counts_feasible_cases_and_the_gap_adds_both_suites():
    tests = list(reg.JACKKNIFE[:1])
    runs = [{"pass": True, "termination": "stopped", "feasible": True},
            {"pass": False, "termination": "jackknife", "feasible": True},
            {"pass": False, "termination": "lane_departure", "feasible": False}]  # fmt: skip
    worse = [dict(r, **{"pass": False, "termination": "jackknife"}) if r["feasible"] else r for r in runs]
    res = {"esc": {tests[0].name: {"runs": worse}}, "oracle": {tests[0].name: {"runs": runs}}}
    md = "\n".join(reg.jackknife_lines(res, tests, ["esc", "oracle"]))
    assert "| 2 (1) | 0/2 (2 jk) | 1/2 (1 jk) |" in md
    res["ppo"] = {tests[0].name: {"runs": runs[1:] + runs[:1]}}  # the same runs in another order
    gap = reg.suite_gap(res, "oracle")
    assert {k: gap[k] for k in ("runs", "oracle", "esc", "gap")} == {
        "runs": 2,
        "oracle": 0.5,
        "esc": 0.0,
        "gap": 0.5,
    }
    assert gap["gap_closed"] == {"ppo": 1.0}


def test_published_suites_are_current_and_the_oracle_bounds_every_run():
    """docs/benchmark/TractorTrailerNonlinear-v2/regulatory: regulatory.md is what markdown()
    makes of regulatory.json; every run some row passes, the oracle passes (it plans over all
    of them, with the same seed and options); over both suites the oracle is at least 15 points
    above esc."""
    import json
    from pathlib import Path

    from agents.controllers.rollout_oracle import DEFAULT_PORTFOLIO

    d = (
        Path(__file__).resolve().parents[2]
        / "docs"
        / "benchmark"
        / "TractorTrailerNonlinear-v2"
        / "regulatory"
    )
    res = json.loads((d / "regulatory.json").read_text())
    oracle = "oracle_clairvoyant"
    assert (d / "regulatory.md").read_text() == reg.markdown(res, oracle)
    assert set(res) - {oracle} <= set(DEFAULT_PORTFOLIO)
    # the command's default rows are the published table's, in its order
    assert tuple(res) == (*reg.PUBLISHED_ROWS, oracle)
    names = [t.name for t in (*reg.TESTS, *reg.JACKKNIFE)]
    for c in res:
        assert list(res[c]) == names, c
    for t in names:
        for k, run in enumerate(res[oracle][t]["runs"]):
            beaten = [c for c in res if c != oracle and res[c][t]["runs"][k]["pass"] and not run["pass"]]
            assert not beaten, (t, k, beaten)
    assert reg.suite_gap(res, oracle)["gap"] >= 0.15


def _yaw_rec(s, r1, r2, term="none"):
    rows = zip(s, r1, r2, strict=True)
    infos = [{"state": {"s": a, "r1": b, "r2": c}, "t": 0.1 * k} for k, (a, b, c) in enumerate(rows)]
    infos[-1]["termination"] = term
    return {"infos": infos, "rewards": np.ones(len(s) - 1)}


def test_rearward_amplification_is_the_peak_yaw_rate_ratio_in_the_window():
    (iso,) = [t for t in reg.TESTS if t.kind == "ra"]
    assert iso.name == "iso14791_lane_change" and iso.need == len(iso.runs) == 4
    s = np.linspace(0.0, 400.0, 201)
    inside = (s >= iso.extra["from"]) & (s <= iso.extra["to"])
    r1 = np.where(inside, 0.05 * np.sin(s / 10.0), 0.0)
    r2 = 1.5 * np.roll(r1, 3)
    r2[~inside] = 0.0
    r2[0] = 5.0  # a yaw before the window does not count
    v = reg.judge(iso, _yaw_rec(s, r1, r2))
    assert (
        abs(v["rearward_amplification"] - 1.5 * np.abs(np.roll(r1, 3)[inside]).max() / np.abs(r1).max())
        < 1e-12
    )
    assert v["pass"]
    assert not reg.judge(iso, _yaw_rec(s, r1, 2.5 * r1))["pass"]  # above the 2.4 limit
    assert not reg.judge(iso, _yaw_rec(s, r1, r2, "lane_departure"))["pass"]
    short = s < 150.0  # ended before the window's end
    assert not reg.judge(iso, _yaw_rec(s[short], r1[short], r2[short]))["pass"]


def test_lane_change_runs_drive_the_single_sine_lane():
    """The ISO runs' road is the single-sine lane shift: 1.46 m to each side, its peak lateral
    acceleration 1.47 m/s^2 at 88 km/h."""
    import gymnasium as gym

    from trailer_env.physics.road import centreline

    (iso,) = [t for t in reg.TESTS if t.kind == "ra"]
    env = gym.make(reg.ENV_ID)
    for k, opts in enumerate(iso.runs):
        env.reset(seed=iso.seed_base + k, options=opts)
        road = env.unwrapped.core.K[0]
        speed = opts["speed"]
        assert abs(np.abs(road).max() * speed**2 - 1.468) < 0.01
        ds = env.unwrapped.config.road_ds
        _, y, heading = centreline(road, ds)
        start, shift, span = opts["lane_shift"]
        end = int(np.ceil((start + span) / ds))
        assert abs(y[end] - shift) < 0.01 and abs(heading[end]) < 3e-3 * 2 * abs(shift) / span
    env.close()


def test_merge_updates_one_test_and_keeps_the_others(tmp_path):
    """``--tests NAME --merge``: the named test's runs replace the stored ones, the others stay."""
    import json
    from pathlib import Path

    published = Path(__file__).resolve().parents[2] / "docs/benchmark/TractorTrailerNonlinear-v2/regulatory"
    old = json.loads((published / "regulatory.json").read_text())
    stored = {
        "zero": {**old["zero"], "mu_split_stop": {"runs": [], "passed": 9, "of": 9, "need": 1, "pass": True}}
    }
    (tmp_path / "regulatory.json").write_text(json.dumps(stored))
    assert (
        reg.main(["--controllers", "zero", "--tests", "mu_split_stop", "--merge", "--out", str(tmp_path)])
        == 0
    )
    new = json.loads((tmp_path / "regulatory.json").read_text())
    assert list(new["zero"]) == [t.name for t in (*reg.TESTS, *reg.JACKKNIFE) if t.name in new["zero"]]
    assert new["zero"]["mu_split_stop"]["of"] == 4  # run again
    for name in old["zero"]:
        if name != "mu_split_stop":
            assert new["zero"][name] == old["zero"][name]
    md = (tmp_path / "regulatory.md").read_text()
    assert md == reg.markdown(new)


def test_jturn_is_passed_by_esc_with_the_lane_offset_and_more_steering_and_not_by_abs_only():
    """The FMVSS 136 J-turn on the v2 task fails for every row; with the trailer axle's offset
    measured on the lane behind the tractor and 0.15 rad of steering authority, esc (which
    slows the truck) passes it and the ABS-only probe (which does not) fails it."""
    from agents.loading import load_controller

    test = next(t for t in reg.TESTS if t.name == "fmvss136_jturn")
    settings = {"trailer_offset": "lane", "steer_cmd_max": 0.15}
    esc = reg.run_test(test, load_controller("esc", reg.ENV_ID, env_kwargs=settings), env_kwargs=settings)
    probe = load_controller("abs_only", reg.ENV_ID, env_kwargs=settings)
    assert esc["pass"] and esc["passed"] >= test.need
    assert not reg.run_test(test, probe, env_kwargs=settings)["pass"]
    assert not reg.run_test(test, load_controller("esc", reg.ENV_ID))["pass"]  # the v2 task


def test_env_kwargs_flag_checks_its_settings(tmp_path, capsys):
    cases = [("{not json", "not valid JSON"), ("[1]", "JSON object"), ('{"frameskip": 2}', "frameskip")]
    for bad, match in cases:
        with pytest.raises(SystemExit):
            reg.main(["--controllers", "zero", "--out", str(tmp_path), "--env-kwargs", bad])
        assert match in capsys.readouterr().err
    with pytest.raises(SystemExit):
        reg.main(["--oracle", "--out", str(tmp_path), "--env-kwargs", '{"trailer_offset": "lane"}'])
    assert "registered task only" in capsys.readouterr().err


def test_the_suite_runs_on_v3_where_esc_passes_the_jturn_and_refuses_a_v1_id(tmp_path, capsys):
    """``--env``: v3 carries the J-turn's mended settings, so its J-turn is the one above; a
    planar id has no suite."""
    from agents.loading import load_controller

    v3 = "trailer_env/TractorTrailerNonlinear-v3"
    test = next(t for t in reg.TESTS if t.name == "fmvss136_jturn")
    assert reg.run_test(test, load_controller("esc", v3), env_id=v3)["pass"]
    with pytest.raises(SystemExit):
        v1 = "trailer_env/TractorTrailerNonlinear-v1"
        reg.main(["--env", v1, "--controllers", "zero", "--out", str(tmp_path)])
    assert "v2 or later" in capsys.readouterr().err


def test_jackknife_validation_cases_are_the_same_manoeuvres_and_no_test_case(tmp_path, capsys):
    """JACKKNIFE_VALIDATION: a case for every jackknife test group (12 brake-in-a-turn runs per
    fault and friction, the sway runs), at radii, speeds, loads and sway masses no test case
    uses, on seeds of their own; ``--split validation`` runs them alone and says so."""
    val, test = reg.JACKKNIFE_VALIDATION, reg.JACKKNIFE
    assert [t.name.replace("jkv_", "") for t in val if "bit" in t.name] == [
        t.name.replace("jk_", "") for t in test if "bit" in t.name
    ]
    key = lambda o: (abs(o.get("curvature", 0.0)), o["speed"] if "speed" in o else None, o["payload_mass"])  # noqa: E731
    test_runs = {key(o) for t in test for o in t.runs}
    assert all(len(t.runs) == 12 for t in val if "bit" in t.name)
    assert not {key(o) for t in val for o in t.runs} & test_runs
    seeds = lambda ts: {t.seed_base + k for t in ts for k in range(len(t.runs))}  # noqa: E731
    assert not seeds(val) & seeds(test) and not seeds(val) & seeds(reg.TESTS)
    assert reg.SPLITS["validation"] == val
    assert [t.name for t in reg.SPLITS["test"]] == [t.name for t in (*reg.TESTS, *test)]
    argv = ["--env", "trailer_env/TractorTrailerNonlinear-v3", "--split", "validation",
            "--tests", "jkv_sway_12.5t", "--controllers", "zero", "--out", str(tmp_path)]  # fmt: skip
    assert reg.main(argv) == 0
    md = (tmp_path / "regulatory.md").read_text()
    assert "Jackknife suite, validation cases" in md and "rear load 12.5 t" in md and "fmvss" not in md
    with pytest.raises(SystemExit):  # a test case is not in the validation split
        reg.main(
            [
                "--split",
                "validation",
                "--tests",
                "jk_sway_10t",
                "--controllers",
                "zero",
                "--out",
                str(tmp_path),
            ]
        )
    assert "unknown test(s)" in capsys.readouterr().err
