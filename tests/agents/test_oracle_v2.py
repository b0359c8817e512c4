"""The v2 oracle (agents/controllers/rollout_oracle.py), its stored results
(agents/benchmark/oracle_v2.py) and the bench's bound check (agents/benchmark/bench_v2.py)."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

import trailer_env
from agents.benchmark import bench_v2, oracle_v2
from agents.benchmark.evaluation import run_episode
from agents.benchmark.metrics_v2 import episode_metrics
from agents.controllers.registry import make_controller
from agents.controllers.rollout_oracle import RolloutOracle

V2 = trailer_env.ids(2)[1]
#: a short episode limit keeps the rollouts cheap; the copies carry the same TimeLimit
STEPS = 100


@pytest.fixture(scope="module")
def portfolio():
    cfg = gym.make(V2).unwrapped.config
    return {n: make_controller(n, cfg, V2) for n in ("zero", "abs_only", "fullbrake")}


@pytest.mark.parametrize("seed", [1_000_004, 1_000_011])
def test_rollout_oracle_is_at_least_every_policy_of_its_portfolio(portfolio, seed):
    """Lexicographic (success, return): at least every policy driven alone, episode by episode."""
    env = gym.make(V2, max_episode_steps=STEPS)
    alone = {n: episode_metrics(run_episode(env, p, seed)) for n, p in portfolio.items()}
    oracle = RolloutOracle(portfolio, every=25)
    got = episode_metrics(run_episode(env, oracle, seed))
    for n, m in alone.items():
        assert (got["success"], got["return"]) >= (m["success"], m["return"] - 1e-9), (n, got, m)
    # one decision per 25 steps; the outcome expected at the first is a floor of what came
    assert [t for t, *_ in oracle.decisions] == list(range(0, got["length"], 25))
    _, _, success, to_go = oracle.decisions[0]
    assert (got["success"], got["return"] + 1e-9) >= (success, to_go)


def test_rollout_oracle_settings_and_bind():
    with pytest.raises(ValueError, match="every=0"):
        RolloutOracle({"zero": object()}, every=0)
    with pytest.raises(ValueError, match="at least one policy"):
        RolloutOracle({})
    oracle = RolloutOracle({"zero": make_controller("zero")}, every=5)
    with pytest.raises(RuntimeError, match="bind"):
        oracle.predict(gym.make(V2).reset(seed=0)[0])


def _row(seed, scenario, ret, success):
    return {"seed": seed, "scenario": scenario, "return": ret, "success": success}


def test_bound_check_names_a_controller_that_beats_the_oracle():
    oracle = [_row(s, "a" if s < 20 else "b", 10.0, True) for s in range(40)]
    fine = [_row(s, r["scenario"], 9.0, True) for s, r in enumerate(oracle)]
    better_on_b = [_row(s, r["scenario"], 9.0 if s < 20 else 12.0, True) for s, r in enumerate(oracle)]
    out, margins = bench_v2.bound_violations({bench_v2.ORACLE: oracle, "fine": fine, "hack": better_on_b})
    assert len(out) == 2 and "'hack' beats the oracle in return overall" in out[0]
    assert "'hack' beats the oracle in return on 'b'" in out[1]
    assert margins["fine"]["all"]["return"][0] == pytest.approx(-1.0)
    assert margins["hack"]["b"]["return"][0] == pytest.approx(2.0)
    # only the seeds the oracle covers count
    out, _ = bench_v2.bound_violations({bench_v2.ORACLE: oracle[:20], "hack": better_on_b})
    assert out == []


def test_stored_results_are_keyed_by_behaviour_and_resumable(tmp_path, portfolio):
    path = tmp_path / "oracle.json"
    oracle = RolloutOracle(portfolio, every=50)
    key = oracle_v2.behaviour_key(oracle, V2)
    assert key == oracle_v2.behaviour_key(RolloutOracle(portfolio, every=50), V2)
    assert key != oracle_v2.behaviour_key(RolloutOracle(portfolio, every=25), V2)
    assert key != oracle_v2.behaviour_key(RolloutOracle(dict(reversed(portfolio.items())), every=50), V2)
    rows = [{"seed": 20_000_000, "scenario": "cruise", "return": 1.0, "success": True}]
    path.write_text(json.dumps({"key": key, "every": 50, "episodes": rows}))
    got, note = oracle_v2.load_rows(V2, [20_000_000, 20_000_001], oracle, path)
    assert got == rows and "cover 1 of 2 seeds" in note and "oracle_v2 --env" in note
    path.write_text(json.dumps({"key": "0" * 16, "every": 50, "episodes": rows}))
    got, note = oracle_v2.load_rows(V2, [20_000_000], oracle, path)
    assert got == [] and "stale" in note
    path.write_text("[1, 2")
    with pytest.raises(ValueError, match="not an oracle results file"):
        oracle_v2.load_rows(V2, [20_000_000], oracle, path)


def test_a_stop_is_a_success_only_where_the_driver_brakes_for_a_hazard():
    """``is_success`` and its users: ``slowdown`` brings the truck to rest on a clear road (the
    env ends it as ``stopped``) and that is no success, for the benchmark's metrics and for the
    planner's rollouts; a stop for a stopped vehicle ahead is one."""
    from trailer_env.envs.v2.layout import TERMINATION_NAMES, is_success

    assert [t for t in TERMINATION_NAMES if is_success(t, False)] == ["none"]
    assert [t for t in TERMINATION_NAMES if is_success(t, True)] == ["none", "stopped"]
    cfg = gym.make(V2).unwrapped.config
    slow = make_controller("slowdown", cfg, V2)
    env = gym.make(V2)
    clear = {"scenario": "cruise", "speed": 15.0, "hazard": None, "gust": None, "curvature": 0.0}
    rec = run_episode(env, slow, 5, options=clear)
    m = episode_metrics(rec)
    assert m["termination"] == "stopped" and not m["success"]
    ahead = {**clear, "hazard": ("stopped", 1.0, 120.0)}
    m = episode_metrics(run_episode(env, slow, 5, options=ahead))
    assert m["termination"] == "stopped" and m["success"]
    oracle = RolloutOracle({"slowdown": slow}, every=25)
    obs, _ = env.reset(seed=5, options=clear)
    oracle.bind(env)
    ok, rewards = oracle._rollout("slowdown", obs)
    assert not ok and rewards.size < 300  # it stopped, and that is no success


