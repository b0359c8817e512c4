"""train.py end to end (tiny run, resume), the SB3 adapter and the classical controllers."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from agents.controllers.pd import PDController
from agents.controllers.registry import make_controller
from agents.controllers.zero import ZeroController

ROOT = Path(__file__).resolve().parents[2]
LINEAR, NONLINEAR = trailer_env.V0_IDS
LINEAR_V1, NONLINEAR_V1 = trailer_env.V1_IDS
LINEAR_V2, NONLINEAR_V2 = trailer_env.ids(2)  # train.py's default is the nonlinear v2 id
TINY = [
    "--total-timesteps",
    "256",
    "--num-envs",
    "2",
    "--n-steps",
    "64",
    "--batch-size",
    "64",
    "--eval-episodes",
    "2",
]


def _train(*argv: str) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *argv], cwd=ROOT, capture_output=True, text=True, timeout=180
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return proc


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs")
    _train(*TINY, "--out-dir", str(out))
    (run,) = list(out.iterdir())
    return run


def test_run_directory_complete(run_dir):
    assert run_dir.name.startswith("trailer_env_TractorTrailerNonlinear-v2__ppo__1__")
    for name in ("model.zip", "vecnormalize.pkl", "args.json", "eval.json"):
        assert (run_dir / name).is_file(), name
    assert list((run_dir / "checkpoints").glob("rl_model_*_steps.zip"))
    assert list((run_dir / "tb").rglob("events.out.tfevents.*"))
    args = json.loads((run_dir / "args.json").read_text())
    assert args["args"]["total_timesteps"] == 256 and args["train_seeds"] == [1000, 1001]
    ev = json.loads((run_dir / "eval.json").read_text())
    assert ev["seeds"] == [10_000_000, 10_000_001] and ev["num_timesteps"] == 256
    # esc on the v1 and v2 ids, the probes on v2
    assert list(ev["controllers"]) == ["ppo", "zero", "pd", "lqr", "esc", "abs_only", "nobrake", "fullbrake"]
    assert args["args"]["residual"] == "esc"  # the v2 default: PPO's correction to esc
    for name in ("ppo", "zero", "pd"):
        r = ev["controllers"][name]
        keys = ("mean_return", "success_rate", "jackknife_rate", "lane_departure_rate", "collision_rate",
                "rollover_rate", "mean_cost")  # fmt: skip
        for key in keys:
            assert np.isfinite(r[key]), (name, key)
        assert len(r["costs"]) == len(r["scenarios"]) == 2
        assert 0.0 <= r["success_rate"] <= 1.0 and r["episodes"] == 2
    assert not list(run_dir.rglob("*.tmp"))


def test_resume_continues_step_count(run_dir):
    proc = _train("--resume", str(run_dir), "--total-timesteps", "512")
    assert "resumed" in proc.stdout and "num_timesteps=256" in proc.stdout
    steps = sorted(int(p.name.split("_")[2]) for p in (run_dir / "checkpoints").glob("rl_model_*_steps.zip"))
    assert steps[-1] == 512 and 256 in steps
    assert json.loads((run_dir / "eval.json").read_text())["num_timesteps"] == 512


@pytest.mark.parametrize("env_id", [LINEAR_V2, NONLINEAR_V2])
def test_saved_model_predicts_valid_actions(run_dir, env_id):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.controllers.ppo import NormalizedPolicy

    model = PPO.load(run_dir / "model.zip", device="cpu")
    vn = VecNormalize.load(str(run_dir / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make(env_id)]))
    vn.training = False
    policy = NormalizedPolicy(model, vn)
    env = gym.make(env_id)
    obs, _ = env.reset(seed=1_000_123)
    for _ in range(20):
        a, _ = policy.predict(obs, deterministic=True)
        assert a.shape == env.action_space.shape and env.action_space.contains(a)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break


def test_sb3_adapter_episode_info():
    from agents.training.sb3_vec import make_sb3_vec_env

    venv = make_sb3_vec_env(LINEAR, num_envs=3)
    venv.seed(1_000_000)
    obs = venv.reset()
    assert obs.shape == (3, venv.observation_space.shape[0]) and obs.dtype == np.float32
    finished = []
    for _ in range(301):
        obs, rew, dones, infos = venv.step(np.ones((3, 1), dtype=np.float32))
        assert rew.shape == (3,) and dones.shape == (3,) and len(infos) == 3
        finished += [i for d, i in zip(dones, infos, strict=True) if d]
    assert finished
    for info in finished:
        assert {"terminal_observation", "TimeLimit.truncated", "episode"} <= set(info)
        assert info["episode"]["l"] >= 1


@pytest.mark.parametrize("name", ["zero", "pd"])
def test_controller_shapes_and_range(name):
    env = gym.make(NONLINEAR)
    ctrl = make_controller(name, env.unwrapped.config)
    obs, _ = env.reset(seed=1_000_000)
    a, state = ctrl.predict(obs)
    assert a.shape == (1,) and a.dtype == np.float32 and state is None
    batch = np.stack([env.observation_space.sample() for _ in range(16)])
    a, _ = ctrl.predict(batch, deterministic=True)
    assert a.shape == (16, 1) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
    if name == "zero":
        assert np.all(a == 0.0)
    with pytest.raises(KeyError):
        make_controller("nope")


def test_zero_controller_zeros():
    a, _ = ZeroController().predict(np.ones((4, 12), dtype=np.float32))
    assert np.array_equal(a, np.zeros((4, 1), dtype=np.float32))


def test_pd_keeps_lane_linear_straight():
    env = gym.make(LINEAR)
    ctrl = PDController(env.unwrapped.config)
    for seed in (1_000_000, 1_000_001):
        obs, _ = env.reset(seed=seed, options={"speed": 10.0, "curvature": 0.0, "gust": None})
        for t in range(300):
            a, _ = ctrl.predict(obs)
            obs, _, term, trunc, info = env.step(a)
            assert not term, (seed, t, info["termination"])
            if trunc:
                break
        assert t == 299 and trunc
        assert abs(info["state"]["ey"]) < 0.5


def test_env_kwargs_parsed_and_checked():
    from agents.training import args as train

    assert train.training_env_kwargs("") == {}
    assert train.training_env_kwargs('{"speed_range": [16, 30], "mu_range": [0.2, 0.9]}') == {
        "speed_range": (16, 30),
        "mu_range": (0.2, 0.9),
    }
    for text, match in [
        ('{"speed_range": [40, 30]}', "speed_range"),
        ('{"bogus": 1}', "unknown setting"),
        ("[1, 2]", "JSON object"),
        ("{speed_range: 3}", "not valid JSON"),
    ]:
        with pytest.raises(ValueError, match=match):
            train.Args(env_kwargs=text).validate()
        with pytest.raises(SystemExit) as exc:
            train.parse_args(["--env-kwargs", text])
        assert exc.value.code == 2


def test_env_kwargs_are_checked_on_the_ids_own_settings():
    """A v2-only setting is valid for the v2 ids (the default) and an error naming it on v1."""
    from agents.training import args as train
    from agents.training.sweep_trials import parse_grid

    text = '{"trailer_offset": "lane", "lane_change_demand_max": 0.9}'
    assert train.training_env_kwargs(text, train.Args.env_id) == {
        "trailer_offset": "lane",
        "lane_change_demand_max": 0.9,
    }
    assert train.parse_args(["--env-kwargs", text]).env_kwargs == text
    one = '{"trailer_offset": "lane"}'  # a grid splits its values on commas
    assert parse_grid([f"env_kwargs={one}"]) == {"env_kwargs": [one]}
    v1 = "trailer_env/TractorTrailerNonlinear-v1"
    with pytest.raises(ValueError, match="trailer_offset"):
        train.training_env_kwargs(text, v1)
    with pytest.raises(ValueError, match="trailer_offset"):
        parse_grid([f"env_kwargs={one}"], v1)
    with pytest.raises(SystemExit) as exc:
        train.parse_args(["--env-id", v1, "--env-kwargs", text])
    assert exc.value.code == 2


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--env-kwargs", "{bad json"], r"--env-kwargs '\{bad json' is not valid JSON"),
        (
            ["--env-kwargs", '{"nope": 1}'],
            r"unknown setting\(s\) \['nope'\]; valid settings: \[.*'lane_limit'",
        ),
        (["--num-envs", "0"], r"--num-envs 0 is out of range: allowed \[1, 4096\]"),
        (["--resume", "no/such/run"], r"--resume 'no/such/run' is not a run directory \(no args.json"),
        (["--hyperparams-yaml", "missing.yml"], r"--hyperparams-yaml 'missing.yml': No such file"),
        (["--hyperparams-yaml", "bad.yml"], r"'bad.yml' is not valid YAML"),
        (["--hyperparams-yaml", "other.yml"], r"no section for 'trailer_env/TractorTrailerNonlinear-v2'"),
        (["--hyperparams-yaml", "badval.yml"], r"n_steps='many' is not a int"),
        (["--env-id", "CartPole-v1"], r"'CartPole-v1' is not a trailer-env id; choose one of trailer_env/Tr"),
        (["--total-timesteps", "-5"], r"--total-timesteps -5 is out of range: allowed \[1, "),
        (["--device", "gpu"], r"--device 'gpu' is not a torch device; use cpu, cuda, cuda:N or auto"),
        (["--learning-rate", "-0.001"], r"--learning-rate -0.001 is out of range: allowed \(0, 1\]"),
        (["--learning-rate", "nan"], r"--learning-rate nan is out of range"),
        (["--batch-size", "1000"], r"--batch-size 1000 does not divide .* = 16384 .*e.g. --batch-size 1024"),
        (["--batch-size", "1"], r"--batch-size 1 is out of range: allowed \[2, "),
        (["--n-steps", "0"], r"--n-steps 0 is out of range"),
        (["--gamma", "1.5"], r"--gamma 1.5 is out of range: allowed \(0, 1\]"),
        (["--gae-lambda", "-1"], r"--gae-lambda -1.0 is out of range"),
        (["--clip-range", "0"], r"--clip-range 0.0 is out of range"),
        (["--ent-coef", "-1"], r"--ent-coef -1.0 is out of range"),
        (["--residual-scale", "0"], r"--residual-scale 0.0 is out of range"),
        (["--n-epochs", "0"], r"--n-epochs 0 is out of range"),
        (["--eval-episodes", "0"], r"--eval-episodes 0 is out of range"),
        (["--checkpoint-freq", "0"], r"--checkpoint-freq 0 is out of range"),
        (["--seed", "-1"], r"--seed -1 is out of range: allowed \[0, 4294966\]"),
        (["--net-arch", "64,,x"], r"--net-arch '64,,x': expected comma-separated layer sizes"),
        (["--residual", "pid"], r"--residual 'pid'; choose one of none, lqr"),
        (["--exp-name", "a/b"], r"--exp-name 'a/b' must be a non-empty name without path separators"),
        (["--seed", "x"], r"argument --seed: invalid int value: 'x'"),
        (["--vec-normalize", "maybe"], r"argument --vec-normalize: expected a boolean, got 'maybe'"),
        (["--nope"], r"unrecognized arguments: --nope"),
    ],
)
def test_bad_training_arguments_exit_2_one_line(argv, match, tmp_path, monkeypatch, capsys):
    """trailer-env train: one line on stderr naming the value and what is allowed, exit 2, no run."""
    from agents import cli
    from agents.training import args as train_args
    from agents.training import run as train_run

    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.yml").write_text("a: [\n")
    (tmp_path / "other.yml").write_text("trailer_env/TractorTrailer-v0:\n  n_steps: 64\n")
    (tmp_path / "badval.yml").write_text(f"{train_args.Args.env_id}:\n  n_steps: many\n")
    monkeypatch.setattr(train_run, "train", lambda args: pytest.fail("train() ran"))
    assert cli.main(["train", *argv]) == 2
    err = capsys.readouterr().err
    (line,) = err.strip().splitlines()
    assert line.startswith("trailer-env train: error: ") and "Traceback" not in err
    assert __import__("re").search(match, line), line
    assert not (tmp_path / "runs").exists()


def test_cuda_without_a_gpu_is_an_error(monkeypatch):
    import torch

    from agents.training import args as train

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ValueError, match=r"--device 'cuda': no CUDA GPU available .*; use cpu"):
        train.Args(device="cuda").validate()
    train.Args(device="cpu").validate()
    train.Args(device="auto").validate()


def test_train_validates_its_args():
    from agents.training import run
    from agents.training.args import Args

    with pytest.raises(ValueError, match="--num-envs 0"):
        run.train(Args(num_envs=0))


def test_train_py_bad_argument_exit_2_one_line():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "--total-timesteps", "-5"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "train.py: error: --total-timesteps -5 is out of range: allowed [1, 1000000000000] "
        "(see train.py --help)"
    ]


@pytest.mark.filterwarnings("ignore::tqdm.TqdmExperimentalWarning")  # SB3's rich progress bar
def test_env_kwargs_reach_the_training_envs(tmp_path, monkeypatch):
    """train() builds its training envs with the settings; eval.json uses the env's defaults."""
    from agents.training import run, sb3_vec
    from agents.training.args import parse_args

    made = []
    real = sb3_vec.make_sb3_vec_env

    def spy(env_id, num_envs=8, **kw):
        venv = real(env_id, num_envs=num_envs, **kw)
        made.append((kw, venv))
        return venv

    monkeypatch.setattr(sb3_vec, "make_sb3_vec_env", spy)
    ev = run.train(
        parse_args(
            [
                *TINY,
                "--out-dir",
                str(tmp_path),
                "--env-kwargs",
                '{"speed_range": [11, 12]}',
                "--residual",
                "none",
            ]
        )
    )
    ((kw, venv),) = made
    assert kw == {"speed_range": (11, 12), "trailer_offset_weight": 0.0, "info_keys": ()}
    assert venv.venv.unwrapped.config.speed_range == (11, 12)
    (run,) = list(tmp_path.iterdir())
    assert json.loads(json.loads((run / "args.json").read_text())["args"]["env_kwargs"]) == {
        "speed_range": [11, 12]
    }
    # evaluation on the default distribution: speeds outside the training range occur
    env = gym.make(NONLINEAR_V1)
    speeds = [env.reset(seed=s)[1]["episode_draw"]["speed"] for s in ev["seeds"]]
    assert ev["controllers"]["ppo"]["seeds"] == ev["seeds"] and max(speeds) > 12.0


