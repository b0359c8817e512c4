"""What the benchmark runs on each task version, said once: the table :data:`SUITES`.

Code that behaves by task version asks :func:`suites_of` (or :func:`jackknife_suite_ids`),
never a tuple of ids; a new task version is one entry here.

=================  ====================================================================
``default_episodes``  random test episodes of ``trailer-env bench`` without ``--episodes``
``scenarios``         the named scripted scenarios (:mod:`agents.benchmark.scenarios`) apply
``strata``            test episodes get their stratum (:mod:`agents.benchmark.strata`) and the
                      version's figures (:mod:`agents.benchmark.bench_v1`: tail risk, the gap to
                      the oracle, per-stratum tables and plots)
``jackknife_models``  the models whose id runs the scripted jackknife suite
                      (:mod:`agents.benchmark.jackknife_suite`) by default
=================  ====================================================================
"""

from __future__ import annotations

from dataclasses import dataclass

from trailer_env.tasks import TASKS, task, task_version

__all__ = ["VersionSuites", "SUITES", "suites_of", "jackknife_suite_ids", "runs_jackknife_suite"]


@dataclass(frozen=True)
class VersionSuites:
    """What ``trailer-env bench`` runs on the ids of one task version (module docstring)."""

    default_episodes: int
    scenarios: bool
    strata: bool
    jackknife_models: tuple[str, ...] = ()


#: per task version (:data:`trailer_env.tasks.TASKS`)
SUITES: dict[int, VersionSuites] = {
    0: VersionSuites(default_episodes=100, scenarios=True, strata=False),
    1: VersionSuites(default_episodes=1000, scenarios=False, strata=True, jackknife_models=("nonlinear",)),
    2: VersionSuites(default_episodes=1000, scenarios=False, strata=False),
    3: VersionSuites(default_episodes=1000, scenarios=False, strata=False),
}


def suites_of(env_id: str) -> VersionSuites:
    """The :class:`VersionSuites` of a registered id's task version."""
    version = task_version(env_id)  # KeyError naming the valid ids for an unknown one
    try:
        return SUITES[version]
    except KeyError:
        raise KeyError(f"no benchmark suites for task version {version} ({env_id})") from None


def runs_jackknife_suite(env_id: str) -> bool:
    """Whether ``env_id`` runs the scripted jackknife suite."""
    return task(env_id).model in suites_of(env_id).jackknife_models


def jackknife_suite_ids() -> tuple[str, ...]:
    """The registered ids that run the jackknife suite, in table order."""
    return tuple(i for i in TASKS if runs_jackknife_suite(i))
