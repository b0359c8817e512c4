"""The ``trailer-env`` console script (:func:`main`).

Its subcommands: the physics ones of :mod:`trailer_env.cli` (analyze, simulate, figures,
inertia, pbs, compile) and ``bench`` (the fixed benchmark), ``evaluate`` (one-episode reports),
``train`` (PPO training, ``train.py``'s arguments) and ``sweep``.  The parsers read the controller
names from :data:`agents.controllers.registry.CONTROLLERS`; the benchmark, the training and
stable-baselines3 are imported by the subcommands that use them.

This module holds ``train``, ``sweep``, the registry of these subcommands, :func:`build_parser`,
:func:`main` and the LQR's part of ``trailer-env compile``; ``bench`` is in
:mod:`agents.cli_bench`, ``evaluate`` in :mod:`agents.cli_evaluate` and their argument types in
:mod:`agents._cli_args`.  The public names of those two modules are importable from here too.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.cli_bench import add_bench_parser, default_episodes, run_bench
from agents.cli_evaluate import add_evaluate_parser, run_evaluate
from agents.controllers.registry import make_controller
from trailer_env import cli as physics_cli
from trailer_env.envs import warmup
from trailer_env.tasks import ids

__all__ = [
    "SUBCOMMANDS",
    "add_bench_parser",
    "add_evaluate_parser",
    "add_sweep_parser",
    "add_train_parser",
    "build_parser",
    "default_episodes",
    "main",
    "run_bench",
    "run_evaluate",
    "run_train",
    "subcommands",
]


# ---------------------------------------------------------------------------------------------
# train
# ---------------------------------------------------------------------------------------------
def add_train_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``train ...``: listed in the help; :func:`main` hands its arguments to :func:`run_train`."""
    p = subparsers.add_parser(
        "train", help="train PPO (train.py; see trailer-env train --help)", add_help=False
    )
    p.set_defaults(handler=lambda args: run_train([]))
    return p


def run_train(rest: Sequence[str]) -> int:
    """``trailer-env train ARGS``: ``train.py``'s arguments (:func:`agents.training.args.parse_args`).

    :return: the exit code (argparse's for ``--help`` and bad flags, 130 on Ctrl-C, else 0)
    """
    from agents.training.args import parse_args

    try:
        try:
            args = parse_args(list(rest), prog=f"{physics_cli.PROG} train")
            from agents.training import run
        except ImportError as exc:  # the core install: no stable-baselines3 or torch
            print(f"{physics_cli.PROG} train: {exc.name or exc} is not installed; training needs the "
                  "rl extra: pip install 'trailer-env[rl]'", file=sys.stderr)  # fmt: skip
            return 2
        run.train(args)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    return 0


# ---------------------------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------------------------
#: the subcommands of this module, after the physics ones of :data:`trailer_env.cli.SUBCOMMANDS`
SUBCOMMANDS: list[tuple[str, physics_cli.AddParser]] = [
    ("bench", add_bench_parser),
    ("evaluate", add_evaluate_parser),
    ("train", add_train_parser),
]


# sweep (agents/training/sweep.py): seeds x hyperparameter grids on Ray Tune, each trial a training run
def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    from agents.training.sweep import add_sweep_parser as add

    return add(subparsers)


SUBCOMMANDS.append(("sweep", add_sweep_parser))


def _compile_controllers() -> None:
    """The compiled steering of the LQR (the ESC's, hence the oracle's base policy's) on a
    batch of v1 observations, float32 as the envs give them and float64."""
    import gymnasium as gym

    from trailer_env.envs.env import TractorTrailerVectorEnv

    spec = gym.spec(ids(1, "nonlinear")[0])  # any id would do: the LQR compiles per dtype
    venv = TractorTrailerVectorEnv(2, **spec.kwargs)
    obs, _ = venv.reset(seed=0)
    ctrl = make_controller("lqr", venv.config)
    ctrl.predict(obs, deterministic=True)  # one signature per observation dtype, not per id
    ctrl.predict(obs.astype(np.float64), deterministic=True)
    venv.close()


warmup.register_part("agents: LQR steering (ESC, oracle base policy)", _compile_controllers)


def subcommands() -> list[tuple[str, physics_cli.AddParser]]:
    """Every subcommand of ``trailer-env``: the physics ones (as registered now), then these."""
    return [*physics_cli.SUBCOMMANDS, *SUBCOMMANDS]


def build_parser() -> argparse.ArgumentParser:
    """The ``trailer-env`` parser with every subcommand."""
    return physics_cli.build_parser(subcommands())


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``trailer-env``; return the exit code (2 for bad input, 1 if output cannot be written).

    :param argv: arguments without the program name (default: ``sys.argv[1:]``)
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["train"]:  # train owns its arguments (one dataclass, see trailer-env train --help)
        return run_train(argv[1:])
    return physics_cli.main(argv, subcommands())


if __name__ == "__main__":
    sys.exit(main())