def test_trailer_offset_shaping_changes_only_the_learner_reward():
    from agents.training.sb3_vec import make_sb3_vec_env
    from trailer_env.envs import kernels as task

    out = {}
    for w in (0.0, 0.7):
        venv = make_sb3_vec_env(NONLINEAR, num_envs=3, trailer_offset_weight=w)
        native = venv.venv.unwrapped
        venv.seed(5)
        venv.reset()
        rewards, env_rewards, offsets, eps = [], [], [], []
        for k in range(120):
            venv.step_async(np.full((3, 1), 0.3 * np.sin(0.1 * k), np.float32))
            _, r, dones, infos = venv.step_wait()
            rewards.append(r)
            env_rewards.append(native.core.res[:, task.R.REWARD].copy())  # the env's own reward
            offsets.append(native.core.res[:, task.R.TRAILER_OFFSET].copy())
            eps += [i["episode"]["r"] for i in infos if "episode" in i]
        out[w] = (np.array(rewards), np.array(env_rewards), np.array(offsets), eps)
    r0, e0, t0, eps0 = out[0.0]
    r1, e1, t1, eps1 = out[0.7]
    np.testing.assert_array_equal(e0, e1)  # same episodes: shaping does not touch the env
    np.testing.assert_allclose(r0, e0.astype(np.float32))
    expected = e1 - 0.7 * np.minimum((t1 / 1.8) ** 2, 1.0)
    np.testing.assert_allclose(r1, expected.astype(np.float32), rtol=1e-6, atol=1e-6)
    assert np.any(np.abs(r1 - r0) > 1e-3)
    assert eps0 == eps1 and len(eps0) > 0  # episode statistics are the env's return
    with pytest.raises(ValueError, match="trailer_offset_weight"):
        make_sb3_vec_env(NONLINEAR, num_envs=1, trailer_offset_weight=-1.0)


