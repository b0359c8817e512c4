"""What each registered task version is, said once: the table :data:`TASKS`.

Every id is one :class:`Task`: its version, its model and the settings it registers on top of
the :class:`~trailer_env.envs.config.TrailerEnvConfig` defaults.  Code that behaves by task
version asks :func:`task_version` (or reads a configuration field), never a tuple of ids;
adding a version is one entry here plus its settings.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from trailer_env.envs.config import V1_SETTINGS, V2_SETTINGS, V3_SETTINGS

NAMESPACE = "trailer_env"
MAX_EPISODE_STEPS = 300  #: 30 s at the control period of 0.1 s


@dataclass(frozen=True)
class Task:
    """One registered id: ``trailer_env/<name>-v<version>``."""

    name: str  #: ``TractorTrailer`` (linear model) or ``TractorTrailerNonlinear``
    version: int
    model: str  #: ``"linear"`` or ``"nonlinear"``
    settings: Mapping[str, Any] = field(default_factory=dict)  #: registration kwargs beyond ``model``
    summary: str = ""

    @property
    def env_id(self) -> str:
        return f"{NAMESPACE}/{self.name}-v{self.version}"

    @property
    def kwargs(self) -> dict[str, Any]:
        """The keyword arguments the id is registered with."""
        return {"model": self.model, **self.settings}


def _pair(version: int, settings: Mapping[str, Any], summary: str) -> tuple[Task, Task]:
    frozen = MappingProxyType(dict(settings))
    return (
        Task("TractorTrailer", version, "linear", frozen, summary + " (linear model)"),
        Task("TractorTrailerNonlinear", version, "nonlinear", frozen, summary),
    )


#: Every registered task, linear before nonlinear within a version.
TASKS: dict[str, Task] = {
    t.env_id: t
    for t in (
        *_pair(0, {}, "the thesis vehicle, steering only"),
        *_pair(1, V1_SETTINGS, "a road-legal 5-axle truck, steering and brake channels"),
        *_pair(
            2, V2_SETTINGS, "the truck as built (roll, load transfer, ABS), a driver who brakes for a hazard"
        ),
        *_pair(
            3,
            V3_SETTINGS,
            "v2 with its measured defects mended: the lane rule, feasible lane changes, the forward radar",
        ),
    )
}


def task(env_id: str) -> Task:
    """The :class:`Task` of a registered id (``KeyError`` naming the valid ids otherwise)."""
    try:
        return TASKS[env_id]
    except KeyError:
        raise KeyError(f"unknown env id {env_id!r}; choose one of {list(TASKS)}") from None


def task_version(env_id: str) -> int:
    """The task version of a registered id (0, 1, ...)."""
    return task(env_id).version


def drives_yawroll(env_id: str) -> bool:
    """Whether the id runs the yaw-roll plant with the driver and the stability system's channels
    (v2 and every later version): the ids whose benchmark, oracle and metrics are the v2 ones."""
    return task(env_id).settings.get("plant") == "yawroll"


def ids(version: int | None = None, model: str | None = None) -> tuple[str, ...]:
    """The registered ids, optionally of one version and/or one model, in table order."""
    return tuple(
        t.env_id
        for t in TASKS.values()
        if (version is None or t.version == version) and (model is None or t.model == model)
    )


def counterpart(env_id: str, model: str) -> str:
    """The id of the same version on the other model (``model`` ``"linear"``/``"nonlinear"``)."""
    v = task_version(env_id)
    found = ids(v, model)
    if not found:
        raise KeyError(f"version {v} has no {model} id")
    return found[0]


def versions() -> tuple[int, ...]:
    """The registered versions, ascending."""
    return tuple(sorted({t.version for t in TASKS.values()}))
