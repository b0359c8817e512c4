"""Gymnasium environments: API checkers, seeding, vector/single equality, payload model,
open-loop stability, braking jackknife, input validation, rendering, info, numerical health."""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from trailer_env.envs.config import OPTION_KEYS, TrailerEnvConfig
from trailer_env.envs.env import TractorTrailerEnv, TractorTrailerVectorEnv
from trailer_env.envs.layout import TERMINATION_NAMES, obs_layout
from trailer_env.physics import jackknife as jk
from trailer_env.physics.params import G
from trailer_env.physics.payload import (
    TARE_MASS,
    Payload,
    full_uniform_payload,
    max_payload,
    trailer_with_payload,
)
from trailer_env.physics.presets import THESIS_MACK

IDX = obs_layout(TrailerEnvConfig())  #: observation indices of the default configuration

IDS = trailer_env.V0_IDS
LINEAR_ID, NONLINEAR_ID = IDS
MODEL = {LINEAR_ID: "linear", NONLINEAR_ID: "nonlinear"}
FULL_LOAD = {
    "payload_mass": max_payload(THESIS_MACK),
    "payload_front": 0.0,
    "payload_length": THESIS_MACK.trailer_length,
}
QUIET = {"gust": None, "brake": None}


def _rollout(env, seed, n_steps=100, action_seed=123, options=None):
    """Observations, rewards of ``n_steps`` random-action steps (reset without seed at episode end)."""
    arng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed, options=options)
    out, rew = [obs], []
    for _ in range(n_steps):
        obs, r, te, tr, _ = env.step(arng.uniform(-1, 1, size=1).astype(np.float32))
        out.append(obs)
        rew.append(r)
        if te or tr:
            obs, _ = env.reset()
            out.append(obs)
    return np.array(out), np.array(rew)


def _run_open_loop(env_id, options, n_steps=300, **settings):
    env = gym.make(env_id, **settings)
    env.reset(seed=0, options=options)
    for k in range(n_steps):
        _, _, te, tr, info = env.step(np.zeros(1, dtype=np.float32))
        if te or tr:
            return k + 1, te, tr, info
    return n_steps, False, False, info


# ------------------------------------------------------------------------------ API checkers
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env_no_warnings(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env_no_warnings(env_id):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)


def test_registration():
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == trailer_env.MAX_EPISODE_STEPS == 300
        assert spec.kwargs["model"] == MODEL[env_id]
        assert gym.make(env_id).unwrapped.config.model == MODEL[env_id]


# ------------------------------------------------------------------------------ seeding
@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory(env_id):
    o1, r1 = _rollout(gym.make(env_id), seed=7)
    o2, r2 = _rollout(gym.make(env_id), seed=7)
    assert np.array_equal(o1, o2)
    assert np.array_equal(r1, r2)
    o3, _ = _rollout(gym.make(env_id), seed=8)
    assert o3.shape != o1.shape or not np.array_equal(o1, o3)
    assert not np.array_equal(o1[0], o3[0])  # different first episode


