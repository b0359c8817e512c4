"""The settings of a training run (:class:`Args`, one ``--flag`` per field) and their command line.

``train.py`` and ``trailer-env train`` parse the command line with :func:`parse_args`: every
bad value is one line on stderr and exit status 2, naming the value and what is allowed
(:meth:`Args.validate`).  An RL-Zoo hyperparameter file (``--hyperparams-yaml``,
:mod:`agents.training.zoo`) sets defaults below the explicit flags; ``--resume`` takes the run's
saved arguments.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.controllers.registry import residual_bases
from agents.controllers.residual import DEFAULT_BRAKE_SCALE, DEFAULT_SCALE
from agents.training.zoo import hyperparams_from_yaml
from trailer_env.cli import OneLineParser, flag_name
from trailer_env.tasks import TASKS, drives_yawroll, task, task_version

#: ``--help`` description and program name (``trailer-env train --help`` prints the same)
DESCRIPTION = "Train PPO (stable-baselines3) on the tractor-semitrailer env, CleanRL style: one ``Args``."
PROG = "train.py"


@dataclass
class Args:
    env_id: str = "trailer_env/TractorTrailerNonlinear-v2"
    """Gymnasium id of the environment to train on (``trailer_env/TractorTrailer-v2`` is the linear
    one; the v1 ids are the earlier task, the v0 ids the thesis vehicle with steering only). On
    the command line an id's task version sets the defaults of TASK_DEFAULTS below the flags."""
    env_kwargs: str = ""
    """JSON object of env settings (fields of trailer_env.envs.config.TrailerEnvConfig) for the
    training envs only, e.g. '{"speed_range": [16, 30]}'; eval.json uses the env's defaults, but
    for the settings that change the observation or action (e.g. '{"actuation": "steer"}')."""
    total_timesteps: int = 3_000_000
    """Total env steps (over all sub-envs) to train for; with ``--resume`` the total including the
    steps already done."""
    num_envs: int = 64
    """Number of sub-envs of the native batched env."""
    seed: int = 1
    """Seed of random, numpy, torch and the envs (sub-env i seeded seed * 1000 + i)."""
    learning_rate: float = 3e-4
    """Adam learning rate of PPO."""
    n_steps: int = 256
    """Steps per sub-env per rollout (rollout size = n_steps * num_envs)."""
    batch_size: int = 4096
    """Minibatch size of the PPO update."""
    n_epochs: int = 5
    """Epochs over each rollout in the PPO update."""
    gamma: float = 0.995
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_range: float = 0.2
    """PPO clipping parameter."""
    ent_coef: float = 0.0
    """Entropy bonus coefficient."""
    net_arch: str = "128,128"
    """Hidden layer sizes of the policy and value MLPs, comma separated (the v0/v1 baselines: 64,64)."""
    residual: str = "esc"
    """Base controller under a residual policy: "none" (plain PPO), "lqr" (PPO learns a
    bounded correction to the LQR's action, see agents/controllers/residual.py), "esc" (to the classical
    stability system's action on every channel of a v1 or later id) or "esc_lamp" (to esc_lamp's,
    v2 and later ids: esc slowing for bends while an ABS lamp is lit; docs/training.md)."""
    residual_scale: float = DEFAULT_SCALE
    """Authority of the residual correction: action = clip(base + scale * ppo, -1, 1)."""
    residual_brake_scale: float = DEFAULT_BRAKE_SCALE
    """Authority of the residual on the brake channels of a v1 id (0: residual_scale on every
    channel); e.g. --residual lqr --residual-brake-scale 1: the LQR's steering corrected at
    residual_scale, the brakes PPO's own."""
    mirror: bool = False
    """Mirror-average the learned policy wherever it is evaluated: (ppo(o) + S ppo(M o)) / 2 with M
    the observation's left-right reflection and S the actions' (agents/controllers/mirror.py; v2
    and later ids). Training is unchanged (the same weights with or without it); args.json records
    it and every loader of the model applies it. On by default on v3 (docs/training.md)."""
    log_std_init: float = -1.0
    """Initial log standard deviation of the Gaussian policy (exploration noise)."""
    vec_normalize: bool = True
    """Normalise observations and rewards with VecNormalize (statistics saved to vecnormalize.pkl)."""
    trailer_offset_weight: float = 0.0
    """Training-reward shaping: subtract this times min((trailer-axle offset / lane_limit)^2, 1)
    per step (the trailer axle's counterpart of the lane term); eval.json uses the env's reward."""
    cost_limit: float = -1.0
    """PPO-Lagrangian: the allowed mean safety cost per episode (sum of info["cost"]); the
    reward becomes r - lambda * cost with lambda learned by dual ascent
    (agents/training/lagrangian.py). -1: no constraint, plain PPO."""
    lagrange_lr: float = 0.05
    """Step size of the Lagrange multiplier per rollout, relative to max(cost_limit, 1)."""
    hyperparams_yaml: str = ""
    """Optional RL-Zoo format YAML (top-level key = env id) overriding hyperparameters; explicit flags win."""
    out_dir: str = "runs"
    """Directory under which the run directory is created."""
    exp_name: str = "ppo"
    """Experiment name, part of the run directory name."""
    update_threads: int = 1
    """Torch threads of the PPO update (the env is idle then; the rollouts run on one). A thread
    count may round a matrix product differently and so change the weights (measured on the v2
    id, 3M steps: seeds 1-3 with 1 and with 2 threads are other models), so reproduce a run with
    its own value (its args.json records it). 1 on v2: the shipped v2 models' (v0/v1: 2)."""
    device: str = "cpu"
    """Torch device: cpu, cuda, cuda:N or auto (cuda if available, else cpu); cuda without a GPU
    is an error, not a silent fall-back to the CPU."""
    checkpoint_freq: int = 1_000_000
    """Env steps between checkpoints (taken at the next rollout boundary)."""
    eval_episodes: int = 50
    """Held-out evaluation episodes per controller (seeds 10_000_000 + k)."""
    resume: str = ""
    """Run directory to resume: loads its newest checkpoint and continues to total_timesteps."""

    def validate(self) -> Args:
        """Check every field; raise ValueError naming the field, the value and what is allowed.

        Called by :func:`parse_args` (``train.py`` and ``trailer-env train``, where the error
        becomes one line on stderr and exit code 2) and by :func:`train`.

        :return: ``self``
        """
        if self.env_id not in TASKS:
            raise ValueError(
                f"--env-id {self.env_id!r} is not a trailer-env id; choose one of {', '.join(TASKS)}"
            )
        training_env_kwargs(self.env_kwargs, self.env_id)
        for name, lo, hi in _INT_RANGES:
            n = getattr(self, name)
            if not lo <= n <= hi:
                raise ValueError(f"{flag_name(name)} {n} is out of range: allowed [{lo}, {hi}]")
        for name, a, b, a_open in _FLOAT_RANGES:
            x = getattr(self, name)
            if not (math.isfinite(x) and (x > a if a_open else x >= a) and x <= b):
                bracket = "(" if a_open else "["
                raise ValueError(f"{flag_name(name)} {x!r} is out of range: allowed {bracket}{a:g}, {b:g}]")
        rollout = self.n_steps * self.num_envs
        if self.batch_size > rollout or rollout % self.batch_size:
            divisors = [d for d in range(2, rollout + 1) if rollout % d == 0]
            hint = min(divisors, key=lambda d: abs(d - self.batch_size)) if divisors else None
            raise ValueError(
                f"--batch-size {self.batch_size} does not divide the rollout size n_steps * num_envs = "
                f"{self.n_steps} * {self.num_envs} = {rollout} (the last minibatch would be truncated)"
                + (f"; e.g. --batch-size {hint}" if hint else "")
            )
        parse_net_arch(self.net_arch)
        if self.cost_limit < 0.0 and self.cost_limit != -1.0:
            raise ValueError(f"--cost-limit {self.cost_limit!r}: a cost limit is >= 0 (-1: no constraint)")
        if self.cost_limit >= 0.0 and task_version(self.env_id) == 0:
            raise ValueError(
                f"--cost-limit {self.cost_limit!r}: {self.env_id} has no safety cost (info['cost']); "
                "the v1 and v2 ids have one"
            )
        if self.mirror and not drives_yawroll(self.env_id):
            raise ValueError(
                f"--mirror true: {self.env_id} has no mirror maps (its observation is not the v2 "
                "layout); the v2 and later ids have them"
            )
        if self.residual not in residual_bases():
            raise ValueError(f"--residual {self.residual!r}; choose one of {', '.join(residual_bases())}")
        from agents.training.eval_env import check_training_setup

        check_training_setup(self, training_env_kwargs(self.env_kwargs, self.env_id))  # before any training
        if not self.exp_name or "/" in self.exp_name or "\\" in self.exp_name:
            raise ValueError(f"--exp-name {self.exp_name!r} must be a non-empty name without path separators")
        if not self.out_dir:
            raise ValueError("--out-dir must not be empty")
        check_device(self.device)
        if self.resume:
            check_resume_dir(self.resume)
        return self


