"""Mirror averaging (:mod:`agents.controllers.mirror`): the averaged policy is equivariant
whatever it averages, a constant bias cancels, a symmetric policy is left as it is, and the
flag travels from training (``--mirror``, on by default on v3) through ``args.json`` to every
loader.  The maps themselves are checked on the plant in ``tests/envs/test_mirror.py``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from agents.controllers.mirror import MirrorAveraged, mirror_averaged
from agents.controllers.residual import ResidualPolicy
from agents.loading import load_controller
from agents.training.args import Args, defaults_for
from trailer_env.envs.v2.layout import mirror_maps

ROOT = Path(__file__).resolve().parents[2]
V3 = "trailer_env/TractorTrailerNonlinear-v3"
N_OBS, N_ACT = 33, 7


class _Affine:
    """``predict`` of ``W o + b`` (any map: no symmetry of its own unless built so)."""

    def __init__(self, w, b):
        self.w, self.b = np.asarray(w, np.float32), np.asarray(b, np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        o = np.asarray(obs, np.float32)
        return (o @ self.w.T + self.b).astype(np.float32), state


@pytest.fixture(scope="module")
def maps():
    names = list(gym.make(V3).unwrapped.obs_index)
    return mirror_maps(names)


def _reflect(o, maps):
    perm, sign, _ = maps
    return o[..., perm] * sign


def test_the_average_is_equivariant_and_cancels_a_bias(maps):
    rng = np.random.default_rng(0)
    learned = _Affine(rng.normal(size=(N_ACT, N_OBS)), rng.normal(size=N_ACT))
    pol = MirrorAveraged(learned, *maps)
    obs = rng.normal(size=(16, N_OBS)).astype(np.float32)
    a, _ = pol.predict(obs)
    b, _ = pol.predict(_reflect(obs, maps))
    np.testing.assert_allclose(b, a * maps[2], rtol=1e-5, atol=1e-5)
    assert not np.allclose(learned.predict(_reflect(obs, maps))[0], learned.predict(obs)[0] * maps[2])
    # one observation as a batch row, and the odd channels of a bias cancel at o = 0
    np.testing.assert_allclose(pol.predict(obs[3])[0], a[3], rtol=1e-6, atol=1e-6)
    zero, _ = pol.predict(np.zeros(N_OBS, np.float32))
    odd = maps[2] < 0
    assert np.all(zero[odd] == 0.0) and np.allclose(zero[~odd], learned.b[~odd])


def test_a_symmetric_policy_is_left_as_it_is(maps):
    rng = np.random.default_rng(1)
    perm, sign, action_sign = maps
    w = rng.normal(size=(N_ACT, N_OBS))
    p = np.eye(N_OBS)[perm] * sign[:, None]  # o -> M o as a matrix
    w_sym = 0.5 * (w + np.diag(action_sign) @ w @ p)  # S W M = W: equivariant
    learned = _Affine(w_sym, np.where(action_sign < 0, 0.0, 0.3))
    obs = rng.normal(size=(8, N_OBS)).astype(np.float32)
    averaged, _ = MirrorAveraged(learned, *maps).predict(obs)
    np.testing.assert_allclose(averaged, learned.predict(obs)[0], atol=1e-5)


def test_bad_maps_and_shapes_are_refused(maps):
    perm, sign, action_sign = maps
    with pytest.raises(ValueError, match="permute"):
        MirrorAveraged(_Affine(np.zeros((N_ACT, N_OBS)), np.zeros(N_ACT)), perm[:-1], sign, action_sign)
    with pytest.raises(ValueError, match=r"\+1 or -1"):
        MirrorAveraged(_Affine(np.zeros((N_ACT, N_OBS)), np.zeros(N_ACT)), perm, sign * 2, action_sign)
    pol = MirrorAveraged(_Affine(np.zeros((N_ACT, N_OBS)), np.zeros(N_ACT)), *maps)
    with pytest.raises(ValueError, match="33 entries"):
        pol.predict(np.zeros(31, np.float32))
    with pytest.raises(ValueError, match="needs a v2 or later id"):
        mirror_averaged(pol, trailer_env.V1_IDS[1], gym.make(trailer_env.V1_IDS[1]).unwrapped.obs_index)


def test_the_shipped_v3_controller_is_mirror_averaged_and_equivariant(maps):
    """``ppo`` on v3 is esc_lamp plus the mirror-averaged correction: base, average and clip are
    all equivariant, so the whole action is, on the observations of a real episode."""
    pol = load_controller("ppo", V3)
    assert isinstance(pol, ResidualPolicy) and isinstance(pol.learned, MirrorAveraged)
    env = gym.make(V3)
    obs, _ = env.reset(seed=10_000_003)
    seen = [obs]
    for _ in range(200):
        obs, _, term, trunc, _ = env.step(pol.predict(obs)[0])
        seen.append(obs)
        if term or trunc:
            break
    batch = np.stack(seen).astype(np.float32)
    a, _ = pol.predict(batch)
    b, _ = pol.predict(_reflect(batch, maps))
    np.testing.assert_allclose(b, a * maps[2], atol=2e-6)
    # the network alone is not symmetric: the average changes its action
    net = pol.learned.learned
    assert np.abs(net.predict(batch)[0] - pol.learned.predict(batch)[0]).max() > 1e-3


def test_the_averaged_policy_runs_in_the_benchmarks_forked_workers():
    """The benchmark forks its workers after the parent has used torch; a two-row product in a
    worker then hung in torch's thread pool.  One observation is two one-row calls: the forked
    run of two episodes ends (within the subprocess's time limit) with the serial run's rows."""
    code = (
        "from agents.benchmark import bench_v2; from agents.loading import load_controller\n"
        f"env = {V3!r}; c = {{'ppo': load_controller('ppo', env)}}; seeds = [20_000_000, 20_000_001]\n"
        "forked = bench_v2._run_all(env, c, seeds, 2)['ppo']\n"
        "serial = bench_v2._run_all(env, c, seeds, 1)['ppo']\n"
        "assert [r['return'] for r in forked] == [r['return'] for r in serial]\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]


def test_mirror_is_v3s_default_and_only_on_v2_layout_ids():
    assert defaults_for(V3)["mirror"] is True
    assert defaults_for("trailer_env/TractorTrailerNonlinear-v2")["mirror"] is False
    with pytest.raises(ValueError, match="no mirror maps"):
        Args(env_id=trailer_env.V1_IDS[1], mirror=True, residual="none").validate()


def test_a_run_trained_with_mirror_loads_mirror_averaged(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "--env-id", V3, "--total-timesteps", "256",
         "--num-envs", "2", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "1",
         "--out-dir", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    (run,) = list(tmp_path.iterdir())
    args = json.loads((run / "args.json").read_text())["args"]
    assert args["mirror"] is True
    pol = load_controller(str(run), V3)
    assert isinstance(pol, ResidualPolicy) and isinstance(pol.learned, MirrorAveraged)
    args["mirror"] = False
    (run / "args.json").write_text(json.dumps({"args": args}))
    assert not isinstance(load_controller(str(run), V3).learned, MirrorAveraged)