_SUBPROCESS_CODE = """
import hashlib, numpy as np, gymnasium as gym, trailer_env
env = gym.make({env_id!r})
arng = np.random.default_rng(123)
obs, _ = env.reset(seed=7)
h = hashlib.sha256(obs.tobytes())
for _ in range(100):
    obs, r, te, tr, _ = env.step(arng.uniform(-1, 1, size=1).astype(np.float32))
    h.update(obs.tobytes()); h.update(np.float64(r).tobytes())
    if te or tr:
        obs, _ = env.reset(); h.update(obs.tobytes())
print(h.hexdigest())
"""


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory_in_other_process(env_id):
    obs, rew = _rollout(gym.make(env_id), seed=7)
    # the same hash sequence as the subprocess computes
    env = gym.make(env_id)
    arng = np.random.default_rng(123)
    o, _ = env.reset(seed=7)
    h = hashlib.sha256(o.tobytes())
    for _ in range(100):
        o, r, te, tr, _ = env.step(arng.uniform(-1, 1, size=1).astype(np.float32))
        h.update(o.tobytes())
        h.update(np.float64(r).tobytes())
        if te or tr:
            o, _ = env.reset()
            h.update(o.tobytes())
    here = h.hexdigest()
    res = subprocess.run(
        [sys.executable, "-c", _SUBPROCESS_CODE.format(env_id=env_id)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert res.stdout.strip() == here


@pytest.mark.parametrize("env_id", IDS)
def test_observations_are_fresh_arrays(env_id):
    opts = {"speed": 15.0, **QUIET}
    a, b = gym.make(env_id), gym.make(env_id)
    oa, _ = a.reset(seed=3, options=opts)
    ob, _ = b.reset(seed=3, options=opts)
    assert np.array_equal(oa, ob)
    prev = None
    for k in range(20):
        oa[:] = np.nan  # vandalise everything env a returned
        act = np.array([0.3 * math.sin(k)], dtype=np.float32)
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
        assert np.array_equal(oa, ob)
        assert oa is not prev
        assert not np.shares_memory(oa, a.unwrapped.core.last_obs)
        prev = oa
    o1, *_ = b.step(np.zeros(1, np.float32))
    o2, *_ = b.step(np.zeros(1, np.float32))
    assert o1 is not o2 and not np.shares_memory(o1, o2)


@pytest.mark.parametrize("env_id", IDS)
def test_observation_is_after_the_physics_step(env_id):
    U, epsi0 = 20.0, 0.05
    env = gym.make(env_id)
    opts = {"speed": U, "ey0": 0.0, "epsi0": epsi0, "psi0": 0.0, "curvature": 0.0, **QUIET}
    obs0, _ = env.reset(seed=0, options=opts)
    assert obs0[IDX["ey"]] == 0.0 and obs0[IDX["epsi"]] == pytest.approx(epsi0)
    obs1, *_ = env.step(np.zeros(1, np.float32))
    assert not np.array_equal(obs0, obs1)
    dt = env.unwrapped.config.dt
    # a positive heading error carries the vehicle to the left: e_y grows by about U epsi dt
    dey = float(obs1[IDX["ey"]] - obs0[IDX["ey"]])
    assert dey > 0
    assert dey == pytest.approx(U * epsi0 * dt, rel=0.3)
    obs0, _ = env.reset(seed=0, options=dict(opts, epsi0=-epsi0))
    obs1, *_ = env.step(np.zeros(1, np.float32))
    assert float(obs1[IDX["ey"]]) == pytest.approx(-dey, rel=1e-3)


# ------------------------------------------------------------------------------ vector env
CALM = {
    "speed_range": (8.0, 9.0),
    "ey0_range": (0.0, 0.0),
    "epsi0_range": (0.0, 0.0),
    "psi0_range": (0.0, 0.0),
    "kappa_max": 0.0,
    "gust_probability": 0.0,
    "brake_probability": 0.0,
}


@pytest.mark.parametrize("settings", [{}, CALM], ids=["random", "calm"])
@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_equals_single_envs(env_id, settings):
    n, seed, n_steps = 4, 11, 330
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **settings)
    assert isinstance(venv.unwrapped, TractorTrailerVectorEnv)
    envs = [gym.make(env_id, **settings) for _ in range(n)]
    vobs, _ = venv.reset(seed=seed)
    sobs = np.array([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])
    assert np.array_equal(vobs, sobs)
    arng = np.random.default_rng(5)
    n_term = n_trunc = 0
    scale = np.array([1.0, 0.3, 0.0, 0.05])  # sub-env 2 coasts: it reaches truncation when calm
    for k in range(n_steps):
        acts = (arng.uniform(-1, 1, size=(n, 1)) * scale[:, None]).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(acts)
        for i, e in enumerate(envs):
            o, r, te, tr, _ = e.step(acts[i])
            if te or tr:
                assert np.array_equal(vinfo["final_obs"][i], o), (k, i)
                o, _ = e.reset()
            assert np.array_equal(vobs[i], o), (k, i)
            assert vrew[i] == r, (k, i)
            assert bool(vterm[i]) == te and bool(vtrunc[i]) == tr, (k, i)
        n_term += int(vterm.sum())
        n_trunc += int(vtrunc.sum())
    # both kinds of episode end were compared
    assert (n_term > 0) if not settings else (n_trunc > 0)


def test_vector_env_seed_list_and_names():
    venv = gym.make_vec(NONLINEAR_ID, num_envs=3, vectorization_mode="vector_entry_point")
    o1, _ = venv.reset(seed=[4, 5, 6])
    o2, _ = venv.reset(seed=4)
    assert np.array_equal(o1, o2)
    with pytest.raises(ValueError):
        venv.reset(seed=[1, 2])
    assert [TractorTrailerVectorEnv.termination_name(c) for c in range(5)] == list(TERMINATION_NAMES)


# ------------------------------------------------------------------------------ payload
def test_full_uniform_payload_reproduces_thesis_trailer():
    p = trailer_with_payload(THESIS_MACK, full_uniform_payload(THESIS_MACK))
    assert p.m2 == THESIS_MACK.m2
    assert p.e == pytest.approx(THESIS_MACK.e, abs=1e-9)
    assert p.I2 == pytest.approx(THESIS_MACK.I2, rel=2e-5)
    assert p.e + p.h == pytest.approx(THESIS_MACK.e + THESIS_MACK.h, abs=1e-12)
    assert max_payload(THESIS_MACK) == pytest.approx(THESIS_MACK.m2 - TARE_MASS)


@pytest.mark.parametrize("front,length", [(0.0, 4.0), (5.0, 6.0), (10.0, 6.15), (0.0, 16.15)])
def test_payload_mass_monotone(front, length):
    masses = np.linspace(0.0, max_payload(THESIS_MACK), 12)
    ps = [trailer_with_payload(THESIS_MACK, Payload(m, front, length)) for m in masses]
    m2 = np.array([p.m2 for p in ps])
    e = np.array([p.e for p in ps])
    I2 = np.array([p.I2 for p in ps])
    assert np.all(np.diff(m2) > 0)
    assert np.all(np.diff(I2) > 0)  # I about the combined cg grows with any added mass
    xp, half = front + 0.5 * length, 0.5 * THESIS_MACK.trailer_length
    de = np.diff(e)
    if xp > half + 1e-9:
        assert np.all(de > 0)
    elif xp < half - 1e-9:
        assert np.all(de < 0)
    else:
        assert np.allclose(e, half, atol=1e-12)
    assert np.isclose(e[0], half)  # empty: the tare's cg


def test_payload_rearward_moves_cg_rearward():
    L, length, m = THESIS_MACK.trailer_length, 4.0, 20000.0
    fronts = np.linspace(0.0, L - length, 10)
    e = np.array([trailer_with_payload(THESIS_MACK, Payload(m, f, length)).e for f in fronts])
    h = np.array([trailer_with_payload(THESIS_MACK, Payload(m, f, length)).h for f in fronts])
    assert np.all(np.diff(e) > 0)
    assert np.all(np.diff(h) < 0)


@pytest.mark.parametrize(
    "mass,front,length", [(0.0, 0.0, 16.15), (15000.0, 3.0, 5.0), (max_payload(THESIS_MACK), 8.0, 8.15)]
)
def test_axle_loads_sum_to_weight(mass, front, length):
    p = trailer_with_payload(THESIS_MACK, Payload(mass, front, length))
    assert sum(p.axle_loads) == pytest.approx((p.m1 + p.m2) * G, rel=1e-12)
    assert all(f > 0 for f in p.axle_loads)


@pytest.mark.parametrize(
    "load",
    [
        Payload(-1.0, 0.0, 5.0),
        Payload(max_payload(THESIS_MACK) * 1.01, 0.0, 5.0),
        Payload(float("nan"), 0.0, 5.0),
        Payload(1000.0, 0.0, 0.0),
        Payload(1000.0, 0.0, -2.0),
        Payload(1000.0, -0.5, 5.0),
        Payload(1000.0, 12.0, 5.0),
        Payload(1000.0, 0.0, 17.0),
        Payload(1000.0, float("inf"), 5.0),
        Payload(1000.0, 0.0, float("nan")),
    ],
)
def test_bad_payload_raises(load):
    with pytest.raises(ValueError, match="payload"):
        trailer_with_payload(THESIS_MACK, load)


def test_bad_payload_option_raises():
    env = gym.make(NONLINEAR_ID)
    with pytest.raises(ValueError, match="payload"):
        env.reset(seed=0, options={"payload_mass": -5.0})


# ------------------------------------------------------------------------------ open loop
@pytest.mark.parametrize("env_id", IDS)
def test_uncontrolled_above_critical_speed_terminates(env_id):
    opts = {"speed": 28.0, "curvature": 0.0, "ey0": 0.0, "epsi0": 0.01, "psi0": 0.0, **FULL_LOAD, **QUIET}
    k, te, tr, info = _run_open_loop(env_id, opts)
    assert te and not tr and k < 300
    assert info["termination"] in ("jackknife", "spin_out", "lane_departure")
    assert info["episode_draw"]["trailer_mass"] == THESIS_MACK.m2


@pytest.mark.parametrize("env_id", IDS)
def test_uncontrolled_at_low_speed_runs_to_truncation(env_id):
    opts = {"speed": 8.0, "curvature": 0.0, "ey0": 0.0, "epsi0": 0.0, "psi0": 0.0, **FULL_LOAD, **QUIET}
    k, te, tr, info = _run_open_loop(env_id, opts)
    assert k == 300 and not te and tr
    assert info["termination"] == "none"
    assert abs(info["state"]["ey"]) < 1e-9 and abs(info["state"]["psi"]) < 1e-9


def test_drive_axle_lock_in_bend_is_tractor_jackknife():
    """Locked drive axle (mu 0.2, 25 m/s, 400 m bend) -> tractor jackknife.

    The tractor has to steer round the bend for the lock to matter (with zero steering it
    drives straight off the lane first, with no articulation), and the lane is widened to 5 m
    so that the lane departure that precedes the jackknife by a few tenths of a second on the
    default 1.8 m lane does not end the episode first.
    """
    p = THESIS_MACK
    env = gym.make(NONLINEAR_ID, lane_limit=5.0)
    opts = {
        "brake": (2.0, 3.0, "drive", 1.0),
        "mu": 0.2,
        "speed": 25.0,
        "curvature": 1.0 / 400.0,
        "gust": None,
        "ey0": 0.0,
        "epsi0": 0.0,
        "psi0": 0.0,
    }
    obs, info = env.reset(seed=0, options=opts)
    assert info["episode_draw"]["brake"] == (2.0, 3.0, "drive", 1.0)
    ix = env.unwrapped.obs_index
    braked = False
    for _ in range(300):
        a = (
            obs[ix["kappa_0"]] * (p.a + p.b) / env.unwrapped.config.steer_cmd_max
            - 0.5 * obs[ix["ey"]]
            - 2.0 * obs[ix["epsi"]]
        )
        obs, _, te, tr, info = env.step(np.array([np.clip(a, -1, 1)], np.float32))
        braked |= info["braking"]
        if te or tr:
            break
    assert braked and te and not tr
    assert info["termination"] == "jackknife"
    assert info["jackknife_class"] == "tractor_jackknife"
    assert 2.0 < info["t"] < 5.0
    assert abs(info["articulation_error"]) > math.radians(30)


# ------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(
    "action,match",
    [
        ([np.nan], "NaN or inf"),
        ([np.inf], "NaN or inf"),
        ([-np.inf], "NaN or inf"),
        ([0.1, 0.2], "shape"),
        ([[0.1]], "shape"),
        (0.1, "shape"),
    ],
)
def test_bad_actions_raise(env_id, action, match):
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(np.asarray(action, dtype=np.float32))


