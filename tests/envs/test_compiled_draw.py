"""The v1 episode draw with its compiled stages gives the bits of the plain Python draw.

With numba, :func:`~trailer_env.envs.episode.draw_episode` makes the road (seeding, draws,
feasibility flattening, bend entry) in one compiled call; without numba it runs
:func:`~trailer_env.physics.road.random_curvature`, :func:`feasible_road` and
:func:`_bend_entry_time`.  The episodes, golden values and stored oracle results depend on
those bits, so both paths must give the same draw record and the same road, episode by episode.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from trailer_env.envs import episode
from trailer_env.physics import steady


@pytest.mark.parametrize("env_id", trailer_env.V1_IDS)
@pytest.mark.parametrize("margin", [None, "tight"])
def test_compiled_draw_is_the_python_draw(env_id, margin, monkeypatch):
    """At the defaults no bend needs flattening; a steady margin that leaves 0.1 m of lane
    makes most roads go through the flattening loop."""
    env = gym.make(env_id)
    core = env.unwrapped.core
    cfg, truck, length = core.cfg, core.truck, core.n_grid * core.cfg.road_ds
    if margin == "tight":
        cfg = dataclasses.replace(cfg, steady_margin=cfg.lane_limit - 0.1)
    flattened = 0
    for seed in range(400):
        monkeypatch.setattr(episode, "HAVE_NUMBA", True)
        fast = episode.draw_episode(np.random.default_rng(seed), cfg, truck, length)
        monkeypatch.setattr(episode, "HAVE_NUMBA", False)
        plain = episode.draw_episode(np.random.default_rng(seed), cfg, truck, length)
        assert repr(fast.info()) == repr(plain.info()), seed
        assert np.array_equal(fast.road, plain.road), seed
        if seed % 10 == 0:  # the reference turn computed on the way is the Python one
            ref = steady.steady_turn(plain.vehicle, *episode.REFERENCE_TURN).articulation
            assert (fast.reference_articulation, plain.reference_articulation) == (ref, None)
        flattened += plain.bends_flattened > 0
    assert (flattened > 100) == (margin == "tight")  # the flattening loop ran (or did not)
    env.close()


def test_batched_uniforms_are_one_call_per_quantity():
    """The draw takes its uniforms in two ``rng.random(n)`` calls around the road seed; that is
    the stream of one ``rng.random()`` per quantity (the order the module docstring gives)."""
    for seed in range(50):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        batched = a.random(8).tolist() + [int(a.integers(2**63 - 1))] + a.random(15).tolist()
        single = (
            [b.random() for _ in range(8)] + [int(b.integers(2**63 - 1))] + [b.random() for _ in range(15)]
        )
        assert batched == single
        assert a.bit_generator.state == b.bit_generator.state
