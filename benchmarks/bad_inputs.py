"""Run the env's bad-input probe (``tests/envs/test_bad_inputs.py``) and print how each bad call
is answered: ``clear`` (the conventional exception, naming the value), ``unclear`` (a
``TypeError``/``ValueError`` that does not name it), ``silent`` (accepted) or ``crash`` (another
exception, or a hang).

    python benchmarks/bad_inputs.py [-v]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "envs"))

from test_bad_inputs import CASES, probe  # noqa: E402


def main() -> None:
    counts = probe(verbose="-v" in sys.argv[1:])
    print(f"{len(CASES)} cases: " + ", ".join(f"{k} {v}" for k, v in counts.items()))


if __name__ == "__main__":
    main()
