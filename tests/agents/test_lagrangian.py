"""PPO-Lagrangian (agents/training/lagrangian.py): the wrapper's arithmetic, the dual step, and
PPO with it on a constrained problem whose answer is known in closed form."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.training.lagrangian import LagrangeUpdate, LagrangianVecEnv, load_history


class Bandit(gym.Env):
    """One-step episodes: action a in [-1, 1], reward -(a - 1)^2, cost a.

    Unconstrained, the best mean action is 1.  Under E[cost] <= d (0 < d < 1) the constrained
    optimum is a mean action d: the Lagrangian -(mu - 1)^2 - sigma^2 - lambda (mu - d) is
    stationary at mu = 1 - lambda / 2, so lambda* = 2 (1 - d)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        a = float(np.clip(action, -1.0, 1.0)[0])
        return np.zeros(1, np.float32), -((a - 1.0) ** 2), True, False, {"cost": a}


class Scripted(gym.Env):
    """Three-step episodes with reward 1 and the costs 0.5, 1, 2."""

    observation_space = Bandit.observation_space
    action_space = Bandit.action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.zeros(1, np.float32), 1.0, self.t == 3, False, {"cost": [0.5, 1.0, 2.0][self.t - 1]}


def test_shaped_reward_episode_cost_and_dual_step():
    env = LagrangianVecEnv(DummyVecEnv([Scripted, Scripted]), cost_limit=2.0, lr=0.4, multiplier=0.5)
    env.reset()
    rewards, last = [], None
    for _ in range(3):
        env.step_async(np.zeros((2, 1), np.float32))
        _, r, dones, infos = env.step_wait()
        rewards.append(r[0])
        last = infos
    assert rewards == pytest.approx([1 - 0.5 * 0.5, 1 - 0.5 * 1.0, 1 - 0.5 * 2.0])
    assert [d["episode_cost"] for d in last] == [3.5, 3.5]
    stats = env.update()
    # 0.5 + 0.4 * (3.5 - 2) / max(2, 1) = 0.8
    assert stats == {"episodes": 2.0, "episode_cost": 3.5, "multiplier": pytest.approx(0.8)}
    assert env.update() is None  # no episode since: no step


def test_multiplier_is_projected_at_zero():
    env = LagrangianVecEnv(DummyVecEnv([Scripted]), cost_limit=10.0, lr=5.0, multiplier=0.1)
    env.reset()
    for _ in range(3):
        env.step_async(np.zeros((1, 1), np.float32))
        env.step_wait()
    assert env.update()["multiplier"] == 0.0  # 0.1 + 5 * (3.5 - 10) / 10 < 0


@pytest.mark.parametrize(
    "kwargs, word",
    [({"cost_limit": -1.0}, "cost_limit"), ({"cost_limit": 1.0, "lr": 0.0}, "lr"),
     ({"cost_limit": float("nan")}, "cost_limit"), ({"cost_limit": 1.0, "multiplier": -2.0}, "multiplier")],
)  # fmt: skip
def test_bad_settings_are_named(kwargs, word):
    with pytest.raises(ValueError, match=word):
        LagrangianVecEnv(DummyVecEnv([Scripted]), **kwargs)


def test_missing_cost_is_a_clear_error():
    class NoCost(Scripted):
        def step(self, action):
            obs, r, term, trunc, _ = super().step(action)
            return obs, r, term, trunc, {}

    env = LagrangianVecEnv(DummyVecEnv([NoCost]), cost_limit=1.0)
    env.reset()
    env.step_async(np.zeros((1, 1), np.float32))
    with pytest.raises(KeyError, match="info_keys"):
        env.step_wait()


def test_history_resumes_from_the_checkpoint(tmp_path):
    path = tmp_path / "lagrange.json"
    rows = [{"num_timesteps": float(n), "multiplier": m} for n, m in ((100, 0.2), (200, 0.4), (300, 0.9))]
    path.write_text(json.dumps(rows))
    env = LagrangianVecEnv(DummyVecEnv([Scripted]), cost_limit=1.0)
    cb = LagrangeUpdate(env, path, upto=250)
    assert env.multiplier == 0.4 and len(cb.history) == 2
    path.write_text("{}")
    with pytest.raises(ValueError, match="multiplier history"):
        load_history(path)


@pytest.mark.parametrize("limit", [0.3, 0.6])
def test_ppo_lagrangian_finds_the_constrained_optimum(limit):
    """PPO + the dual step on the bandit: the mean action goes to the limit (not to 1) and the
    multiplier to 2 (1 - d)."""
    env = LagrangianVecEnv(DummyVecEnv([Bandit] * 4), cost_limit=limit, lr=0.5)
    model = PPO(
        "MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=5, learning_rate=3e-3, gamma=0.0,
        gae_lambda=1.0, seed=0, device="cpu", policy_kwargs={"net_arch": [8], "log_std_init": -1.0},
    )  # fmt: skip
    update = LagrangeUpdate(env)
    model.learn(20_000, callback=update)
    tail = update.history[-40:]
    multiplier = np.mean([r["multiplier"] for r in tail])
    cost = np.mean([r["episode_cost"] for r in tail])
    mu = float(model.predict(np.zeros(1, np.float32), deterministic=True)[0][0])
    assert abs(mu - limit) < 0.05, (mu, limit)
    assert abs(cost - limit) < 0.05, (cost, limit)
    assert abs(multiplier - 2.0 * (1.0 - limit)) < 0.2, (multiplier, limit)
