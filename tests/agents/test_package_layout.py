"""The layout of ``agents/``: one registry of controller names, no module left at a flat path."""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import pytest

import trailer_env
from agents.controllers.base import Policy
from agents.controllers.registry import (
    CONTROLLERS,
    evaluated_in_training,
    make_base,
    make_controller,
    residual_bases,
)
from trailer_env.tasks import ids

#: the modules of the flat layout before agents/ was split by job (none of them is kept as a shim)
FLAT = (
    "lqr", "esc", "oracle", "residual", "evaluation", "scenarios", "strata", "jackknife_suite", "metrics",
    "runner", "report", "exposure", "gif", "bench_v1", "sweep", "sb3_vec",
)  # fmt: skip


@pytest.mark.parametrize("name", FLAT)
def test_flat_module_paths_are_gone(name):
    assert importlib.util.find_spec(f"agents.{name}") is None


def test_packages_by_job():
    for package in ("agents.controllers", "agents.benchmark", "agents.training"):
        spec = importlib.util.find_spec(package)
        assert spec is not None and spec.submodule_search_locations


@pytest.mark.parametrize("env_id", [ids(0, "linear")[0], ids(1, "nonlinear")[0], ids(2, "nonlinear")[0]])
def test_every_classical_entry_builds_where_it_applies(env_id):
    cfg = gym.make(env_id).unwrapped.config
    for name, spec in CONTROLLERS.items():
        if name.startswith("ppo"):
            continue  # the shipped models: tests/agents/test_shipped_models.py
        if cfg.model not in spec.models:
            with pytest.raises(ValueError, match=f"controller '{name}' is for the nonlinear ids"):
                make_controller(name, cfg, env_id)
        elif cfg.plant not in spec.plants:
            with pytest.raises(ValueError, match=f"controller '{name}' is for the ids .*, not {env_id}"):
                make_controller(name, cfg, env_id)
        elif spec.needs_brakes and trailer_env.task_version(env_id) == 0:  # it would be the LQR
            with pytest.raises(ValueError, match=f"controller '{name}' needs brake channels.*{env_id}"):
                make_controller(name, cfg, env_id)
        else:
            assert isinstance(make_controller(name, cfg, env_id), Policy), name


def test_every_entry_point_resolves():
    """Each entry names a callable factory (the registry imports them only when building)."""
    for name, spec in CONTROLLERS.items():
        assert callable(spec.factory()), name
        assert spec.entry_point.startswith("agents.controllers."), name


def test_names_read_from_the_registry():
    assert list(CONTROLLERS)[:4] == ["zero", "pd", "lqr", "esc"]
    assert residual_bases() == ("none", "lqr", "esc", "esc_lamp")
    assert make_base("none", None) is None  # type: ignore[arg-type]
    with pytest.raises(
        ValueError, match=r"residual base 'pd'; choose one of \('none', 'lqr', 'esc', 'esc_lamp'\)"
    ):
        make_base("pd", gym.make(trailer_env.V0_IDS[0]).unwrapped.config)
    # training's eval.json: the classical ones of the task version, esc where it has brake channels
    assert evaluated_in_training(ids(0, "nonlinear")[0]) == ["zero", "pd", "lqr"]
    assert evaluated_in_training(ids(1, "nonlinear")[0]) == ["zero", "pd", "lqr", "esc"]
    with pytest.raises(KeyError, match="unknown controller 'nope'; known: zero, pd, lqr, esc, esc_lamp"):
        make_controller("nope")
    with pytest.raises(ValueError, match="needs the env id"):
        make_controller("ppo")
