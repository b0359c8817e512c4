"""The compiled and the pure-Python/numpy paths compute the same bits."""

import math

import gymnasium as gym
import numpy as np
import oracle_numpy
import pytest

import trailer_env
from trailer_env.physics import sim
from trailer_env.physics._jitable import HAVE_NUMBA
from trailer_env.physics.mathfn import atan, atan2
from trailer_env.physics.nonlinear import PlantConfig, make_input, plant_vector
from trailer_env.physics.presets import THESIS_MACK

needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed: nothing to compare")


def test_atan_matches_libm_to_one_ulp():
    x = np.concatenate(
        [np.random.default_rng(0).standard_normal(20000) * 10, [0.0, 0.66, 2.4142135623730951, 1e300]]
    )
    ref = np.array([math.atan(v) for v in x])
    assert np.max(np.abs(atan(x) - ref) / np.maximum(np.abs(ref), 1e-300)) < 3e-16
    for y, xx in ((1.0, -1.0), (-1.0, 0.0), (0.0, -1.0), (-2.0, -3.0), (0.5, 2.0)):
        assert atan2(y, xx) == pytest.approx(math.atan2(y, xx), rel=1e-15, abs=1e-300)


def _batch(n=32, seed=0):
    rng = np.random.default_rng(seed)
    P = np.tile(plant_vector(THESIS_MACK, PlantConfig(tyre="fiala")), (n, 1))
    P[:, 15] = rng.uniform(0.1, 1.0, n)
    Zs = np.zeros((n, sim.N_Z))
    Zs[:, sim.Z.U] = rng.uniform(5, 30, n)
    Zs[:, sim.Z.PSI] = rng.uniform(-0.05, 0.05, n)
    K = np.tile(np.linspace(0, 0.004, 400), (n, 1))
    U = np.tile(make_input(0.0), (n, 1))
    U[:, 0] = rng.uniform(-0.1, 0.1, n)
    U[:, 2] = (rng.random(n) < 0.3) * 1.0
    U[:, 5] = 1 - U[:, 2]
    return Zs, U, P, K


@needs_numba
@pytest.mark.parametrize("tyre", [0, 1, 2])
def test_sim_numba_equals_numpy_bitwise(tyre):
    Zs, U, P, K = _batch()
    za, zb = Zs, Zs
    for _ in range(40):
        za, aya = sim.step(za, U, P, K, 2.0, 0.1, 5, tyre, backend="numba")
        zb, ayb = oracle_numpy.step(zb, U, P, K, 2.0, 0.1, 5, tyre)
    assert np.array_equal(za, zb) and np.array_equal(aya, ayb)
    assert np.isfinite(za).all()


def test_sim_python_rows_equal_numpy_oracle_bitwise():
    Zs, U, P, K = _batch(n=4)
    za, aya = sim.step(Zs, U, P, K, 2.0, 0.1, 5, 1, backend="python")
    zb, ayb = oracle_numpy.step(Zs, U, P, K, 2.0, 0.1, 5, 1)
    assert np.array_equal(za, zb) and np.array_equal(aya, ayb)


@needs_numba
@pytest.mark.parametrize("env_id", trailer_env.ENV_IDS)
def test_env_numba_equals_python_path_bitwise(env_id):
    if trailer_env.tasks.drives_yawroll(env_id):
        opts = {"scenario": "hazard_in_bend", "gust": (1.0, 2.0, 15000.0)}
    else:
        opts = (
            {"gust": (1.0, 2.0, 15000.0), "brake": (2.0, 1.0, "drive", 1.0)} if "Nonlinear" in env_id else {}
        )
    envs = [gym.make(env_id, backend=b, articulation_noise=0.01) for b in ("numba", "python")]
    obs = [e.reset(seed=3, options=opts)[0] for e in envs]
    assert np.array_equal(obs[0], obs[1])
    rng = np.random.default_rng(1)
    for _ in range(40):
        a = rng.uniform(-1, 1, envs[0].action_space.shape).astype(np.float32)
        out = [e.step(a) for e in envs]
        assert np.array_equal(out[0][0], out[1][0])
        assert out[0][1] == out[1][1] and out[0][2] == out[1][2]
        if out[0][2]:
            break


@needs_numba
@pytest.mark.parametrize("env_id", trailer_env.V0_IDS[1:] + trailer_env.V1_IDS[1:])
def test_rewards_of_both_paths_are_bitwise_equal_over_many_steps(env_id):
    """The reward squares the lane offset and the steering rate; numba compiles ``x**2`` to
    ``x * x`` while Python's is libm's ``pow(x, 2.0)``, one value in about 1200 a bit apart (seed
    4 of the v0 nonlinear id, step 9, was one).  The kernel squares by products, so over a
    thousand steps every reward and observation of the two paths is the same."""
    steps = 0
    for seed in range(8):
        envs = [gym.make(env_id, backend=b) for b in ("numba", "python")]
        for e in envs:
            e.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(200):
            a = (rng.uniform(-1, 1, envs[0].action_space.shape) * 0.3).astype(np.float32)
            out = [e.step(a) for e in envs]
            steps += 1
            assert out[0][1] == out[1][1] and np.array_equal(out[0][0], out[1][0]), (seed, steps)
            if out[0][2] or out[0][3]:
                break
    assert steps > 350