@pytest.mark.parametrize(
    "action,match",
    [
        (np.array([0.0, 0.0, np.nan, 0.0], np.float32), "NaN or inf"),
        (np.array([0.0, 0.0, 0.0, np.inf]), "NaN or inf"),
        (np.array(["0", "a", "0", "0"]), "not an array of numbers"),
        (np.zeros(3, np.float32), "shape"),
    ],
)
def test_bad_v1_actions_raise(action, match):
    env = gym.make(trailer_env.V1_IDS[1]).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_v1_action_types_give_the_same_step():
    """The fast path of a float32 array, a float64 array and a list take the same action."""
    out = []
    a32 = np.array([0.3, -0.2, 0.1, 0.0], np.float32)
    for a in (a32, a32.astype(float), a32.tolist()):
        env = gym.make(trailer_env.V1_IDS[1]).unwrapped
        env.reset(seed=3)
        out.append(env.step(a)[0])
    assert np.array_equal(out[0], out[1]) and np.array_equal(out[0], out[2])


def test_bad_vector_actions_raise():
    venv = gym.make_vec(LINEAR_ID, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 1), np.float32))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 1), np.float32))
    with pytest.raises(ValueError, match="NaN"):
        venv.step(np.array([[0.0], [np.nan]], np.float32))
    with pytest.warns(RuntimeWarning, match="clipped"):  # past the bounds: clipped, said
        venv.step(np.array([[0.0], [1.2]], np.float32))


