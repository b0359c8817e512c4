"""The env of a training run's evaluation (``eval.json``) and the checks made before training.

The evaluation runs on the id's registered settings (the benchmark's env), not on the training
envs' ``--env-kwargs``, except for the settings that change the observation or the action
(:func:`evaluation_env_kwargs`: ``actuation``, ``observe_brakes``, ``preview_times``, ...): a
policy trained with them can only run with them.  :func:`check_training_setup` (called by
:meth:`agents.training.args.Args.validate`) refuses, before any training, a run whose residual
base or evaluation cannot work on those envs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from agents.controllers.registry import not_applicable
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.tasks import task

if TYPE_CHECKING:
    from agents.training.args import Args

__all__ = ["env_config", "evaluation_env_kwargs", "check_training_setup"]


def env_config(env_id: str, env_kwargs: dict[str, Any]) -> TrailerEnvConfig:
    """The configuration ``gym.make(env_id, **env_kwargs)`` gives (without making the env)."""
    return TrailerEnvConfig.from_kwargs(**{**task(env_id).kwargs, **env_kwargs})


def _interface(cfg: TrailerEnvConfig) -> tuple[Any, ...]:
    """What a policy depends on: the observation entries and the action channels."""
    from trailer_env.envs.contracts import action_index, obs_layout

    return tuple(obs_layout(cfg)), tuple(action_index(cfg))


def evaluation_env_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The settings of ``env_kwargs`` the evaluation env takes over: those that change the
    observation or the action of ``env_id``'s env."""
    base = _interface(env_config(env_id, {}))
    return {k: v for k, v in env_kwargs.items() if _interface(env_config(env_id, {k: v})) != base}


def check_training_setup(args: Args, env_kwargs: dict[str, Any]) -> None:
    """``ValueError`` naming the flag when the run could not finish: a residual base that does
    not apply to the training envs, or an evaluation env whose observation or action differs
    from the training envs' (e.g. settings that change them only together)."""
    train_cfg = env_config(args.env_id, env_kwargs)
    if args.residual != "none":
        reason = not_applicable(args.residual, train_cfg, args.env_id)
        if reason is not None:
            raise ValueError(f"--residual {args.residual!r}: {reason}")
    eval_kwargs = evaluation_env_kwargs(args.env_id, env_kwargs)
    if _interface(env_config(args.env_id, eval_kwargs)) != _interface(train_cfg):
        raise ValueError(
            f"--env-kwargs {args.env_kwargs!r}: the evaluation env (the id's settings and "
            f"{sorted(eval_kwargs) or 'none of these'}) would not have the training envs' "
            "observation and action; pass the settings that change them one by one"
        )
