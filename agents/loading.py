"""Controllers of the benchmark by name or path: the registry's names, shipped PPO models, runs.

:func:`load_controller` gives a ``predict`` object for an env id: a name of
:data:`agents.controllers.registry.CONTROLLERS` (``zero``, ``pd``, ``lqr``, ``esc``, the
oracles, the shipped PPO baselines of :data:`agents.controllers.ppo.SHIPPED_MODEL_DIR`) or the
path of a ``train.py`` run or model; :func:`load_checkpoint` the policy of a run's checkpoint.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.benchmark.evaluation import unwrapped
from agents.controllers.ppo import load_ppo, sb3_algorithm
from agents.controllers.registry import CONTROLLERS, make_controller
from trailer_env.envs.config import TrailerEnvConfig

__all__ = [
    "NO_VECNORMALIZE",
    "find_vecnormalize",
    "load_controller",
    "load_checkpoint",
    "vecnormalize_candidates",
]


def _env_config(env_id: str, env_kwargs: dict[str, Any] | None = None) -> TrailerEnvConfig:
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return unwrapped(env).config
    finally:
        env.close()


def load_checkpoint(run_dir: str | Path, steps: int, env_id: str) -> Any:
    """The policy of a ``train.py`` run's checkpoint after ``steps`` env steps (with its
    VecNormalize statistics and the run's residual composition from ``args.json``)."""
    from agents.training.callbacks import checkpoint_paths

    run = Path(run_dir)
    zp, vn = checkpoint_paths(run / "checkpoints", int(steps))
    if not zp.exists():
        raise ValueError(f"run {run} has no checkpoint of {steps} steps ({zp.name})")
    if not vn.exists():
        normalized = True  # train.py's default; a run without args.json is taken to have normalized
        args = run / "args.json"
        if args.is_file():
            try:
                data = json.loads(args.read_text())
                normalized = bool(data.get("args", data).get("vec_normalize", True))
            except (json.JSONDecodeError, AttributeError) as exc:
                raise ValueError(f"{args} is not a train.py args file: {exc}") from None
        if normalized:
            raise ValueError(
                f"run {run} trained under VecNormalize but its checkpoint of {steps} steps has no "
                f"statistics ({vn.name} is missing): its policy would see raw observations"
            )
    return load_ppo(zp, vn if vn.exists() else None, env_id, run / "args.json")


#: ``load_controller(..., vecnormalize=NO_VECNORMALIZE)``: the model takes raw observations
NO_VECNORMALIZE = "none"


def vecnormalize_candidates(model_path: Path) -> list[Path]:
    """Where the ``VecNormalize`` statistics of a model zip are looked for, in this order:
    ``<stem>.vecnormalize.pkl`` (the shipped models), ``vecnormalize.pkl`` beside it (a
    ``train.py`` run), ``vec_normalize.pkl`` beside it (stable-baselines3's docs), and the RL
    Zoo's ``<stem>/vecnormalize.pkl`` (``logs/ppo/<env>_1/<env>.zip`` with
    ``logs/ppo/<env>_1/<env>/vecnormalize.pkl``)."""
    return [
        model_path.with_name(model_path.stem + ".vecnormalize.pkl"),
        model_path.with_name("vecnormalize.pkl"),
        model_path.with_name("vec_normalize.pkl"),
        model_path.parent / model_path.stem / "vecnormalize.pkl",
    ]


def _zoo_stats_dirs(model_path: Path) -> list[Path]:
    """The RL Zoo's statistics folders beside a model (``best_model.zip``, checkpoints): the
    sub-folders holding a ``config.yml`` or ``vecnormalize.pkl``."""
    if not model_path.parent.is_dir():
        return []
    return sorted(
        d
        for d in model_path.parent.iterdir()
        if d.is_dir() and ((d / "config.yml").is_file() or (d / "vecnormalize.pkl").is_file())
    )


def _trained_raw(model_path: Path) -> bool:
    """Whether the model's own folder says it was trained without ``VecNormalize``: a
    ``train.py`` run's ``args.json`` (or ``<stem>.json``) with ``vec_normalize`` false, or an
    RL Zoo ``config.yml`` without ``normalize``."""
    for cand in (model_path.with_suffix(".json"), model_path.with_name("args.json")):
        if cand.is_file():
            try:
                args = json.loads(cand.read_text()).get("args", {})
            except (OSError, ValueError, AttributeError):
                continue
            if isinstance(args, dict) and "vec_normalize" in args:
                return args["vec_normalize"] is False
    for d in [model_path.parent / model_path.stem, *_zoo_stats_dirs(model_path)]:
        cfg = d / "config.yml"
        if cfg.is_file():
            try:
                import yaml

                hyper = dict(yaml.load(cfg.read_text(), Loader=yaml.UnsafeLoader) or {})
            except Exception:  # an unreadable config says nothing either way
                continue
            return not hyper.get("normalize", False)
    return False