def test_same_seed_same_model_in_another_process(tmp_path):
    """Two train.py processes with the same arguments give the same weights, VecNormalize
    statistics and eval returns, bit for bit (benchmarks/rebuild_check.py); another seed not."""
    args = ["--total-timesteps", "512", "--num-envs", "2", "--n-steps", "128", "--batch-size", "64",
            "--eval-episodes", "1"]  # fmt: skip
    runs = []
    for name, seed in (("a", "5"), ("b", "5"), ("c", "6")):
        _train(*args, "--seed", seed, "--out-dir", str(tmp_path / name))
        (run,) = list((tmp_path / name).iterdir())
        runs.append(run)
    check = [sys.executable, str(ROOT / "benchmarks" / "rebuild_check.py")]
    same = subprocess.run([*check, str(runs[0]), "--against", str(runs[1])], capture_output=True, text=True)
    assert same.returncode == 0 and same.stdout.count("identical") == 3, same.stdout + same.stderr
    other = subprocess.run([*check, str(runs[0]), "--against", str(runs[2])], capture_output=True, text=True)
    assert other.returncode == 1 and "max abs difference" in other.stdout, other.stdout + other.stderr


def test_update_threads_for_the_updates_one_thread_for_the_rollouts():
    """UpdateThreads: torch runs the PPO updates on --update-threads threads, the rollouts
    (env steps and the policy's forward passes) and everything after training on one."""
    import torch

    from agents.training.args import Args
    from agents.training.callbacks import UpdateThreads
    from agents.training.run import make_model
    from agents.training.sb3_vec import make_sb3_vec_env

    args = Args(num_envs=4, n_steps=32, batch_size=64, n_epochs=1, update_threads=3)
    venv = make_sb3_vec_env(args.env_id, num_envs=args.num_envs)
    model = make_model(args, venv, device="cpu")
    seen: dict[str, set[int]] = {"update": set(), "rollout": set()}
    update, step_wait = model.train, venv.step_wait

    def train():
        seen["update"].add(torch.get_num_threads())
        update()

    def stepped():
        seen["rollout"].add(torch.get_num_threads())
        return step_wait()

    model.train, venv.step_wait = train, stepped
    torch.set_num_threads(2)
    model.learn(3 * 4 * 32, callback=UpdateThreads(args.update_threads))
    assert seen == {"update": {3}, "rollout": {1}}
    assert torch.get_num_threads() == 1
    with pytest.raises(ValueError, match=r"--update-threads 0 is out of range: allowed \[1, 1024\]"):
        Args(update_threads=0).validate()


