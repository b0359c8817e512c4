"""Compile the numba kernels ahead of use, into numba's on-disk cache (``trailer-env compile``).

With numba installed, the env's step, reset and sensor-noise kernels, and the physics' compiled
solves, are compiled on their first call and cached on disk (``cache=True``): beside the
modules in ``__pycache__``, or under ``NUMBA_CACHE_DIR``.  On a new install the first
``env.reset()`` therefore pays for the compilation, about a minute of one core for the v1
task, and every later process loads the kernels in about a second.  :func:`compile_kernels`
does that first call now, for every registered id, the single env and the native vector env
(serial and threaded), so that a container image, a cluster node or a fleet of Ray workers
that start together find the cache full instead of each compiling the same kernels.

Each part runs real episodes (random actions, with resets), so it compiles exactly what a user
of that path would; :func:`compile_counter` reports how many functions numba compiled rather
than loaded, and ``tests/envs/test_warmup.py`` checks, on an empty cache directory, that after
:func:`compile_kernels` those paths compile nothing.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from trailer_env.physics._jitable import HAVE_NUMBA


@dataclass(frozen=True)
class Part:
    """One part of :func:`compile_kernels`: its label, wall seconds and the number of functions
    numba compiled in it (0: all loaded from the cache, or compiled by an earlier part)."""

    label: str
    seconds: float
    compiled: int


@contextmanager
def compile_counter() -> Iterator[list[str]]:
    """A list that collects the name (``module.qualname``) of every function numba compiles,
    rather than loads from its cache, inside the ``with`` block, nested compilations included
    (numba's own helpers too)."""
    names: list[str] = []
    if not HAVE_NUMBA:
        yield names
        return
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            disp = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
            fn = getattr(disp, "py_func", None)
            names.append(f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(disp))}")

        def on_end(self, ev: Any) -> None:
            pass

    listener = _Listener()
    event.register("numba:compile", listener)
    try:
        yield names
    finally:
        event.unregister("numba:compile", listener)


def _episodes(env: Any, steps: int, seed: int) -> None:
    """``steps`` random-action steps of a single or vector env from ``reset(seed)``, with resets."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    vector = hasattr(env, "num_envs")
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if not vector and (term or trunc):
            env.reset()


def env_parts(env_ids: Sequence[str] | None = None, steps: int = 60) -> list[tuple[str, Callable[[], None]]]:
    """The parts of :func:`compile_kernels` for ``env_ids`` (default: every registered id): per
    id, the single env through ``gymnasium.make`` and the native vector env of 2 sub-envs,
    serial and threaded (the kernels the vector env threads from 512 sub-envs, and the SB3
    adapter from 16), ``steps`` random-action steps each; then the physics' compiled solves that
    a reset can leave to the Python path (the critical speed of a rear load, a steady turn)."""
    import gymnasium as gym

    import trailer_env

    ids = trailer_env.ENV_IDS if env_ids is None else tuple(env_ids)
    unknown = [i for i in ids if i not in trailer_env.ENV_IDS]
    if unknown:
        raise ValueError(f"unknown env id {unknown[0]!r}; choose from {', '.join(trailer_env.ENV_IDS)}")

    def single(env_id: str) -> Callable[[], None]:
        def run() -> None:
            env = gym.make(env_id)
            _episodes(env, steps, 0)
            env.close()

        return run

    def vector(env_id: str, threaded: bool) -> Callable[[], None]:
        def run() -> None:
            venv = gym.make_vec(
                env_id, num_envs=2, vectorization_mode="vector_entry_point", threaded=threaded
            )
            _episodes(venv, steps, 0)
            venv.close()

        return run

    parts: list[tuple[str, Callable[[], None]]] = []
    for env_id in ids:
        parts.append((f"{env_id}: single env", single(env_id)))
        parts.append((f"{env_id}: vector env, serial", vector(env_id, False)))
        parts.append((f"{env_id}: vector env, threaded", vector(env_id, True)))
    parts.append(("physics: critical speed, steady turn", _physics))
    return parts


def _physics() -> None:
    """The compiled solves of the Python API (also a reset's fallback): the critical-speed
    search of a rear load and the steady turn with and without friction."""
    from trailer_env.physics import linear, steady
    from trailer_env.physics import truck as trk

    rear = trk.loaded_vehicle(trk.US_5AXLE_53FT_VAN, trk.Payload(15000.0, 13.5, 3.0))
    linear.critical_speed(rear, u_max=30 / 1.05)
    steady.steady_turn(rear, 20.0, 0.003, mu=0.5)
    steady.steady_turn(rear, 20.0, 0.001)


#: parts other packages add (:func:`register_part`), run after :func:`env_parts`
EXTRA_PARTS: list[tuple[str, Callable[[], None]]] = []


def register_part(label: str, fn: Callable[[], None]) -> None:
    """Add a part to the default run of :func:`compile_kernels` (e.g. a controller's kernel)."""
    if any(lab == label for lab, _ in EXTRA_PARTS):
        raise ValueError(f"compile part {label!r} is already registered")
    EXTRA_PARTS.append((label, fn))


def compile_kernels(
    parts: Sequence[tuple[str, Callable[[], None]]] | None = None,
    progress: Callable[[Part], None] | None = None,
) -> list[Part]:
    """Run ``parts`` (default: :func:`env_parts` and :data:`EXTRA_PARTS`), each ``(label, fn)``,
    and time them.

    :param progress: called with each :class:`Part` as it finishes (e.g. to print it)
    :returns: the parts in order
    :raises ImportError: numba is not installed (the env then runs its numpy path: nothing to
        compile)
    """
    if not HAVE_NUMBA:
        raise ImportError("numba is not installed: the env runs its numpy path, nothing to compile")
    out = []
    for label, fn in [*env_parts(), *EXTRA_PARTS] if parts is None else parts:
        t = time.perf_counter()
        with compile_counter() as names, warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*out of date", category=DeprecationWarning)
            fn()
        part = Part(label, time.perf_counter() - t, len(names))
        out.append(part)
        if progress is not None:
            progress(part)
    return out


def cache_location() -> str:
    """Where numba caches the kernels: ``NUMBA_CACHE_DIR`` if set, else beside the modules."""
    from numba.core import config

    d = getattr(config, "CACHE_DIR", "")
    return str(d) if d else "__pycache__ beside the trailer_env modules (numba's default)"


__all__ = [
    "Part",
    "compile_counter",
    "compile_kernels",
    "env_parts",
    "register_part",
    "cache_location",
]
