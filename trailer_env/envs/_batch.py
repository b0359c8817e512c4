"""The batch kernels of a step function, written once for every task version.

A task version (v0/v1: :mod:`trailer_env.envs.kernels`, v2: :mod:`trailer_env.envs.v2.kernel`)
writes the step of one env as ``step_row(k, r, work)`` on a :class:`~typing.NamedTuple` of the
batch's arrays ``k``; :class:`BatchKernels` turns it into the functions the cores call: the
serial and the multi-threaded compiled loops over the batch, the compiled observation of one
env, and the same loop in plain Python (bit-identical results), called as ``fn(*arrays)``.
:func:`pack_constants` packs the task constants every step reads (its ``c`` vector).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import IntEnum
from typing import Any

import numpy as np

from trailer_env.physics import jackknife as jk
from trailer_env.physics._jitable import HAVE_NUMBA

__all__ = ["BatchKernels", "pack_constants", "stage"]


def stage(fn):
    """A stage of a step: :func:`~trailer_env.physics._jitable.jitable`, compiled without
    reference counting (passing the arrays' structure would otherwise count references to each
    of its arrays at every stage).  A stage allocates nothing: its scratch is the caller's
    ``work``."""
    if not HAVE_NUMBA:  # pragma: no cover
        return fn
    from numba.extending import register_jitable

    return register_jitable(_nrt=False)(fn)


#: the source of the batch loop, its parameters the fields of the structure ``Arrays`` in order
#: (positional parameters are the dispatcher's fast path: star arguments cost a tuple per
#: call); the structure is rebuilt inside, for free.  The class is held under the name
#: ``Arrays``, its own name: numba's threaded loop rebuilds the structure in each thread by the
#: class's ``__name__``, looked up under the name of the variable that holds the class.
_KERNEL_SOURCE = """
def make(Arrays, step_row, work_buffer, rng):
    def kernel({params}):
        k = Arrays({params})
        for r in rng(act.shape[0]):
            step_row(k, r, work_buffer(obs.shape[1]))

    return kernel
