"""The registered ids under the real third-party clients, used the way their READMEs use them.

Stable-baselines3 (PPO and SAC straight on ``gym.make(id)``, SB3's ``Monitor`` and
``make_vec_env``), Gymnasium's standard wrapper chain (``RecordEpisodeStatistics``,
``NormalizeObservation``, ``ClipAction``, ``NormalizeReward``, and the vector
``RecordEpisodeStatistics`` over the native vector env and over ``SyncVectorEnv``) and the RL
Zoo's ``rl_zoo3.train`` command (skipped when rl_zoo3 is not installed), skrl's PPO with its
default configuration and Tianshou's high-level PPO (both in the ``dev`` extra: never skipped).  All of them
reserve ``info["episode"]`` for their episode statistics ``{"r", "l", "t"}``; the env's own
per-episode draw is ``info["episode_draw"]``.

Budgets are tiny: these check that the clients run end to end, not that they learn.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import trailer_env

IDS = trailer_env.ENV_IDS
RESERVED = "episode"  #: the info key Gymnasium and SB3 fill with {"r", "l", "t"}


def _rollout_to_end(env: gym.Env, seed: int, action: float = 0.0, max_steps: int = 400):
    obs, info = env.reset(seed=seed)
    rewards = []
    for _ in range(max_steps):
        obs, r, term, trunc, info = env.step(np.full(env.action_space.shape, action, np.float32))
        rewards.append(float(r))
        if term or trunc:
            return rewards, info
    raise AssertionError(f"no episode end within {max_steps} steps")


# ------------------------------------------------------------------------------ the env itself
@pytest.mark.parametrize("env_id", IDS)
def test_env_leaves_the_reserved_episode_key_free(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=0)
    assert RESERVED not in info
    load_key = "payload_cg" if trailer_env.tasks.drives_yawroll(env_id) else "trailer_e"
    assert {"speed", "mu", load_key} <= set(info["episode_draw"])
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert RESERVED not in info and "episode_draw" in info


# ------------------------------------------------------------------------------ stable-baselines3
@pytest.mark.parametrize("env_id", IDS)
def test_sb3_ppo_on_gym_make(env_id):
    from stable_baselines3 import PPO

    env = gym.make(env_id)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(128)  # two rollouts: the first one ends in a buffer of infos SB3 reads
    assert model.num_timesteps == 128


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_ppo_under_monitor_logs_episode_stats(env_id):
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make(env_id))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    # Monitor's own bookkeeping and the learner's ep_info_buffer (behind ep_rew_mean) agree
    _, info = _rollout_to_end(env, seed=3, action=1.0)
    ep = info[RESERVED]
    assert set(ep) == {"r", "l", "t"}
    assert ep["l"] == env.get_episode_lengths()[-1]
    assert ep["r"] == pytest.approx(env.get_episode_rewards()[-1])
    assert "episode_draw" in info
    for ep_info in model.ep_info_buffer:
        assert set(ep_info) == {"r", "l", "t"}


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_ppo_ep_rew_mean_from_monitor(env_id):
    """The untrained policy ends episodes (lane departure, jackknife) well within this budget."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.utils import safe_mean

    env = Monitor(gym.make(env_id))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(64 * 6)
    assert len(env.get_episode_rewards()) >= 1
    assert len(model.ep_info_buffer) == len(env.get_episode_rewards())
    assert [e["r"] for e in model.ep_info_buffer] == pytest.approx(env.get_episode_rewards())
    assert np.isfinite(safe_mean([e["r"] for e in model.ep_info_buffer]))  # what ep_rew_mean logs


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_sac_on_gym_make(env_id):
    from stable_baselines3 import SAC

    env = gym.make(env_id)
    model = SAC(
        "MlpPolicy",
        env,
        learning_starts=50,
        batch_size=32,
        buffer_size=1000,
        train_freq=8,
        gradient_steps=1,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.learn(300)
    assert model.num_timesteps >= 300  # rounded up to whole train_freq chunks
    assert model._n_updates > 0  # past learning_starts: the replay buffer of infos was used


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_make_vec_env(env_id):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(env_id, n_envs=2, seed=0)  # DummyVecEnv of Monitor(gym.make(id))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(2 * 64 * 2)
    assert model.num_timesteps == 256
    venv.reset()
    done_infos = []
    for _ in range(400):
        _, _, dones, infos = venv.step(np.ones((2, *venv.action_space.shape), np.float32))
        done_infos += [i for d, i in zip(dones, infos, strict=True) if d]
        if len(done_infos) >= 2:
            break
    assert done_infos
    for info in done_infos:
        assert set(info[RESERVED]) == {"r", "l", "t"} and "terminal_observation" in info
        assert "episode_draw" in info


# ------------------------------------------------------------------------------ gymnasium wrappers
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_record_episode_statistics(env_id):
    env = gym.wrappers.RecordEpisodeStatistics(gym.make(env_id))
    rewards, info = _rollout_to_end(env, seed=1, action=1.0)
    ep = info[RESERVED]
    assert set(ep) == {"r", "l", "t"}
    assert int(ep["l"]) == len(rewards)
    assert float(ep["r"]) == pytest.approx(sum(rewards), rel=1e-6, abs=1e-6)
    assert env.length_queue[-1] == len(rewards)
    assert "episode_draw" in info  # the env's own draw still there


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_standard_wrapper_chain(env_id):
    base = gym.make(env_id)
    env = gym.wrappers.RecordEpisodeStatistics(base)
    env = gym.wrappers.NormalizeObservation(env)
    env = gym.wrappers.ClipAction(env)
    env = gym.wrappers.NormalizeReward(env)
    obs, info = env.reset(seed=2)
    assert np.all(np.isfinite(obs))
    normed, n = [], 0
    rng = np.random.default_rng(0)
    while True:
        # out-of-range actions: ClipAction must bring them into [-1, 1] for the env's check
        obs, r, term, trunc, info = env.step(
            rng.uniform(-3.0, 3.0, size=env.action_space.shape).astype(np.float32)
        )
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        normed.append(float(r))
        n += 1
        if term or trunc:
            break
        assert n < 400
    ep = info[RESERVED]
    assert set(ep) == {"r", "l", "t"} and int(ep["l"]) == n
    # RecordEpisodeStatistics sits under NormalizeReward, so it sums the env's raw rewards
    raw = _raw_rewards_replay(env_id, seed=2, n=n, rng=np.random.default_rng(0))
    assert float(ep["r"]) == pytest.approx(sum(raw), rel=1e-6, abs=1e-6)
    assert not np.allclose(normed, raw)  # NormalizeReward did scale what the learner sees


def _raw_rewards_replay(env_id: str, seed: int, n: int, rng: np.random.Generator) -> list[float]:
    env = gym.make(env_id)
    env.reset(seed=seed)
    out = []
    for _ in range(n):
        a = np.clip(rng.uniform(-3.0, 3.0, size=env.action_space.shape).astype(np.float32), -1.0, 1.0)
        out.append(float(env.step(a)[1]))
    return out


@pytest.mark.parametrize("mode", ["vector_entry_point", "sync"])
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_vector_record_episode_statistics(env_id, mode):
    """Gymnasium's vector ``RecordEpisodeStatistics`` over the native vector env (same-step
    autoreset) and over Gymnasium's ``SyncVectorEnv`` of the single env (next-step autoreset:
    the reset step after an episode end counts towards no episode)."""
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    n = 3
    venv = RecordEpisodeStatistics(gym.make_vec(env_id, num_envs=n, vectorization_mode=mode))
    ref = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode)
    next_step = mode == "sync"
    assert venv.metadata["autoreset_mode"] == (
        gym.vector.AutoresetMode.NEXT_STEP if next_step else gym.vector.AutoresetMode.SAME_STEP
    )
    venv.reset(seed=10)
    ref.reset(seed=10)
    ret, length, seen = np.zeros(n), np.zeros(n, int), 0
    prev_done = np.zeros(n, bool)
    a = np.ones(venv.action_space.shape, np.float32)
    for _ in range(400):
        _, r, term, trunc, info = venv.step(a)
        _, r_ref, *_ = ref.step(a)
        np.testing.assert_array_equal(r, r_ref)  # the wrapper passes rewards through
        live = ~prev_done if next_step else np.ones(n, bool)
        ret[live] += r[live]
        length[live] += 1
        done = term | trunc
        if done.any():
            ep = info[RESERVED]
            np.testing.assert_array_equal(info["_" + RESERVED], done)
            np.testing.assert_allclose(ep["r"][done], ret[done], rtol=1e-6, atol=1e-6)
            np.testing.assert_array_equal(ep["l"][done], length[done])
            ret[done], length[done], seen = 0.0, 0, seen + int(done.sum())
        else:
            assert RESERVED not in info
        prev_done = done
        if seen >= n:
            break
    assert seen >= n
    assert len(venv.return_queue) == seen


