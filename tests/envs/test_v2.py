"""The v2 ids: Gymnasium's and SB3's contracts, determinism, the driver and the hazard, the
channels' authority, the options' errors, and the probes the task must punish."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from trailer_env.envs.v2.draw import RECORD_KEYS, SCENARIOS
from trailer_env.envs.v2.layout import ACTIONS, FAILURES, TERMINATION_NAMES, Termination

V2_IDS = trailer_env.tasks.ids(2)
NL = "trailer_env/TractorTrailerNonlinear-v2"


def run(env, policy, seed, options=None, steps=300):
    obs, info = env.reset(seed=seed, options=options)
    infos = [info]
    total = 0.0
    for _ in range(steps):
        obs, r, te, tr, info = env.step(policy(obs))
        total += r
        infos.append(info)
        if te or tr:
            break
    return total, infos


def neutral(obs):
    return np.zeros(len(ACTIONS), dtype=np.float32)


@pytest.mark.parametrize("env_id", (*V2_IDS, *trailer_env.ids(3)))
def test_v2_passes_both_checkers_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    # made before the filter: gym.make warns that a lower version is "out of date" (README)
    first, second = gym.make(env_id).unwrapped, gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check(first)
        sb3_check(second, warn=True)
    env = gym.make(env_id)
    assert env.action_space.shape == (len(ACTIONS),)
    assert list(env.unwrapped.action_index) == [a.name for a in ACTIONS]
    assert np.all(env.unwrapped.neutral_action == 0.0)


def test_same_seed_same_episode_and_vector_equals_single():
    """Exact seeding; the native vector env's sub-env i is the single env seeded seed + i."""
    a = gym.make(NL)
    b = gym.make(NL)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (40, len(ACTIONS))).astype(np.float32)
    oa, _ = a.reset(seed=123)
    ob, _ = b.reset(seed=123)
    assert np.array_equal(oa, ob)
    for act in acts:
        ra, rb = a.step(act), b.step(act)
        assert np.array_equal(ra[0], rb[0]) and ra[1] == rb[1]
        if ra[2] or ra[3]:
            break
    venv = gym.make_vec(NL, num_envs=3, vectorization_mode="vector_entry_point")
    vo, _ = venv.reset(seed=50)
    singles = [gym.make(NL) for _ in range(3)]
    so = np.stack([s.reset(seed=50 + i)[0] for i, s in enumerate(singles)])
    assert np.array_equal(vo, so)
    for act in acts[:10]:
        batch = np.tile(act, (3, 1))
        vo, vr, vte, vtr, _ = venv.step(batch)
        for i, s in enumerate(singles):
            o, r, te, tr, _ = s.step(act)
            assert np.array_equal(vo[i], o) and vr[i] == r
        if vte.any() or vtr.any():
            break


def test_episode_draw_has_fixed_keys_and_types():
    """Every episode reports the same keys with the same types (no None, no NaN: batching
    clients such as Tianshou stack them)."""
    env = gym.make(NL)
    types = None
    seen = set()
    for seed in range(60):
        _, info = env.reset(seed=seed)
        d = info["episode_draw"]
        assert tuple(d) == RECORD_KEYS
        t = tuple(type(v) for v in d.values())
        types = types or t
        assert t == types
        assert not any(isinstance(v, float) and math.isnan(v) for v in d.values())
        seen.add(d["scenario"])
    assert seen == set(SCENARIOS)


def test_driver_brakes_for_a_stopped_vehicle_and_stops_in_lane():
    """A hazard ahead on a dry road: the driver reacts, brakes to a stop before it; the truck's
    ABS keeps the wheels rolling; the episode ends ``stopped`` with the rest of it scored."""
    env = gym.make(NL)
    from agents.controllers.probes import ABSOnly

    ctl = ABSOnly(env.unwrapped.config)
    opts = {"scenario": "hazard_stop", "mu": 0.8, "abs_state": "ok", "hazard": ("stopped", 3.0, 120.0)}
    total, infos = run(env, lambda o: ctl.predict(o)[0], 1, opts)
    last = infos[-1]
    assert last["termination"] == "stopped"
    assert last["hazard_gap"] > 0.0
    braking = [i for i in infos[1:] if i["braking"]]
    assert braking and braking[0]["t"] >= 3.0 + 0.7  # the reaction time
    assert all(i["locked"] == 0 for i in infos[1:])
    assert last["reward_terminal"] > 0  # standing in lane for the rest of the episode


