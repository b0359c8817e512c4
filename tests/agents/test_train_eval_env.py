"""Training's evaluation (``eval.json``) runs on the training envs' observation and action
settings, and a setting it cannot honour fails before any training (issue 32)."""

from __future__ import annotations

import json

import pytest

import trailer_env
from agents.training import run
from agents.training.args import Args, parse_args
from agents.training.eval_env import check_training_setup, evaluation_env_kwargs

V1 = trailer_env.ids(1, "nonlinear")[0]
TINY = ["--total-timesteps", "64", "--num-envs", "2", "--n-steps", "32", "--batch-size", "64",
        "--n-epochs", "1", "--eval-episodes", "1", "--net-arch", "8"]  # fmt: skip


def test_evaluation_takes_over_the_interface_settings_only():
    kw = {"actuation": "steer", "speed_range": (11.0, 12.0), "observe_brakes": True}
    got = evaluation_env_kwargs(V1, kw)
    assert "actuation" in got and "speed_range" not in got  # the benchmark's speeds, the policy's channels
    assert evaluation_env_kwargs(V1, {"speed_range": (11.0, 12.0)}) == {}


def test_steering_only_training_runs_to_its_evaluation(tmp_path):
    """It trained the whole budget, then crashed in the evaluation (reshape of 1 action into 4)."""
    ev = run.train(parse_args([*TINY, "--env-id", V1, "--env-kwargs", '{"actuation": "steer"}',
                               "--out-dir", str(tmp_path)]))  # fmt: skip
    assert ev["env_kwargs"] == {"actuation": "steer"}
    assert "ppo" in ev["controllers"] and "lqr" in ev["controllers"]
    assert "esc" not in ev["controllers"]  # it would be the LQR again without brake channels
    (run_dir,) = tmp_path.iterdir()
    assert json.loads((run_dir / "eval.json").read_text())["controllers"]["ppo"]["episodes"] == 1


@pytest.mark.parametrize(
    "env_id, env_kwargs, match",
    [
        (V1, '{"actuation": "steer"}', r"--residual 'esc': .*needs brake channels.*actuation='steer'"),
        (trailer_env.ids(0, "linear")[0], "", r"--residual 'esc': .*TractorTrailer-v0 has steering only"),
    ],
)
def test_esc_base_without_brakes_fails_before_training(env_id, env_kwargs, match):
    with pytest.raises(ValueError, match=match):
        Args(env_id=env_id, env_kwargs=env_kwargs, residual="esc").validate()
    check_training_setup(Args(env_id=env_id, residual="lqr"), {})  # the LQR base applies