@pytest.mark.parametrize("model", ["linear", "nonlinear"])
def test_step_before_reset_raises(model):
    env = TractorTrailerEnv(model=model)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))


@pytest.mark.parametrize("env_id", IDS)
def test_contradicting_lane_settings_raise_at_make(env_id):
    """A steady margin at or above the lane limit leaves no offtracking any road can keep: an
    error at make, naming both (it once made reset() flatten the road without end)."""
    lim = gym.make(env_id).unwrapped.config.lane_limit
    with pytest.raises(ValueError, match=r"steady_margin=.* must be below lane_limit="):
        gym.make(env_id, steady_margin=lim)


def test_road_flattening_is_bounded():
    """No limit makes the flattening loop run without end (both paths)."""
    from trailer_env.envs import episode
    from trailer_env.physics.presets import get_preset

    road = np.full(50, 0.01)
    out, k, off, n = episode.feasible_road(road, get_preset("thesis-mack"), 20.0, 0.8, -1.0)
    assert n == episode.MAX_FLATTEN and k == 0.0 and not out.any()
    veh = get_preset("thesis-mack")
    lr = veh.d + veh.e + veh.h
    road, k, off, n, _, _ = episode._road_stage(
        3, 600.0, 2.0, 0.01, episode.coefficients(veh), lr, lr**2, 20.0, 0.8, -1.0
    )
    assert n == episode.MAX_FLATTEN and k == 0.0 and not road.any()