# ------------------------------------------------------------------------------ RL Zoo
HAS_ZOO = importlib.util.find_spec("rl_zoo3") is not None


@pytest.mark.skipif(not HAS_ZOO, reason="rl_zoo3 not installed (pip install -e '.[dev]')")
@pytest.mark.parametrize("env_id", IDS)
def test_rl_zoo_train(env_id, tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        env_id,
        "--gym-packages",
        "trailer_env",
        "-n",
        "2048",
        "--eval-freq",
        "-1",
        "--log-folder",
        str(tmp_path / "logs"),
        "--seed",
        "0",
        "--device",
        "cpu",
        "-params",
        "n_steps:256",
        "batch_size:64",
        "n_epochs:1",
    ]
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    res = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    # the zoo names runs after the id with "/" replaced: logs/ppo/trailer_env-<name>_1/trailer_env-<name>.zip
    name = env_id.replace("/", "-")
    models = sorted((tmp_path / "logs" / "ppo").glob(f"{name}_*/{name}.zip"))
    assert len(models) == 1, sorted(str(p) for p in tmp_path.rglob("*"))
    from stable_baselines3 import PPO

    model = PPO.load(models[0], device="cpu")
    assert model.n_steps == 256 and model.batch_size == 64
    monitor = sorted((tmp_path / "logs" / "ppo").glob(f"{name}_*/0.monitor.csv"))
    assert monitor and len(monitor[0].read_text().splitlines()) >= 3  # header, columns, >= 1 episode


