"""The compiled v1 reset (:mod:`trailer_env.envs.compiled.reset`) gives the bits of the Python reset.

Oracle: ``BatchCore._reset_v1`` (the Python draw, the loaded vehicle, the plant vector, the
first observation), selected with ``core._compiled_reset = False``.  Compared: observations,
rewards, the ``episode_draw`` infos, every sub-env's episode record and vehicle, and the
generator states after the episodes, on the vector env (both autoreset modes) and the single
env, with the rear loads' sway-speed rule, the bend flattening, and noise-free sensors.
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import trailer_env
from trailer_env.envs import episode, record
from trailer_env.envs.compiled import constants as compiled_constants
from trailer_env.envs.compiled import reset as compiled_reset
from trailer_env.physics import truck as trk

V1 = trailer_env.V1_IDS[1]
pytestmark = pytest.mark.skipif(not compiled_reset.HAVE_NUMBA, reason="the compiled reset needs numba")


def _episodes(compiled: bool, n: int, steps: int, **kwargs):
    env = gym.make_vec(V1, n, vectorization_mode="vector_entry_point", **kwargs)
    core = env.unwrapped.core
    assert core._compiled_reset
    core._compiled_reset = compiled
    obs, info = env.reset(seed=7)
    out = [obs.copy(), json.dumps(info["episode_draw"], default=repr)]
    rng = np.random.default_rng(3)
    ended = 0
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        ended += int(np.sum(terminated | truncated))
        out += [obs.copy(), reward.copy(), terminated.copy(), truncated.copy()]
        out.append(
            json.dumps({k: np.asarray(v).tolist() for k, v in info["episode_draw"].items()}, default=repr)
        )
    records = [json.dumps(core.episode[i], sort_keys=True, default=repr) for i in range(n)]
    vehicles = [repr(core.params[i]) for i in range(n)]
    states = [g.bit_generator.state for g in core.rngs]
    env.close()
    return out, records, vehicles, states, ended


def _same(a, b) -> None:
    for x, y in zip(a[0], b[0], strict=True):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y)
        else:
            assert x == y
    assert a[1:4] == b[1:4]


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"autoreset_mode": AutoresetMode.NEXT_STEP},
        {"articulation_noise": 0.0, "articulation_bias_max": 0.0},  # noise-free sensors
        {"steady_margin": 1.0, "load_class_probs": (0.0, 0.0, 0.2, 0.8)},  # flattening, rear loads
        {"threaded": True},  # the finish on numba's threads
    ],
    ids=["default", "next-step", "noise-free", "flattened-rear", "threaded"],
)
def test_vector_env_episodes_equal_the_python_reset(kwargs):
    fast = _episodes(True, 48, 120, **kwargs)
    plain = _episodes(False, 48, 120, **kwargs)
    _same(fast, plain)
    assert fast[4] > 150  # random actions end many episodes: the autoresets ran


def test_records_cover_every_branch():
    """The Python records of one compiled run take every value the record builder maps: all
    load and friction classes, both sway modes, braking with and without a lock in either group
    and in bends, gusts on and off, flattened bends."""
    env = gym.make_vec(
        V1, 64, vectorization_mode="vector_entry_point", steady_margin=1.0,
        load_class_probs=(0.2, 0.2, 0.2, 0.4),
    )  # fmt: skip
    core = env.unwrapped.core
    seen: dict[str, set] = {}
    for seed in range(12):
        env.reset(seed=100 * seed)
        for i in range(core.n):
            for key in ("load_class", "mu_class", "critical_mode", "lock_axle", "brake_in_bend"):
                seen.setdefault(key, set()).add(core.episode[i][key])
            seen.setdefault("gust", set()).add(core.episode[i]["gust"][0] == math.inf)
            seen.setdefault("flattened", set()).add(core.episode[i]["bends_flattened"] > 0)
    env.close()
    assert seen["load_class"] == {"empty", "light", "normal", "rear"}
    assert seen["mu_class"] == {"dry", "wet", "snow", "ice"}
    assert {"oscillatory", "none"} <= seen["critical_mode"]
    assert seen["lock_axle"] == {"none", "drive", "trailer"}
    assert seen["brake_in_bend"] == {True, False}
    assert seen["gust"] == seen["flattened"] == {True, False}


def test_single_env_resets_equal_the_python_reset():
    """``gym.make`` resets (a batch of one) over many seeds, also with an MT19937 generator."""
    fast, plain = gym.make(V1), gym.make(V1)
    plain.unwrapped.core._compiled_reset = False
    for seed in range(150):
        a, ia = fast.reset(seed=seed)
        b, ib = plain.reset(seed=seed)
        assert np.array_equal(a, b), seed
        assert repr(ia) == repr(ib), seed
        ca, cb = fast.unwrapped.core, plain.unwrapped.core
        assert repr(ca.params[0]) == repr(cb.params[0]), seed
        assert np.array_equal(ca.P, cb.P) and np.array_equal(ca.K, cb.K) and np.array_equal(ca.nl, cb.nl)
        for _ in range(5):
            a = fast.step(np.zeros(fast.action_space.shape))[0]
            b = plain.step(np.zeros(plain.action_space.shape))[0]
            assert np.array_equal(a, b), seed
    for core in (fast.unwrapped.core, plain.unwrapped.core):
        core.rngs = (np.random.Generator(np.random.MT19937(11)),)
        core.reset_one(0)
    assert repr(fast.unwrapped.core.episode[0]) == repr(plain.unwrapped.core.episode[0])
    assert np.array_equal(fast.unwrapped.core.last_obs, plain.unwrapped.core.last_obs)
    # the generators were left in the same state: the same next draws
    assert fast.unwrapped.core.rngs[0].random(8).tolist() == plain.unwrapped.core.rngs[0].random(8).tolist()


def test_deferred_vehicle_is_loaded_vehicle():
    env = gym.make_vec(V1, 32, vectorization_mode="vector_entry_point")
    env.reset(seed=1)
    core = env.unwrapped.core
    for i in range(core.n):
        d = core.episode[i]
        load = trk.Payload(d["payload_mass"], d["payload_cg"], d["payload_length"])
        assert core.params[i] == trk.loaded_vehicle(core.truck, load)
    env.close()


def test_the_compiled_reset_runs_wherever_numba_does(monkeypatch):
    """No check of the machine decides the path: every v1 nonlinear id resets compiled, single
    env and vector env (the reset's functions are the Python reset's, compiled)."""
    assert compiled_reset.available()
    calls = []
    real = compiled_reset.reset_compiled

    def counted(core, idx, gens):
        calls.append(idx.size)
        return real(core, idx, gens)

    monkeypatch.setattr(compiled_reset, "reset_compiled", counted)
    for env_id in trailer_env.V1_IDS:
        for env in (gym.make(env_id), gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point")):
            core = env.unwrapped.core
            assert core._compiled_reset == (not core.linear)
            before = len(calls)
            env.reset(seed=0)
            assert len(calls) == before + (not core.linear)
            env.close()
    assert calls == [1, 3]


def test_the_record_has_one_schema():
    """The Python draw's record, the compiled record of one sub-env and the vector env's columns
    have the keys of ``record.SCHEMA``, in its order, with its types."""
    cfg = gym.make(V1).unwrapped.core.cfg
    rng = np.random.default_rng(5)
    for _ in range(20):
        info = episode.draw_episode(rng, cfg, trk.US_5AXLE_53FT_VAN, 2000.0).info()
        assert list(info) == list(record.SCHEMA)
        assert all(type(info[k]) is t for k, t in record.SCHEMA.items()), info
    env = gym.make_vec(V1, 8, vectorization_mode="vector_entry_point")
    env.reset(seed=2)
    core = env.unwrapped.core
    for i in range(core.n):
        rec = core.episode[i]
        assert list(rec) == list(record.SCHEMA)
        assert all(type(rec[k]) is t for k, t in record.SCHEMA.items()), rec
    cols = compiled_reset.columns(core, np.arange(core.n))
    assert list(cols) == list(record.SCHEMA)
    env.close()
    # one row's record is its column values, key by key, on rows of every branch
    env = gym.make_vec(V1, 64, vectorization_mode="vector_entry_point", steady_margin=1.0,
                       load_class_probs=(0.2, 0.2, 0.2, 0.4))  # fmt: skip
    core = env.unwrapped.core
    for seed in range(4):
        env.reset(seed=seed)
        cols = record.columns(core._rec)
        for i in range(core.n):
            one = record.record(core._rec[i])
            for key, kind in record.SCHEMA.items():
                col = cols[key]
                want = col.item(i) if isinstance(col, np.ndarray) else col[i]
                assert one[key] == want or (one[key] != one[key] and want != want), (key, one[key], want)
                assert type(one[key]) is kind
    env.close()


@pytest.mark.parametrize("compiled", [True, False])
def test_invalid_load_raises_the_python_error(compiled):
    """A light-load limit above the trailer's payload limit: the drawn load does not fit, and
    both paths raise the payload check's error."""
    env = gym.make(V1, load_class_probs=(0.0, 1.0, 0.0, 0.0), light_payload_max=1e5)
    env.unwrapped.core._compiled_reset = compiled
    mass = float(np.random.default_rng(0).random(2)[1]) * 1e5  # the draw of seed 0: 26,979 kg
    with pytest.raises(ValueError, match=rf"payload mass {mass!r} kg outside \[0, 21000\]"):
        env.reset(seed=0)


