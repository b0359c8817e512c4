"""SB3 models as users save them, through the loader of ``evaluate`` and ``bench``
(:func:`agents.loading.load_controller`): every algorithm by its own class, the VecNormalize
statistics where SB3's docs and the RL Zoo put them, and a model without them refused.

The models are tiny real ones (``tests/agents/tiny_models.py``, a few hundred steps each).
"""

from __future__ import annotations

import json
import shutil

import gymnasium as gym
import numpy as np
import pytest
from tiny_models import ENV_ID

from agents import cli
from agents.benchmark.evaluation import evaluate
from agents.controllers.ppo import NormalizedPolicy, sb3_algorithm
from agents.loading import find_vecnormalize, load_controller


def _obs(n=3):
    env = gym.make(ENV_ID)
    return np.stack([env.reset(seed=20_000_000 + k)[0] for k in range(n)])


@pytest.mark.parametrize("layout", ["sb3docs", "zoo", "zoo_best"])
def test_statistics_found_where_sb3_users_and_the_zoo_put_them(layout, tiny_models):
    from stable_baselines3 import PPO

    path = tiny_models[layout]
    pol = load_controller(str(path), ENV_ID)
    assert isinstance(pol, NormalizedPolicy) and pol.vecnormalize is not None
    assert find_vecnormalize(path).name in ("vec_normalize.pkl", "vecnormalize.pkl")
    obs = _obs()
    normed = pol.vecnormalize.normalize_obs(obs).astype(np.float32)
    assert not np.allclose(normed, obs)  # the statistics do change what the policy sees
    want, _ = PPO.load(path, device="cpu").predict(normed, deterministic=True)
    np.testing.assert_array_equal(pol.predict(obs)[0], want)


def test_model_without_statistics_is_refused_unless_told(tiny_models):
    path = tiny_models["nostats"]
    with pytest.raises(ValueError, match=r"no VecNormalize statistics found .*--vecnormalize none"):
        load_controller(str(path), ENV_ID)
    assert load_controller(str(path), ENV_ID, vecnormalize="none").vecnormalize is None
    given = load_controller(str(path), ENV_ID, vecnormalize=tiny_models["vecnorm"])
    assert given.vecnormalize is not None


def test_a_train_run_without_vec_normalize_says_so_in_its_args(tiny_models, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(tiny_models["nostats"], run / "model.zip")
    (run / "args.json").write_text(json.dumps({"args": {"vec_normalize": False, "residual": "none"}}))
    assert load_controller(str(run), ENV_ID).vecnormalize is None
    (run / "args.json").write_text(json.dumps({"args": {"vec_normalize": True}}))
    with pytest.raises(ValueError, match="no VecNormalize statistics"):
        load_controller(str(run), ENV_ID)


def test_a_checkpoint_without_its_statistics_is_refused(tiny_models, tmp_path):
    """``load_checkpoint`` of a run trained under VecNormalize whose checkpoint lost its
    statistics: an error naming the missing file, not a policy on raw observations."""
    from agents.loading import load_checkpoint

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(tiny_models["nostats"], run / "checkpoints" / "rl_model_500_steps.zip")
    (run / "args.json").write_text(json.dumps({"args": {"vec_normalize": True, "residual": "none"}}))
    with pytest.raises(ValueError, match=r"rl_model_vecnormalize_500_steps.pkl is missing"):
        load_checkpoint(run, 500, ENV_ID)
    shutil.copy(tiny_models["vecnorm"], run / "checkpoints" / "rl_model_vecnormalize_500_steps.pkl")
    assert load_checkpoint(run, 500, ENV_ID).vecnormalize is not None
    (run / "checkpoints" / "rl_model_vecnormalize_500_steps.pkl").unlink()
    (run / "args.json").write_text(json.dumps({"args": {"vec_normalize": False, "residual": "none"}}))
    assert load_checkpoint(run, 500, ENV_ID).vecnormalize is None  # trained on raw observations


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_models_load_by_their_own_class(algo, tiny_models):
    from stable_baselines3 import SAC, TD3

    path = tiny_models[algo]
    assert sb3_algorithm(path) == ("stable_baselines3", algo.upper())
    pol = load_controller(str(path), ENV_ID, vecnormalize="none")
    assert isinstance(pol.model, {"sac": SAC, "td3": TD3}[algo])
    a, _ = pol.predict(_obs(1)[0])
    assert a.shape == (4,) and np.all(np.abs(a) <= 1)
    res = evaluate(pol, ENV_ID, [20_000_000])
    assert res["episodes"] == 1 and np.isfinite(res["mean_return"])


def test_a2c_is_told_from_ppo(tmp_path):
    from stable_baselines3 import A2C

    model = A2C(
        "MlpPolicy", gym.make(ENV_ID), n_steps=8, seed=0, device="cpu", policy_kwargs={"net_arch": [8]}
    )
    model.learn(16)
    model.save(tmp_path / "a2c.zip")
    assert sb3_algorithm(tmp_path / "a2c.zip") == ("stable_baselines3", "A2C")
    assert isinstance(load_controller(str(tmp_path / "a2c.zip"), ENV_ID, vecnormalize="none").model, A2C)


def test_bench_runs_sac_and_td3_zips(tiny_models, tmp_path, capsys):
    out = tmp_path / "bench"
    models = f"lqr,sac={tiny_models['sac']},td3={tiny_models['td3']}"
    argv = ["bench", "--env", ENV_ID, "--controllers", models,
            "--vecnormalize", "none", "--episodes", "1", "--scenarios", "none", "--no-plots",
            "--no-progress", "--no-jackknife-suite", "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0, capsys.readouterr().err
    agg = json.loads((out / "aggregate.json").read_text())
    assert {"lqr", "sac", "td3"} <= set(agg)
    assert "wrote" in capsys.readouterr().out