def test_rl_zoo_policy_kwargs_read_as_data(tmp_path, capsys):
    """RL-Zoo's policy_kwargs string is parsed, never run: literals, dict(...) and nn.<name>."""
    from agents.training.args import parse_args
    from agents.training.zoo import parse_policy_kwargs

    text = (
        "dict(log_std_init=-2, ortho_init=False, activation_fn=nn.ReLU, net_arch=dict(pi=[256, 256], vf=[8]))"
    )
    assert parse_policy_kwargs(text) == {
        "log_std_init": -2,
        "ortho_init": False,
        "activation_fn": "nn.ReLU",
        "net_arch": {"pi": [256, 256], "vf": [8]},
    }
    assert parse_policy_kwargs("{'net_arch': (32, 32)}") == {"net_arch": [32, 32]}
    for bad, match in [
        ("__import__('os').system('echo run')", "is not supported"),
        ("dict(net_arch=[64] * 2)", r"'\[64\] \* 2' is not supported"),
        ("dict(f=open('x'))", r"\"open\('x'\)\" is not supported"),
        ("[64, 64]", "is not a dict"),
        ("dict(", "not an expression"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_policy_kwargs(bad)
    path = tmp_path / "zoo.yml"
    kwargs = "dict(net_arch=[32, 16], activation_fn=nn.Tanh)"
    path.write_text(f'{NONLINEAR_V2}:\n  n_steps: 128\n  policy_kwargs: "{kwargs}"\n')
    args = parse_args(["--hyperparams-yaml", str(path)])
    assert (args.n_steps, args.net_arch) == (128, "32,16")
    assert "ignoring policy_kwargs keys ['activation_fn']" in capsys.readouterr().err


def test_task_version_sets_the_defaults_below_the_flags():
    from agents.training import args as train_args

    a = train_args.parse_args([])
    assert (a.env_id, a.residual, a.total_timesteps) == (
        "trailer_env/TractorTrailerNonlinear-v2",
        "esc",
        3_000_000,
    )
    v1 = "trailer_env/TractorTrailerNonlinear-v1"
    a = train_args.parse_args(["--env-id", v1])
    assert (a.residual, a.total_timesteps) == ("none", 16_000_000)
    a = train_args.parse_args(["--env-id", v1, "--residual", "lqr", "--total-timesteps", "5"])
    assert (a.residual, a.total_timesteps) == ("lqr", 5)
    assert train_args.defaults_for(v1)["residual"] == "none"
    # v3: the correction is to esc_lamp's action, held to 0.02 rad of steering
    v3 = "trailer_env/TractorTrailerNonlinear-v3"
    a = train_args.parse_args(["--env-id", v3])
    assert (a.residual, a.residual_scale, a.residual_brake_scale) == ("esc_lamp", 0.13333, 0.2)
    assert train_args.parse_args(["--env-id", v3, "--residual", "esc"]).residual == "esc"


@pytest.mark.parametrize(
    "argv, match",
    [(["--cost-limit", "-0.5"], "cost limit is >= 0"),
     (["--cost-limit", "3", "--env-id", "trailer_env/TractorTrailer-v0"], "no safety cost"),
     (["--lagrange-lr", "0"], "lagrange-lr")],
)  # fmt: skip
def test_bad_cost_limit_exit_2(argv, match, capsys):
    from agents.training import args as train_args

    with pytest.raises(SystemExit) as exc:
        train_args.parse_args(argv)
    assert exc.value.code == 2
    assert re.search(match, capsys.readouterr().err)


def test_adapter_passes_the_cost_on_every_step():
    from agents.training.sb3_vec import make_sb3_vec_env

    venv = make_sb3_vec_env("trailer_env/TractorTrailerNonlinear-v2", num_envs=3, info_keys=("cost",))
    venv.seed(5)
    venv.reset()
    native = make_sb3_vec_env("trailer_env/TractorTrailerNonlinear-v2", num_envs=3).venv
    native.reset(seed=[5, 6, 7])
    for _ in range(5):
        a = np.zeros((3, 7), np.float32)
        _, _, _, infos = venv.step(a)
        _, _, _, _, info = native.step(a)
        assert [d["cost"] for d in infos] == list(np.asarray(info["cost"], float))


def test_rebuild_check_names_the_shipped_model_a_run_stands_for(tmp_path):
    """benchmarks/rebuild_check.py without --shipped: the model from the run's args.json (id
    version, model, seed, cost limit); a run that stands for none, or has no args.json, is an
    error that says to pass --shipped."""
    from bench_scripts import load_script

    mod = load_script("rebuild_check")
    nl2, nl3, lin3 = (
        "trailer_env/TractorTrailerNonlinear-v2",
        "trailer_env/TractorTrailerNonlinear-v3",
        "trailer_env/TractorTrailer-v3",
    )
    assert mod.shipped_name({"env_id": nl2, "seed": 1}) == "ppo"
    assert mod.shipped_name({"env_id": nl3, "seed": 3, "cost_limit": -1.0}) == "ppo_seed3"
    assert mod.shipped_name({"env_id": nl3, "seed": 1, "cost_limit": 2.0}) == "ppo_lagrangian"
    assert mod.shipped_name({"env_id": lin3, "seed": 1}) == "ppo_linear"
    assert mod.shipped_name({"env_id": nl3, "seed": 7}) is None
    run = tmp_path / "run"
    run.mkdir()
    with pytest.raises(SystemExit):
        mod.main([str(run)])
    (run / "args.json").write_text(json.dumps({"args": {"env_id": nl3, "seed": 7}}))
    with pytest.raises(SystemExit):
        mod.main([str(run)])