def test_refusing_the_drivers_braking_collides():
    """The release channels can cut the driver's pressure; doing so before a stopped vehicle
    ends in a collision (the penalty) and a deceleration deficit on every braking step."""
    env = gym.make(NL)
    opts = {"scenario": "hazard_stop", "mu": 0.8, "abs_state": "ok", "hazard": ("stopped", 3.0, 80.0)}
    j = env.unwrapped.action_index

    def refuse(obs):
        a = np.zeros(len(ACTIONS), dtype=np.float32)
        a[j["release_tractor"]] = a[j["release_trailer"]] = -1.0
        return a

    _, infos = run(env, refuse, 2, opts)
    assert infos[-1]["termination"] == "collision"
    assert infos[-1]["reward_terminal"] == -env.unwrapped.config.collision_penalty
    deficits = [i["decel_deficit"] for i in infos[1:] if i["decel_request"] > 0]
    assert deficits and min(deficits[3:]) > 0.5


def test_abs_fault_on_the_drive_tandem_jackknifes_without_help():
    """A laden truck braking for a hazard in a 400 m bend on snow: with the drive tandem's ABS
    inoperative the driver's braking locks it and the tractor jackknifes under steering alone;
    with working ABS it stops in its lane."""
    env = gym.make(NL)
    from agents.controllers.probes import ABSOnly

    ctl = ABSOnly(env.unwrapped.config)
    base = {
        "scenario": "hazard_in_bend", "mu": 0.25, "hazard": ("stopped", 2.0, 160.0), "speed": 22.0,
        "payload_mass": 21000.0, "payload_cg": 7.2, "payload_length": 15.0, "curvature": 1 / 400,
    }  # fmt: skip
    _, faulty = run(env, lambda o: ctl.predict(o)[0], 3, {**base, "abs_state": "drive_fault"})
    _, ok = run(env, lambda o: ctl.predict(o)[0], 3, {**base, "abs_state": "ok"})
    assert any(int(i.get("locked", 0)) & 2 for i in faulty[1:])
    assert faulty[-1]["termination"] == "jackknife"
    assert all(i.get("locked", 0) == 0 for i in ok[1:])
    assert ok[-1]["termination"] == "stopped"


def test_termination_codes_extend_v1s():
    assert (
        TERMINATION_NAMES[: len(trailer_env.envs.layout.TERMINATION_NAMES)]
        == trailer_env.envs.layout.TERMINATION_NAMES
    )
    assert Termination.STOPPED not in FAILURES and Termination.COLLISION in FAILURES


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"scenario": "picnic"}, "scenario"),
        ({"mu": 2.0}, "mu"),
        ({"speed": True}, "speed"),
        ({"abs_state": "broken"}, "abs_state"),
        ({"hazard": ("parked", 1.0, 50.0)}, "hazard kind"),
        ({"hazard": ("stopped", 1.0, -5.0)}, "hazard"),
        ({"gust": (1.0, 2.0, "big")}, "gust"),
        ({"retarder": (1.0, 2.0, -5.0)}, "retarder"),
        ({"payload_mass": 50000.0}, "payload_mass"),
        ({"frobnicate": 1}, "unknown reset option"),
    ],
)
def test_bad_reset_options_are_named(options, match):
    env = gym.make(NL)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_reset_options_must_be_a_dict():
    with pytest.raises(TypeError, match="dict"):
        gym.make(NL).reset(seed=0, options="speed=20")  # type: ignore[arg-type]


