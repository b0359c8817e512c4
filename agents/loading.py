"""Controllers of the benchmark by name or path: ``zero``, ``pd``, ``lqr``, ``esc``, shipped PPO models, runs.

:func:`load_controller` gives a ``predict`` object; the shipped baselines are in
:data:`SHIPPED_MODEL_DIR` (``agents/models/``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from agents.controllers import make_controller
from agents.evaluation import NormalizedPolicy, unwrapped
from trailer_env.envs.config import TrailerEnvConfig

if TYPE_CHECKING:
    from agents.residual import ResidualPolicy

SHIPPED_MODEL_DIR = Path(__file__).resolve().parent / "models"
CONTROLLER_NAMES = ("zero", "pd", "lqr", "esc", "oracle", "oracle_clairvoyant", "ppo", "ppo_linear")
#: the sampling MPC of :mod:`agents.oracle`, on the nonlinear ids (v0 and v1) only
ORACLE_NAMES = ("oracle", "oracle_clairvoyant")


def _env_config(env_id: str, env_kwargs: dict[str, Any] | None = None) -> TrailerEnvConfig:
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return unwrapped(env).config
    finally:
        env.close()


def _load_ppo(model_path: Path, vecnorm_path: Path | None, env_id: str, args_path: Path | None = None) -> Any:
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
    meta = _residual_meta(model_path, args_path)
    if meta is not None:
        from agents.residual import ResidualPolicy, make_base

        base_name, scale, brake_scale = meta
        if base_name != "none":
            policy = ResidualPolicy(policy, make_base(base_name, _env_config(env_id)), scale, brake_scale)
    return policy


def _residual_meta(model_path: Path, args_path: Path | None = None) -> tuple[str, float, float] | None:
    """``(base, scale, brake scale)`` of a residual policy from ``args_path``, or the run's ``args.json`` or
    ``<stem>.json`` beside the model."""
    cands = (args_path,) if args_path is not None else ()
    for cand in (*cands, model_path.with_suffix(".json"), model_path.with_name("args.json")):
        if cand.exists():
            try:
                args = json.loads(cand.read_text()).get("args", {})
            except (OSError, ValueError) as exc:
                raise ValueError(f"cannot read training arguments {cand}: {exc}") from None
            return (
                str(args.get("residual", "none")),
                float(args.get("residual_scale", 0.5)),
                float(args.get("residual_brake_scale", 0.0)),
            )
    return None


#: shipped baselines per task version: ``ppo`` is the main one (trained on the nonlinear
#: variant of that version), ``ppo_linear`` the one trained on the linear variant
SHIPPED_MODELS = {
    "v0": {"ppo": "ppo_nonlinear", "ppo_nonlinear": "ppo_nonlinear", "ppo_linear": "ppo_linear"},
    "v1": {"ppo": "ppo_v1_nonlinear", "ppo_nonlinear": "ppo_v1_nonlinear", "ppo_linear": "ppo_v1_linear"},
}


def shipped_model_stem(name: str, env_id: str) -> str:
    """File stem under ``agents/models/`` of the shipped model ``name`` for ``env_id``'s version."""
    import trailer_env

    version = "v1" if env_id in trailer_env.V1_IDS else "v0"
    return SHIPPED_MODELS[version][name.lower()]


def load_checkpoint(run_dir: str | Path, steps: int, env_id: str) -> Any:
    """The policy of a ``train.py`` run's checkpoint after ``steps`` env steps (with its
    VecNormalize statistics and the run's residual composition from ``args.json``)."""
    from agents.training import checkpoint_paths

    run = Path(run_dir)
    zp, vn = checkpoint_paths(run / "checkpoints", int(steps))
    if not zp.exists():
        raise ValueError(f"run {run} has no checkpoint of {steps} steps ({zp.name})")
    return _load_ppo(zp, vn if vn.exists() else None, env_id, run / "args.json")


def load_controller(name_or_path: str, env_id: str, env_kwargs: dict[str, Any] | None = None) -> Any:
    """A ``predict`` object: ``zero``, ``pd``, ``lqr``, ``esc`` (:mod:`agents.esc`: the LQR
    plus stability-control braking; the LQR on ids without brake channels), ``oracle`` /
    ``oracle_clairvoyant`` (:class:`agents.oracle.OracleController` at its default settings,
    nonlinear ids only; it needs ``bind(env)`` after each reset, which the runner does),
    ``ppo`` (shipped model) or a PPO path.

    ``ppo`` (or ``ppo_nonlinear``) loads the main baseline of the id's version
    (``agents/models/ppo_nonlinear.zip`` on the v0 ids, ``ppo_v1_nonlinear.zip`` on the v1
    ids), ``ppo_linear`` the one trained on that version's linear variant
    (``ppo_linear.zip``, ``ppo_v1_linear.zip``), each with its sibling
    ``<name>.vecnormalize.pkl`` and ``<name>.json`` (training arguments).  A path is a run
    directory of ``train.py`` (``model.zip`` and ``vecnormalize.pkl``) or a model ``.zip`` (with
    an optional sibling ``<stem>.vecnormalize.pkl`` or ``vecnormalize.pkl``).  Unusable files
    raise ``ValueError`` naming the file.  ``env_kwargs``: settings of the env the controller
    will drive (e.g. ``actuation="steer"`` on a v1 id), as passed to ``gym.make``.
    """
    key = str(name_or_path).strip()
    cfg = _env_config(env_id, env_kwargs)
    if key.lower() in ("zero", "pd"):
        return make_controller(key.lower(), cfg)
    if key.lower() == "lqr":
        from agents.lqr import LQRController

        return LQRController(cfg)
    if key.lower() == "esc":
        from agents.esc import ESCController

        return ESCController(cfg)
    if key.lower() in ORACLE_NAMES:
        import trailer_env
        from agents.oracle import OracleController

        nonlinear = (trailer_env.V0_IDS[1], trailer_env.V1_IDS[1])
        if env_id not in nonlinear:
            raise ValueError(
                f"controller {key.lower()!r} is for the nonlinear ids ({', '.join(nonlinear)}), not {env_id}"
            )
        return OracleController(cfg, clairvoyant=key.lower() == "oracle_clairvoyant")
    if key.lower() in SHIPPED_MODELS["v0"]:
        stem = shipped_model_stem(key, env_id)
        zp = SHIPPED_MODEL_DIR / f"{stem}.zip"
        if zp.exists():
            return _load_ppo(zp, SHIPPED_MODEL_DIR / f"{stem}.vecnormalize.pkl", env_id)
        raise ValueError(
            f"no shipped PPO model: {zp} does not exist; train one with train.py "
            "and pass its run directory or model .zip"
        )
    path = Path(key)
    if path.is_dir():
        zp = path / "model.zip"
        if not zp.exists():
            raise ValueError(f"run directory {path} has no model.zip")
        return _load_ppo(zp, path / "vecnormalize.pkl", env_id)
    if path.is_file():
        vn = path.with_name(path.stem + ".vecnormalize.pkl")
        if not vn.exists():
            vn = path.with_name("vecnormalize.pkl")
        return _load_ppo(path, vn if vn.exists() else None, env_id)
    raise ValueError(
        f"unknown controller {key!r}: neither one of {', '.join(CONTROLLER_NAMES)} nor "
        "an existing run directory or model file"
    )
