"""The physics subcommands of ``trailer-env``: analyse, simulate, make figures, pendulum inertias,
PBS-style measures, and compiling the numba kernels ahead of use.

Subcommands are registered in :data:`SUBCOMMANDS` as ``(name, add_parser)`` pairs; an
``add_<name>_parser(subparsers)`` function builds the subcommand's parser and sets its handler
(``parser.set_defaults(handler=run_<name>)``), a function ``(args) -> exit code``.  Another
module adds a subcommand with :func:`register_subcommand` before calling :func:`main`.

This module holds the registry, the top-level parser and :func:`main`, and re-exports the
argument plumbing of :mod:`trailer_env._cli_args` (:data:`PROG`, :class:`OneLineParser`, the
argument types, :func:`flag_name`).  The subcommands themselves are in
:mod:`trailer_env.cli_simulate` (simulate), :mod:`trailer_env.cli_reports` (analyze, figures,
inertia, pbs) and :mod:`trailer_env.cli_compile` (compile).

The ``trailer-env`` console script is :func:`agents.cli.main`: these subcommands plus
``bench``, ``evaluate`` and ``train``.  This package imports nothing from ``agents``;
``python -m trailer_env.cli`` runs the physics subcommands alone.

Bad input (unknown preset, speeds that are not positive numbers, ...) gives one line on stderr
naming the value and the allowed choices or range (:class:`OneLineParser`), and exit code 2,
without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from trailer_env._cli_args import (
    PROG,
    AddParser,
    Handler,
    OneLineParser,
    duration_arg,
    flag_name,
    speed_arg,
    speed_list_arg,
    steer_deg_arg,
    time_step_arg,
)
from trailer_env.analysis.manoeuvres import DivergedError
from trailer_env.cli_compile import add_compile_parser
from trailer_env.cli_reports import add_analyze_parser, add_figures_parser, add_inertia_parser, add_pbs_parser
from trailer_env.cli_simulate import add_simulate_parser

__all__ = [
    "PROG",
    "AddParser",
    "Handler",
    "OneLineParser",
    "duration_arg",
    "flag_name",
    "speed_arg",
    "speed_list_arg",
    "steer_deg_arg",
    "time_step_arg",
    "SUBCOMMANDS",
    "register_subcommand",
    "build_parser",
    "main",
]


# ---------------------------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------------------------
SUBCOMMANDS: list[tuple[str, AddParser]] = [
    ("analyze", add_analyze_parser),
    ("simulate", add_simulate_parser),
    ("figures", add_figures_parser),
    ("inertia", add_inertia_parser),
    ("pbs", add_pbs_parser),
    ("compile", add_compile_parser),
]


def register_subcommand(name: str, add_parser: AddParser) -> None:
    """Add a subcommand; ``add_parser(subparsers)`` must ``set_defaults(handler=...)``.

    :param name: subcommand name, not already registered
    :param add_parser: builds the subcommand's parser on the ``add_subparsers`` object
    """
    if any(n == name for n, _ in SUBCOMMANDS):
        raise ValueError(f"subcommand {name!r} is already registered")
    SUBCOMMANDS.append((name, add_parser))


def build_parser(subcommands: Sequence[tuple[str, AddParser]] | None = None) -> argparse.ArgumentParser:
    """The top-level parser with ``subcommands`` (default: every registered one).

    :param subcommands: ``(name, add_parser)`` pairs, e.g. these and those of another package
    """
    parser = OneLineParser(
        prog=PROG,
        description="Tractor-semitrailer dynamics (thesis model, corrected): analysis, manoeuvres, figures.",
    )
    from trailer_env import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for _name, add_parser in SUBCOMMANDS if subcommands is None else subcommands:
        add_parser(sub)
    return parser


def main(
    argv: Sequence[str] | None = None, subcommands: Sequence[tuple[str, AddParser]] | None = None
) -> int:
    """Run the CLI; return the exit code (2 for bad input, 1 if output cannot be written or a
    simulation diverged).

    :param argv: arguments without the program name (default: ``sys.argv[1:]``)
    :param subcommands: as in :func:`build_parser` (default: every registered one)
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(subcommands)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed usage and the error
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return int(args.handler(args))
    except (ValueError, KeyError) as exc:  # bad input found past argparse
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        print(f"{PROG} {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except DivergedError as exc:  # the model left its range: no output written
        print(f"{PROG} {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # e.g. `trailer-env analyze --json | head`
        sys.stdout = None  # no flush error at interpreter exit
        return 0
    except OSError as exc:  # cannot write the output directory or files
        print(f"{PROG} {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