@pytest.mark.parametrize("env_id", IDS)
def test_bad_settings_raise(env_id):
    # an unknown keyword is a TypeError in Python's words (clients such as TorchRL probe for it)
    with pytest.raises(TypeError, match="got an unexpected keyword argument 'bogus'"):
        gym.make(env_id, bogus=1)
    with pytest.raises(TypeError, match="unexpected keyword arguments 'a', 'b'"):
        gym.make(env_id, b=1, a=2)
    with pytest.raises(ValueError, match="dt"):
        gym.make(env_id, dt=5.0)
    with pytest.raises(ValueError, match="speed_range"):
        gym.make(env_id, speed_range=(30.0, 8.0))
    with pytest.raises(ValueError, match="lane_limit"):
        gym.make(env_id, lane_limit=float("nan"))
    with pytest.raises(ValueError, match="tyre"):
        gym.make(env_id, tyre="slick")
    with pytest.raises(TypeError, match="bogus"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", bogus=1)


@pytest.mark.parametrize("env_id", IDS)
def test_bad_reset_options_raise(env_id):
    env = gym.make(env_id)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"bogus": 1})
    with pytest.raises(ValueError, match="speed"):
        env.reset(seed=0, options={"speed": 100.0})
    with pytest.raises(ValueError, match="road"):
        env.reset(seed=0, options={"road": [np.nan, 0.0, 0.0]})
    linear = trailer_env.task(env_id).model == "linear"
    env.reset(seed=0, options={"speed": 12.0} if linear else {"speed": 12.0, "mu": 0.5})
    if linear:  # the linear model has no friction: the option cannot apply
        with pytest.raises(ValueError, match="mu=0.5"):
            env.reset(seed=0, options={"mu": 0.5})