# ------------------------------------------------------------------------------- arguments
#: the defaults of a task version's training run where they differ from the fields' (which are
#: the v2 ones): the command line (:func:`parse_args`) puts them below an RL-Zoo file and the flags
TASK_DEFAULTS: dict[int, dict[str, Any]] = {
    0: {"residual": "none", "total_timesteps": 16_000_000, "net_arch": "64,64", "update_threads": 2},
    1: {"residual": "none", "total_timesteps": 16_000_000, "net_arch": "64,64", "update_threads": 2},
    2: {},
    # v3: the correction is to esc_lamp's action (esc slowing for bends while an ABS lamp is
    # lit: a correction of 0.2 cannot reach that deceleration from esc's); the steering
    # correction held to v2's 0.02 rad road-wheel angle (0.13333 of v3's 0.15 rad), the six
    # brake and throttle channels at 0.2 as on v2 (docs/training.md, "v3")
    # and the policy mirror-averaged: the same weights, a symmetric controller (it keeps the
    # lane within 0.78-0.90 x esc's RMS offset where the plain seeds kept 1.00-1.20 x)
    3: {"residual": "esc_lamp", "residual_scale": 0.13333, "residual_brake_scale": 0.2, "mirror": True},
}

#: ``(field, min, max)`` of the integer fields (seed: sub-env seeds seed * 1000 + i < 2**32)
_INT_RANGES = (
    ("total_timesteps", 1, 10**12),
    ("num_envs", 1, 4096),
    ("seed", 0, 4_294_966),
    ("n_steps", 1, 1_000_000),
    ("batch_size", 2, 10**9),
    ("n_epochs", 1, 10_000),
    ("checkpoint_freq", 1, 10**12),
    ("eval_episodes", 1, 1_000_000),
    ("update_threads", 1, 1024),
)
#: ``(field, low, high, low end open)`` of the float fields
_FLOAT_RANGES = (
    ("learning_rate", 0.0, 1.0, True),
    ("gamma", 0.0, 1.0, True),
    ("gae_lambda", 0.0, 1.0, False),
    ("clip_range", 0.0, 10.0, True),
    ("ent_coef", 0.0, 10.0, False),
    ("residual_scale", 0.0, 2.0, True),
    ("residual_brake_scale", 0.0, 2.0, False),
    ("log_std_init", -20.0, 2.0, False),
    ("trailer_offset_weight", 0.0, 1e4, False),
    ("cost_limit", -1.0, 1e6, False),
    ("lagrange_lr", 0.0, 100.0, True),
)


