"""agents.benchmark.trajopt: IPOPT trajectory optimisation over the true plant.

Layered by oracle: the batched evaluator against single-env episodes (same seed, same actions,
the same rewards), the optimiser against problems whose optimum is known in closed form, and
the bound by construction on a real episode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import trailer_env  # noqa: F401  (registers the ids)
from agents.benchmark import trajopt
from agents.benchmark.trajopt import (
    MARGINS,
    SAFETY,
    Outcome,
    PlanEvaluator,
    Schedule,
    apply,
    block_margins,
    optimise,
)
from trailer_env.envs.v2.layout import is_success

ENV_ID = "trailer_env/TractorTrailerNonlinear-v3"
SEED = 20_000_850


def _single(plan: np.ndarray, seed: int = SEED) -> tuple[float, str, int, bool]:
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=seed)
    hazard = info["episode_draw"]["hazard_kind"] != "none"
    ret, steps = 0.0, 0
    for t in range(env.spec.max_episode_steps):
        _, r, terminated, truncated, info = env.step(plan[min(t, len(plan) - 1)])
        ret, steps = ret + r, steps + 1
        if terminated or truncated:
            break
    term = info["termination"] if terminated else "none"
    return ret, term, steps, is_success(term, hazard)


@pytest.fixture(scope="module")
def evaluator():
    return PlanEvaluator(ENV_ID, SEED, rows=8)


def test_batched_rows_replay_single_env_episodes(evaluator):
    """Row i of the batch is the single env's episode under plan i, reward for reward: a quiet
    plan that runs to the limit, and a hard left steer that leaves the lane."""
    neutral = gym.make(ENV_ID).unwrapped.neutral_action
    quiet = np.repeat(neutral[None], 300, axis=0)
    steer = quiet.copy()
    steer[:, 0] = 1.0
    outcomes, margins = evaluator.evaluate_margins(np.stack([quiet, steer]))
    for plan, o in zip((quiet, steer), outcomes, strict=True):
        ret, term, steps, success = _single(plan)
        assert o == Outcome(success, ret, term, steps)
    assert outcomes[1].termination == "lane_departure" and not outcomes[1].success
    assert margins.shape == (2, 300, len(MARGINS))
    lane = MARGINS.index("lane")
    # the departure crosses the lane margin, and the row holds it to the time limit
    end = outcomes[1].length - 1
    assert margins[1, end, lane] > 0 and np.all(margins[1, end:] == margins[1, end])
    assert np.all(margins[1, :end, lane] <= 0)
    if outcomes[0].termination == "none":
        assert np.all(margins[0, :, lane] <= 0)


def test_a_closed_loop_row_replays_the_policy_s_single_env_episode(evaluator):
    """With ``feedback`` (a batch-capable policy) and zero corrections, a row is the policy's
    own episode; a schedule hands over at its decision steps."""
    from agents.loading import load_controller

    esc, zero = load_controller("esc", ENV_ID), load_controller("zero", ENV_ID)
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=SEED)
    hazard = info["episode_draw"]["hazard_kind"] != "none"
    ret, steps, term = 0.0, 0, "none"
    for t in range(300):
        a, _ = (esc if t < 50 else zero).predict(obs, deterministic=True)
        obs, r, terminated, truncated, info = env.step(np.asarray(a, dtype=np.float32))
        ret, steps = ret + r, steps + 1
        if terminated or truncated:
            term = info["termination"] if terminated else "none"
            break
    schedule = Schedule({"esc": esc, "zero": zero}, [(0, "esc"), (50, "zero")])
    assert [schedule.name(t) for t in (0, 49, 50, 299)] == ["esc", "esc", "zero", "zero"]
    (o,) = evaluator.evaluate(np.zeros((1, 300, 7)), schedule)
    assert o == Outcome(is_success(term, hazard), ret, term, steps)
    with pytest.raises(ValueError, match="starts at step 0"):
        Schedule({"esc": esc}, [(5, "esc")])
    with pytest.raises(ValueError, match=r"\['pd'\]"):
        Schedule({"esc": esc}, [(0, "esc"), (9, "pd")])


def test_bad_plans_are_refused(evaluator):
    with pytest.raises(ValueError, match=r"expected \(n, T, 7\)"):
        evaluator.evaluate(np.zeros((1, 10, 3)))
    with pytest.raises(ValueError, match=r"within \[-1, 1\]"):
        evaluator.evaluate(np.full((1, 10, 7), 1.5))
    with pytest.raises(ValueError, match="finite"):
        evaluator.evaluate(np.full((1, 10, 7), np.nan))
    with pytest.raises(ValueError, match="rows=0"):
        PlanEvaluator(ENV_ID, SEED, rows=0)


def test_apply_and_block_margins_in_closed_form():
    warm = np.zeros((5, 2), dtype=np.float32)
    warm[:, 1] = 0.9
    d = np.array([0.5, 0.5, -0.25, 0.0, 2.0, -3.0])  # blocks of 2 steps: 3 blocks x 2 channels
    a = apply(warm, d, 2)
    assert a.dtype == np.float32
    np.testing.assert_allclose(a[:, 0], [0.5, 0.5, -0.25, -0.25, 1.0])
    np.testing.assert_allclose(a[:, 1], [1.0, 1.0, 0.9, 0.9, -1.0])  # clipped to the action box
    m = np.zeros((1, 5, len(MARGINS)))
    m[0, :, 0] = [-0.5, -0.2, -0.9, -0.8, -0.1]
    worst = block_margins(m, 2).reshape(3, len(MARGINS))
    np.testing.assert_allclose(worst[:, 0], np.array([-0.2, -0.8, -0.1]) + SAFETY[0])
    np.testing.assert_allclose(worst[:, 1:], np.tile(SAFETY[1:], (3, 1)))


class _Quadratic:
    """A stand-in evaluator with a known optimum: return ``-sum (a - target)^2`` over the
    plan, success always, and a lane margin ``a[:, 0] - 0.5`` (the limit at a = 0.5 + ...)."""

    def __init__(self, target: np.ndarray, constrain: bool = False):
        self.horizon, self.n_act = target.shape
        self.target, self.constrain = target, constrain
        self.evaluations = 0

    def evaluate_margins(self, plans, feedback=None):
        plans = np.asarray(plans, dtype=np.float64)
        self.evaluations += len(plans)
        ret = -((plans - self.target) ** 2).sum(axis=(1, 2))
        margins = np.full((len(plans), self.horizon, len(MARGINS)), -1.0)
        if self.constrain:
            margins[:, :, 0] = plans[:, :, 0] - 0.5 + 1e-9
        return [Outcome(True, float(r), "none", self.horizon) for r in ret], margins


def test_optimise_finds_a_known_unconstrained_optimum():
    """Blocks of 2 steps: the optimum of each block is the mean of its targets (least squares),
    inside the trust region; IPOPT reaches it from the warm start zero."""
    target = np.array([[0.1, -0.2], [0.3, 0.0], [-0.1, 0.15], [-0.1, 0.05]])
    res = optimise(_Quadratic(target), np.zeros_like(target), block=2, max_iter=50, fd_step=1e-4)
    want = np.repeat(target.reshape(2, 2, 2).mean(axis=1), 2, axis=0)
    np.testing.assert_allclose(res.plan, want, atol=2e-3)
    assert res.best.ret > res.warm.ret
    assert res.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def test_optimise_stops_at_an_active_constraint():
    """A target beyond the lane margin (less the safety share): the optimum sits on it."""
    target = np.full((4, 1), 0.8)
    res = optimise(_Quadratic(target, constrain=True), np.zeros_like(target), block=4, max_iter=50,
                   fd_step=1e-4, radius=1.0)  # fmt: skip
    np.testing.assert_allclose(res.plan, 0.5 - SAFETY[0], atol=2e-3)


def test_optimise_bounds_its_warm_start_on_a_real_episode(evaluator):
    """The best plan is at least the warm start (success first, then return), and it replays."""
    neutral = gym.make(ENV_ID).unwrapped.neutral_action
    warm = np.repeat(neutral[None], 300, axis=0)
    res = optimise(evaluator, warm, block=100, max_iter=1)
    assert res.best.score >= res.warm.score
    assert res.evaluations >= 1 + trajopt.blocks(300, 7, 100)
    assert evaluator.evaluate(res.plan[None])[0] == res.best


@pytest.mark.parametrize(
    "kwargs, match",
    [({"fd_step": 0.0}, "fd_step"), ({"max_iter": 0}, "max_iter"), ({"radius": 0.01}, "radius"),
     ({"block": 0}, "block")],
)  # fmt: skip
def test_optimise_refuses_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        optimise(_Quadratic(np.zeros((4, 1))), np.zeros((4, 1)), **kwargs)


def test_the_stored_comparison_is_what_the_script_makes_of_its_episodes():
    """nmpc.json's episodes are the script's choice on the stored v3 table, its summary and
    nmpc.md are made from them, each optimised plan bounds its warm start, and the planner's
    replayed returns are its stored rows' (the script stops otherwise)."""
    import json

    from bench_scripts import load_script

    from agents.benchmark.report import read_episodes

    mod = load_script("nmpc_oracle_v3")
    stored = json.loads((mod.STORED / "nmpc" / "nmpc.json").read_text())
    episodes = read_episodes(mod.STORED / "episodes.csv")
    assert stored["seeds"] == mod.choose(episodes, 10, 10)
    assert {r["seed"] for r in stored["episodes"]} == set(stored["seeds"])
    assert json.loads(json.dumps(mod.summary(stored["episodes"]))) == stored["summary"]
    assert (mod.STORED / "nmpc" / "nmpc.md").read_text() == mod.markdown(stored)
    oracle = episodes["oracle_clairvoyant"]
    for r in stored["episodes"]:
        assert r["planner"]["return"] == pytest.approx(float(oracle[r["seed"]]["return"]), abs=1e-9)
        assert r["planner"]["success"] == (oracle[r["seed"]]["success"] == "True")
        pairs = [("nmpc_open", "planner"), ("nmpc", "planner_closed_loop"), ("nmpc_esc", "esc")]
        for best, warm in pairs:
            assert (r[best]["success"], r[best]["return"]) >= (r[warm]["success"], r[warm]["return"])


def test_the_script_chooses_failures_first_then_the_lowest_returns():
    from bench_scripts import load_script

    mod = load_script("nmpc_oracle_v3")
    rows = {
        s: {"success": str(s != 5), "return": str(r)}
        for s, r in ((1, 10.0), (2, 5.0), (3, 7.0), (4, 1.0), (5, 50.0))
    }
    picked = mod.choose({"oracle_clairvoyant": rows}, 3, 1)
    assert picked[:3] == [5, 4, 2] and len(picked) == 4 and picked[3] in (1, 3)
    assert mod.choose({"oracle_clairvoyant": rows}, 0, 0) == [5]  # a failure always
