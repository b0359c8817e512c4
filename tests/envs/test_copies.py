"""A copied or pickled env behaves exactly as the original, step for step: single envs and the
native vector env, every id (subprocess vector envs under spawn are handed pickled envs)."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from trailer_env.envs.env import TractorTrailerVectorEnv

COPIES = {"deepcopy": copy.deepcopy, "pickle": lambda e: pickle.loads(pickle.dumps(e))}


def _steps(env, actions):
    return [env.step(a) for a in actions]


def _same(out_a, out_b):
    for (oa, ra, ta, ua, _), (ob, rb, tb, ub, _) in zip(out_a, out_b, strict=True):
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb)
        assert np.array_equal(ta, tb) and np.array_equal(ua, ub)


@pytest.mark.parametrize("how", list(COPIES))
@pytest.mark.parametrize("env_id", trailer_env.ENV_IDS)
def test_copy_steps_as_the_original(env_id, how):
    env = gym.make(env_id)
    env.reset(seed=11)
    twin = COPIES[how](env)
    # 15 steps: random steering of 0.3 leaves v3's lane (0.15 rad of authority) after 20
    acts = np.random.default_rng(0).uniform(-0.3, 0.3, (15, *env.action_space.shape)).astype(np.float32)
    out, out_twin = _steps(env, acts), _steps(twin, acts)
    _same(out, out_twin)
    psi = env.unwrapped.obs_index["psi"]
    # the hitch-angle sensor's noise survives the copy (it was lost to a deep copy once)
    assert np.std(np.diff([o[0][psi] for o in out_twin])) > 1e-3


@pytest.mark.parametrize("how", list(COPIES))
@pytest.mark.parametrize("env_id", [trailer_env.ids(1, "nonlinear")[0], trailer_env.ids(2, "nonlinear")[0]])
def test_native_vector_env_copies(env_id, how):
    cfg = gym.make(env_id).unwrapped.config
    venv = TractorTrailerVectorEnv(3, config=cfg)
    venv.reset(seed=5)
    twin = COPIES[how](venv)
    acts = np.random.default_rng(1).uniform(-0.3, 0.3, (25, 3, *venv.single_action_space.shape))
    _same(_steps(venv, acts.astype(np.float32)), _steps(twin, acts.astype(np.float32)))
