"""Gymnasium environments: lane keeping with jackknife avoidance, single and natively batched.

This module holds the single env, :class:`TractorTrailerEnv`.  The vector env,
:class:`~trailer_env.envs.vector_env.TractorTrailerVectorEnv`, is in
:mod:`trailer_env.envs.vector_env` and importable from here, where the registration's entry points
(``trailer_env.envs.env:TractorTrailerEnv`` and ``trailer_env.envs.env:TractorTrailerVectorEnv``)
name both; the checks of settings, actions and seeds are in :mod:`trailer_env.envs._inputs`.
"""

from __future__ import annotations

import textwrap
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from trailer_env.envs._inputs import _check_seed, _make_config, _single_action
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.envs.contracts import action_index, make_core, neutral_action, obs_bounds, obs_layout
from trailer_env.envs.layout import observation_table
from trailer_env.envs.vector_env import TractorTrailerVectorEnv

__all__ = ["TractorTrailerEnv", "TractorTrailerVectorEnv"]


class TractorTrailerEnv(gym.Env):
    """
    ## Description
    A tractor-semitrailer (thesis Mack CXN 603 with a 53 ft trailer) drives along a road lane of
    random straights and bends at constant speed.  The agent steers to keep the lane without
    letting the combination jackknife, swing its trailer or spin out.  The trailer's payload
    (mass, fore-aft position and extent), the speed (across the preset's critical speed), the
    road friction, the bends and the disturbances (initial perturbation, side-wind gusts and,
    on the nonlinear model, braking events that can lock an axle) are drawn per episode.  The
    ``linear`` model is the corrected thesis 3-DOF model, stepped exactly (matrix exponential);
    the ``nonlinear`` model has exact large-angle kinematics and saturating tyres (RK4).

    ## Action Space
    ``Box(-1, 1, (1,), float32)``: normalised steering command; ``steer_cmd_max`` (0.1 rad)
    road-wheel angle at +-1, through the plant's steering actuator (lag, rate limit, lock).

    ## Observation Space
    ``Box(float32)`` with finite bounds, physical units (see ``docs/env.md``; generated from
    :data:`trailer_env.envs.layout.OBSERVATION`, K = ``len(preview_times)``):

    {observation_table}

    ## Rewards
    Per step: ``w_lane (1 - min((e_y / lane_limit)^2, 1))`` minus ``w_articulation`` per degree
    of *growth* of the observed articulation error ``|psi_obs - psi_ss|`` (``psi_ss`` the steady
    value the observed curvature implies), minus ``w_steer a^2 + w_steer_rate (a - a_prev)^2``;
    terminal penalties ``jackknife_penalty`` and ``departure_penalty``.  Every term is in
    ``info`` (``reward_lane``, ``reward_articulation``, ``reward_steer``, ``reward_terminal``).

    ## Starting State
    On the lane centre line at the start of a 30 m straight, with small random offset, heading
    error and articulation, zero yaw rates.

    ## Episode End
    Termination: jackknife (``|psi - psi_ss| > 30 deg`` or ``|psi| > 60 deg``), spin-out
    (tractor body slip > 30 deg, nonlinear model), or lane departure (tractor cg or trailer axle
    more than ``lane_limit`` from the centre); ``stopped`` (no penalty) when braking brings the
    truck below ``stop_speed``.  ``info["termination"]`` names the reason,
    ``info["jackknife_class"]`` the class.  Truncation: only by ``max_episode_steps`` (300 steps
    = 30 s) of the registration.

    ## Arguments
    ``gym.make("trailer_env/TractorTrailerNonlinear-v0", render_mode=None, **settings)`` where
    ``settings`` are fields of :class:`TrailerEnvConfig` (or ``config=TrailerEnvConfig(...)``);
    ``reset(options=...)`` fixes any randomised quantity (``OPTION_KEYS``)::

        >>> import gymnasium as gym, trailer_env
        >>> env = gym.make("trailer_env/TractorTrailerNonlinear-v0", mu_range=(0.3, 0.3))
        >>> obs, info = env.reset(seed=0, options={"speed": 25.0})

    ## Version History
    * v0: initial release.
    * v0 (info key renamed): the per-episode draws moved from ``info["episode"]`` to
      ``info["episode_draw"]`` (same content), leaving ``info["episode"]`` to the episode
      statistics ``{"r", "l", "t"}`` of Gymnasium and SB3 wrappers; dynamics, reward and spaces
      unchanged.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, config: TrailerEnvConfig | None = None, **kwargs: Any):
        self.config = _make_config(config, kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}; choose one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / self.config.dt)))
        self.core = make_core(self.config, 1)
        lo, hi = obs_bounds(self.config)
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self.action_index = action_index(self.config)  #: channel name -> action index
        self.neutral_action = neutral_action(self.config)  #: steering centred, brakes to the driver
        self.action_space = spaces.Box(-1.0, 1.0, (len(self.action_index),), dtype=np.float32)
        self.obs_index = obs_layout(self.config)
        self._ready = False
        self._renderer = None
        self._trail: list[tuple[float, float]] = []

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        _check_seed(seed)
        super().reset(seed=None if seed is None else int(seed))
        self.core.rngs = (self.np_random,)
        self.core.reset_one(0, options)
        self._ready = True
        self._trail = []
        return self.core.last_obs[0].copy(), self.core.info_one(0, False)

    def step(self, action: Any):
        if not self._ready:
            raise RuntimeError("step() called before reset() (or after the episode ended): call reset()")
        reward, terminated = self.core.step_one(_single_action(action, self.core.n_act))
        if terminated:
            self._ready = False
        if self.render_mode == "human":
            self.render()
        return self.core.last_obs[0].copy(), reward, terminated, False, self.core.info_one(0, True)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        from trailer_env.envs.render import render_frame

        frame, self._renderer = render_frame(self, self._renderer, self._trail)
        if self.render_mode == "human":
            from trailer_env.envs.render import show_frame

            show_frame(frame)
            return None
        return frame

    def close(self):
        if self._renderer is not None:
            from trailer_env.envs.render import close_renderer

            close_renderer(self._renderer)
            self._renderer = None


if TractorTrailerEnv.__doc__:  # the observation table, generated from the one definition
    TractorTrailerEnv.__doc__ = TractorTrailerEnv.__doc__.replace(
        "    {observation_table}", textwrap.indent(observation_table(), "    ")
    )