@pytest.mark.parametrize("env_id", V2_IDS)
def test_observation_entries_are_what_their_names_say(env_id):
    """With a noise-free, unbiased hitch sensor each plant-state entry of the observation is the
    info's state, rounded to float32 (the v2 analogue of tests/envs/test_layout.py's test)."""
    env = gym.make(env_id, articulation_noise=0.0, articulation_bias_max=0.0)
    lay = env.unwrapped.obs_index
    obs, info = env.reset(seed=4, options={"scenario": "cruise", "speed": 12.0, "curvature": 0.002})
    action = env.unwrapped.neutral_action.copy()
    for _ in range(60):  # into the bend, PD steering
        action[0] = np.clip(-0.5 * obs[lay["ey"]] - 2.0 * obs[lay["epsi"]], -1, 1)
        obs, _, term, _, info = env.step(action)
        assert not term
    st = info["state"]
    for name, key in (("ey", "ey"), ("epsi", "epsi"), ("yaw_rate", "r1"), ("speed", "u"), ("delta", "delta")):
        assert obs[lay[name]] == np.float32(st[key])
    assert obs[lay["psi"]] == np.float32(st["psi"])
    assert obs[lay["psi_rate"]] == np.float32(st["r2"] - st["r1"])
    assert obs[lay["kappa_0"]] == pytest.approx(0.002, rel=1e-6)
    assert obs[lay["driver_pedal"]] == 0.0  # cruise: no hazard, the driver does not brake


def test_lane_shift_option_replaces_the_road_and_checks_its_values():
    import pytest

    from trailer_env.physics.road import single_sine_lane_change

    env = gym.make("trailer_env/TractorTrailerNonlinear-v2")
    opts = {"lane_shift": (50.0, -2.0, 80.0), "speed": 20.0}
    _, info = env.reset(seed=1, options=opts)
    core = env.unwrapped.core
    ds, n = env.unwrapped.config.road_ds, core.K.shape[1]
    want = single_sine_lane_change(n * ds, ds, 50.0, -2.0, 80.0)[:n]
    assert np.array_equal(core.K[0], want)
    d = info["episode_draw"]
    assert d["bend_distance"] == 50.0 and d["bend_radius"] == pytest.approx(80.0**2 / (2 * np.pi * 2.0))
    with pytest.raises(ValueError, match="curvature and lane_shift"):
        env.reset(seed=1, options={"lane_shift": (50.0, 1.0, 80.0), "curvature": 0.01})
    for bad in ((50.0, 0.0, 80.0), (50.0, 1.0, 5.0), (-1.0, 1.0, 80.0), (50.0, 9.0, 80.0), (1.0, 2.0)):
        with pytest.raises(ValueError, match="lane_shift"):
            env.reset(seed=1, options={"lane_shift": bad})
    with pytest.raises(TypeError, match="lane_shift"):
        env.reset(seed=1, options={"lane_shift": 3.0})
    env.close()


def test_lane_change_demand_setting_stretches_only_the_lane_changes_that_ask_too_much():
    """``lane_change_demand_max``: every lane change asks at most that share of mu g on its
    centre (the record's ``lane_demand``, which is the road grid's peak |kappa| U^2 / (mu g));
    an episode that asked less, and every other scenario, is the same episode."""
    from trailer_env.physics.params import G

    share = 0.6
    plain, capped = gym.make(NL), gym.make(NL, lane_change_demand_max=share)
    stretched = kept = others = 0
    for seed in range(40):
        opts = {"scenario": "lane_change"} if seed < 30 else None
        o1, i1 = plain.reset(seed=seed, options=opts)
        o2, i2 = capped.reset(seed=seed, options=opts)
        d1, d2 = i1["episode_draw"], i2["episode_draw"]
        road = capped.unwrapped.core.K[0]
        assert d2["lane_demand"] == pytest.approx(np.max(np.abs(road)) * d2["speed"] ** 2 / (d2["mu"] * G))
        same = {k: v for k, v in d1.items() if k != "lane_demand"} == {
            k: v for k, v in d2.items() if k != "lane_demand"
        }
        assert same  # the same random numbers: only the lane's length may differ
        if d1["scenario"] == "lane_change" and d1["lane_demand"] > share:
            stretched += 1
            assert d2["lane_demand"] <= share + 1e-12
            assert d2["lane_demand"] > 0.9 * share  # stretched just enough
        else:
            kept += d1["scenario"] == "lane_change"
            others += d1["scenario"] != "lane_change"
            assert np.array_equal(o1, o2) and d1 == d2
            assert np.array_equal(plain.unwrapped.core.K[0], road)
    assert stretched > 0 and kept > 0 and others > 0


