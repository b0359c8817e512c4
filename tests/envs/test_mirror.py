"""The left-right reflection of the v2 and v3 tasks (:func:`trailer_env.envs.v2.layout.mirror_maps`).

Oracle: the plant itself.  The truck, its brakes and its sensors are symmetric about the lane's
centre line, so an episode on the reflected road (the bend's curvature, the gust's force and the
initial offsets, heading and articulation negated), driven by the reflected actions, must
observe the reflection of every observation, step for step.  A sign or a swap missing from the
maps (or a plant that is not symmetric) fails here, in whichever entry it is.  The truck is
driven by ``esc`` (it keeps the lane) plus random corrections on every channel.  The sensor noise
and bias are switched off: they are drawn per step, not reflected.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import trailer_env  # noqa: F401  (registers the ids)
from agents.controllers.registry import make_controller
from trailer_env.envs.v2.layout import ACTIONS, MIRROR_ODD_ACTIONS, mirror_maps

QUIET = {"articulation_noise": 0.0, "articulation_rate_noise": 0.0, "articulation_bias_max": 0.0}
IDS = ("trailer_env/TractorTrailerNonlinear-v2", "trailer_env/TractorTrailerNonlinear-v3",
       "trailer_env/TractorTrailer-v3")  # fmt: skip
#: the random corrections' spread per channel: differential and trailer braking large enough to
#: load the sides unequally
SPREAD = np.array([0.1, 0.6, 0.3, 0.2, 0.3, 0.3, 0.3])


def _options(side: float) -> dict:
    """A bend, a gust on the trailer and a hazard the driver brakes for, on side ``side``."""
    return {
        "scenario": "hazard_in_bend",
        "mu": 0.5,
        "speed": 22.0,
        "curvature": side / 300.0,
        "gust": (2.0, 3.0, side * 15000.0),
        "hazard": ("stopped", 4.0, 160.0),
        "ey0": side * 0.2,
        "epsi0": side * 0.01,
        "psi0": side * 0.02,
    }


@pytest.mark.parametrize("env_id", IDS)
def test_the_reflected_episode_observes_the_reflected_observations(env_id):
    left, right = gym.make(env_id, **QUIET), gym.make(env_id, **QUIET)
    names = list(left.unwrapped.obs_index)
    esc = make_controller("esc", left.unwrapped.config, env_id)
    perm, sign, action_sign = mirror_maps(names)
    obs_l, _ = left.reset(seed=3, options=_options(1.0))
    obs_r, _ = right.reset(seed=3, options=_options(-1.0))
    rng = np.random.default_rng(0)
    moved = np.zeros(len(names), bool)  # the entries the episode exercised
    steps = 0
    for _ in range(240):
        steps += 1
        np.testing.assert_allclose(obs_r, obs_l[perm] * sign, rtol=1e-6, atol=1e-7)
        a = (rng.uniform(-1.0, 1.0, len(ACTIONS)) * SPREAD).astype(np.float32)
        a_l = np.clip(esc.predict(obs_l)[0] + a, -1, 1)
        a_r = np.clip(esc.predict(obs_r)[0] + a * action_sign, -1, 1)
        obs_l, r_l, term_l, trunc_l, info_l = left.step(a_l)
        obs_r, r_r, term_r, trunc_r, info_r = right.step(a_r)
        assert r_r == pytest.approx(r_l, rel=1e-6, abs=1e-9)
        assert (term_r, trunc_r, info_r["termination"]) == (term_l, trunc_l, info_l["termination"])
        moved |= np.abs(obs_l) > 1e-6
        if term_l or trunc_l:
            break
    assert steps > 100  # past the bend's start and the gust
    # every odd entry and every swapped pair took part (else the check above proves nothing of it)
    assert moved[sign < 0].all(), [n for n, m, s in zip(names, moved, sign, strict=True) if s < 0 and not m]
    assert moved[perm != np.arange(len(names))].all()


def test_mirror_maps_are_an_involution_and_name_the_channels():
    names = list(gym.make(IDS[1]).unwrapped.obs_index)
    perm, sign, action_sign = mirror_maps(names)
    x = np.random.default_rng(1).normal(size=(4, len(names))).astype(np.float32)
    once = x[..., perm] * sign
    np.testing.assert_array_equal(once[..., perm] * sign, x)
    assert [a.name for a, s in zip(ACTIONS, action_sign, strict=True) if s < 0] == list(MIRROR_ODD_ACTIONS)
    assert int((sign < 0).sum()) == 7 + 7  # seven scalars and the seven curvature previews
    with pytest.raises(ValueError, match="not v2 entries"):
        mirror_maps([*names, "camber"])
    with pytest.raises(ValueError, match="but not the other"):
        mirror_maps([n for n in names if n != "pressure_drive_right"])
    with pytest.raises(ValueError, match="repeat"):
        mirror_maps([*names, "ey"])