def test_config_fields_documented():
    import dataclasses

    for f in dataclasses.fields(TrailerEnvConfig):
        if "range" in f.metadata:
            assert f.metadata["unit"] and f.metadata["doc"]
    assert set(OPTION_KEYS) >= {"speed", "payload_mass", "curvature", "gust", "brake"}


# ------------------------------------------------------------------------------ render
@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0, options={"curvature": 1 / 400})
    for _ in range(3):
        env.step(np.zeros(1, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] > 100 and frame.shape[1] > 100
    assert frame.std() > 0  # not blank
    env.close()


@pytest.mark.parametrize("dt", [0.1, 0.05, 0.2])
def test_render_fps_is_one_over_dt(dt):
    env = gym.make(NONLINEAR_ID, dt=dt, render_mode="rgb_array")
    assert env.unwrapped.metadata["render_fps"] == pytest.approx(1.0 / dt)
    assert env.metadata["render_fps"] == pytest.approx(1.0 / dt)


def test_bad_render_mode_raises():
    with pytest.raises(ValueError, match="render_mode"):
        TractorTrailerEnv(render_mode="ascii")


# ------------------------------------------------------------------------------ info
@pytest.mark.parametrize("env_id", IDS)
def test_info_contents(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=2, options={"speed": 22.0})
    assert info["episode_draw"]["speed"] == 22.0
    for key in (
        "payload_mass",
        "payload_front",
        "payload_length",
        "trailer_mass",
        "trailer_e",
        "trailer_I2",
        "mu",
        "gust",
        "brake",
    ):
        assert key in info["episode_draw"]
    assert {"ey", "epsi", "psi", "r1", "r2", "u", "delta"} <= set(info["state"])
    arng = np.random.default_rng(0)
    for _ in range(300):
        obs, r, te, tr, info = env.step(arng.uniform(-1, 1, 1).astype(np.float32))
        terms = (
            info["reward_lane"] + info["reward_articulation"] + info["reward_steer"] + info["reward_terminal"]
        )
        assert r == pytest.approx(terms, rel=1e-12, abs=1e-12)
        assert info["reward_articulation"] <= 0.0 and info["reward_steer"] <= 0.0
        assert info["termination"] in TERMINATION_NAMES
        assert info["jackknife_class"] in jk.EVENT_NAMES.values()
        assert info["state"]["ey"] == pytest.approx(float(obs[IDX["ey"]]), abs=1e-5)
        assert info["episode_draw"]["speed"] == 22.0
        if te or tr:
            break
    assert te and info["termination"] != "none" and info["reward_terminal"] < 0
    if info["termination"] != "jackknife":
        assert info["jackknife_class"] in ("none", "spin_out")
    assert (MODEL[env_id] == "linear") == (info["episode_draw"]["mu"] == math.inf)


# ------------------------------------------------------------------------------ health
def _random_episodes(env_id, n_episodes, num_envs, seed=0):
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    obs, info = venv.reset(seed=seed)
    arng = np.random.default_rng(seed)
    done_eps, steps, reasons = 0, 0, np.zeros(len(TERMINATION_NAMES), dtype=np.int64)

    def check_info(d):
        for k, v in d.items():
            if k.startswith("_") or k.startswith("final"):
                continue
            if isinstance(v, dict):  # state, episode_draw: dicts of arrays, as Gymnasium's vector infos
                assert "_" + k in d and all(f"_{sub}" in v for sub in v if not sub.startswith("_"))
                check_info(
                    {sk: sv for sk, sv in v.items() if not isinstance(sv, np.ndarray) or sv.dtype != object}
                )
                continue
            v = np.asarray(v)
            if v.dtype.kind == "f":
                if k == "mu" and MODEL[env_id] == "linear":
                    assert np.all(np.isinf(v)), k  # linear tyres: no friction limit
                else:
                    assert np.all(np.isfinite(v)), k

    check_info(info)
    while done_eps < n_episodes:
        obs, rew, te, tr, info = venv.step(arng.uniform(-1, 1, (num_envs, 1)).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rew))
        assert venv.single_observation_space.contains(obs[0])
        check_info(info)
        if "final_info" in info:
            check_info(info["final_info"])
            for i in np.nonzero(info["_final_obs"])[0]:
                assert np.all(np.isfinite(info["final_obs"][i]))
        codes = np.array([TERMINATION_NAMES.index(t) for t in info["termination"]])
        np.add.at(reasons, codes[te], 1)
        done_eps += int(np.sum(te | tr))
        steps += 1
    return done_eps, reasons


