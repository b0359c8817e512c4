"""A digest of what the task *does*: the behaviour fingerprint of a configuration.

:func:`dynamics_digest` runs a fixed battery through :class:`~trailer_env.envs.core.BatchCore`
(the code every env and the oracle's rollouts step with) and hashes every number it produces:
64 episodes drawn from fixed seeds and the episodes that replace them as they end, 300 steps
each, half of the rows with the neutral action (they live long enough to reach the driver's
braking and the gusts of the event window), half with uniform random actions on every channel
(locks, releases, jackknifes, departures).  It hashes the draw of every episode (its record,
road, plant vector, disturbance schedules, ZOH matrices), and after every step the
observations, rewards, terminations, event classes, states, results, brake states and
articulation histories, all bit for bit.

Stored results keyed on it (the oracle's, :func:`agents.benchmark.oracle_store.behaviour_digest`)
stay current through a refactor or speed-up that keeps every bit of the behaviour, and go stale when any of
it moves: in the kernel, the batch core, the episode draws or the physics below them.  What the
battery does not reach (a branch no row of it takes) it cannot see; the golden tests of the
registered ids (``tests/envs/test_golden*.py``) guard the same behaviour independently.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from typing import Any

import numpy as np

from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.envs.core import BatchCore
from trailer_env.envs.layout import neutral_action

ROWS = 64  #: episodes advanced together
STEPS = 300  #: control steps of the battery (one full episode length)
SEED = 31_415_926  #: row ``i`` is seeded with ``SEED + i``, the actions with ``SEED``
#: per-env arrays of an episode's draw, hashed at each reset
_DRAW_ARRAYS = ("K", "P", "Ad", "Bd", "Arow", "Brow", "gust", "brake", "drv", "bias", "psi_q", "speed0")
#: per-env arrays the step writes, hashed after every step
_STEP_ARRAYS = ("lin", "nl", "obs", "res", "prev_a", "prev_art", "t", "ay", "ax", "brk", "hist", "hist_len")


def _as_hashed(record: dict[str, Any]) -> dict[str, Any]:
    """An episode record with its values for what there is not as ``None``, the form the digest
    has always hashed: the record's convention for them (inf, 0, ``"none"``) is not behaviour,
    so the stored results keyed on the digest stay current through it."""
    out = dict(record)
    inf = float("inf")
    gust = out.get("gust")
    if isinstance(gust, tuple) and gust[0] == inf:
        out["gust"] = None
        if "gust_per_trailer_mass" in out:
            out["gust_per_trailer_mass"] = None
    if out.get("brake_start") == inf:
        out.update(
            dict.fromkeys(("brake_start", "brake_duration", "brake_pressure", "lock_axle", "brake_in_bend"))
        )
    brake = out.get("brake")
    if isinstance(brake, tuple) and brake[0] == inf:
        out["brake"] = None
    for key in ("lock_axle", "critical_mode"):
        if out.get(key) == "none":
            out[key] = None
    if out.get("critical_speed") == inf:
        out["critical_speed"] = None
    if out.get("mu") == inf:
        out["mu"] = None
    return out


def dynamics_digest(cfg: TrailerEnvConfig, max_steps: int = 300) -> str:
    """16 hex digits of the SHA-256 of the battery's numbers under ``cfg`` (module docstring);
    ``cfg.backend`` is ignored (the numba and Python paths are bit-identical)."""
    return battery_digest(dataclasses.replace(cfg, backend="auto"), int(max_steps))


@functools.lru_cache(maxsize=8)
def battery_digest(cfg: TrailerEnvConfig, max_steps: int = 300, rows: int = ROWS, steps: int = STEPS) -> str:
    """The digest of a battery of ``rows`` rows and ``steps`` steps on ``cfg`` as given
    (backend included; :func:`dynamics_digest` is the one of the full battery)."""
    core = BatchCore(cfg, rows, max_steps)
    core.rngs = [np.random.default_rng(SEED + i) for i in range(rows)]
    h = hashlib.sha256()
    arrays = core.arrays

    def reset(i: int) -> None:
        core.reset_one(i)
        h.update(json.dumps(_as_hashed(core.episode[i]), sort_keys=True, default=repr).encode())
        for name in _DRAW_ARRAYS:
            h.update(np.ascontiguousarray(getattr(arrays, name)[i]).tobytes())
        h.update(core.last_obs[i].tobytes())

    for i in range(rows):
        reset(i)
    rng = np.random.default_rng(SEED)
    random_rows = np.arange(rows) % 2 == 1
    neutral = neutral_action(cfg).astype(np.float64)
    for _ in range(steps):
        a = np.tile(neutral, (rows, 1))
        a[random_rows] = rng.uniform(-1.0, 1.0, (int(random_rows.sum()), core.n_act))
        _, reward, terminated = core.step(a)
        h.update(reward.tobytes())
        h.update(terminated.tobytes())
        h.update(core.cls.tobytes())
        for name in _STEP_ARRAYS:
            h.update(np.ascontiguousarray(getattr(arrays, name)).tobytes())
        for ended in np.nonzero(terminated | (core.t >= max_steps))[0]:
            reset(int(ended))
    return h.hexdigest()[:16]
