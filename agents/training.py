"""PPO training (stable-baselines3) on the tractor-semitrailer env: ``Args``, its parser, ``train(args)``.

:func:`train` does one whole run (seeding, run directory, learning, evaluation) from an
:class:`Args`; ``train.py`` and ``trailer-env train`` parse the command line with
:func:`parse_args` and call it.

Training runs on the native batched env through :class:`agents.sb3_vec.SB3VecEnvAdapter`
(sub-env ``i`` seeded ``seed * 1000 + i``), with ``VecNormalize`` on observations and rewards.
The run directory ``<out_dir>/<env>__<exp_name>__<seed>__<unix time>/`` holds ``model.zip``,
``vecnormalize.pkl``, ``args.json``, TensorBoard logs (``tb/``), periodic ``checkpoints/`` and
``eval.json``: PPO (deterministic), the zero and the PD controllers on the held-out seeds
``10_000_000 + k``, ``k < eval_episodes`` (:func:`agents.evaluation.evaluate`).

Checkpoints are taken at rollout boundaries (after a PPO update, before the next rollout), so a
checkpoint's ``num_timesteps`` is exactly the number of env steps its weights were trained on;
``--resume`` continues from the newest one with ``reset_num_timesteps=False``.  Ctrl-C saves
a checkpoint (the weights of the last update, with their step count) before exiting.  On resume
the env episodes restart (fresh resets with the training seeds); the step count does not.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import itertools
import json
import math
import random
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback

from trailer_env.cli import OneLineParser, flag_name

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv

    from trailer_env.envs.env import TractorTrailerVectorEnv

#: ``--help`` description and program name (``trailer-env train --help`` prints the same)
DESCRIPTION = "Train PPO (stable-baselines3) on the tractor-semitrailer env, CleanRL style: one ``Args``."
PROG = "train.py"


@dataclass
class Args:
    env_id: str = "trailer_env/TractorTrailerNonlinear-v1"
    """Gymnasium id of the environment to train on (``trailer_env/TractorTrailer-v1`` is the linear
    one; the v0 ids are the thesis vehicle with steering only)."""
    env_kwargs: str = ""
    """JSON object of env settings (fields of trailer_env.envs.config.TrailerEnvConfig) for the
    training envs only, e.g. '{"speed_range": [16, 30]}'; eval.json always uses the env's defaults."""
    total_timesteps: int = 16_000_000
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
    net_arch: str = "64,64"
    """Hidden layer sizes of the policy and value MLPs, comma separated."""
    residual: str = "none"
    """Base controller under a residual policy: "none" (plain PPO), "lqr" (PPO learns a
    bounded correction to the LQR's action, see agents/residual.py) or "esc" (to the classical
    stability system's action on every channel of a v1 id)."""
    residual_scale: float = 0.2
    """Authority of the residual correction: action = clip(base + scale * ppo, -1, 1)."""
    residual_brake_scale: float = 0.0
    """Authority of the residual on the brake channels of a v1 id (0: residual_scale on every
    channel); e.g. --residual lqr --residual-brake-scale 1: the LQR's steering corrected at
    residual_scale, the brakes PPO's own."""
    log_std_init: float = -1.0
    """Initial log standard deviation of the Gaussian policy (exploration noise)."""
    vec_normalize: bool = True
    """Normalise observations and rewards with VecNormalize (statistics saved to vecnormalize.pkl)."""
    trailer_offset_weight: float = 0.0
    """Training-reward shaping: subtract this times min((trailer-axle offset / lane_limit)^2, 1)
    per step (the trailer axle's counterpart of the lane term); eval.json uses the env's reward."""
    hyperparams_yaml: str = ""
    """Optional RL-Zoo format YAML (top-level key = env id) overriding hyperparameters; explicit flags win."""
    out_dir: str = "runs"
    """Directory under which the run directory is created."""
    exp_name: str = "ppo"
    """Experiment name, part of the run directory name."""
    update_threads: int = 2
    """Torch threads of the PPO update (the env is idle then; the rollouts run on one). At the
    defaults 1 and 2 give the same weights, bit for bit; in general a thread count may round a
    matrix product differently, so reproduce a run with its own value."""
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
        import trailer_env

        if self.env_id not in trailer_env.ENV_IDS:
            raise ValueError(
                f"--env-id {self.env_id!r} is not a trailer-env id; "
                f"choose one of {', '.join(trailer_env.ENV_IDS)}"
            )
        training_env_kwargs(self.env_kwargs)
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
        from agents.residual import BASES

        if self.residual not in BASES:
            raise ValueError(f"--residual {self.residual!r}; choose one of {', '.join(BASES)}")
        if not self.exp_name or "/" in self.exp_name or "\\" in self.exp_name:
            raise ValueError(f"--exp-name {self.exp_name!r} must be a non-empty name without path separators")
        if not self.out_dir:
            raise ValueError("--out-dir must not be empty")
        check_device(self.device)
        if self.resume:
            check_resume_dir(self.resume)
        return self


