"""The shipped PPO baselines load and act in both env ids."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from agents.loading import SHIPPED_MODEL_DIR, load_controller
from agents.residual import ResidualPolicy


@pytest.mark.parametrize("name", ["ppo", "ppo_linear"])
def test_shipped_files_complete(name):
    stem = {"ppo": "ppo_nonlinear", "ppo_linear": "ppo_linear"}[name]
    for suffix in (".zip", ".vecnormalize.pkl", ".json"):
        assert (SHIPPED_MODEL_DIR / f"{stem}{suffix}").is_file()
    meta = json.loads((SHIPPED_MODEL_DIR / f"{stem}.json").read_text())
    want = (
        "trailer_env/TractorTrailer-v0" if name == "ppo_linear" else "trailer_env/TractorTrailerNonlinear-v0"
    )
    assert meta["args"]["env_id"] == want


@pytest.mark.parametrize("name", ["ppo", "ppo_linear"])
@pytest.mark.parametrize("env_id", trailer_env.V0_IDS)
def test_shipped_model_acts(name, env_id):
    pol = load_controller(name, env_id)
    assert isinstance(pol, ResidualPolicy)
    env = gym.make(env_id)
    obs, _ = env.reset(seed=20_000_001, options={"gust": None, "speed": 12.0, "curvature": 0.0})
    total = 0.0
    for _ in range(100):
        a, _ = pol.predict(obs, deterministic=True)
        assert a.shape == (1,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
        obs, r, te, tr, info = env.step(a)
        total += r
        assert not te, info["termination"]
    batch, _ = pol.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 1)
    assert total > 50.0


def test_corrupt_shipped_style_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "ppo_nonlinear.zip"
    bad.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ValueError, match="ppo_nonlinear.zip"):
        load_controller(str(bad), trailer_env.ENV_IDS[1])