def parse_net_arch(text: str) -> list[int]:
    """``--net-arch`` as a list of hidden layer sizes (positive integers, comma separated)."""
    items = [x.strip() for x in text.split(",")]
    if not all(x.isdigit() and 0 < int(x) <= 65536 for x in items):
        raise ValueError(
            f"--net-arch {text!r}: expected comma-separated layer sizes in [1, 65536], e.g. 64,64"
        )
    return [int(x) for x in items]


def check_device(device: str) -> None:
    """ValueError unless ``device`` is ``auto`` or a torch device that exists here."""
    if device == "auto":
        return
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(
            f"--device {device!r} is not a torch device; use cpu, cuda, cuda:N or auto"
        ) from None
    if dev.type == "cpu":
        return
    if dev.type != "cuda":
        raise ValueError(f"--device {device!r}: only cpu, cuda, cuda:N or auto are supported")
    if not torch.cuda.is_available():
        raise ValueError(
            f"--device {device!r}: no CUDA GPU available (this torch build: {torch.__version__}); use cpu"
        )
    if dev.index is not None and dev.index >= torch.cuda.device_count():
        raise ValueError(f"--device {device!r}: only {torch.cuda.device_count()} CUDA device(s)")


def check_resume_dir(run_dir: str) -> None:
    """ValueError unless ``run_dir`` is a run directory with args.json and a checkpoint."""
    from agents.training.callbacks import latest_checkpoint  # SB3 and torch only when resuming

    path = Path(run_dir)
    if not (path / "args.json").is_file():
        raise ValueError(f"--resume {run_dir!r} is not a run directory (no args.json in it)")
    try:
        latest_checkpoint(path / "checkpoints")
    except FileNotFoundError as exc:
        raise ValueError(f"--resume {run_dir!r}: {exc}") from None


def _field_docs() -> dict[str, str]:
    """Docstrings written under the dataclass fields (for ``--help``)."""
    try:
        tree = ast.parse(Path(__file__).read_text())
    except OSError:
        return {}
    docs: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and node.name == "Args":
            body = node.body
            for a, b in itertools.pairwise(body):
                if (
                    isinstance(a, ast.AnnAssign)
                    and isinstance(a.target, ast.Name)
                    and isinstance(b, ast.Expr)
                    and isinstance(b.value, ast.Constant)
                ):
                    docs[a.target.id] = str(b.value.value)
    return docs