# ------------------------------------------------------------------------------- arguments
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


def _str2bool(v: str) -> bool:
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
        typ = {"int": int, "float": float, "str": str, "bool": _str2bool}[str(f.type)]
        kw: dict[str, Any] = {
            "type": typ,
            "default": argparse.SUPPRESS,
            "help": f"{docs.get(f.name, '')} (default: {f.default!r})",
        }
        if typ is _str2bool:
            kw.update(nargs="?", const=True, metavar="BOOL")
        if f.name == "resume":
            kw["metavar"] = "RUN_DIR"
        p.add_argument(flag, **kw)
    return p


_ZOO_KEYS = {"n_timesteps": "total_timesteps", "n_envs": "num_envs", "normalize": "vec_normalize"}


def apply_hyperparams_yaml(values: dict[str, Any], path: str, env_id: str) -> dict[str, Any]:
    """Overrides from an RL-Zoo hyperparameter file (section ``env_id``)."""
    import yaml  # type: ignore[import-untyped, unused-ignore]

    try:
        with open(path) as fh:
            data = yaml.safe_load(fh) or {}
    except OSError as exc:
        raise ValueError(f"--hyperparams-yaml {path!r}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise ValueError(
            f"--hyperparams-yaml {path!r} is not valid YAML: {' '.join(str(exc).split())}"
        ) from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"--hyperparams-yaml {path!r}: expected sections (env id: hyperparameters)")
    if env_id not in data:
        raise ValueError(
            f"--hyperparams-yaml {path!r}: no section for {env_id!r} (sections: {', '.join(map(str, data))})"
        )
    names = {f.name for f in dataclasses.fields(Args)}
    out: dict[str, Any] = {}
    for key, val in data[env_id].items():
        key = _ZOO_KEYS.get(key, key)
        if key == "policy_kwargs":
            pk = val if isinstance(val, dict) else _safe_eval_policy_kwargs(str(val))
            arch = pk.get("net_arch")
            if isinstance(arch, dict):
                arch = arch.get("pi")
            if arch is not None:
                out["net_arch"] = ",".join(str(int(x)) for x in arch)
            unknown = set(pk) - {"net_arch"}
            if unknown:
                print(f"[train] ignoring policy_kwargs keys {sorted(unknown)}", file=sys.stderr)
        elif key == "vec_normalize":
            out[key] = bool(val) if not isinstance(val, str) else "true" in val.lower()
        elif key in names:
            if isinstance(val, str) and key in ("learning_rate", "clip_range"):
                m = re.fullmatch(r"(?:lin_)?([0-9.eE+-]+)", val.strip())
                if not m:
                    raise ValueError(f"{path}: {key}={val!r} not supported (a number or lin_<number>)")
                val = float(m.group(1))
            try:
                out[key] = type(getattr(Args, key))(val)
            except (TypeError, ValueError):
                raise ValueError(
                    f"{path}: {key}={val!r} is not a {type(getattr(Args, key)).__name__}"
                ) from None
        elif key not in ("policy", "n_envs"):
            print(f"[train] ignoring hyperparameter {key!r} from {path}", file=sys.stderr)
    values.update(out)
    return values


def _safe_eval_policy_kwargs(text: str) -> dict[str, Any]:
    import torch.nn as nn

    try:
        kw = eval(text, {"__builtins__": {}}, {"dict": dict, "nn": nn, "list": list})  # noqa: S307
    except Exception as exc:  # any error of the expression: the file's content is bad
        raise ValueError(f"policy_kwargs {text!r}: {type(exc).__name__}: {exc}") from None
    if not isinstance(kw, dict):
        raise ValueError(f"policy_kwargs {text!r} is not a dict")
    return kw


