"""Every sub-env's sensor noise of a step in one compiled call, from the sub-envs' own generators.

A batch step draws two standard normals (articulation, articulation rate) from each sub-env's
``numpy.random.Generator``.  One ``rng.standard_normal(out=row)`` per sub-env costs about 1 us
of Python each, about a fifth of a step at N = 4096.  numba compiles ``Generator`` methods on
the generator's own bit generator (through its ``ctypes`` interface, the state numpy's
methods advance), and its ``standard_normal`` is numpy's ziggurat with numpy's tables.  So
:func:`fill` gives numpy's draws, bit for bit, and leaves every generator in the state numpy's
calls would have left it in (the ziggurat's rare branches call libm's ``exp`` and ``log``, as
numpy's C code does); ``tests/envs/test_noise.py`` checks both, on those branches too.  It is
used wherever numba is: nothing here depends on the CPU.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trailer_env.physics._jitable import HAVE_NUMBA
from trailer_env.physics._linjit import lazy_njit


def _fill_py(gens, skip, out):  # pragma: no cover - compiled by numba
    """``out[i] = gens[i].standard_normal(out.shape[1])`` for every ``i`` not in ``skip``
    (whose rows become zeros and whose generators are not drawn from)."""
    for i in range(out.shape[0]):
        if skip[i]:
            for j in range(out.shape[1]):
                out[i, j] = 0.0
        else:
            g = gens[i]
            for j in range(out.shape[1]):
                out[i, j] = g.standard_normal()


fill = lazy_njit(_fill_py)


def _first_py(x):  # pragma: no cover - compiled by numba
    out = List()
    out.append(x)
    return out


def _push_py(out, x):  # pragma: no cover - compiled by numba
    out.append(x)


if HAVE_NUMBA:  # the global of the two above
    from numba.typed import List

_first, _push = lazy_njit(_first_py), lazy_njit(_push_py)


def typed_list(items: Any) -> Any:
    """``numba.typed.List(items)`` (a non-empty sequence of one type), built by two compiled
    functions of this module, which numba's cache keeps: ``List(items)`` itself runs numba's
    own compiled helpers, which numba never caches, so each process compiled them again
    (about a second)."""
    out = _first(items[0])
    for x in items[1:]:
        _push(out, x)
    return out


def generators(rngs: tuple[Any, ...]) -> Any | None:
    """The argument of :func:`fill` for ``rngs`` (a numba typed list holding them), or ``None``
    where the compiled draw does not apply: numba missing, or a generator that is not a
    ``numpy.random.Generator``."""
    if not HAVE_NUMBA or not all(type(g) is np.random.Generator for g in rngs):
        return None
    return typed_list(rngs)
