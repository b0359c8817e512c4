"""trailer-env: tractor-semitrailer dynamics (corrected thesis model and a nonlinear-tyre variant)
and Gymnasium environments for jackknife avoidance.

Registered ids (``import trailer_env`` registers them):

* ``trailer_env/TractorTrailer-v0``: the linear thesis model (exact zero-order hold);
* ``trailer_env/TractorTrailerNonlinear-v0``: exact kinematics, Fiala tyres, braking events.

Both have a native batched vector env: ``gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")``.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_IDS = ("trailer_env/TractorTrailer-v0", "trailer_env/TractorTrailerNonlinear-v0")
MAX_EPISODE_STEPS = 300

for _id, _model in zip(ENV_IDS, ("linear", "nonlinear"), strict=True):
    if _id not in registry:
        register(
            id=_id,
            entry_point="trailer_env.envs.env:TractorTrailerEnv",
            vector_entry_point="trailer_env.envs.env:TractorTrailerVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs={"model": _model},
        )
