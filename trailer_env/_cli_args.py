"""The argument plumbing shared by the ``trailer-env`` subcommands: the program name, the parser
class whose errors are one line (:class:`OneLineParser`), the argument types that check a number
against its range (``speed_arg``, ``duration_arg``, ...), the ``--preset`` option and
:func:`flag_name`.

:mod:`trailer_env.cli` re-exports the public names; the subcommand modules
(:mod:`trailer_env.cli_simulate`, :mod:`trailer_env.cli_reports`, :mod:`trailer_env.cli_compile`)
import them from here, so that :mod:`trailer_env.cli` can import those modules.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any, NoReturn

from trailer_env.analysis.manoeuvres import MAX_DURATION, MAX_SPEED, MAX_STEER
from trailer_env.physics.presets import PRESETS

PROG = "trailer-env"
Handler = Callable[[argparse.Namespace], int]
AddParser = Callable[[Any], argparse.ArgumentParser]  # argument: the ``add_subparsers`` object


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr (``PROG CMD: error: ...``), exit 2.

    Its subparsers are of the same class (``add_subparsers`` uses the parser's own class).
    """

    def error(self, message: str) -> NoReturn:
        """Print ``message`` on one line (pointing to ``--help``) and exit with code 2."""
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


# ---------------------------------------------------------------------------------------------
# Argument types (argparse turns their ArgumentTypeError into "error: argument ...", exit 2)
# ---------------------------------------------------------------------------------------------
def number_arg(text: str, what: str, lo: float, hi: float, *, lo_open: bool, unit: str) -> float:
    """``text`` as a finite number in ``(lo, hi]`` (``lo_open``) or ``[lo, hi]``; else an
    ``ArgumentTypeError`` naming ``what``, the value and the range in ``unit``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} {text!r} is not a number") from None
    if not (math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi):
        bracket = "(" if lo_open else "["
        raise argparse.ArgumentTypeError(
            f"{what} {text!r} is out of range: allowed {bracket}{lo:g}, {hi:g}] {unit}"
        )
    return value


def speed_arg(text: str) -> float:
    """A forward speed in (0, 100] m/s."""
    return number_arg(text, "speed", 0.0, MAX_SPEED, lo_open=True, unit="m/s")


def speed_list_arg(text: str) -> list[float]:
    """Comma-separated forward speeds, each in (0, 100] m/s, e.g. ``4,10,25``."""
    items = [s.strip() for s in text.split(",")]
    if not text.strip() or any(not s for s in items):
        raise argparse.ArgumentTypeError(
            f"bad speeds list {text!r}: expected comma-separated numbers in (0, {MAX_SPEED:g}] m/s, "
            "e.g. 4,10,25"
        )
    return [speed_arg(s) for s in items]


def steer_deg_arg(text: str) -> float:
    """A steer amplitude in degrees, within +-45 deg."""
    lim = math.degrees(MAX_STEER)
    return number_arg(text, "steer angle", -lim, lim, lo_open=False, unit="deg")


def duration_arg(text: str) -> float:
    """A simulated duration in (0, 3600] s."""
    return number_arg(text, "duration", 0.0, MAX_DURATION, lo_open=True, unit="s")


def time_step_arg(text: str) -> float:
    """An output sample interval in (0, 1] s."""
    return number_arg(text, "time step", 0.0, 1.0, lo_open=True, unit="s")


def add_preset_arg(parser: argparse.ArgumentParser) -> None:
    """The ``--preset`` option: a parameter set or a truck (default ``thesis-mack``)."""
    from trailer_env.physics.truck import TRUCKS

    parser.add_argument(
        "--preset",
        default="thesis-mack",
        choices=[*PRESETS, *TRUCKS],
        help="parameter set (default: %(default)s); a truck preset is taken at its nominal load",
    )


def flag_name(field: str) -> str:
    """The command-line flag of a field or option name: ``brake_time`` -> ``--brake-time``."""
    return "--" + field.replace("_", "-")
