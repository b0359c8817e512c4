"""The env's compiled twins: the v1 reset of many sub-envs in two compiled calls
(:mod:`~trailer_env.envs.compiled.reset`, its constant vector in
:mod:`~trailer_env.envs.compiled.constants`) and the sensor-noise draw of a batch
(:mod:`~trailer_env.envs.compiled.noise`).

They run with numba installed and call the physics and the draw stages the Python reset calls
(:mod:`trailer_env.physics.loading`, :func:`~trailer_env.physics.plant_params.pack_plant`, the
stage functions of :mod:`trailer_env.envs.episode`, :func:`~trailer_env.envs.kernels.start_row`):
nothing in them is a second implementation of the reset's physics.
"""