@pytest.mark.parametrize("env_id", IDS)
def test_random_episodes_are_finite(env_id):
    n, reasons = _random_episodes(env_id, 500, 64)
    assert n >= 500 and reasons[1:].sum() > 0


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_many_random_episodes_are_finite(env_id):
    n, reasons = _random_episodes(env_id, 10_000, 256, seed=1)
    assert n >= 10_000 and reasons[1:].sum() > 0


def _random_curvature_reference(
    rng, length, ds, kappa_max, straight=(40.0, 250.0), arc=(60.0, 300.0), transition=(20.0, 60.0)
):
    """The road generator written with ``rng.uniform`` and ``rng.choice`` (the oracle of the
    cheaper draws in :func:`trailer_env.physics.road.random_curvature`)."""
    n = int(np.ceil(length / ds)) + 2
    knots_s, knots_k = [0.0, 30.0], [0.0, 0.0]
    s = 30.0
    while s < length + ds:
        s += rng.uniform(*straight)
        knots_s.append(s)
        knots_k.append(0.0)
        k = 0.0 if kappa_max <= 0 else rng.uniform(0.3, 1.0) * kappa_max * rng.choice([-1.0, 1.0])
        s += rng.uniform(*transition)
        knots_s += [s]
        knots_k += [k]
        s += rng.uniform(*arc)
        knots_s += [s]
        knots_k += [k]
        s += rng.uniform(*transition)
        knots_s += [s]
        knots_k += [0.0]
    return np.interp(np.arange(n) * ds, knots_s, knots_k)


@pytest.mark.parametrize("seed", range(40))
def test_random_road_equals_uniform_and_choice_draws(seed):
    from trailer_env.physics.road import random_curvature

    kmax = (0.0, 0.001, 0.0025, 0.02)[seed % 4]
    length = 500.0 + 37.0 * seed
    ref = _random_curvature_reference(np.random.default_rng(seed), length, 2.0, kmax)
    got = random_curvature(np.random.default_rng(seed), length, 2.0, kmax)
    np.testing.assert_array_equal(got, ref)


def test_cheap_uniform_draw_is_generator_uniform():
    """The env draws ``lo + (hi - lo) * rng.random()`` for ``rng.uniform(lo, hi)``: same bits."""
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    for lo, hi in [
        (8.0, 30.0),
        (0.0, 1.0),
        (0.25, 1.0),
        (-0.3, 0.3),
        (-0.035, 0.035),
        (0.15, 1.0),
        (2.0, 20.0),
        (-1.0, 1.0),
        (1e-3, 7e4),
    ]:
        for _ in range(2000):
            assert a.uniform(lo, hi) == lo + (hi - lo) * b.random()


