"""trailer-env: tractor-semitrailer dynamics (corrected thesis model and a nonlinear-tyre variant)
and Gymnasium environments for jackknife avoidance.

Registered ids (``import trailer_env`` registers them):

* ``trailer_env/TractorTrailerNonlinear-v3``: **the task**: v2 with its measured defects mended
  (the trailer's lane offset on the lane behind the tractor, feasible lane changes, the forward
  radar, the braking scenarios over-sampled; ``docs/env_v3.md``);
* ``trailer_env/TractorTrailer-v3``: its linear-tyre counterpart;
* ``trailer_env/TractorTrailerNonlinear-v2``: the truck as built (roll, load transfer, its own ABS)
  and a driver who brakes for a hazard (``docs/env_v2.md``); ``trailer_env/TractorTrailer-v2``
  its linear-tyre counterpart;
* ``trailer_env/TractorTrailerNonlinear-v1``: the jackknife-avoidance task of v1: a road-legal
  5-axle tractor with a 53 ft van on truck tyres, a stability system's brake channels,
  jackknife-prone episodes (``docs/env.md``);
* ``trailer_env/TractorTrailer-v1``: its linear counterpart (same vehicle and tyre law);
* ``trailer_env/TractorTrailer-v0``: the linear thesis model, steering only (exact zero-order hold);
* ``trailer_env/TractorTrailerNonlinear-v0``: the thesis vehicle, exact kinematics, Fiala tyres,
  braking events, steering only.

Every id has a native batched vector env: ``gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")``.
"""

import warnings

from gymnasium.envs.registration import register, registry

from trailer_env.tasks import MAX_EPISODE_STEPS, TASKS, ids, task, task_version

__version__ = "0.2.0"

#: the ids of each version (derived from :data:`trailer_env.tasks.TASKS`; code that behaves by
#: version asks :func:`task_version`)
V0_IDS = ids(0)
V1_IDS = ids(1)
ENV_IDS = tuple(TASKS)

# Gymnasium warns that an id is "out of date" whenever a higher version of its name is
# registered; here every version is its own task (trailer_env.tasks), none an old one
warnings.filterwarnings(
    "ignore", message=r".*The environment trailer_env/\S+ is out of date", category=DeprecationWarning
)

for _task in TASKS.values():
    if _task.env_id not in registry:
        register(
            id=_task.env_id,
            entry_point="trailer_env.envs.env:TractorTrailerEnv",
            vector_entry_point="trailer_env.envs.env:TractorTrailerVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=_task.kwargs,
        )

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "TASKS", "V0_IDS", "V1_IDS", "task", "task_version"]
