"""One whole PPO training run: :func:`train` (``train.py``, ``trailer-env train``, each sweep trial).

Training runs on the native batched env through :class:`agents.training.sb3_vec.SB3VecEnvAdapter`
(sub-env ``i`` seeded ``seed * 1000 + i``), with ``VecNormalize`` on observations and rewards.
The run directory ``<out_dir>/<env>__<exp_name>__<seed>__<unix time>/`` holds ``model.zip``,
``vecnormalize.pkl``, ``args.json``, TensorBoard logs (``tb/``), periodic ``checkpoints/``
(:mod:`agents.training.callbacks`) and ``eval.json``: PPO (deterministic) and the classical
controllers the registry evaluates on the id's task version
(:func:`agents.controllers.registry.evaluated_in_training`) on the held-out seeds
``10_000_000 + k``, ``k < eval_episodes`` (:func:`agents.benchmark.evaluation.evaluate`).

``--resume`` continues from the newest checkpoint with ``reset_num_timesteps=False``.  Ctrl-C
saves a checkpoint (the weights of the last update, with their step count) before exiting.  On
resume the env episodes restart (fresh resets with the training seeds); the step count does not.
"""

from __future__ import annotations

import dataclasses
import json
import random
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.vec_env import VecNormalize

from agents.benchmark.evaluation import eval_seeds, evaluate, unwrapped
from agents.controllers.base import Policy
from agents.controllers.mirror import MirrorAveraged, mirror_averaged
from agents.controllers.ppo import NormalizedPolicy
from agents.controllers.registry import evaluated_in_training, make_base, make_controller
from agents.controllers.residual import ResidualPolicy
from agents.training import sb3_vec
from agents.training.args import Args, parse_net_arch, training_env_kwargs
from agents.training.callbacks import (
    RolloutCheckpoint,
    UpdateThreads,
    latest_checkpoint,
    save_checkpoint,
    save_model_atomic,
)
from agents.training.eval_env import evaluation_env_kwargs
from agents.training.lagrangian import HISTORY_FILE, LagrangeUpdate, LagrangianVecEnv
from trailer_env._io import atomic_write
from trailer_env.envs.contracts import obs_layout

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv

    from trailer_env.envs.env import TractorTrailerVectorEnv

__all__ = ["seed_everything", "print_summary", "make_model", "train"]


def seed_everything(seed: int) -> None:
    """Seed ``random``, numpy and torch; one torch thread."""
    import torch

    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    torch.set_num_threads(1)


def print_summary(evals: dict[str, Any]) -> None:
    """The ``eval.json`` results as a table on stdout."""
    cols: tuple[str, ...] = (
        "mean_return",
        "success_rate",
        "jackknife_rate",
        "lane_departure_rate",
        "spin_out_rate",
    )
    if all("decel_delivered" in r for r in evals["controllers"].values()):  # v2
        cols = ("mean_return", "success_rate", "jackknife_rate", "lane_departure_rate", "collision_rate",
                "rollover_rate", "decel_delivered", "mean_cost")  # fmt: skip
    try:
        from rich.console import Console
        from rich.table import Table

        t = Table(title=f"eval on {evals['env_id']} ({evals['episodes']} held-out seeds)")
        t.add_column("controller")
        for c in cols:
            t.add_column(c, justify="right")
        for name, r in evals["controllers"].items():
            t.add_row(name, *(_cell(c, r[c]) for c in cols))
        Console().print(t)
    except ImportError:  # pragma: no cover
        print("controller  " + "  ".join(cols))
        for name, r in evals["controllers"].items():
            print(f"{name:10s}  " + "  ".join(f"{r[c]:.3f}" for c in cols))


def _cell(column: str, value: float) -> str:
    """A figure of the summary table: returns and costs as numbers, the rest as shares."""
    if column in ("mean_return", "mean_cost"):
        return f"{value:.2f}"
    return f"{value:.1%}" if column == "decel_delivered" else f"{value:.0%}"


def make_model(args: Args, env: Any, **overrides: Any) -> Any:
    """A new PPO learner with the hyperparameters of ``args`` on ``env``.

    :param overrides: other or replaced ``PPO`` keyword arguments (e.g. ``tensorboard_log``)
    """
    arch = parse_net_arch(args.net_arch)
    kwargs: dict[str, Any] = {
        "learning_rate": args.learning_rate,
        "n_steps": args.n_steps,
        "batch_size": args.batch_size,
        "n_epochs": args.n_epochs,
        "gamma": args.gamma,
        "gae_lambda": args.gae_lambda,
        "clip_range": args.clip_range,
        "ent_coef": args.ent_coef,
        "policy_kwargs": {"net_arch": {"pi": arch, "vf": arch}, "log_std_init": args.log_std_init},
        "device": args.device,
        "seed": args.seed,
        "verbose": 0,
    }
    return PPO("MlpPolicy", env, **{**kwargs, **overrides})