@pytest.mark.parametrize(
    "env_id", ["trailer_env/TractorTrailerNonlinear-v0", "trailer_env/TractorTrailerNonlinear-v1"]
)
@pytest.mark.parametrize("mode", [gym.vector.AutoresetMode.NEXT_STEP, gym.vector.AutoresetMode.SAME_STEP])
def test_native_vector_env_equals_gymnasium_sync_mode(env_id, mode):
    """Same seeds, same autoreset mode: the native batched env and Gymnasium's SyncVectorEnv of
    the single env give the same episodes (observations, rewards, flags, across autoresets) and
    infos of the same names and types (termination names with their _masks)."""
    n = 3
    kw = {"lane_limit": 0.6} if env_id.endswith("v0") else {}  # episodes that end and restart
    native = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw
    )
    sync = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kw
    )
    assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"] == mode
    o1, i1 = native.reset(seed=11)
    o2, i2 = sync.reset(seed=11)
    assert np.array_equal(o1, o2)
    rng = np.random.default_rng(3)
    ends = 0
    for _ in range(120):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        s1, s2 = native.step(a), sync.step(a)
        for x, y in zip(s1[:4], s2[:4], strict=True):
            assert np.array_equal(x, y)
        inf1, inf2 = s1[4], s2[4]
        stepped = inf2.get("_termination", np.zeros(n, bool))
        assert np.array_equal(inf1["_termination"], stepped)
        assert list(inf1["termination"][stepped]) == list(inf2["termination"][stepped])
        ends += int(np.sum(s1[2] | s1[3]))
    assert ends >= 2


def test_final_info_shares_no_array_with_the_infos():
    """Same-step autoreset: ``final_info`` holds the finished sub-envs' infos, the infos hold
    the restarted ones'; no array is the same object in both (writing one leaves the other)."""

    def arrays(d):
        for v in d.values():
            if isinstance(v, dict):
                yield from arrays(v)
            elif isinstance(v, np.ndarray):
                yield v

    venv = gym.make_vec(trailer_env.V1_IDS[1], 16, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        *_, infos = venv.step(rng.uniform(-1, 1, venv.action_space.shape))
        if "final_info" in infos:
            break
    final = infos["final_info"]
    top = {k: v for k, v in infos.items() if k not in ("final_info", "final_obs")}
    assert {id(a) for a in arrays(final)}.isdisjoint(id(a) for a in arrays(top))
    assert (
        np.shares_memory(
            infos["final_obs"][np.nonzero(infos["_final_obs"])[0][0]], venv.unwrapped.core.last_obs
        )
        is False
    )
    venv.close()


@pytest.mark.parametrize("env_id", trailer_env.ENV_IDS)
def test_actions_past_the_bounds_are_clipped_as_gymnasiums_envs_do(env_id):
    """An action outside [-1, 1] steps as the clipped one (Gymnasium's own continuous envs clip;
    skrl's default Gaussian policy samples past the bounds), with a RuntimeWarning; the native
    vector env does the same."""
    envs = [gym.make(env_id), gym.make(env_id)]
    for e in envs:
        e.reset(seed=3)
    n = envs[0].action_space.shape[0]
    wide = np.linspace(-3.0, 2.5, n).astype(np.float32)
    with pytest.warns(RuntimeWarning, match=r"outside \[-1, 1\] are clipped"):
        out_wide = envs[0].step(wide)
    out_clip = envs[1].step(np.clip(wide, -1, 1))
    assert np.array_equal(out_wide[0], out_clip[0]) and out_wide[1] == out_clip[1]
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=3)
    with pytest.warns(RuntimeWarning, match="clipped"):
        venv.step(np.tile(wide, (2, 1)))


def test_backend_numpy_is_the_python_paths_old_name():
    """``backend="numpy"`` (the old name of the Python path) still works, says its new name, and
    steps as ``backend="python"``."""
    with pytest.warns(DeprecationWarning, match="backend='python'"):
        old = gym.make("trailer_env/TractorTrailerNonlinear-v1", backend="numpy")
    new = gym.make("trailer_env/TractorTrailerNonlinear-v1", backend="python")
    assert old.unwrapped.core.cfg.backend == "python" and not old.unwrapped.core.use_numba
    a, _ = old.reset(seed=4)
    b, _ = new.reset(seed=4)
    for _ in range(5):
        assert np.array_equal(a, b)
        a = old.step(np.zeros(old.action_space.shape, np.float32))[0]
        b = new.step(np.zeros(new.action_space.shape, np.float32))[0]
    with pytest.raises(ValueError, match="backend='cuda'; choose 'auto', 'numba' or 'python'"):
        gym.make("trailer_env/TractorTrailerNonlinear-v1", backend="cuda")