@pytest.mark.parametrize("value", [0.1, 2.5, -0.5, "0.5"])
def test_lane_change_demand_setting_names_its_range(value):
    with pytest.raises((ValueError, TypeError), match=r"lane_change_demand_max.*(0\.25, 2|\[0, 2\])"):
        gym.make(NL, lane_change_demand_max=value)


def test_rear_load_friction_setting_moves_only_the_rear_loads_on_slippery_roads():
    """``rear_load_mu_min``: a rear load is never drawn on a road whose friction class peaks
    below the setting (its share of the scenario's friction mix goes to the others); every other
    episode, and a rear load already on such a road, is the same episode."""
    from trailer_env.physics.built import FRICTION_CLASSES

    plain, mended = gym.make(NL), gym.make(NL, rear_load_mu_min=0.4)
    moved = kept = others = 0
    for seed in range(300):
        o1, i1 = plain.reset(seed=seed, options={"scenario": "cruise"})
        o2, i2 = mended.reset(seed=seed, options={"scenario": "cruise"})
        d1, d2 = i1["episode_draw"], i2["episode_draw"]
        if d2["load_class"] == "rear":
            assert FRICTION_CLASSES[d2["mu_class"]][0] >= 0.4
        if d1["load_class"] == "rear" and FRICTION_CLASSES[d1["mu_class"]][0] < 0.4:
            moved += 1
            assert d2["mu_class"] in ("dry", "wet") and d2["payload_mass"] == d1["payload_mass"]
        else:
            kept += d1["load_class"] == "rear"
            others += d1["load_class"] != "rear"
            assert np.array_equal(o1, o2) and d1 == d2
    assert moved > 0 and kept > 0 and others > 0


@pytest.mark.parametrize("value", [-0.1, 0.9, "0.4"])
def test_rear_load_friction_setting_names_its_range(value):
    with pytest.raises((ValueError, TypeError), match=r"rear_load_mu_min"):
        gym.make(NL, rear_load_mu_min=value)


def test_bend_abs_setting_moves_only_the_no_abs_trucks_in_slippery_bends():
    """``bend_no_abs_mu_min``: a truck without any ABS never brakes for a hazard in a bend on a
    road below the setting's friction; it gets one group's fault instead, and every other
    episode is the same episode."""
    plain, mended = gym.make(NL), gym.make(NL, bend_no_abs_mu_min=0.4)
    moved = others = 0
    for seed in range(400):
        o1, i1 = plain.reset(seed=seed, options={"scenario": "hazard_in_bend"})
        o2, i2 = mended.reset(seed=seed, options={"scenario": "hazard_in_bend"})
        d1, d2 = i1["episode_draw"], i2["episode_draw"]
        assert d2["abs_state"] != "none" or d2["mu"] >= 0.4
        if d1["abs_state"] == "none" and d1["mu"] < 0.4:
            moved += 1
            assert d2["abs_state"] in ("trailer_fault", "drive_fault")
            assert {k: v for k, v in d2.items() if k != "abs_state"} == {
                k: v for k, v in d1.items() if k != "abs_state"
            }
        else:
            others += 1
            assert np.array_equal(o1, o2) and d1 == d2
    assert moved > 0 and others > 0