def train(args: Args) -> dict[str, Any]:
    """One whole training run: seed, make the run directory, learn, save, evaluate.

    :param args: the run's settings (e.g. from :func:`agents.training.args.parse_args`)
    :return: the content of the run's ``eval.json``
    :raises ValueError: a bad setting (:meth:`Args.validate`)
    """
    args.validate()
    seed_everything(args.seed)

    train_seed = args.seed * 1000
    if args.resume:
        run_dir = Path(args.resume)
    else:
        name = f"{args.env_id.replace('/', '_')}__{args.exp_name}__{args.seed}__{int(time.time())}"
        run_dir = Path(args.out_dir) / name
    ckpt_dir = run_dir / "checkpoints"
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    tb_dir = run_dir / "tb"

    env_kwargs = training_env_kwargs(args.env_kwargs, args.env_id)
    constrained = args.cost_limit >= 0.0
    eval_kwargs = evaluation_env_kwargs(args.env_id, env_kwargs)  # actuation etc.: the policy's interface
    adapter = sb3_vec.make_sb3_vec_env(  # looked up at the call: tests replace it
        args.env_id,
        num_envs=args.num_envs,
        trailer_offset_weight=args.trailer_offset_weight,
        info_keys=("cost",) if constrained else (),
        **env_kwargs,
    )
    cfg = unwrapped(gym.make(args.env_id, **eval_kwargs)).config  # evaluation: the env's defaults
    train_cfg = cast("TractorTrailerVectorEnv", adapter.venv.unwrapped).config  # the training envs'
    base = make_base(args.residual, train_cfg)
    venv: VecEnv = adapter
    if base is not None:
        venv = sb3_vec.ResidualVecEnv(adapter, base, args.residual_scale, args.residual_brake_scale)
    lagrange: LagrangianVecEnv | None = None
    if constrained:
        lagrange = LagrangianVecEnv(venv, args.cost_limit, args.lagrange_lr)
        venv = lagrange
    if args.resume:
        steps, model_path, vn_path = latest_checkpoint(ckpt_dir)
        env = VecNormalize.load(str(vn_path), venv) if vn_path is not None else venv
        if isinstance(env, VecNormalize):
            env.training, env.norm_reward = True, True
        model = PPO.load(model_path, env=env, device=args.device, tensorboard_log=str(tb_dir))
        model.tensorboard_log = str(tb_dir)
        print(f"[train] resumed {model_path} at num_timesteps={model.num_timesteps}")
    else:
        env = (
            VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=args.gamma)
            if args.vec_normalize
            else venv
        )
        model = make_model(args, env, tensorboard_log=str(tb_dir))
    env.seed(train_seed)  # after PPO's own set_random_seed (which would seed seed + i)
    vecnorm = env if isinstance(env, VecNormalize) else None

    record = {
        "args": dataclasses.asdict(args),
        "train_seeds": [train_seed + i for i in range(args.num_envs)],
        "eval_seeds": eval_seeds(args.eval_episodes),
        "python": sys.version.split()[0],
        "command": sys.argv,
    }
    if not args.resume or not (run_dir / "args.json").exists():
        atomic_write(run_dir / "args.json", json.dumps(record, indent=2))

    ckpt = RolloutCheckpoint(model, vecnorm, ckpt_dir, args.checkpoint_freq, args.num_envs)
    callbacks: list[Any] = [ckpt, UpdateThreads(args.update_threads)]
    if lagrange is not None:  # resumed: the multiplier of the checkpoint's step count
        update = LagrangeUpdate(lagrange, run_dir / HISTORY_FILE, upto=model.num_timesteps)
        callbacks.append(update)
    cb = CallbackList(callbacks)
    remaining = args.total_timesteps - model.num_timesteps
    t0, start_steps = time.time(), model.num_timesteps
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=cb,
                progress_bar=True,
                reset_num_timesteps=not args.resume,
                tb_log_name="PPO",
            )
    except KeyboardInterrupt:
        path = save_checkpoint(model, vecnorm, ckpt_dir, ckpt.trained_steps)
        print(
            f"\n[train] interrupted: checkpoint {path} (num_timesteps={ckpt.trained_steps}); "
            f"continue with: python train.py --resume {run_dir}"
        )
        env.close()
        raise SystemExit(130) from None
    elapsed = time.time() - t0
    fps = (model.num_timesteps - start_steps) / max(elapsed, 1e-9)
    save_checkpoint(model, vecnorm, ckpt_dir, model.num_timesteps)
    save_model_atomic(model, vecnorm, run_dir / "model.zip", run_dir / "vecnormalize.pkl")
    print(
        f"[train] num_timesteps={model.num_timesteps} ({model.num_timesteps - start_steps} this run, "
        f"{fps:.0f} env-steps/s); saved {run_dir / 'model.zip'}"
    )

    # ---------------------------------------------------------------- evaluation
    if vecnorm is not None:
        vecnorm.training, vecnorm.norm_reward = False, False
    seeds = eval_seeds(args.eval_episodes)
    policy: NormalizedPolicy | MirrorAveraged | ResidualPolicy = NormalizedPolicy(model, vecnorm)
    if args.mirror:
        policy = mirror_averaged(policy, args.env_id, obs_layout(cfg))
    if base is not None:
        policy = ResidualPolicy(policy, base, args.residual_scale, args.residual_brake_scale)
    controllers: dict[str, Policy] = {"ppo": policy}  # then the registry's ones of this task version
    controllers |= {
        name: make_controller(name, cfg, args.env_id) for name in evaluated_in_training(args.env_id, cfg)
    }
    evals = {
        "env_id": args.env_id,
        "episodes": len(seeds),
        "seeds": seeds,
        "num_timesteps": int(model.num_timesteps),
        "train_fps": fps,
        "env_kwargs": eval_kwargs,
        "controllers": {
            k: evaluate(c, args.env_id, seeds, env_kwargs=eval_kwargs) for k, c in controllers.items()
        },
    }
    atomic_write(run_dir / "eval.json", json.dumps(evals, indent=2))
    env.close()
    print_summary(evals)
    print(f"[train] run directory: {run_dir}")
    return evals
