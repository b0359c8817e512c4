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

import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from golden_store import check_episode, check_run, close, expected, write
from test_golden import SEEDS, digest, single_episode, vector_run

import trailer_env

V1_IDS = trailer_env.V1_IDS
DRAW_SEEDS = 400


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
    check_run(got, want, exact)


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
