"""Every info key has one type and shape per id, in every episode (Tianshou and other batching
clients stack the infos of many episodes): inf, 0, ``"none"`` or ``False`` where a quantity does
not apply, never ``None`` in one episode and a number or a tuple in another."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from trailer_env.envs.v2.draw import SCENARIOS

SEEDS = range(200)
#: scripted episodes of the v0/v1 ids (options that switch events and loads on and off)
OPTIONS_V01: tuple[dict[str, Any], ...] = (
    {"gust": None, "brake": None},
    {"gust": (2.0, 1.0, 5000.0), "speed": 20.0},
    {"curvature": 0.002, "payload_mass": 10000.0},
    {"kappa_max": 0.003, "psi0": 0.01},
)
OPTIONS_NL: tuple[dict[str, Any], ...] = ({"brake": (3.0, 2.0, "trailer", 1.0)}, {"mu": 0.3})


def signature(v: Any) -> Any:
    """The type and shape of an info value (recursively for tuples and dicts)."""
    if isinstance(v, dict):
        return {k: signature(x) for k, x in v.items()}
    if isinstance(v, (tuple, list)):
        return (type(v).__name__, tuple(signature(x) for x in v))
    if isinstance(v, np.ndarray):
        return ("ndarray", str(v.dtype), v.shape)
    return type(v).__name__


def _options(env_id: str) -> list[dict[str, Any]]:
    task = trailer_env.task(env_id)
    if trailer_env.tasks.drives_yawroll(env_id):
        return [{"scenario": s} for s in SCENARIOS] + [{"gust": None, "hazard": None}, {"curvature": 0.002}]
    opts = list(OPTIONS_V01)
    if task.version == 1 or task.model == "nonlinear":
        opts.append({"brake": None})
    if task.model == "nonlinear":
        opts.extend(OPTIONS_NL)
    if task.version == 1 and task.model == "nonlinear":
        opts.append({"brake": (3.0, 2.0, (0.3, 0.3, 1.2))})
    if task.version == 1:
        opts.append({"payload_mass": 20000.0, "payload_cg": 14.0, "payload_length": 1.0})
    return opts


@pytest.mark.parametrize("env_id", trailer_env.ENV_IDS)
def test_info_keys_have_one_type_and_shape(env_id):
    env = gym.make(env_id)
    reset_sig: dict[str, Any] = {}
    step_sig: dict[str, Any] = {}
    runs = [(s, None) for s in SEEDS] + [(1000 + k, o) for k, o in enumerate(_options(env_id))]
    for seed, options in runs:
        _, info = env.reset(seed=seed, options=options)
        for key, sig in signature(info).items():
            assert reset_sig.setdefault(key, sig) == sig, (env_id, seed, options, key, sig, reset_sig[key])
        assert reset_sig.keys() == info.keys()
        _, _, _, _, info = env.step(env.action_space.sample() * 0.0)
        for key, sig in signature(info).items():
            assert step_sig.setdefault(key, sig) == sig, (env_id, seed, options, key, sig, step_sig[key])
        assert step_sig.keys() == info.keys()
    env.close()
    draw = reset_sig["episode_draw"]
    assert not any(s == "NoneType" for s in draw.values()), draw


@pytest.mark.parametrize("env_id", trailer_env.ENV_IDS)
def test_vector_episode_draw_has_one_dtype_per_key(env_id):
    """The vector env's ``episode_draw`` arrays: numbers as floats (no object arrays of
    ``None`` and numbers mixed)."""
    venv = gym.make_vec(env_id, num_envs=64, vectorization_mode="vector_entry_point")
    _, info = venv.reset(seed=7)
    for key, arr in info["episode_draw"].items():
        if arr.dtype == object:
            kinds = {signature(v) for v in arr.tolist()} if not isinstance(arr[0], tuple) else None
            assert kinds is None or len(kinds) == 1, (key, kinds)
            assert not any(v is None for v in arr.tolist()), key
    venv.close()