def find_vecnormalize(model_path: Path, vecnormalize: str | Path | None = None) -> Path | None:
    """The ``VecNormalize`` statistics of the model zip ``model_path``, or ``None`` for a model
    trained on raw observations.

    :param vecnormalize: a statistics file, ``"none"`` (:data:`NO_VECNORMALIZE`: raw
        observations), or ``None``: look where SB3 users and the RL Zoo put them
        (:func:`vecnormalize_candidates`, the RL Zoo's folder beside a ``best_model.zip``)
    :raises ValueError: no statistics found and nothing says the model takes raw observations
        (a policy trained under ``VecNormalize`` fed raw observations acts at random), naming
        the places looked at and how to say which
    """
    if vecnormalize is not None:
        if str(vecnormalize).lower() == NO_VECNORMALIZE:
            return None
        path = Path(vecnormalize)
        if not path.is_file():
            raise ValueError(f"VecNormalize statistics {str(path)!r} do not exist")
        return path
    cands = vecnormalize_candidates(model_path)
    for cand in cands:
        if cand.is_file():
            return cand
    zoo = [d / "vecnormalize.pkl" for d in _zoo_stats_dirs(model_path) if (d / "vecnormalize.pkl").is_file()]
    if len(zoo) == 1:
        return zoo[0]
    if _trained_raw(model_path):
        return None
    looked = ", ".join(c.name if c.parent == model_path.parent else str(c.relative_to(model_path.parent))
                       for c in cands)  # fmt: skip
    raise ValueError(
        f"model {model_path}: no VecNormalize statistics found (looked for {looked} beside it"
        + (f"; {len(zoo)} RL Zoo folders hold one" if zoo else "")
        + "); a model trained under VecNormalize needs them: give the file with --vecnormalize PATH, "
        "or say the model takes raw observations with --vecnormalize none"
    )


def load_controller(
    name_or_path: str,
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    vecnormalize: str | Path | None = None,
) -> Any:
    """A ``predict`` object for ``env_id``: a registered controller at its default settings, or
    a trained policy (an SB3 model zip of any algorithm :func:`agents.controllers.ppo.load_sb3`
    knows: PPO, SAC, TD3, ...).

    Names (:data:`agents.controllers.registry.CONTROLLERS`): ``zero``, ``pd``, ``lqr``, ``esc``
    (the LQR plus stability-control braking; ids with brake channels only),
    ``oracle`` / ``oracle_clairvoyant`` (the sampling MPC, nonlinear ids only; it needs
    ``bind(env)`` after each reset, which the runner does), ``ppo`` (or ``ppo_nonlinear``: the
    main shipped baseline of the id's version, ``agents/models/ppo_nonlinear.zip`` on the v0
    ids, ``ppo_v1_nonlinear.zip`` on the v1 ids) and ``ppo_linear`` (the one trained on that
    version's linear variant), each shipped model with its sibling ``<name>.vecnormalize.pkl``
    and ``<name>.json`` (training arguments).  A path is a run directory of ``train.py``
    (``model.zip`` and ``vecnormalize.pkl``) or a model ``.zip`` with its ``VecNormalize``
    statistics where SB3 users and the RL Zoo put them (:func:`find_vecnormalize`); a model
    without them is refused unless ``vecnormalize`` names the file or is ``"none"`` (raw
    observations).  Unusable files raise ``ValueError`` naming the file.  ``env_kwargs``:
    settings of the env the controller will drive (e.g. ``actuation="steer"`` on a v1 id), as
    passed to ``gym.make``.
    """
    key = str(name_or_path).strip()
    cfg = _env_config(env_id, env_kwargs)
    if key.lower() in CONTROLLERS:
        if vecnormalize is not None:
            raise ValueError(
                f"--vecnormalize {str(vecnormalize)!r} applies to model paths, not the named "
                f"controller {key!r}"
            )
        return make_controller(key, cfg, env_id)
    path = Path(key)
    if path.is_dir():
        zp = path / "model.zip"
        if not zp.exists():
            raise ValueError(f"run directory {path} has no model.zip")
        path = zp
    if path.is_file():
        sb3_algorithm(path)  # an unusable file is named before its statistics are looked for
        vn = find_vecnormalize(path, vecnormalize)
        return load_ppo(path, vn, env_id, env_kwargs=env_kwargs)
    raise ValueError(
        f"unknown controller {key!r}: neither one of {', '.join(CONTROLLERS)} nor "
        "an existing run directory or model file"
    )