def test_env_settings_enter_the_key_and_the_command_checks_them(portfolio, tmp_path, capsys):
    """Results under other env settings (``--env-kwargs``) have their own key, are never the
    stored file, and need the task's observation (the portfolio reads it)."""
    oracle = RolloutOracle(portfolio, every=50)
    plain = oracle_v2.behaviour_key(oracle, V2)
    lane = oracle_v2.behaviour_key(oracle, V2, {"trailer_offset": "lane"})
    assert lane != plain and plain == oracle_v2.behaviour_key(oracle, V2, {})
    out = ["--out", str(tmp_path / "o.json")]
    cases = [
        (["--env-kwargs", '{"trailer_offset": "lane"}'], "needs --out"),
        (["--env-kwargs", "[1]", *out], "JSON object"),
        (["--env-kwargs", '{"forward_sensor": true}', *out], "observation"),
        (["--env-kwargs", '{"trailer_offset": "exact"}', *out], "trailer_offset"),
    ]
    for argv, match in cases:
        with pytest.raises(SystemExit):
            oracle_v2.main(["--episodes", "1", *argv])
        assert match in capsys.readouterr().err


def test_stored_oracle_under_the_lane_offset_is_current():
    """docs/.../oracle_clairvoyant_trailer_offset_lane.json: the key of the default oracle on the
    env with trailer_offset="lane", the settings recorded, the first 200 test seeds."""
    path = oracle_v2.stored_path(V2).with_name("oracle_clairvoyant_trailer_offset_lane.json")
    data = json.loads(path.read_text())
    settings = {"trailer_offset": "lane"}
    assert data["settings"] == settings
    assert data["key"] == oracle_v2.behaviour_key(oracle_v2.build(V2), V2, settings)
    assert sorted(int(r["seed"]) for r in data["episodes"]) == list(range(20_000_000, 20_000_200))


@pytest.mark.parametrize(("name", "every", "count"), [("", 20, 200), ("_every10", 10, 100)])
def test_stored_oracle_on_the_validation_seeds_is_current(name, every, count):
    """docs/.../oracle_clairvoyant_validation.json (the learning curves' oracle level) and the
    same oracle deciding every 10 steps (docs/oracle.md): the key of that oracle on the
    registered task, the first validation seeds."""
    path = oracle_v2.stored_path(V2).with_name(f"oracle_clairvoyant_validation{name}.json")
    data = json.loads(path.read_text())
    assert not data.get("settings") and data["every"] == every
    assert data["key"] == oracle_v2.behaviour_key(oracle_v2.build(V2, every=every), V2)
    assert sorted(int(r["seed"]) for r in data["episodes"]) == list(range(10_000_000, 10_000_000 + count))


