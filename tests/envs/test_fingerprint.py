"""The behaviour fingerprint (:mod:`trailer_env.envs.fingerprint`) that keys stored results:
the same for the same behaviour, on either backend; different for any change of it."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import pytest

import trailer_env
from trailer_env.envs import fingerprint as fp
from trailer_env.envs import reset as reset_mod
from trailer_env.envs.compiled import reset as compiled_reset

V1 = trailer_env.V1_IDS[1]


def _cfg(env_id: str = V1):
    return gym.make(env_id).unwrapped.config


def test_digest_is_reproducible_and_ignores_the_backend_setting():
    cfg = _cfg()
    d = fp.dynamics_digest(cfg)
    fp.battery_digest.cache_clear()
    assert fp.dynamics_digest(dataclasses.replace(cfg, backend="numba")) == d
    assert len(d) == 16 and int(d, 16) >= 0


def test_numpy_and_numba_paths_give_the_same_digest():
    """A small battery: the Python step loop is slow, and bit-identical to the compiled one."""
    cfg = _cfg()
    small = {"rows": 4, "steps": 40}
    numba_d = fp.battery_digest(dataclasses.replace(cfg, backend="numba"), 300, **small)
    assert fp.battery_digest(dataclasses.replace(cfg, backend="python"), 300, **small) == numba_d


@pytest.mark.parametrize("change", [{"n_substeps": 4}, {"mu_jitter": 0.11}, {"w_lane": 1.01}])
def test_a_change_of_settings_changes_the_digest(change):
    cfg = _cfg()
    assert fp.dynamics_digest(dataclasses.replace(cfg, **change)) != fp.dynamics_digest(cfg)


def test_one_ulp_of_behaviour_changes_the_digest(monkeypatch):
    """A code change with the same settings: the steady-articulation coefficient of every
    episode one part in 1e15 off (it enters the reward of every step).  The change is made in
    the Python reset, which the compiled reset reproduces bit for bit: the same digest."""
    cfg = _cfg()
    before = fp.dynamics_digest(cfg)
    monkeypatch.setattr(compiled_reset, "available", lambda: False)  # every reset on the Python path
    fp.battery_digest.cache_clear()
    assert fp.dynamics_digest(cfg) == before
    real = reset_mod.steady_articulation_coefficient
    monkeypatch.setattr(
        reset_mod, "steady_articulation_coefficient", lambda *a, **k: real(*a, **k) * (1 + 1e-15)
    )
    fp.battery_digest.cache_clear()
    try:
        assert fp.dynamics_digest(cfg) != before
    finally:
        fp.battery_digest.cache_clear()


def test_the_v0_and_v1_ids_have_distinct_digests():
    digests = {fp.dynamics_digest(_cfg(e)) for e in trailer_env.ENV_IDS}
    assert len(digests) == len(trailer_env.ENV_IDS)