def test_critical_speed_left_to_python(monkeypatch):
    """A rear load whose compiled search ends in its ``FALLBACK`` is finished after the
    Python search: emulated by holding every rear load back from the first finish call."""
    real = compiled_reset.finish
    given = []

    def finish(threaded, idx, c, rec, *rest):
        rear = (rec[idx, record.Rec.CLS] == record.REAR) & (rec[idx, record.Rec.CRIT_GIVEN] == 0.0)
        if rear.any():  # left to Python, as the compiled search's FALLBACK leaves them
            rec[idx[rear], record.Rec.CRIT_GIVEN] = -1.0
            return real(threaded, idx[~rear], c, rec, *rest) + int(rear.sum())
        given.append(int(np.sum(rec[idx, record.Rec.CRIT_GIVEN] == 1.0)))
        return real(threaded, idx, c, rec, *rest)

    monkeypatch.setattr(compiled_reset, "finish", finish)
    kwargs = {"load_class_probs": (0.0, 0.0, 0.5, 0.5)}
    fast = _episodes(True, 16, 60, **kwargs)
    monkeypatch.setattr(compiled_reset, "finish", real)
    _same(fast, _episodes(False, 16, 60, **kwargs))
    assert sum(given) > 20  # rear loads finished with the critical speed of the Python search