# ------------------------------------------------------------------------------ TorchRL
@pytest.mark.parametrize("env_id", [trailer_env.ids(v, "nonlinear")[0] for v in trailer_env.tasks.versions()])
def test_torchrl_gym_env(env_id):
    """TorchRL's ``GymEnv(id)`` as its docs show it: it probes ``gym.make`` with ``frameskip``
    and falls back on the ``TypeError`` of an unknown keyword; its spec check and a rollout."""
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv(env_id)
    check_env_specs(env)
    td = env.rollout(12)
    assert td["next", "reward"].shape[-1] == 1 and td.shape[0] >= 1
    env.close()


def test_torchrl_parallel_env():
    """``ParallelEnv`` of ``GymEnv`` (worker processes build the env from the string id)."""
    from torchrl.envs import ParallelEnv

    penv = ParallelEnv(2, _torchrl_env)
    try:
        td = penv.rollout(8)
        assert tuple(td.shape) == (2, 8)
    finally:
        penv.close()


def _torchrl_env():
    from torchrl.envs import GymEnv

    return GymEnv(trailer_env.ids(2, "nonlinear")[0])


def test_spawned_workers_build_the_env_from_the_prefixed_id():
    """From a script that never imports trailer_env (python -c, a notebook, an import inside a
    function), SB3's SubprocVecEnv under spawn builds the env from ``trailer_env:<id>``: Gymnasium
    imports the module before the look-up, in every worker (README, "Quick start")."""
    code = textwrap.dedent(
        """
        def main():
            from stable_baselines3.common.env_util import make_vec_env
            from stable_baselines3.common.vec_env import SubprocVecEnv
            env = make_vec_env("trailer_env:trailer_env/TractorTrailerNonlinear-v2", n_envs=2,
                               vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "spawn"})
            print(env.reset().shape)
            env.close()
        main()
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "(2, 31)"


# ------------------------------------------------------------------------------ skrl
V1 = trailer_env.ids(1, "nonlinear")[0]


def test_skrl_ppo_default_config(tmp_path):
    """skrl's PPO (``PPO_CFG`` defaults but a short rollout, and its logs and checkpoints under
    ``tmp_path``, not the working directory's ``runs/``) with a Gaussian policy, as its docs
    write one: unclipped Gaussian samples leave [-1, 1]; the env clips them and says so."""
    import torch
    from skrl.agents.torch.base import ExperimentCfg
    from skrl.agents.torch.ppo import PPO, PPO_CFG
    from skrl.envs.wrappers.torch import wrap_env
    from skrl.memories.torch import RandomMemory
    from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
    from skrl.trainers.torch import SequentialTrainer

    class Policy(GaussianMixin, Model):
        def __init__(self, observation_space, action_space, device):
            Model.__init__(
                self, observation_space=observation_space, action_space=action_space, device=device
            )
            GaussianMixin.__init__(self)
            self.net = torch.nn.Sequential(torch.nn.Linear(self.num_observations, 32), torch.nn.Tanh(),
                                           torch.nn.Linear(32, self.num_actions))  # fmt: skip
            self.log_std = torch.nn.Parameter(torch.zeros(self.num_actions))

        def compute(self, inputs, role=""):
            return self.net(inputs["observations"]), {"log_std": self.log_std}

    class Value(DeterministicMixin, Model):
        def __init__(self, observation_space, action_space, device):
            Model.__init__(
                self, observation_space=observation_space, action_space=action_space, device=device
            )
            DeterministicMixin.__init__(self)
            self.net = torch.nn.Sequential(torch.nn.Linear(self.num_observations, 32), torch.nn.Tanh(),
                                           torch.nn.Linear(32, 1))  # fmt: skip

        def compute(self, inputs, role=""):
            return self.net(inputs["observations"]), {}

    torch.manual_seed(0)
    env = wrap_env(gym.make(V1))
    memory = RandomMemory(memory_size=64, num_envs=env.num_envs, device=env.device)
    models = {
        "policy": Policy(env.observation_space, env.action_space, env.device),
        "value": Value(env.observation_space, env.action_space, env.device),
    }
    agent = PPO(models=models, memory=memory, observation_space=env.observation_space,
                action_space=env.action_space, device=env.device,
                cfg=PPO_CFG(rollouts=64, experiment=ExperimentCfg(directory=str(tmp_path))))  # fmt: skip
    # the test closes the env itself: skrl's close at interpreter exit would log to pytest's
    # closed capture stream ("--- Logging error ---")
    trainer = SequentialTrainer(env=env, agents=agent, cfg={"timesteps": 300, "headless": True,
                                                            "disable_progressbar": True,
                                                            "close_environment_at_exit": False})  # fmt: skip
    with pytest.warns(RuntimeWarning, match="clip"):  # Gaussian samples outside [-1, 1]
        trainer.train()
    obs, _ = env.reset()
    with torch.no_grad():
        actions, _ = agent.policy.act({"observations": obs}, role="policy")
    assert actions.shape == (1, 4) and torch.isfinite(actions).all()
    assert any(tmp_path.iterdir())  # its experiment directory
    env.close()


# ------------------------------------------------------------------------------ Tianshou
def test_tianshou_high_level_ppo_one_epoch(tmp_path):
    """Tianshou's high-level API (``PPOExperimentBuilder`` on ``EnvFactoryRegistered``), one short epoch."""
    from tianshou.highlevel.config import OnPolicyTrainingConfig
    from tianshou.highlevel.env import EnvFactoryRegistered, VectorEnvType
    from tianshou.highlevel.experiment import ExperimentConfig, PPOExperimentBuilder

    experiment = PPOExperimentBuilder(
        EnvFactoryRegistered(task=V1, venv_type=VectorEnvType.DUMMY),
        ExperimentConfig(
            seed=0, device="cpu", watch=False, persistence_enabled=False, persistence_base_dir=str(tmp_path)
        ),  # fmt: skip
        OnPolicyTrainingConfig(
            max_epochs=1,
            epoch_num_steps=256,
            num_training_envs=2,
            num_test_envs=1,
            test_step_num_episodes=1,
            buffer_size=256,
            collection_step_num_env_steps=128,
            batch_size=64,
            update_step_num_repetitions=1,
        ),  # fmt: skip
    ).build()
    result = experiment.run()
    stats = result.trainer_result
    assert stats is not None and stats.update_step > 0 and stats.train_step >= 256
    assert stats.best_reward is not None and np.isfinite(stats.best_reward)
