"""Trained PPO policies as controllers: the shipped baselines and the models of ``train.py`` runs.

:class:`NormalizedPolicy` is an SB3 model with its frozen ``VecNormalize`` statistics behind
one ``predict``; :func:`load_ppo` loads a model ``.zip`` (with its statistics and, from the
run's training arguments, the residual composition of :mod:`agents.controllers.residual`);
:func:`load_shipped` loads a baseline of :data:`SHIPPED_MODEL_DIR` (``agents/models/``) by
name for an id's task version (:data:`SHIPPED_MODELS`).  The shipped zips pickle no module of
this package (only SB3's, gymnasium's, numpy's and torch's), so they load whatever the
package's layout (``tests/agents/test_shipped_models.py``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np

from agents.controllers.registry import make_base
from agents.controllers.residual import DEFAULT_BRAKE_SCALE, DEFAULT_SCALE, ResidualPolicy
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.tasks import task_version

if TYPE_CHECKING:
    from trailer_env.envs.env import TractorTrailerEnv

__all__ = [
    "NormalizedPolicy",
    "SHIPPED_MODEL_DIR",
    "SHIPPED_MODELS",
    "shipped_model_stem",
    "load_ppo",
    "load_shipped",
    "shipped",
]

SHIPPED_MODEL_DIR = Path(__file__).resolve().parents[1] / "models"
#: shipped baselines per task version: ``ppo`` is the main one (trained on the nonlinear
#: variant of that version), ``ppo_linear`` the one trained on the linear variant
SHIPPED_MODELS: dict[int, dict[str, str]] = {
    0: {"ppo": "ppo_nonlinear", "ppo_nonlinear": "ppo_nonlinear", "ppo_linear": "ppo_linear"},
    1: {"ppo": "ppo_v1_nonlinear", "ppo_nonlinear": "ppo_v1_nonlinear", "ppo_linear": "ppo_v1_linear"},
    2: {"ppo": "ppo_v2_nonlinear", "ppo_nonlinear": "ppo_v2_nonlinear"},
}


class NormalizedPolicy:
    """An SB3 model plus (optional) ``VecNormalize`` statistics as one ``predict`` object.

    ``predict`` normalises the raw observation with the frozen statistics, then asks the model.
    """

    def __init__(self, model: Any, vecnormalize: Any = None):
        self.model = model
        self.vecnormalize = vecnormalize

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """SB3 protocol; deterministic unless asked otherwise (an evaluation of the policy)."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.vecnormalize is not None:
            obs = self.vecnormalize.normalize_obs(obs).astype(np.float32)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def _env_config(env_id: str) -> TrailerEnvConfig:
    env = gym.make(env_id)
    try:
        return cast("TractorTrailerEnv", env.unwrapped).config
    finally:
        env.close()


def load_ppo(
    model_path: Path, vecnorm_path: Path | None, env_id: str, args_path: Path | None = None
) -> NormalizedPolicy | ResidualPolicy:
    """The policy of a PPO model ``.zip`` for ``env_id``: with the ``VecNormalize`` statistics
    at ``vecnorm_path`` (if it exists), and composed with its base controller
    (:func:`agents.controllers.registry.make_base`) when the run's training arguments
    (:func:`residual_meta`) name one.  Unusable files raise
    ``ValueError`` naming the file."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    try:
        model = PPO.load(str(model_path), device="cpu")
    except Exception as exc:  # zipfile, pickle, torch errors: all mean "not a usable model"
        raise ValueError(f"cannot load PPO model {model_path}: {type(exc).__name__}: {exc}") from None
    env = gym.make(env_id)
    shape = env.observation_space.shape
    if model.observation_space.shape != shape or model.action_space.shape != env.action_space.shape:
        env.close()
        raise ValueError(
            f"PPO model {model_path} is incompatible with {env_id}: observation "
            f"{model.observation_space.shape} / action {model.action_space.shape}, "
            f"env has {shape} / {env.action_space.shape}"
        )
    vn = None
    if vecnorm_path is not None and vecnorm_path.exists():
        try:
            vn = VecNormalize.load(str(vecnorm_path), DummyVecEnv([lambda: env]))
        except Exception as exc:
            raise ValueError(
                f"cannot load VecNormalize statistics {vecnorm_path}: {type(exc).__name__}: {exc}"
            ) from None
        vn.training, vn.norm_reward = False, False
    else:
        env.close()
    policy: NormalizedPolicy | ResidualPolicy = NormalizedPolicy(model, vn)
    meta = residual_meta(model_path, args_path)
    if meta is not None:
        base_name, scale, brake_scale = meta
        if base_name != "none":
            policy = ResidualPolicy(policy, make_base(base_name, _env_config(env_id)), scale, brake_scale)
    return policy


def residual_meta(model_path: Path, args_path: Path | None = None) -> tuple[str, float, float] | None:
    """``(base, scale, brake scale)`` of a residual policy from ``args_path``, or the run's
    ``args.json`` or ``<stem>.json`` beside the model; a setting the file does not hold is
    training's default (:data:`~agents.controllers.residual.DEFAULT_SCALE`,
    :data:`~agents.controllers.residual.DEFAULT_BRAKE_SCALE`)."""
    cands = (args_path,) if args_path is not None else ()
    for cand in (*cands, model_path.with_suffix(".json"), model_path.with_name("args.json")):
        if cand.exists():
            try:
                args = json.loads(cand.read_text()).get("args", {})
            except (OSError, ValueError) as exc:
                raise ValueError(f"cannot read training arguments {cand}: {exc}") from None
            return (
                str(args.get("residual", "none")),
                float(args.get("residual_scale", DEFAULT_SCALE)),
                float(args.get("residual_brake_scale", DEFAULT_BRAKE_SCALE)),
            )
    return None


def shipped_model_stem(name: str, env_id: str) -> str:
    """File stem under ``agents/models/`` of the shipped model ``name`` for ``env_id``'s version."""
    return SHIPPED_MODELS[task_version(env_id)][name.lower()]


def load_shipped(name: str, env_id: str) -> NormalizedPolicy | ResidualPolicy:
    """The shipped model ``name`` (``ppo``, ``ppo_nonlinear``, ``ppo_linear``) of ``env_id``'s
    task version, with its sibling ``<stem>.vecnormalize.pkl`` and ``<stem>.json``."""
    zp = SHIPPED_MODEL_DIR / f"{shipped_model_stem(name, env_id)}.zip"
    if not zp.exists():
        raise ValueError(
            f"no shipped PPO model: {zp} does not exist; train one with train.py "
            "and pass its run directory or model .zip"
        )
    return load_ppo(zp, zp.with_name(f"{zp.stem}.vecnormalize.pkl"), env_id)


def shipped(env_config: TrailerEnvConfig, env_id: str | None, name: str) -> NormalizedPolicy | ResidualPolicy:
    """The registry's factory of the shipped model ``name`` (:func:`load_shipped`; it needs the
    env id, whose version picks the model)."""
    if env_id is None:
        raise ValueError(f"controller {name!r} needs the env id (agents.loading.load_controller)")
    return load_shipped(name, env_id)
