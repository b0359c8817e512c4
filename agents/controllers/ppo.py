"""Trained policies as controllers: the shipped PPO baselines, ``train.py`` runs, any SB3 model zip.

:class:`NormalizedPolicy` is an SB3 model with its frozen ``VecNormalize`` statistics behind
one ``predict``; :func:`load_sb3` loads a model zip by the class of the algorithm that saved it
(PPO, SAC, TD3, ...: :func:`sb3_algorithm` reads it from the zip); :func:`load_ppo` loads a
model ``.zip`` (with its statistics and, from the run's training arguments, the residual
composition of :mod:`agents.controllers.residual`);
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
from gymnasium import spaces

from agents.controllers.mirror import MirrorAveraged, mirror_averaged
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
    "SB3_POLICY_MODULES",
    "sb3_algorithm",
    "load_sb3",
    "load_ppo",
    "load_shipped",
    "shipped",
]

SHIPPED_MODEL_DIR = Path(__file__).resolve().parents[1] / "models"
#: shipped baselines per task version: ``ppo`` is the main one (trained on the nonlinear
#: variant of that version, training seed 1), ``ppo_seed2``/``ppo_seed3`` the same run from training
#: seeds 2 and 3, ``ppo_linear`` the one trained on the linear variant, ``ppo_lagrangian`` (v2)
#: PPO-Lagrangian with a cost limit (``docs/training.md``)
SHIPPED_MODELS: dict[int, dict[str, str]] = {
    0: {"ppo": "ppo_nonlinear", "ppo_nonlinear": "ppo_nonlinear", "ppo_linear": "ppo_linear",
        "ppo_seed2": "ppo_nonlinear_seed2", "ppo_seed3": "ppo_nonlinear_seed3"},
    1: {"ppo": "ppo_v1_nonlinear", "ppo_nonlinear": "ppo_v1_nonlinear", "ppo_linear": "ppo_v1_linear",
        "ppo_seed2": "ppo_v1_nonlinear_seed2", "ppo_seed3": "ppo_v1_nonlinear_seed3"},
    2: {"ppo": "ppo_v2_nonlinear", "ppo_nonlinear": "ppo_v2_nonlinear", "ppo_linear": "ppo_v2_linear",
        "ppo_seed2": "ppo_v2_nonlinear_seed2", "ppo_seed3": "ppo_v2_nonlinear_seed3",
        "ppo_lagrangian": "ppo_v2_lagrangian"},
    3: {"ppo": "ppo_v3_nonlinear", "ppo_nonlinear": "ppo_v3_nonlinear", "ppo_linear": "ppo_v3_linear",
        "ppo_seed2": "ppo_v3_nonlinear_seed2", "ppo_seed3": "ppo_v3_nonlinear_seed3",
        "ppo_lagrangian": "ppo_v3_lagrangian"},
}  # fmt: skip


class NormalizedPolicy:
    """An SB3 model plus (optional) ``VecNormalize`` statistics as one ``predict`` object.

    ``predict`` normalises the raw observation with the frozen statistics, then asks the model.
    For an SB3 policy in evaluation mode it runs the body of SB3's ``BasePolicy.predict`` itself,
    without the ``set_training_mode(False)`` that SB3 repeats on every call (a walk over every
    module, a quarter of a call's time), and for a deterministic action of a Gaussian
    actor-critic it takes the actor's mean without building the distribution
    (:func:`_mean_actor`); the actions are the same bit for bit
    (``tests/agents/test_shipped_models.py``).  A policy in training mode, or one that overrides
    ``predict``, goes through ``model.predict``.
    """

    def __init__(self, model: Any, vecnormalize: Any = None):
        self.model = model
        self.vecnormalize = vecnormalize
        policy = getattr(model, "policy", None)
        if policy is not None and hasattr(policy, "set_training_mode"):
            policy.set_training_mode(False)  # an evaluation object: once, not per call
        #: the SB3 policy whose ``BasePolicy.predict`` body :meth:`predict` runs (None: ask the model)
        self._plain = policy if _plain_predict(policy) else None
        #: the same policy where its deterministic action is its actor's mean (:func:`_mean_actor`)
        self._mean = self._plain if _mean_actor(self._plain) else None

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """SB3 protocol; deterministic unless asked otherwise (an evaluation of the policy)."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.vecnormalize is not None:
            obs = self.vecnormalize.normalize_obs(obs).astype(np.float32)
        policy = self._plain
        if policy is None or policy.training:
            return self.model.predict(
                obs, state=state, episode_start=episode_start, deterministic=deterministic
            )
        import torch as th  # already loaded: the policy is a torch module

        obs_tensor, vectorized = policy.obs_to_tensor(obs)
        with th.no_grad():
            if deterministic and self._mean is not None:
                # the body of ActorCriticPolicy.get_distribution up to the Gaussian's mean, which
                # is what DiagGaussianDistribution.get_actions(deterministic=True) returns
                from stable_baselines3.common.policies import BaseModel

                features = BaseModel.extract_features(policy, obs_tensor, policy.pi_features_extractor)
                actions = policy.action_net(policy.mlp_extractor.forward_actor(features))
            else:
                actions = policy._predict(obs_tensor, deterministic=deterministic)
        actions = actions.cpu().numpy().reshape((-1, *policy.action_space.shape))
        if isinstance(policy.action_space, spaces.Box):
            if policy.squash_output:
                actions = policy.unscale_action(actions)
            else:
                actions = np.clip(actions, policy.action_space.low, policy.action_space.high)
        if not vectorized:
            actions = actions.squeeze(axis=0)
        return actions, state


def _plain_predict(policy: Any) -> bool:
    """``policy`` uses SB3's own ``BasePolicy.predict`` (whose body :class:`NormalizedPolicy` runs)."""
    if policy is None:
        return False
    from stable_baselines3.common.policies import BasePolicy

    return isinstance(policy, BasePolicy) and type(policy).predict is BasePolicy.predict


def _mean_actor(policy: Any) -> bool:
    """``policy`` is SB3's own ``ActorCriticPolicy`` (none of the methods its deterministic action
    goes through overridden) with a diagonal Gaussian, so that action is the actor's mean:
    ``action_net(mlp_extractor.forward_actor(features))``, without building the distribution
    (a third of a call's time).  The same tensor, bit for bit (``tests/agents/test_shipped_models.py``)."""
    if policy is None:
        return False
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy

    names = ("_predict", "get_distribution", "_get_action_dist_from_latent")
    return (
        isinstance(policy, ActorCriticPolicy)
        and all(getattr(type(policy), n) is getattr(ActorCriticPolicy, n) for n in names)
        and type(policy.action_dist) is DiagGaussianDistribution
        and not policy.squash_output
    )


#: the algorithms :func:`load_sb3` loads, by the module of the policy class a zip names
#: (``data["policy_class"]["__module__"]``); PPO, A2C and TRPO share SB3's ActorCriticPolicy,
#: TD3 and DDPG the TD3 policy (TD3's class loads both)
SB3_POLICY_MODULES: dict[str, tuple[str, str]] = {
    "stable_baselines3.common.policies": ("stable_baselines3", "PPO"),  # or A2C, TRPO: see load_sb3
    "stable_baselines3.sac.policies": ("stable_baselines3", "SAC"),
    "stable_baselines3.td3.policies": ("stable_baselines3", "TD3"),
    "sb3_contrib.tqc.policies": ("sb3_contrib", "TQC"),
    "sb3_contrib.crossq.policies": ("sb3_contrib", "CrossQ"),
    "sb3_contrib.common.recurrent.policies": ("sb3_contrib", "RecurrentPPO"),
    "sb3_contrib.ars.policies": ("sb3_contrib", "ARS"),
}
#: what the messages call supported
SUPPORTED_ALGORITHMS = (
    "PPO, A2C, SAC, TD3, DDPG (stable-baselines3), TRPO, TQC, CrossQ, RecurrentPPO, ARS (sb3-contrib)"
)


def sb3_algorithm(model_path: Path) -> tuple[str, str]:
    """``(package, class name)`` of the algorithm that saved the SB3 model zip ``model_path``,
    read from the zip's ``data`` (the policy class's module; for SB3's shared actor-critic
    policy, the algorithm's own hyperparameters).  ``ValueError`` naming the file for a file
    that is not an SB3 model zip or one of an algorithm :data:`SB3_POLICY_MODULES` lacks."""
    import zipfile

    try:
        size = model_path.stat().st_size
        if size == 0:
            raise ValueError(f"model {model_path} is empty (0 bytes), not a model zip")
        with zipfile.ZipFile(model_path) as z:
            names = z.namelist()
            if "data" not in names:
                raise ValueError(
                    f"model {model_path} is not a stable-baselines3 model, or a truncated one: the zip has "
                    "no 'data' entry "
                    f"(it holds {', '.join(names[:5]) or 'nothing'}); save one with model.save(path)"
                )
            data = json.loads(z.read("data"))
    except zipfile.BadZipFile as exc:
        raise ValueError(
            f"model {model_path} is not a zip file, or a truncated or corrupt one ({exc}); "
            "a stable-baselines3 model is the .zip of model.save(path)"
        ) from None
    except (OSError, EOFError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(
            f"model {model_path} is unreadable or corrupt: {type(exc).__name__}: {exc}"
        ) from None
    policy = data.get("policy_class") if isinstance(data, dict) else None
    module = policy.get("__module__") if isinstance(policy, dict) else None
    if not isinstance(module, str):
        raise ValueError(
            f"model {model_path} is not a stable-baselines3 model: its data names no policy class"
        )
    if module.startswith(("stable_baselines3.dqn", "sb3_contrib.qrdqn", "sb3_contrib.common.maskable")):
        raise ValueError(
            f"model {model_path} is of a discrete-action algorithm ({module}); the trailer-env ids "
            f"have continuous actions. Supported: {SUPPORTED_ALGORITHMS}"
        )
    if module not in SB3_POLICY_MODULES:
        raise ValueError(
            f"model {model_path} has a policy of {module}, of no algorithm this loader knows; "
            f"supported: {SUPPORTED_ALGORITHMS}"
        )
    package, name = SB3_POLICY_MODULES[module]
    if name == "PPO":  # PPO, A2C and TRPO save the same policy: their own settings tell them apart
        name = "TRPO" if "cg_max_steps" in data else "PPO" if "clip_range" in data else "A2C"
        package = "sb3_contrib" if name == "TRPO" else package
    return package, name


def load_sb3(model_path: Path) -> Any:
    """The SB3 model of a zip, loaded (on the CPU) by the class of the algorithm that saved it
    (:func:`sb3_algorithm`); ``ValueError`` naming the file when it cannot be."""
    import importlib

    package, name = sb3_algorithm(model_path)
    try:
        cls = getattr(importlib.import_module(package), name)
    except ImportError:
        raise ValueError(
            f"model {model_path} is a {name} model of {package}, which is not installed: "
            f"pip install {package.replace('_', '-')}"
        ) from None
    try:
        return cls.load(str(model_path), device="cpu")
    except Exception as exc:  # zipfile, pickle, torch errors: all mean "not a usable model"
        raise ValueError(f"cannot load {name} model {model_path}: {type(exc).__name__}: {exc}") from None


def load_ppo(
    model_path: Path,
    vecnorm_path: Path | None,
    env_id: str,
    args_path: Path | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> NormalizedPolicy | MirrorAveraged | ResidualPolicy:
    """The policy of an SB3 model ``.zip`` (PPO or any algorithm of :func:`load_sb3`) for
    ``env_id``: with the ``VecNormalize`` statistics at ``vecnorm_path`` (``None``: the model
    takes raw observations), mirror-averaged (:mod:`agents.controllers.mirror`) when the run's
    training arguments (:func:`training_args`) say ``mirror``, and composed with its base controller
    (:func:`agents.controllers.registry.make_base`) when the run's training arguments
    (:func:`residual_meta`) name one.  ``env_kwargs``: the settings of the env it will drive.
    Unusable files raise ``ValueError`` naming the file."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    model = load_sb3(Path(model_path))
    if vecnorm_path is not None and not Path(vecnorm_path).is_file():
        raise ValueError(f"VecNormalize statistics {vecnorm_path} of model {model_path} do not exist")
    env = gym.make(env_id, **(env_kwargs or {}))
    shape = env.observation_space.shape
    if model.observation_space.shape != shape or model.action_space.shape != env.action_space.shape:
        env.close()
        raise ValueError(
            f"model {model_path} is incompatible with {env_id}: observation "
            f"{model.observation_space.shape} / action {model.action_space.shape}, "
            f"env has {shape} / {env.action_space.shape}"
        )
    vn = None
    if vecnorm_path is not None:
        try:
            vn = VecNormalize.load(str(vecnorm_path), DummyVecEnv([lambda: env]))
        except Exception as exc:
            raise ValueError(
                f"cannot load VecNormalize statistics {vecnorm_path}: {type(exc).__name__}: {exc}"
            ) from None
        vn.training, vn.norm_reward = False, False
    else:
        env.close()
    policy: NormalizedPolicy | MirrorAveraged | ResidualPolicy = NormalizedPolicy(model, vn)
    args = training_args(model_path, args_path)
    if args is not None:
        driven = cast("TractorTrailerEnv", env.unwrapped)  # the env it will drive (closed or not)
        if bool(args.get("mirror", False)):
            policy = mirror_averaged(policy, env_id, driven.obs_index)
        base_name, scale, brake_scale = _residual(args)
        if base_name != "none":
            policy = ResidualPolicy(policy, make_base(base_name, driven.config), scale, brake_scale)
    return policy


def residual_meta(model_path: Path, args_path: Path | None = None) -> tuple[str, float, float] | None:
    """``(base, scale, brake scale)`` of a residual policy from ``args_path``, or the run's
    ``args.json`` or ``<stem>.json`` beside the model; a setting the file does not hold is
    training's default (:data:`~agents.controllers.residual.DEFAULT_SCALE`,
    :data:`~agents.controllers.residual.DEFAULT_BRAKE_SCALE`)."""
    args = training_args(model_path, args_path)
    return None if args is None else _residual(args)


def _residual(args: dict[str, Any]) -> tuple[str, float, float]:
    """``(base, scale, brake scale)`` of a run's training arguments (training's defaults where
    they do not say)."""
    return (
        str(args.get("residual", "none")),
        float(args.get("residual_scale", DEFAULT_SCALE)),
        float(args.get("residual_brake_scale", DEFAULT_BRAKE_SCALE)),
    )


def training_args(model_path: Path, args_path: Path | None = None) -> dict[str, Any] | None:
    """The ``args`` of a model's training run: from ``args_path``, or the run's ``args.json``
    or ``<stem>.json`` beside the model; ``None`` where there is none (a model from elsewhere).
    Their ``mirror`` makes :func:`load_ppo` mirror-average the policy
    (:mod:`agents.controllers.mirror`)."""
    cands = (args_path,) if args_path is not None else ()
    for cand in (*cands, model_path.with_suffix(".json"), model_path.with_name("args.json")):
        if cand.exists():
            try:
                args = json.loads(cand.read_text()).get("args", {})
            except (OSError, ValueError, AttributeError) as exc:
                raise ValueError(f"cannot read training arguments {cand}: {exc}") from None
            if not isinstance(args, dict):
                raise ValueError(f"training arguments {cand}: 'args' is not an object")
            return args
    return None


def shipped_model_stem(name: str, env_id: str) -> str:
    """File stem under ``agents/models/`` of the shipped model ``name`` for ``env_id``'s version."""
    version = task_version(env_id)
    try:
        return SHIPPED_MODELS[version][name.lower()]
    except KeyError:
        have = [f"v{v}" for v, names in SHIPPED_MODELS.items() if name.lower() in names]
        raise ValueError(
            f"no shipped model {name!r} for {env_id} (task version {version}); "
            f"it is shipped for {', '.join(have) or 'no version'}"
        ) from None


def load_shipped(
    name: str, env_id: str, directory: Path | None = None
) -> NormalizedPolicy | MirrorAveraged | ResidualPolicy:
    """The shipped model ``name`` (``ppo``, ``ppo_nonlinear``, ``ppo_linear``) of ``env_id``'s
    task version, with its sibling ``<stem>.vecnormalize.pkl`` and ``<stem>.json``, from
    ``directory`` (default :data:`SHIPPED_MODEL_DIR`; the v2 oracle's pinned models have theirs)."""
    zp = (directory or SHIPPED_MODEL_DIR) / f"{shipped_model_stem(name, env_id)}.zip"
    if not zp.exists():
        raise ValueError(
            f"no shipped PPO model: {zp} does not exist; train one with train.py "
            "and pass its run directory or model .zip"
        )
    return load_ppo(zp, zp.with_name(f"{zp.stem}.vecnormalize.pkl"), env_id)


def shipped(
    env_config: TrailerEnvConfig, env_id: str | None, name: str
) -> NormalizedPolicy | MirrorAveraged | ResidualPolicy:
    """The registry's factory of the shipped model ``name`` (:func:`load_shipped`; it needs the
    env id, whose version picks the model)."""
    if env_id is None:
        raise ValueError(f"controller {name!r} needs the env id (agents.loading.load_controller)")
    return load_shipped(name, env_id)
