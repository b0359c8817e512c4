"""Golden records per floating-point platform, and how a run is held to them.

A golden file ``golden/<name>.<cpu level>.json`` holds ``{"platform": key, "values": ...}``
with ``key`` from :func:`trailer_env._platform.numerics_platform`.  On the platform of a record
the values are compared bit for bit (digests of every observation, reward and info; a digest
a platform's record leaves out, with a ``note`` saying why, is not compared there).  On a
platform without a record the bits cannot agree (OpenBLAS rounds a reset's small solves,
eigenvalues and matrix exponentials by CPU), so the run is held to the reference record
(:data:`REFERENCE`) within a tolerance: every episode's length and end exactly, its return to
``RTOL``.  Record a platform (only in a commit that says so)::

    python tests/envs/test_golden.py --write      # v0
    python tests/envs/test_golden_v1.py --write   # v1
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from trailer_env._platform import numerics_platform, platform_level

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
REFERENCE = "x86_64-v3"  #: the CPU level whose records every platform is held to within RTOL
RTOL = 1e-6  #: relative tolerance of returns across platforms (the measured spread is ~1e-9)
PLATFORM = numerics_platform()


def records(name: str) -> dict[str, dict[str, Any]]:
    """``{platform key: values}`` of every recorded platform of golden set ``name``."""
    out = {}
    for path in sorted(GOLDEN_DIR.glob(f"{name}.*.json")):
        data = json.loads(path.read_text())
        out[data["platform"]] = data["values"]
    return out


def expected(name: str) -> tuple[dict[str, Any], bool]:
    """``(values, exact)``: this platform's record (compared bit for bit), else the
    reference record (compared within the tolerance)."""
    recs = records(name)
    if PLATFORM in recs:
        return recs[PLATFORM], True
    ref = [v for k, v in recs.items() if platform_level(k) == REFERENCE]
    assert ref, f"no {REFERENCE} record of golden set {name!r} in {GOLDEN_DIR}"
    return ref[0], False


def write(name: str, values: dict[str, Any]) -> Path:
    """Record ``values`` as this platform's golden set ``name``."""
    path = GOLDEN_DIR / f"{name}.{platform_level(PLATFORM)}.json"
    path.write_text(json.dumps({"platform": PLATFORM, "values": values}, indent=1, sort_keys=True) + "\n")
    return path


#: what every exact record holds; other digests (``infos``) may be left out of a platform's
#: record when they could not be re-recorded there (the file's ``note`` says why)
REQUIRED = ("obs", "return")


def _recorded(got: dict[str, Any], want: dict[str, Any]) -> dict[str, Any]:
    """``got`` restricted to the keys of the record ``want`` (which holds at least
    :data:`REQUIRED`)."""
    missing = [k for k in REQUIRED if k not in want]
    assert not missing, f"golden record without {missing}"
    return {k: got[k] for k in want}


def close(got: str | float, want: str | float) -> bool:
    """Returns (floats or their repr strings) equal within :data:`RTOL`."""
    g, w = float(got), float(want)
    return math.isclose(g, w, rel_tol=RTOL, abs_tol=RTOL)


def check_episode(got: dict[str, Any], want: dict[str, Any], exact: bool, what: str) -> None:
    """An episode record (``length``, ``end``, ``return``, digests) against its golden one."""
    if exact:
        assert _recorded(got, want) == want, what
        return
    assert (got["length"], got.get("end")) == (want["length"], want.get("end")), what
    assert close(got["return"], want["return"]), f"{what}: return {got['return']} vs {want['return']}"


def check_run(got: dict[str, Any], want: dict[str, Any], exact: bool) -> None:
    """A vector-env run record (``return``, digests) against its golden one."""
    if exact:
        assert _recorded(got, want) == want
    else:
        assert close(got["return"], want["return"]), (got["return"], want["return"])