"""


def _make(arrays_cls, step_row, work_buffer, parallel):  # pragma: no cover - compiled code
    """The compiled loop of ``step_row`` over a batch (threaded with ``parallel``).

    The loop is a closure (numba keys a cached kernel by its bytecode and the contents of its
    closure: the serial and the threaded loop, and the loops of two task versions, are kept
    apart), compiled from :data:`_KERNEL_SOURCE` under this file's name (numba's cache lives
    beside a source file)."""
    import numba

    namespace: dict = {"__name__": __name__}
    source = _KERNEL_SOURCE.format(params=", ".join(arrays_cls._fields))
    exec(compile(source, __file__, "exec"), namespace)
    kernel = namespace["make"](arrays_cls, step_row, work_buffer, numba.prange if parallel else range)
    return numba.njit(cache=True, parallel=parallel)(kernel)


def _make_observe(arrays_cls, observe_row, work_buffer):  # pragma: no cover - compiled code
    """The compiled ``observe_row`` of one env."""
    import numba

    @numba.njit(cache=True)
    def observe_kernel(r, *arrays):  # star arguments: cheaper to dispatch than the NamedTuple
        k = arrays_cls(*arrays)
        return observe_row(k, r, work_buffer(k.obs.shape[1]))

    return observe_kernel


class BatchKernels:
    """The batch kernels of one step (see the module docstring).

    :param arrays_cls: the NamedTuple of the batch's arrays (fields ``act`` and ``obs`` among
        them: the batch size is ``act.shape[0]``, the observation size ``obs.shape[1]``)
    :param step_row: ``step_row(k, r, work)``, one step of env ``r`` (a :func:`stage`)
    :param observe_row: ``observe_row(k, r, work)``, the observation of env ``r``'s state
    :param work_buffer: ``work_buffer(n_obs)``, one env's scratch (``@jitable``)
    """

    def __init__(
        self, arrays_cls: type, step_row: Callable, observe_row: Callable, work_buffer: Callable
    ) -> None:
        if arrays_cls.__name__ != "Arrays":  # see _KERNEL_SOURCE
            raise ValueError(f"the arrays' structure must be a class named Arrays, not {arrays_cls.__name__}")
        self.arrays_cls = arrays_cls
        self.step_row = step_row
        self.observe_row = observe_row
        self.work_buffer = work_buffer
        self._kernels: dict[str, Any] = {}

    def compiled(self) -> dict[str, Any]:
        """The compiled kernels ``serial``, ``parallel`` and ``observe`` (built, or loaded from
        numba's cache, on first use)."""
        if not HAVE_NUMBA:
            raise ImportError("backend='numba' needs numba: pip install 'trailer-env[fast]'")
        if not self._kernels:
            a, w = self.arrays_cls, self.work_buffer
            self._kernels["serial"] = _make(a, self.step_row, w, False)
            self._kernels["parallel"] = _make(a, self.step_row, w, True)
            self._kernels["observe"] = _make_observe(a, self.observe_row, w)
        return self._kernels

    def observe(self, k: Any, r: int, use_numba: bool) -> Any:
        """``observe_row`` of env ``r`` (compiled with numba, else in Python; identical results)."""
        if use_numba:
            return self.compiled()["observe"](r, *k)
        return self.observe_row(k, r, self.work_buffer(k.obs.shape[1]))

    def batch_kernel(self, n: int, use_numba: bool, threaded: bool | None, min_batch: int) -> Callable:
        """The function that runs ``step_row`` for every env of a batch of ``n``, called as
        ``fn(*arrays)``: the threaded kernel (numba's threads) or the serial one, by
        ``threaded``, or (``None``) threaded from ``min_batch`` rows; without numba the Python
        loop.  Rows are independent: the same bits either way."""
        if use_numba:
            if threaded is None:
                threaded = n >= min_batch
            return self.compiled()["parallel" if threaded else "serial"]
        return self.python_batch

    def python_batch(self, *arrays: Any) -> None:
        """The batch loop in Python (one scratch buffer for every row)."""
        k = self.arrays_cls(*arrays)
        work = self.work_buffer(k.obs.shape[1])
        for r in range(k.act.shape[0]):
            self.step_row(k, r, work)


def pack_constants(index: type[IntEnum], cfg: Any, own: dict[Any, float]) -> np.ndarray:
    """The packed task constants of a step (the vector ``c``, indexed by the members of
    ``index``): the entries every task version has, from its config ``cfg`` and the default
    jackknife criteria, and the version's ``own`` entries (keyed by member).  Every member gets
    exactly one value."""
    crit = jk.JackknifeCriteria()
    common = {
        "DT": cfg.dt,
        "NSUB": cfg.n_substeps,
        "STEER_CMD_MAX": cfg.steer_cmd_max,
        "LANE_LIMIT": cfg.lane_limit,
        "W_LANE": cfg.w_lane,
        "W_ART": cfg.w_articulation,
        "W_STEER": cfg.w_steer,
        "W_RATE": cfg.w_steer_rate,
        "W_BRAKE": cfg.w_brake,
        "JK_PEN": cfg.jackknife_penalty,
        "DEP_PEN": cfg.departure_penalty,
        "STOP_SPEED": cfg.stop_speed,
        "ERR_LIMIT": crit.error_limit,
        "ABS_LIMIT": crit.absolute_limit,
        "SPIN_TAN": math.tan(crit.spin_slip_limit),
        "DS": cfg.road_ds,
        "COST_ART": cfg.cost_articulation,
        "COST_LANE": cfg.cost_lane_fraction,
    }
    values = {index[name]: v for name, v in common.items()}
    assert not set(values) & set(own), "an own constant repeats a common one"
    values.update(own)
    assert set(values) == set(index)
    c = np.zeros(len(index))
    for key, v in values.items():
        c[key] = v
    return c