def test_bend_hazard_check_lengthens_only_the_hazards_on_curved_lanes():
    """``hazard_check_bends``: the hazard's distance is the stop at the friction the lane's
    sharpest bend leaves; the same draw otherwise, and never a shorter distance."""
    plain, mended = gym.make(NL), gym.make(NL, hazard_check_bends=True)
    for seed in range(100):
        d1 = plain.reset(seed=seed, options={"scenario": "hazard_in_bend"})[1]["episode_draw"]
        d2 = mended.reset(seed=seed, options={"scenario": "hazard_in_bend"})[1]["episode_draw"]
        assert d2["hazard_gap"] > d1["hazard_gap"] and d2["decel_capacity"] < d1["decel_capacity"]
        assert d2["gap_ratio"] == d1["gap_ratio"] and d2["bend_radius"] == d1["bend_radius"]


def test_bend_settings_widen_the_bends_of_hazard_in_bend_only():
    """``bend_radius_range`` and ``bend_lateral_max`` (a training distribution's settings): at
    their defaults the draw is the registered task's; widened, the bends are as tight as the cap
    allows, never above ``bend_lateral_max`` of ``mu g``, and the hazard stays beyond the stop."""
    v3 = "trailer_env/TractorTrailerNonlinear-v3"
    same = gym.make(v3, bend_radius_range=(250.0, 600.0), bend_lateral_max=0.5)
    plain = gym.make(v3)
    wide = gym.make(v3, bend_radius_range=(150.0, 600.0), bend_lateral_max=0.75)
    demand = []
    for seed in range(60):
        opts = {"scenario": "hazard_in_bend"}
        d0 = plain.reset(seed=seed, options=opts)[1]["episode_draw"]
        assert same.reset(seed=seed, options=opts)[1]["episode_draw"] == d0
        d = wide.reset(seed=seed, options=opts)[1]["episode_draw"]
        lat = d["speed"] ** 2 / d["bend_radius"] / (d["mu"] * 9.81)
        assert 150.0 - 1e-9 <= d["bend_radius"] and lat <= 0.75 + 1e-9
        assert d["hazard_gap"] > d["stop_distance"] - 1e-9 and d["decel_capacity"] > 0.0
        demand.append(lat)
        for other in ("hazard_stop", "gust"):  # the other scenarios draw as before
            o = {"scenario": other}
            drawn = wide.reset(seed=seed, options=o)[1]["episode_draw"]
            assert drawn == plain.reset(seed=seed, options=o)[1]["episode_draw"]
    assert max(demand) > 0.6  # beyond the registered cap of 0.5


@pytest.mark.parametrize(
    "kw",
    [{"bend_no_abs_mu_min": 0.9}, {"bend_no_abs_mu_min": -0.1}, {"hazard_check_bends": 1},
     {"bend_lateral_max": 0.8}, {"bend_lateral_max": 0.0}, {"bend_radius_range": (600.0, 150.0)},
     {"bend_radius_range": (10.0, 600.0)}],
)  # fmt: skip
def test_v3_draw_settings_name_their_range(kw):
    with pytest.raises((ValueError, TypeError), match=next(iter(kw))):
        gym.make(NL, **kw)


@pytest.mark.parametrize(
    "kw",
    [{"rear_load_mu_min": 0.4}, {"bend_no_abs_mu_min": 0.4}, {"hazard_check_bends": True},
     {"trailer_offset": "lane"}, {"forward_sensor": True}, {"bend_lateral_max": 0.7},
     {"bend_radius_range": (150.0, 600.0)}],
)  # fmt: skip
def test_yawroll_draw_settings_are_refused_on_the_other_plants(kw):
    """A setting of the yaw-roll draw or observation on a v0 or v1 id is an error naming it,
    not a setting silently ignored."""
    with pytest.raises(ValueError, match=rf"{next(iter(kw))}=.* needs plant='yawroll'"):
        gym.make("trailer_env/TractorTrailerNonlinear-v1", **kw)