@pytest.mark.parametrize("compiled", [True, False])
def test_bad_axle_load_raises_the_python_error(compiled):
    """A tractor whose fifth wheel sits 2 m behind its drive tandem with 1 % of its weight on the
    steer axle: the kingpin load lifts the steer axle, and both paths raise plant_vector's
    error (the compiled finish flags the row, the Python path builds the message)."""
    import dataclasses

    env = gym.make(V1, load_class_probs=(0.0, 0.0, 1.0, 0.0))
    core = env.unwrapped.core
    tractor = dataclasses.replace(core.truck.tractor, front_load_share=0.01, fifth_wheel_lead=-2.0)
    core.truck = dataclasses.replace(core.truck, tractor=tractor)
    core._kc = compiled_constants.constants(core)
    core._compiled_reset = compiled
    with pytest.raises(ValueError, match=r"static front axle load -\d+\.\d N must be > 0"):
        env.reset(seed=0)


def test_the_tyre_law_of_both_resets_is_the_c_librarys():
    """The Python reset's scalar tyre law calls the C library's sin and atan, as compiled code
    does: numpy's own loops (SIMD on AVX-512 builds) are not used for it."""
    import math

    from trailer_env.physics.truck import TRUCK_TYRE as t

    for fz in (0.0, 1234.5, 35224.7, 1e5, -3.0):
        x = max(fz, 0.0)
        assert t.stiffness(fz) == t.p_ky1 * t.fz0 * math.sin(2.0 * math.atan(x / (t.p_ky2 * t.fz0)))
