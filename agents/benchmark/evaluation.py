"""Episodes of any controller with SB3's ``predict`` protocol: recorded, measured, evaluated.

:func:`run_episode` records one episode, :func:`measure` gives its benchmark metrics and
:func:`evaluate` the summary of one episode per seed (``train.py``'s ``eval.json``).

Held-out seeds: ``EVAL_SEED_BASE + k`` for ``k < n`` (``eval_seeds(n)``), i.e. 10_000_000,
10_000_001, ... (every seed base is in :mod:`agents.benchmark.scenarios`).  They are disjoint
from the training seeds of ``train.py`` (sub-env ``i`` of a run with ``--seed s`` is seeded
``s * 1000 + i``, and the PD gains were tuned on seeds >= 1_000_000 below 10_000_000), as long
as ``seed * 1000 + num_envs < 10_000_000``.

Every episode runs in a fresh single env ``gym.make(env_id)`` reset with ``reset(seed=s)``,
so results do not depend on batching, and PPO, the zero and the PD controller see the same
episodes.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np

import trailer_env
from agents.benchmark.metrics import episode_metrics
from agents.benchmark.metrics_v2 import episode_metrics as episode_metrics_v2
from agents.benchmark.scenarios import EVAL_SEED_BASE

if TYPE_CHECKING:
    from trailer_env.envs.env import TractorTrailerEnv

__all__ = ["EVAL_SEED_BASE", "unwrapped", "eval_seeds", "run_episode", "measure", "evaluate"]


def unwrapped(env: gym.Env) -> TractorTrailerEnv:
    """``env.unwrapped`` typed as the trailer env (its ``config``, ``core``, ``obs_index``); no check."""
    return cast("TractorTrailerEnv", env.unwrapped)


def eval_seeds(n: int) -> list[int]:
    """The documented held-out evaluation seeds ``10_000_000 + k``, ``k < n``."""
    return [EVAL_SEED_BASE + k for k in range(int(n))]


def run_episode(
    env: gym.Env,
    controller: Any,
    seed: int,
    options: dict[str, Any] | None = None,
    deterministic: bool = True,
) -> dict[str, Any]:
    """One recorded episode: ``obs (T+1, n)``, ``actions (T,)`` (the first channel, steering),
    ``action_channels (T, n_act)`` (every channel, as applied), ``rewards (T,)``, ``infos`` (T+1)."""
    obs, info = env.reset(seed=int(seed), options=options)
    bind = getattr(controller, "bind", None)
    if callable(bind):  # controllers that plan on the env's model (e.g. a sampling MPC)
        bind(env)
    observations, actions, channels, rewards, infos = [obs], [], [], [], [info]
    state, start = None, True
    while True:
        action, state = controller.predict(
            obs, state=state, episode_start=np.array([start]), deterministic=deterministic
        )
        start = False
        action = np.clip(np.asarray(action, dtype=np.float32).reshape(env.action_space.shape), -1, 1)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(float(action[0]))
        channels.append(action.copy())
        rewards.append(float(reward))
        infos.append(info)
        if terminated or truncated:
            break
    return {
        "obs": np.array(observations),
        "actions": np.array(actions),
        "action_channels": np.array(channels).reshape(len(actions), -1),
        "rewards": np.array(rewards),
        "infos": infos,
    }


def measure(env: gym.Env, record: dict[str, Any]) -> dict[str, Any]:
    """:func:`agents.benchmark.metrics.episode_metrics` of a recorded episode of ``env``."""
    u = unwrapped(env)
    if u.config.plant == "yawroll":  # v2: its own metrics (the driver, collisions, rollover)
        ey = np.asarray(record["obs"])[:, u.obs_index["ey"]]
        psi = np.asarray(record["obs"])[:, u.obs_index["psi"]]
        return {
            **episode_metrics_v2(record),
            "rms_lateral_offset": float(np.sqrt(np.mean(ey**2))),
            "peak_lateral_offset": float(np.max(np.abs(ey))),
            "peak_articulation_deg": float(np.degrees(np.max(np.abs(psi)))),
        }
    return episode_metrics(
        record["obs"],
        record["actions"],
        record["rewards"],
        record["infos"],
        u.obs_index,
        u.config.dt,
        u.core.full.d,
    )


def evaluate(
    controller: Any,
    env_id: str,
    seeds: list[int],
    deterministic: bool = True,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run one episode per seed with ``controller.predict``; summary statistics as a dict.

    Returns ``episodes``, ``mean_return``, ``std_return``, ``mean_length``, ``success_rate``
    (no termination: the episode ran to the time limit; on v2 also a stop in lane where the
    driver brakes for a hazard), ``jackknife_rate``,
    ``spin_out_rate``, ``lane_departure_rate`` and per-episode ``returns``, ``lengths``,
    ``terminations`` and ``seeds``.
    """
    env = gym.make(env_id, **(env_kwargs or {}))
    returns, lengths, terms = [], [], []
    v2_rows: list[dict[str, Any]] = []
    v2 = trailer_env.tasks.drives_yawroll(env_id)
    try:
        for s in seeds:
            rec = run_episode(env, controller, s, deterministic=deterministic)
            returns.append(sum(rec["rewards"].tolist()))  # sequential sum, as accumulated
            lengths.append(len(rec["rewards"]))
            terms.append(str(rec["infos"][-1].get("termination", "none")))
            if v2:
                v2_rows.append(episode_metrics_v2(rec))
    finally:
        env.close()
    k = max(len(seeds), 1)
    # v2: a stop in lane in an episode whose driver brakes for a hazard is a success too
    # (trailer_env.envs.v2.layout.is_success)
    n_ok = sum(r["success"] for r in v2_rows) if v2 else sum(t == "none" for t in terms)
    r = np.asarray(returns, dtype=np.float64)
    return {
        "env_id": env_id,
        "episodes": len(seeds),
        "mean_return": float(r.mean()) if r.size else float("nan"),
        "std_return": float(r.std()) if r.size else float("nan"),
        "mean_length": float(np.mean(lengths)) if lengths else float("nan"),
        "success_rate": n_ok / k,
        "jackknife_rate": sum(t == "jackknife" for t in terms) / k,
        "spin_out_rate": sum(t == "spin_out" for t in terms) / k,
        "lane_departure_rate": sum(t == "lane_departure" for t in terms) / k,
        "seeds": [int(s) for s in seeds],
        "returns": [float(x) for x in returns],
        "lengths": [int(x) for x in lengths],
        "terminations": terms,
        **(_v2_summary(v2_rows) if v2 else {}),
    }


def _v2_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The v2 benchmark's further figures (:mod:`agents.benchmark.bench_v2`) of ``rows``:
    collision and rollover rates, mean ``decel_delivered`` (episodes in which the driver
    braked), ``peak_ltr`` and episode ``cost``, and the per-episode values."""
    k = max(len(rows), 1)
    dd = np.array([r["decel_delivered"] for r in rows], dtype=np.float64)
    return {
        "collision_rate": sum(r["collision"] for r in rows) / k,
        "rollover_rate": sum(r["rollover"] for r in rows) / k,
        "decel_delivered": float(np.nanmean(dd)) if np.isfinite(dd).any() else math.nan,
        "mean_peak_ltr": float(np.mean([r["peak_ltr"] for r in rows])) if rows else math.nan,
        "mean_cost": float(np.mean([r["cost"] for r in rows])) if rows else math.nan,
        "costs": [float(r["cost"]) for r in rows],
        "scenarios": [str(r["scenario"]) for r in rows],
    }