def training_env_kwargs(text: str) -> dict[str, Any]:
    """``--env-kwargs`` parsed and checked against :class:`TrailerEnvConfig` (lists -> tuples)."""
    if not text.strip():
        return {}
    try:
        kw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--env-kwargs {text!r} is not valid JSON: {exc}") from None
    if not isinstance(kw, dict):
        raise ValueError(f"--env-kwargs must be a JSON object of env settings, got {text!r}")
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in kw.items()}
    from trailer_env.envs.config import TrailerEnvConfig

    try:
        TrailerEnvConfig.from_kwargs(**kw)  # ValueError naming an unknown or out-of-range field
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
            if explicit.get("hyperparams_yaml"):
                apply_hyperparams_yaml(values, explicit["hyperparams_yaml"], env_id)
        values.update(explicit)
        return Args(**values).validate()
    except (ValueError, TypeError, KeyError, OSError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        parser.error(str(msg))


# ------------------------------------------------------------------------------- helpers
def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    from trailer_env._io import atomic_write

    atomic_write(path, text)


def save_model_atomic(model: Any, vecnorm: Any, model_path: Path, vecnorm_path: Path | None) -> None:
    """Save the model (and the VecNormalize statistics) atomically."""
    from trailer_env._io import atomic_path

    with atomic_path(model_path, suffix=".zip") as tmp:
        model.save(tmp)
    if vecnorm is not None and vecnorm_path is not None:
        with atomic_path(vecnorm_path, suffix=".pkl") as tmp:
            vecnorm.save(str(tmp))


def checkpoint_paths(ckpt_dir: Path, steps: int) -> tuple[Path, Path]:
    """SB3 ``CheckpointCallback`` naming."""
    return ckpt_dir / f"rl_model_{steps}_steps.zip", ckpt_dir / f"rl_model_vecnormalize_{steps}_steps.pkl"


def latest_checkpoint(ckpt_dir: Path) -> tuple[int, Path, Path | None]:
    """``(steps, model path, VecNormalize path or None)`` of the newest checkpoint in ``ckpt_dir``."""
    found = []
    for p in ckpt_dir.glob("rl_model_*_steps.zip"):
        m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", p.name)
        if m:
            found.append((int(m.group(1)), p))
    if not found:
        raise FileNotFoundError(f"no checkpoint rl_model_<steps>_steps.zip in {ckpt_dir}")
    steps, path = max(found)
    vn = checkpoint_paths(ckpt_dir, steps)[1]
    return steps, path, vn if vn.exists() else None


def seed_everything(seed: int) -> None:
    """Seed ``random``, numpy and torch; one torch thread."""
    import torch

    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    torch.set_num_threads(1)


def print_summary(evals: dict[str, Any]) -> None:
    """The ``eval.json`` results as a table on stdout."""
    cols = ("mean_return", "success_rate", "jackknife_rate", "lane_departure_rate", "spin_out_rate")
    try:
        from rich.console import Console
        from rich.table import Table

        t = Table(title=f"eval on {evals['env_id']} ({evals['episodes']} held-out seeds)")
        t.add_column("controller")
        for c in cols:
            t.add_column(c, justify="right")
        for name, r in evals["controllers"].items():
            t.add_row(name, *(f"{r[c]:.2f}" if c == "mean_return" else f"{r[c]:.0%}" for c in cols))
        Console().print(t)
    except ImportError:  # pragma: no cover
        print("controller  " + "  ".join(cols))
        for name, r in evals["controllers"].items():
            print(f"{name:10s}  " + "  ".join(f"{r[c]:.3f}" for c in cols))


def save_checkpoint(model: Any, vecnorm: Any, ckpt_dir: Path, steps: int) -> Path:
    """Save ``model`` (and ``vecnorm``) as the checkpoint of ``steps`` env steps; return its path.

    The saved ``num_timesteps`` is ``steps`` (the model's own counter is left as it was).
    """
    mp, vp = checkpoint_paths(ckpt_dir, steps)
    saved = model.num_timesteps
    model.num_timesteps = steps
    try:
        save_model_atomic(model, vecnorm, mp, vp)
    finally:
        model.num_timesteps = saved
    return mp


class RolloutCheckpoint(CheckpointCallback):
    """CheckpointCallback that saves at rollout boundaries (atomic files, model + VecNormalize).

    :param model: the model being trained (its ``num_timesteps`` now is the last saved count)
    :param vecnorm: its ``VecNormalize`` wrapper, or ``None``
    :param ckpt_dir: the run's ``checkpoints/`` directory
    :param every: env steps between checkpoints
    :param num_envs: sub-envs of the training env
    """

    def __init__(self, model: Any, vecnorm: Any, ckpt_dir: Path, every: int, num_envs: int):
        super().__init__(save_freq=max(every // num_envs, 1), save_path=str(ckpt_dir), save_vecnormalize=True)
        self.every = max(int(every), 1)
        self.vecnorm, self.ckpt_dir = vecnorm, ckpt_dir
        self.trained_steps = model.num_timesteps
        self.last_saved = model.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self.trained_steps = self.model.num_timesteps  # weights now reflect exactly these steps
        if self.trained_steps - self.last_saved >= self.every:
            save_checkpoint(self.model, self.vecnorm, self.ckpt_dir, self.trained_steps)
            self.last_saved = self.trained_steps


class UpdateThreads(BaseCallback):
    """Torch's thread count by phase: ``threads`` for each PPO update, one for the rollouts
    and after training.

    During a rollout the env and the policy take turns on the batch (a forward pass of 64 rows
    gains nothing from threads, and the vector env's step uses numba's own).  During the update
    the env is idle, and minibatches of thousands of rows run on ``threads`` cores: with the
    ``train.py`` defaults on 2 cores, 1.3-1.5x faster updates (``benchmarks/throughput.py``).

    :param threads: torch threads of the update
    """

    def __init__(self, threads: int):
        super().__init__()
        self.threads = int(threads)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        import torch

        torch.set_num_threads(1)

    def _on_rollout_end(self) -> None:  # the update follows
        import torch

        torch.set_num_threads(self.threads)

    def _on_training_end(self) -> None:
        self._on_rollout_start()


# ------------------------------------------------------------------------------- train
def make_model(args: Args, env: Any, **overrides: Any) -> Any:
    """A new PPO learner with the hyperparameters of ``args`` on ``env``.

    :param overrides: other or replaced ``PPO`` keyword arguments (e.g. ``tensorboard_log``)
    """
    from stable_baselines3 import PPO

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

    :param args: the run's settings (e.g. from :func:`parse_args`)
    :return: the content of the run's ``eval.json``
    :raises ValueError: a bad setting (:meth:`Args.validate`)
    """
    args.validate()
    seed_everything(args.seed)

    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    import trailer_env
    from agents.controllers import make_controller
    from agents.evaluation import NormalizedPolicy, eval_seeds, evaluate, unwrapped
    from agents.residual import ResidualPolicy, ResidualVecEnv, make_base
    from agents.sb3_vec import make_sb3_vec_env  # looked up now: tests replace it

    train_seed = args.seed * 1000
    if args.resume:
        run_dir = Path(args.resume)
    else:
        name = f"{args.env_id.replace('/', '_')}__{args.exp_name}__{args.seed}__{int(time.time())}"
        run_dir = Path(args.out_dir) / name
    ckpt_dir = run_dir / "checkpoints"
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    tb_dir = run_dir / "tb"

    env_kwargs = training_env_kwargs(args.env_kwargs)
    adapter = make_sb3_vec_env(
        args.env_id, num_envs=args.num_envs, trailer_offset_weight=args.trailer_offset_weight, **env_kwargs
    )
    cfg = unwrapped(gym.make(args.env_id)).config  # the env's defaults: evaluation
    train_cfg = cast("TractorTrailerVectorEnv", adapter.venv.unwrapped).config  # the training envs'
    base = make_base(args.residual, train_cfg)
    venv: VecEnv = adapter
    if base is not None:
        venv = ResidualVecEnv(adapter, base, args.residual_scale, args.residual_brake_scale)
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
        atomic_write_text(run_dir / "args.json", json.dumps(record, indent=2))

    ckpt = RolloutCheckpoint(model, vecnorm, ckpt_dir, args.checkpoint_freq, args.num_envs)
    cb = CallbackList([ckpt, UpdateThreads(args.update_threads)])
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
    policy: NormalizedPolicy | ResidualPolicy = NormalizedPolicy(model, vecnorm)
    if base is not None:
        policy = ResidualPolicy(policy, base, args.residual_scale, args.residual_brake_scale)
    controllers = {
        "ppo": policy,
        "zero": make_controller("zero", cfg),
        "pd": make_controller("pd", cfg),
        "lqr": make_base("lqr", cfg),
    }
    if args.env_id in trailer_env.V1_IDS:  # the classical stability system of the brake channels
        controllers["esc"] = make_base("esc", cfg)
    evals = {
        "env_id": args.env_id,
        "episodes": len(seeds),
        "seeds": seeds,
        "num_timesteps": int(model.num_timesteps),
        "train_fps": fps,
        "controllers": {k: evaluate(c, args.env_id, seeds) for k, c in controllers.items()},
    }
    atomic_write_text(run_dir / "eval.json", json.dumps(evals, indent=2))
    env.close()
    print_summary(evals)
    print(f"[train] run directory: {run_dir}")
    return evals