def test_portfolio_learned_policies_are_the_pinned_models_not_the_shipped_ones():
    """The oracle's learned members load from PORTFOLIO_MODEL_DIR (the first v2 release's
    models, trained with MLP 64-64, with their statistics and arguments), which are other files
    than the shipped baselines of the same names: retraining a baseline leaves the key as is."""
    import hashlib

    from agents.controllers.ppo import SHIPPED_MODEL_DIR, SHIPPED_MODELS, NormalizedPolicy
    from agents.controllers.residual import ResidualPolicy

    learned = [n for n in oracle_v2.DEFAULT_PORTFOLIO if n in SHIPPED_MODELS[2]]
    assert learned == ["ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian", "ppo_linear"]
    digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()  # noqa: E731
    for name in learned:
        stem = SHIPPED_MODELS[2][name]
        pinned = oracle_v2.PORTFOLIO_MODEL_DIR / f"{stem}.zip"
        args = json.loads(pinned.with_suffix(".json").read_text())["args"]
        assert args["net_arch"] == "64,64" and args["residual"] == "esc", name
        assert pinned.with_name(f"{stem}.vecnormalize.pkl").is_file()
        assert digest(pinned) != digest(SHIPPED_MODEL_DIR / f"{stem}.zip"), name
        pol = oracle_v2.portfolio_member(name, V2)
        assert isinstance(pol, ResidualPolicy) and isinstance(pol.learned, NormalizedPolicy)
    assert type(oracle_v2.portfolio_member("esc", V2)).__name__ == "StabilityV2"


def test_v3_portfolio_holds_esc_lamp_and_the_pinned_v3_release_on_it():
    """On v3 the portfolio is v2's with ``esc_lamp`` after ``esc``; its learned members are the
    v3 release's models on esc_lamp (steering correction 0.13333 of 0.15 rad), pinned in
    PORTFOLIO_MODEL_DIRS[3], other files than v2's pinned ones; they act on v3's observation with
    the radar, and the stored v3 oracle files hold the key the pinned portfolio makes."""
    import numpy as np

    from agents.controllers.ppo import SHIPPED_MODELS
    from agents.controllers.rollout_oracle import DEFAULT_PORTFOLIO, PORTFOLIOS

    v3 = "trailer_env/TractorTrailerNonlinear-v3"
    assert oracle_v2.portfolio(v3) == PORTFOLIOS[3] == ("esc", "esc_lamp", *DEFAULT_PORTFOLIO[1:])
    assert oracle_v2.portfolio(V2) == DEFAULT_PORTFOLIO
    with pytest.raises(ValueError, match="v2 or later"):
        oracle_v2.portfolio("trailer_env/TractorTrailerNonlinear-v1")
    assert oracle_v2.build(v3).names == PORTFOLIOS[3]
    pinned_dir = oracle_v2.PORTFOLIO_MODEL_DIRS[3]
    assert pinned_dir != oracle_v2.PORTFOLIO_MODEL_DIRS[2] == oracle_v2.PORTFOLIO_MODEL_DIR
    env = gym.make(v3)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (33,)
    for name in ("ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian", "ppo_linear"):
        stem = SHIPPED_MODELS[3][name]
        args = json.loads((pinned_dir / f"{stem}.json").read_text())["args"]
        assert args["residual_scale"] == 0.13333 and args["residual"] == "esc_lamp", name
        member = oracle_v2.portfolio_member(name, v3)
        assert type(member.base).__name__ == "StabilityV2" and member.base.lamp_curve_ay > 0, name
        a, _ = member.predict(obs, deterministic=True)
        assert a.shape == env.action_space.shape and np.all(np.isfinite(a)), name
    env.close()
    key = oracle_v2.current_key(v3)
    for stored in ("oracle_clairvoyant.json", "oracle_clairvoyant_validation.json"):
        data = json.loads(oracle_v2.stored_path(v3).with_name(stored).read_text())
        assert data["key"] == key, f"{stored} is stale"
