"""Which floating-point platform this process computes on.

The env's numbers are exact functions of its inputs on one platform, but not across platforms:
numpy's and scipy's OpenBLAS pick their kernels by CPU (an AVX-512 machine and an AVX2 machine
round the small matrix solves, eigenvalues and matrix exponentials of a reset differently, in
the last bits), and numba compiles for the host CPU.  Stored results that are replayed bit for
bit (golden values, stored oracle episodes, shipped models' ``eval.json``) record the platform
they were made on; elsewhere they can only be compared within a tolerance.
"""

from __future__ import annotations

import platform

import numpy as np


def numerics_platform() -> str:
    """``<machine>-<level>`` with the x86-64 micro-architecture level numpy detects
    (``x86_64-v4``: AVX-512; ``x86_64-v3``: AVX2 and FMA; ``x86_64-v2``), then the numpy,
    scipy and numba versions; e.g. ``x86_64-v3 numpy 2.4.6 scipy 1.17.1 numba 0.68.1``."""
    machine = platform.machine().lower() or "unknown"
    level = ""
    try:
        from numpy._core._multiarray_umath import (  # type: ignore[import-not-found]
            __cpu_features__ as feats,
        )
    except ImportError:  # pragma: no cover - numpy < 2
        feats = {}
    if machine in ("x86_64", "amd64"):
        machine = "x86_64"
        level = next((f"-v{k}" for k in (4, 3, 2) if feats.get(f"X86_V{k}")), "-v1")
    versions = [f"numpy {np.__version__}"]
    for name in ("scipy", "numba"):
        try:
            mod = __import__(name)
            versions.append(f"{name} {mod.__version__}")
        except ImportError:  # pragma: no cover - optional
            versions.append(f"{name} none")
    return f"{machine}{level} " + " ".join(versions)


def platform_level(key: str) -> str:
    """The CPU part of a :func:`numerics_platform` key (``x86_64-v3``)."""
    return key.split(" ")[0]
