"""The v3 ids: v2 with its measured defects mended by settings (docs/env_v3.md).

Oracles: the registration table (v3 is v2 plus exactly the listed settings), the draw's own
guarantees checked on every drawn episode (no rear load on a slippery road, no lane change that
asks more than 0.9 ``mu g``, the radar in the observation), and the scenario shares against
the registered probabilities (binomial bounds)."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest

import trailer_env
from trailer_env.envs.config import V2_SETTINGS, V3_SETTINGS
from trailer_env.envs.v2.draw import SCENARIOS
from trailer_env.physics.built import FRICTION_CLASSES

V3 = ("trailer_env/TractorTrailer-v3", "trailer_env/TractorTrailerNonlinear-v3")
MENDED = {"trailer_offset", "lane_change_demand_max", "steer_cmd_max", "forward_sensor", "rear_load_mu_min",
          "scenario_probs"}  # fmt: skip


def test_v3_is_v2_with_exactly_the_mended_settings():
    v2 = trailer_env.task("trailer_env/TractorTrailerNonlinear-v2").kwargs
    v3 = trailer_env.task("trailer_env/TractorTrailerNonlinear-v3").kwargs
    assert {k for k in set(v2) | set(v3) if v2.get(k) != v3.get(k)} == MENDED
    assert {k: v for k, v in V3_SETTINGS.items() if k not in MENDED} == V2_SETTINGS
    assert math.isclose(sum(V3_SETTINGS["scenario_probs"]), 1.0)
    assert trailer_env.tasks.drives_yawroll("trailer_env/TractorTrailer-v3")
    assert not trailer_env.tasks.drives_yawroll("trailer_env/TractorTrailerNonlinear-v1")


@pytest.mark.parametrize("env_id", V3)
def test_v3_draws_keep_their_guarantees(env_id):
    env = gym.make(env_id)
    names = env.unwrapped.obs_index
    assert "hazard_range" in names and "hazard_closing_speed" in names
    counts = dict.fromkeys(SCENARIOS, 0)
    n = 400
    for seed in range(n):
        _, info = env.reset(seed=20_000_000 + seed)
        d = info["episode_draw"]
        counts[d["scenario"]] += 1
        if d["load_class"] == "rear":
            assert FRICTION_CLASSES[d["mu_class"]][0] >= 0.4, d
        if d["scenario"] == "lane_change":
            assert d["lane_demand"] <= 0.9 + 1e-9, d
    env.close()
    for name, p in zip(SCENARIOS, V3_SETTINGS["scenario_probs"], strict=True):
        sd = math.sqrt(n * p * (1.0 - p))
        assert abs(counts[name] - n * p) <= 4.0 * sd, (name, counts[name], n * p)
