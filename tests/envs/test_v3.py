"""The v3 ids: v2 with its measured defects mended by settings (docs/env_v3.md).

Oracles: the registration table (v3 is v2 plus exactly the listed settings), the draw's own
guarantees checked on every drawn episode (no rear load on a slippery road, no lane change that
asks more than 0.9 ``mu g``, no hazard nearer than the stop at the friction its bend leaves nor
farther than 1.15 times it, no truck without any ABS braking in a bend on snow or ice, the radar
in the observation), the scenario shares against the registered probabilities (binomial
bounds), and the braking capacity in a bend against its closed form (friction circle)."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest

import trailer_env
from trailer_env.envs.config import V2_SETTINGS, V3_SETTINGS
from trailer_env.envs.v2.draw import SCENARIOS, deceleration_capacity
from trailer_env.physics.built import BUILT_TRUCKS, FRICTION_CLASSES, load_from_density
from trailer_env.physics.params import G
from trailer_env.physics.truck import Payload
from trailer_env.physics.yawroll_params import yawroll_vehicle

V3 = ("trailer_env/TractorTrailer-v3", "trailer_env/TractorTrailerNonlinear-v3")
MENDED = {"trailer_offset", "lane_change_demand_max", "steer_cmd_max", "forward_sensor", "rear_load_mu_min",
          "hazard_check_bends", "bend_no_abs_mu_min", "hazard_factor_range", "scenario_probs"}  # fmt: skip
BUILT = next(iter(BUILT_TRUCKS.values()))
ETA = BUILT.brakes.abs_efficiency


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
        if d["scenario"] == "hazard_in_bend":
            assert d["abs_state"] != "none" or d["mu"] >= 0.4, d
        if d["hazard_kind"] != "none":
            # the most the tyres can brake while the lane's sharpest bend takes its share
            lat = d["lane_demand"] * d["mu"]  # [g]
            grip = ETA * d["mu"] * 0.5 * (1.0 + d["left_friction_share"])
            a_max = G * math.sqrt(grip * grip - lat * lat)
            assert d["decel_capacity"] <= a_max * (1.0 + 1e-9), d
            u, lead = d["speed"], d["hazard_speed"]
            brake = u * d["reaction_time"] + (u * u - lead * lead) / (2.0 * a_max) + 5.0
            assert 1.0 <= d["gap_ratio"] <= 1.15 and d["hazard_gap"] >= brake * (1.0 - 1e-9), d
    env.close()
    for name, p in zip(SCENARIOS, V3_SETTINGS["scenario_probs"], strict=True):
        sd = math.sqrt(n * p * (1.0 - p))
        assert abs(counts[name] - n * p) <= 4.0 * sd, (name, counts[name], n * p)


def _vehicle(payload_mass):
    """The v2 truck with a payload of ``payload_mass`` kg spread over the deck (paper rolls)."""
    t = BUILT.truck.trailer
    payload = Payload(payload_mass, 0.5 * (t.deck_front + t.deck_rear), t.deck_length)
    return yawroll_vehicle(BUILT, load_from_density(BUILT, payload, 600.0))


@pytest.mark.parametrize("payload_mass", [0.0, 9_000.0, 18_000.0])
def test_braking_capacity_in_a_bend_is_the_friction_circle_where_the_tyres_limit(payload_mass):
    """On ice every group is friction-limited (the brakes give far more), so the loads' sum is
    the weight whatever the pitch transfers: the capacity is ``eta mu_mean g`` on a straight road
    and what the friction circle leaves in a bend; on a dry road the brakes limit first."""
    veh = _vehicle(payload_mass)
    for mu, share in ((0.1, 1.0), (0.12, 0.3)):
        grip = ETA * mu * 0.5 * (1.0 + share)
        assert deceleration_capacity(veh, mu, ETA, share) == pytest.approx(grip * G, rel=1e-9)
        assert deceleration_capacity(veh, mu, ETA, share, 0.0) == deceleration_capacity(veh, mu, ETA, share)
        for lat in (0.2 * grip, 0.5 * grip, 0.9 * grip):
            want = G * math.sqrt(grip * grip - lat * lat)
            assert deceleration_capacity(veh, mu, ETA, share, lat * G) == pytest.approx(want, rel=1e-9)
    dry = [deceleration_capacity(veh, 0.9, ETA, 1.0, a) for a in (0.0, 1.0, 2.0, 4.0)]
    assert dry[0] < ETA * 0.9 * G  # the brakes, not the tyres, limit a dry stop
    assert all(a > b for a, b in zip(dry, dry[1:], strict=False))
