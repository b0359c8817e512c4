"""Golden values: the behaviour lock of the registered v1 ids.

The v1 counterpart of :mod:`tests.envs.test_golden` (same digests, same seeds): whole episodes
under the ESC baseline and under a fixed random action sequence, through the single env and the
native vector env, and the ``episode_draw`` of 400 resets, which pass through every load,
friction and braking class, the critical-speed search of rear loads and the bend flattening.
The published v1 results (the benchmark, the stored oracle episodes, the shipped models'
``eval.json``) rest on these trajectories; every refactor and speed-up must leave them green.

Records are per floating-point platform (:mod:`golden_store`); record this one (only in a
commit that says why)::

    python tests/envs/test_golden_v1.py --write
"""

from __future__ import annotations

import math
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from golden_store import check_episode, close, expected, write
from test_golden import SEEDS, VECTOR_STEPS, digest, random_actions

import trailer_env

V1_IDS = trailer_env.V1_IDS
DRAW_SEEDS = 400


def _esc(env_id: str) -> Any:
    from agents.esc import ESCController

    return ESCController(gym.make(env_id).unwrapped.config)


def single_episode(env_id: str, policy: str, seed: int) -> dict[str, Any]:
    """Digests of one single-env episode (``policy`` is ``esc`` or ``random``)."""
    env = gym.make(env_id)
    ctrl = _esc(env_id) if policy == "esc" else None
    acts = random_actions(300, env.action_space.shape)
    obs, info = env.reset(seed=seed)
    obs_log, rewards, flags, info_log = [obs], [], [], [info]
    for t in range(300):
        a = ctrl.predict(obs, deterministic=True)[0] if ctrl is not None else acts[t]
        obs, r, term, trunc, info = env.step(a)
        obs_log.append(obs)
        rewards.append(r)
        flags.append((term, trunc))
        info_log.append(info)
        if term or trunc:
            break
    env.close()
    return {
        "length": len(rewards),
        "return": repr(math.fsum(rewards)),
        "end": info_log[-1].get("termination"),
        "obs": digest(np.array(obs_log)),
        "rewards": digest(rewards),
        "flags": digest(flags),
        "infos": digest(info_log),
    }


def vector_run(env_id: str, policy: str) -> dict[str, Any]:
    """Digests of ``VECTOR_STEPS`` steps of the native vector env over the five seeds."""
    n = len(SEEDS)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    ctrl = _esc(env_id) if policy == "esc" else None
    acts = random_actions(VECTOR_STEPS, venv.action_space.shape)
    obs, info = venv.reset(seed=SEEDS[0])
    obs_log, rewards, flags, info_log = [obs], [], [], [info]
    for t in range(VECTOR_STEPS):
        a = ctrl.predict(obs, deterministic=True)[0] if ctrl is not None else acts[t]
        obs, r, term, trunc, info = venv.step(a)
        obs_log.append(obs)
        rewards.append(r)
        flags.append((term, trunc))
        info_log.append(info)
    venv.close()
    return {
        "return": repr(float(np.sum(rewards))),
        "obs": digest(np.array(obs_log)),
        "rewards": digest(rewards),
        "flags": digest(flags),
        "infos": digest(info_log),
    }


def draws(env_id: str) -> dict[str, Any]:
    """Digests of the first observation and ``episode_draw`` of ``DRAW_SEEDS`` resets."""
    venv = gym.make_vec(env_id, num_envs=DRAW_SEEDS, vectorization_mode="vector_entry_point")
    obs, info = venv.reset(seed=SEEDS[0])
    d = {k: v for k, v in info["episode_draw"].items() if not k.startswith("_")}
    venv.close()
    classes = sorted(set(d["load_class"].tolist()) | set(d["mu_class"].tolist()))
    sums = {
        k: repr(float(np.sum(d[k]))) for k in ("speed", "mu", "trailer_mass", "trailer_I2", "sharpest_bend")
    }
    return {"obs": digest(obs), "episode_draw": digest(d), "classes": classes, "sums": sums}


def compute() -> dict[str, Any]:
    """Every golden value."""
    out: dict[str, Any] = {}
    for env_id in V1_IDS:
        e: dict[str, Any] = {"draws": draws(env_id)}
        for policy in ("esc", "random"):
            e[f"single/{policy}"] = {str(s): single_episode(env_id, policy, s) for s in SEEDS}
            e[f"vector/{policy}"] = vector_run(env_id, policy)
        out[env_id] = e
    return out


@pytest.mark.parametrize("env_id", V1_IDS)
@pytest.mark.parametrize("policy", ["esc", "random"])
def test_single_env_episodes_match_golden(env_id, policy):
    values, exact = expected("v1")
    want = values[env_id][f"single/{policy}"]
    for s in SEEDS:
        check_episode(single_episode(env_id, policy, s), want[str(s)], exact, f"{env_id} {policy} seed {s}")


@pytest.mark.parametrize("env_id", V1_IDS)
@pytest.mark.parametrize("policy", ["esc", "random"])
def test_vector_env_matches_golden(env_id, policy):
    values, exact = expected("v1")
    got, want = vector_run(env_id, policy), values[env_id][f"vector/{policy}"]
    if exact:
        assert got == want
    else:
        assert close(got["return"], want["return"]), (got["return"], want["return"])


@pytest.mark.parametrize("env_id", V1_IDS)
def test_episode_draws_match_golden(env_id):
    values, exact = expected("v1")
    got, want = draws(env_id), values[env_id]["draws"]
    assert {"empty", "light", "normal", "rear", "dry", "ice"} <= set(got["classes"])
    if exact:
        assert got == want
    else:
        assert got["classes"] == want["classes"]
        for k, v in want["sums"].items():
            assert close(got["sums"][k], v), (k, got["sums"][k], v)


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python tests/envs/test_golden_v1.py --write")
    print(f"wrote {write('v1', compute())}")
