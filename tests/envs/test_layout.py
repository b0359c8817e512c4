"""The one definition of each contract (trailer_env.envs.layout) and what is generated from it
agree: the doc tables, the env docstring, the spaces, the infos and the kernel's arguments."""

from __future__ import annotations

import inspect

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from trailer_env.envs import kernels, layout
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.envs.env import TractorTrailerEnv, TractorTrailerVectorEnv
from trailer_env.physics._jitable import HAVE_NUMBA

IDS = trailer_env.V0_IDS + trailer_env.V1_IDS  # the planar layout; v2 has its own (tests/envs/test_v2.py)


def test_docs_tables_are_generated_from_the_code():
    text = layout.DOC.read_text()
    for name in layout.GENERATED:
        assert f"<!-- generated: {name} -->" in text
    assert layout.render_markdown(text) == text, "run: python -m trailer_env.envs.layout --markdown"


def test_env_docstring_has_the_generated_observation_table():
    doc = TractorTrailerEnv.__doc__ or ""
    table = layout.observation_table()
    assert all(line.strip() in doc for line in table.splitlines())
    assert "{observation_table}" not in doc


def test_every_config_field_is_in_the_config_table():
    table = layout.config_table()
    for f in TrailerEnvConfig.__dataclass_fields__:
        assert f"| `{f}` |" in table


@pytest.mark.parametrize("preview", [(0.0, 0.5, 1.0, 2.0), (0.0,), (0.5, 1.5, 3.0)])
def test_layout_and_bounds_match_the_env_spaces(preview):
    cfg = TrailerEnvConfig(preview_times=preview)
    lay, (lo, hi) = layout.obs_layout(cfg), layout.obs_bounds(cfg)
    assert list(lay.values()) == list(range(len(lay))) and lo.size == len(lay) == hi.size
    base = [e for e in layout.OBSERVATION if e.group == "base"]
    assert len(lay) == len(base) - 1 + len(preview)
    off = layout.obs_offsets(cfg)
    for entry, spec in zip(layout.ObsEntry, layout.OBSERVATION, strict=True):
        key = f"{spec.name}_0" if spec.preview else spec.name
        if spec.group != "base":  # not part of a default (v0) observation
            assert off[entry] == -1 and key not in lay
            continue
        assert lay[key] == off[entry]
        assert (lo[off[entry]], hi[off[entry]]) == (np.float32(spec.low), np.float32(spec.high))
    v1 = TrailerEnvConfig(preview_times=preview, observe_brakes=True)
    assert len(layout.obs_layout(v1)) == len(layout.OBSERVATION) - 1 + len(preview)
    assert all(k >= 0 for k in layout.obs_offsets(v1))
    for env_id in trailer_env.V0_IDS:
        env = gym.make(env_id, preview_times=preview)
        assert env.unwrapped.obs_index == lay
        space = env.observation_space
        assert np.array_equal(space.low, lo) and np.array_equal(space.high, hi)
        venv = TractorTrailerVectorEnv(2, config=env.unwrapped.config)
        assert venv.obs_index == lay and np.array_equal(venv.single_observation_space.low, lo)


@pytest.mark.parametrize("env_id", IDS)
def test_observation_entries_are_what_their_names_say(env_id):
    env = gym.make(env_id, articulation_noise=0.0, articulation_bias_max=0.0)
    lay = env.unwrapped.obs_index
    opts = {"speed": 12.0, "curvature": 0.002, "gust": None, "brake": None}
    obs, info = env.reset(seed=4, options=opts)
    action = env.unwrapped.neutral_action.copy()
    for _ in range(60):  # into the bend, PD steering
        action[0] = np.clip(-0.5 * obs[lay["ey"]] - 2.0 * obs[lay["epsi"]], -1, 1)
        obs, _, term, _, info = env.step(action)
        assert not term
    st = info["state"]
    for name, key in (("ey", "ey"), ("epsi", "epsi"), ("yaw_rate", "r1"), ("speed", "u"), ("delta", "delta")):
        assert obs[lay[name]] == np.float32(st[key])
    assert obs[lay["psi"]] == np.float32(st["psi"])  # noise-free, unbiased sensor
    assert obs[lay["psi_rate"]] == np.float32(st["r2"] - st["r1"])
    assert obs[lay["kappa_0"]] == pytest.approx(0.002, rel=1e-6)


def test_termination_names_come_from_the_enum():
    assert layout.TERMINATION_NAMES == tuple(t.name.lower() for t in layout.Termination)
    assert [int(t) for t in layout.Termination] == list(range(5))
    assert layout.TERMINATION_NAMES == ("none", "jackknife", "spin_out", "lane_departure", "stopped")
    for t in layout.Termination:
        assert TractorTrailerVectorEnv.termination_name(int(t)) == t.name.lower()


@pytest.mark.parametrize("env_id", IDS)
def test_single_and_vector_env_report_the_same_termination(env_id):
    opts = {"ey0": 1.0, "epsi0": 0.2, "gust": None, "brake": None}  # a start inside the lane, leaving it
    env = gym.make(env_id)
    venv = TractorTrailerVectorEnv(1, config=env.unwrapped.config)
    env.reset(seed=1, options=opts)
    venv.reset(seed=1, options=opts)
    a = np.zeros(env.action_space.shape, np.float32)
    for _ in range(100):
        _, _, term, _, info = env.step(a)
        _, _, vterm, _, vinfo = venv.step(a[None])
        assert vterm[0] == term
        if term:
            break
    assert term and info["termination"] == "lane_departure"
    # same-step autoreset: the finished step's info is in final_info, the top level is the reset's
    assert (
        vinfo["final_info"]["termination"][0] == "lane_departure" and vinfo["final_info"]["_termination"][0]
    )
    assert not vinfo["_termination"][0]
    keys = set(layout.STEP_INFO) | (set(layout.V1_STEP_INFO) if env.unwrapped.config.v1_features else set())
    assert set(info) - {"state", "episode_draw", "t"} == keys | {"jackknife_class"}
    assert set(layout.STEP_INFO) | {"jackknife_class"} <= set(vinfo)


def test_state_columns_decode_to_the_info_state():
    for env_id in IDS:
        env = gym.make(env_id)
        _, info = env.reset(seed=2)
        core = env.unwrapped.core
        names = layout.LIN_STATE if core.linear else layout.NL_STATE
        for name, col in names.items():
            assert info["state"][name] == core.z[0, col]
        assert info["state"]["u"] == core.speed0[0]


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_compiled_kernel_takes_the_fields_of_arrays_in_order():
    for name in ("serial", "parallel"):
        params = list(inspect.signature(kernels._compiled()[name].py_func).parameters)
        assert params == list(kernels.Arrays._fields)