def defaults_for(env_id: str) -> dict[str, Any]:
    """Every field's default for a run on ``env_id``: the fields' own, then the id's task
    version's (:data:`TASK_DEFAULTS`), as ``train.py --env-id ID`` takes them."""
    return (
        {f.name: f.default for f in dataclasses.fields(Args)}
        | {"env_id": env_id}
        | dict(TASK_DEFAULTS[task_version(env_id)])
    )


def _other_defaults(name: str) -> str:
    """``--help``'s note of the task versions whose default of ``name`` differs."""
    diff = {v: d[name] for v, d in TASK_DEFAULTS.items() if name in d}
    by_value: dict[Any, list[str]] = {}
    for v, value in diff.items():
        by_value.setdefault(value, []).append(f"v{v}")
    return "".join(f"; {' and '.join(vs)} ids: {value!r}" for value, vs in by_value.items())


def str2bool(v: str) -> bool:
    """A boolean flag's value: 1/true/yes/y/on or 0/false/no/n/off (any case)."""
    if v.lower() in ("1", "true", "yes", "y", "on"):
        return True
    if v.lower() in ("0", "false", "no", "n", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected a boolean, got {v!r}")


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """One ``--flag`` per :class:`Args` field, its docstring as the help; errors are one line."""
    docs = _field_docs()
    p = OneLineParser(
        prog=prog, description=DESCRIPTION, formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    for f in dataclasses.fields(Args):
        flag = flag_name(f.name)
        typ = {"int": int, "float": float, "str": str, "bool": str2bool}[str(f.type)]
        kw: dict[str, Any] = {
            "type": typ,
            "default": argparse.SUPPRESS,
            "help": f"{docs.get(f.name, '')} (default: {f.default!r}{_other_defaults(f.name)})",
        }
        if typ is str2bool:
            kw.update(nargs="?", const=True, metavar="BOOL")
        if f.name == "resume":
            kw["metavar"] = "RUN_DIR"
        p.add_argument(flag, **kw)
    return p


def training_env_kwargs(text: str, env_id: str | None = None) -> dict[str, Any]:
    """``--env-kwargs`` parsed and checked against :class:`TrailerEnvConfig` (lists -> tuples),
    on top of ``env_id``'s registered settings where it is given (a v2-only setting such as
    ``trailer_offset`` is valid on the v2 ids only)."""
    from agents._cli_args import parse_env_kwargs
    from trailer_env.envs.config import TrailerEnvConfig

    kw = parse_env_kwargs(text)
    if not kw:
        return {}
    base = dict(task(env_id).kwargs) if env_id in TASKS else {}
    try:
        TrailerEnvConfig.from_kwargs(**{**base, **kw})  # ValueError naming an unknown or out-of-range field
    except (TypeError, ValueError) as exc:
        raise ValueError(f"--env-kwargs {text!r}: {' '.join(str(exc).split())}") from None
    return kw


def parse_args(argv: list[str] | None = None, prog: str = PROG) -> Args:
    """:class:`Args` from the command line (``--resume``: the run's saved ones; explicit flags win).

    Every bad argument (:meth:`Args.validate`, an unreadable ``--hyperparams-yaml`` or
    ``--resume`` directory) is one line on stderr and ``SystemExit(2)``.

    :param argv: arguments without the program name (default: ``sys.argv[1:]``)
    :param prog: program name in the messages
    """
    parser = build_parser(prog)
    explicit = vars(parser.parse_args(argv))
    values: dict[str, Any] = {}
    try:
        if explicit.get("resume"):
            check_resume_dir(explicit["resume"])
            saved = json.loads((Path(explicit["resume"]) / "args.json").read_text())["args"]
            values.update({k: v for k, v in saved.items() if k in {f.name for f in dataclasses.fields(Args)}})
        else:
            env_id = explicit.get("env_id", Args.env_id)
            if env_id in TASKS:  # else validate() names the bad id
                values.update(TASK_DEFAULTS[task_version(env_id)])
            if explicit.get("hyperparams_yaml"):
                defaults = {f.name: f.default for f in dataclasses.fields(Args)} | values
                values.update(hyperparams_from_yaml(explicit["hyperparams_yaml"], env_id, defaults))
        values.update(explicit)
        return Args(**values).validate()
    except (ValueError, TypeError, KeyError, OSError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        parser.error(str(msg))
