"""trailer-env: tractor-semitrailer dynamics (corrected thesis model and a nonlinear-tyre variant)
and Gymnasium environments for jackknife avoidance.

Registered ids (``import trailer_env`` registers them):

* ``trailer_env/TractorTrailerNonlinear-v1``: **the jackknife-avoidance task**: a road-legal
  5-axle tractor with a 53 ft van on truck tyres, a stability system's brake channels,
  jackknife-prone episodes (``docs/env.md``);
* ``trailer_env/TractorTrailer-v1``: its linear counterpart (same vehicle and tyre law);
* ``trailer_env/TractorTrailer-v0``: the linear thesis model, steering only (exact zero-order hold);
* ``trailer_env/TractorTrailerNonlinear-v0``: the thesis vehicle, exact kinematics, Fiala tyres,
  braking events, steering only.

Every id has a native batched vector env: ``gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")``.
"""

from gymnasium.envs.registration import register, registry

from trailer_env.envs.config import V1_SETTINGS

__version__ = "0.2.0"

V0_IDS = ("trailer_env/TractorTrailer-v0", "trailer_env/TractorTrailerNonlinear-v0")
V1_IDS = ("trailer_env/TractorTrailer-v1", "trailer_env/TractorTrailerNonlinear-v1")
ENV_IDS = V0_IDS + V1_IDS
MAX_EPISODE_STEPS = 300

for _ids, _extra in ((V0_IDS, {}), (V1_IDS, V1_SETTINGS)):
    for _id, _model in zip(_ids, ("linear", "nonlinear"), strict=True):
        if _id not in registry:
            register(
                id=_id,
                entry_point="trailer_env.envs.env:TractorTrailerEnv",
                vector_entry_point="trailer_env.envs.env:TractorTrailerVectorEnv",
                max_episode_steps=MAX_EPISODE_STEPS,
                kwargs={"model": _model, **_extra},
            )
