"""Gymnasium environments: lane keeping with jackknife avoidance, single and natively batched."""

from __future__ import annotations

import math
import textwrap
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from trailer_env.envs.config import InputTypeError, TrailerEnvConfig
from trailer_env.envs.contracts import (
    action_index,
    make_core,
    neutral_action,
    obs_bounds,
    obs_layout,
    termination_names,
    termination_slot,
)
from trailer_env.envs.layout import observation_table
from trailer_env.envs.v2.layout import TERMINATION_NAMES as V2_TERMINATION_NAMES
from trailer_env.physics import jackknife as jk


def _make_config(config: TrailerEnvConfig | None, kwargs: dict[str, Any]) -> TrailerEnvConfig:
    if config is not None and kwargs:
        import dataclasses

        return dataclasses.replace(config, **kwargs)
    return config if config is not None else TrailerEnvConfig.from_kwargs(**kwargs)


_LO, _HI = -1.0 - 1e-6, 1.0 + 1e-6  #: the action range, with float32 rounding allowed


def _single_action(action: Any, n_act: int = 1) -> float | list[float] | np.ndarray:
    """The single env's action (a float for one channel), validated like :func:`_check_action`."""
    if type(action) is np.ndarray and action.shape == (n_act,) and action.dtype.kind == "f":  # fast path
        vals = action.tolist()
        if all(_LO <= v <= _HI for v in vals):  # False for NaN: the checked path says what is wrong
            return vals[0] if n_act == 1 else vals
    if n_act == 1:
        return float(_check_action(action, (1,))[0])
    return _check_action(action, (n_act,))


def _check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    raw = np.asarray(action) if not isinstance(action, np.ndarray) else action
    if raw.dtype.kind not in "fiu":  # complex, bool, strings, objects (None): not an action
        what = "complex numbers" if raw.dtype.kind == "c" else f"dtype {raw.dtype}"
        raise InputTypeError(
            f"action {action!r} is not an array of numbers ({what}); expected real numbers of shape "
            f"{shape} in [-1, 1]"
        )
    try:
        a = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputTypeError(
            f"action {action!r} is not an array of numbers of shape {shape} in [-1, 1]"
        ) from None
    if a.shape != shape:
        raise ValueError(f"action has shape {a.shape}; expected {shape} (normalised channels in [-1, 1])")
    lo, hi = float(a.min()), float(a.max())  # NaN propagates into both
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"action {a.tolist()} contains NaN or inf; allowed range is [-1, 1]")
    if lo < _LO or hi > _HI:
        # as Gymnasium's own continuous envs (Pendulum, MountainCarContinuous, LunarLander) do:
        # clipped to the space, so that policies that sample past the bounds (skrl's default
        # Gaussian one) run; said once per process and call site, not silently
        warnings.warn(
            "trailer_env: actions outside [-1, 1] are clipped to the action space "
            "(NaN and inf raise); this is said once",
            RuntimeWarning,
            stacklevel=3,
        )
        a = np.clip(a, -1.0, 1.0)
    return a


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


class TractorTrailerVectorEnv(VectorEnv):
    """Native batched version of :class:`TractorTrailerEnv` (numpy arrays over ``num_envs``).

    Same physics and task code as the single env (one :class:`BatchCore`); sub-env ``i`` is
    seeded with ``seed + i`` as Gymnasium's vector envs do, so it is step for step equal to a
    single env reset with that seed, and to ``gym.make_vec(id, vectorization_mode="sync")``
    with the same autoreset mode.

    Infos follow Gymnasium's vector conventions: every key of the single env's info, with the
    same name and type (``termination`` and ``jackknife_class`` as names, ``state`` and
    ``episode_draw`` as dicts of arrays), each with its ``_key`` mask of the sub-envs that have it.

    :param autoreset_mode: ``AutoresetMode.SAME_STEP`` (default: the returned observation of a
        finished sub-env is its new episode's first; ``info["final_obs"]`` and
        ``info["final_info"]`` hold the last ones, masked by ``_final_obs``/``_final_info``) or
        ``AutoresetMode.NEXT_STEP`` (Gymnasium's default: the step after an episode's end resets
        that sub-env and returns its first observation with reward 0).
    :param threaded: step the sub-envs on numba's threads (``True``) or on one (``False``);
        the default, ``None``, threads from 512 sub-envs.  The same episodes either way.  A
        threaded step brings GNU OpenMP's rules to the process: import torch before the first
        step, and fork no child that steps threaded too (``docs/env.md``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": [], "render_fps": 10}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 300,
        config: TrailerEnvConfig | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        threaded: bool | None = None,
        **kwargs: Any,
    ):
        kwargs.pop("render_mode", None)
        self.config = _make_config(config, kwargs)
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, (bool, np.bool_)):
            raise InputTypeError(f"num_envs={num_envs!r} must be an integer >= 1")
        if max_episode_steps is not None and (
            not isinstance(max_episode_steps, (int, np.integer)) or isinstance(max_episode_steps, bool)
        ):
            raise InputTypeError(f"max_episode_steps={max_episode_steps!r} must be None or an integer >= 1")
        if max_episode_steps is not None and max_episode_steps < 1:
            raise ValueError(f"max_episode_steps={max_episode_steps!r} must be None or an integer >= 1")
        if int(num_envs) < 1:
            raise ValueError(f"num_envs={num_envs!r} must be >= 1")
        modes = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
        mode = AutoresetMode(autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        if mode not in modes:
            raise ValueError(f"autoreset_mode={autoreset_mode!r}; choose one of {[m.value for m in modes]}")
        self.autoreset_mode = mode
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        if threaded not in (None, True, False):
            raise ValueError(
                f"threaded={threaded!r}; choose None (threaded from 512 sub-envs), True or False"
            )
        self.core = make_core(self.config, self.num_envs, max_episode_steps, threaded)
        self._term_names = np.array(termination_names(self.config), dtype=object)
        self._term_slot = termination_slot(self.config)
        lo, hi = obs_bounds(self.config)
        self.single_observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self.action_index = action_index(self.config)
        self.neutral_action = neutral_action(self.config)
        n_act = len(self.action_index)
        self.single_action_space = spaces.Box(-1.0, 1.0, (n_act,), dtype=np.float32)
        self.observation_space = spaces.Box(
            np.tile(lo, (self.num_envs, 1)), np.tile(hi, (self.num_envs, 1)), dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_envs, n_act), dtype=np.float32)
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / self.config.dt)), autoreset_mode=mode)
        self.obs_index = obs_layout(self.config)
        self._ready = False
        self._pending = np.zeros(self.num_envs, dtype=bool)  #: NEXT_STEP: sub-envs to reset next step
        self._draws: dict[str, np.ndarray] = {}  #: episode_draw as arrays, updated at each reset
        self._unrecorded: list[int] = []  #: sub-envs reset since the arrays were last written
        self._step_slots = dict(self.core._step_info)  #: per-step info key -> result slot
        self._all = np.ones(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
                _check_seed(seed)
                seeds = [int(seed) + i for i in range(self.num_envs)]
            elif isinstance(seed, (list, tuple, np.ndarray)):
                seeds = list(seed)
                for s in seeds:
                    _check_seed(s)
            else:
                raise InputTypeError(
                    f"seed={seed!r} must be None, an integer >= 0 or a list of {self.num_envs} of them"
                )
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} envs: seed={seed!r}")
            self.core.rngs = [np.random.default_rng(s) for s in seeds]
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seeds[0])
        if options:
            for i in range(self.num_envs):
                self._reset_sub(i, options)
        else:
            self.core.reset_many(np.arange(self.num_envs))
            self._unrecorded.extend(range(self.num_envs))
        self._pending[:] = False
        self._ready = True
        return self.core.last_obs.copy(), self._infos(None, self._all)

    def _reset_sub(self, i: int, options: dict[str, Any] | None) -> None:
        """Reset sub-env ``i``; its draw goes into the ``episode_draw`` arrays when the infos
        are next built (:meth:`_record_draws`)."""
        self.core.reset_one(i, options)
        self._unrecorded.append(i)

    def _record_draws(self) -> None:
        """Write the draws of the sub-envs reset since the last infos into the ``episode_draw``
        arrays, in the order of their resets (:meth:`step_arrays` skips the infos, so the
        adapters that use it skip this work too)."""
        ids = list(dict.fromkeys(self._unrecorded))  # each sub-env once: its current draw
        self._unrecorded.clear()
        if len(ids) < 2 or not self._record_columns(ids):
            for i in ids:
                self._record_draw(i)

    def _record_columns(self, ids: list[int]) -> bool:
        """:meth:`_record_draw` of the sub-envs ``ids`` key by key, when every key has its array
        and every value fits it without a change of type (else ``False``, nothing written)."""
        draws = self._draws
        cols = self.core.record_columns(ids)  # the compiled resets' records, unbuilt
        if cols is None:
            records = [self.core.episode[i] for i in ids]
            keys = records[0].keys()
            if any(r.keys() != keys for r in records):
                return False
            cols = {key: [r[key] for r in records] for key in keys}
        if not all(k in draws for k in cols):
            return False
        columns = []
        for key, vals in cols.items():
            arr = draws[key]
            if isinstance(vals, np.ndarray):  # numbers, NaN for None
                if arr.dtype == object:
                    vals = [None if v != v else v for v in vals.tolist()]
            elif arr.dtype != object:
                if not all(type(v) is float or type(v) is int or v is None for v in vals):
                    return False
                vals = [np.nan if v is None else v for v in vals]
            columns.append((arr, vals))
        for arr, vals in columns:
            if arr.dtype == object:
                for i, v in zip(ids, vals, strict=True):
                    arr[i] = v
            else:
                arr[ids] = vals
        return True

    def _record_draw(self, i: int) -> None:
        draws = self._draws
        for key, val in self.core.episode[i].items():
            arr = draws.get(key)
            if arr is not None:  # the common cases: a known key, a number or None into floats
                if arr.dtype == object:
                    arr[i] = val
                    continue
                kind = type(val)
                if kind is float or kind is int:
                    arr[i] = val
                    continue
                if val is None:
                    arr[i] = np.nan
                    continue
            numeric = isinstance(val, (int, float)) and not isinstance(val, bool)
            if arr is None:
                arr = (
                    np.full(self.num_envs, np.nan) if numeric else np.full(self.num_envs, None, dtype=object)
                )
                self._draws[key] = arr
            elif arr.dtype != object and not numeric and val is not None:
                arr = self._draws[key] = arr.astype(object)  # a key that is not always a number
            if arr.dtype == object:
                arr[i] = val
            else:
                arr[i] = np.nan if val is None else val

    def step(self, actions: Any):
        if not self._ready:
            raise RuntimeError("step() called before reset(): call reset()")
        a = _check_action(actions, (self.num_envs, self.core.n_act))
        pending = self._pending.copy()
        obs, reward, terminated = self.core.step(a, skip=pending if pending.any() else None)
        obs, reward, info = obs.copy(), reward.copy(), self.core.step_info()
        truncated = self._truncated(terminated)
        done = terminated | truncated
        if pending.any():  # NEXT_STEP: these sub-envs were not stepped; reset them now
            self._restart(pending, obs)
            reward[pending] = 0.0
            terminated[pending] = False
            truncated[pending] = False
            done = terminated | truncated
        infos = self._infos(info, ~pending)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._pending = done.copy()
            return obs, reward.astype(np.float64), terminated, truncated, infos
        idx = np.nonzero(done)[0]
        if idx.size:
            final_obs = np.empty(self.num_envs, dtype=object)
            rows = obs[idx]  # a copy: the rows below are views into it, not into obs
            for j, i in enumerate(idx.tolist()):
                final_obs[i] = rows[j]
            infos["final_obs"] = final_obs
            infos["_final_obs"] = done.copy()
            # final_info takes the arrays just built; the ones the infos keep are copied below
            infos["final_info"] = _masked(
                {k: v for k, v in infos.items() if not k.startswith("_")}, done, False
            )
            infos["_final_info"] = done.copy()
            self._restart(done, obs)
            # the restarted sub-envs' infos are their reset infos, as in Gymnasium's vector envs
            infos.update(self._infos(None, self._all))
            for key in info:
                infos[key] = infos[key].copy()
                infos["_" + key] = ~done
        return obs, reward.astype(np.float64), terminated, truncated, infos

    def step_arrays(self, actions: Any, keys: tuple[str, ...] = ()) -> tuple[Any, ...]:
        """:meth:`step` without its Gymnasium info dicts, for adapters that translate the step
        into another library's convention (``agents.training.sb3_vec``): the same episodes, observations
        and rewards, bit for bit, without building the ``state``, ``episode_draw`` and
        ``final_info`` dicts nobody reads there.  Same-step autoreset only.

        :param keys: per-step info arrays to return (keys of ``info``, e.g. ``"trailer_offset"``);
            ``"termination"`` gives the names, as ``info["termination"]`` does.
        :returns: ``(obs, reward, terminated, truncated, final_obs, arrays)``: ``final_obs`` is
            ``(num_envs, obs_dim)`` float32, the last observation of every sub-env that finished
            (rows of the others are those of ``obs``), ``arrays`` a dict of the ``keys``.
        """
        if not self._ready:
            raise RuntimeError("step() called before reset(): call reset()")
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError("step_arrays() needs autoreset_mode SAME_STEP; use step()")
        slots = self._step_slots
        unknown = [k for k in keys if k != "termination" and k not in slots]
        if unknown:  # checked before the step: a bad call leaves the env as it was
            raise KeyError(f"step_arrays: no per-step info array {unknown}; choose from {sorted(slots)}")
        a = _check_action(actions, (self.num_envs, self.core.n_act))
        obs, reward, terminated = self.core.step(a)
        obs, reward = obs.copy(), reward.copy()
        arrays: dict[str, np.ndarray] = {}
        for key in keys:  # read before the resets below overwrite the finished rows
            if key == "termination":
                arrays[key] = self._term_names[self.core.res[:, self._term_slot].astype(np.int64)]
            else:
                arrays[key] = self.core.res[:, slots[key]].copy()
        truncated = self._truncated(terminated)
        done = terminated | truncated
        final_obs = obs.copy()
        self._restart(done, obs)
        return obs, reward.astype(np.float64), terminated, truncated, final_obs, arrays

    def _truncated(self, terminated: np.ndarray) -> np.ndarray:
        """The sub-envs at the time limit that did not terminate on this step."""
        if self.max_episode_steps is None:
            return np.zeros(self.num_envs, dtype=bool)
        return (self.core.t >= self.max_episode_steps) & ~terminated

    def _restart(self, which: np.ndarray, obs: np.ndarray) -> None:
        """Reset the sub-envs in the mask ``which``, their first observations into ``obs``."""
        idx = np.nonzero(which)[0]
        if idx.size:
            self.core.reset_many(idx)
            self._unrecorded.extend(idx.tolist())
            obs[idx] = self.core.last_obs[idx]

    def _infos(self, info: dict[str, np.ndarray] | None, stepped: np.ndarray) -> dict[str, Any]:
        """Vector infos: the single env's keys as arrays, each with its ``_key`` mask."""
        if self._unrecorded:
            self._record_draws()
        out: dict[str, Any] = {}
        if info is not None:
            info = dict(info)
            info["termination"] = self._term_names[info["termination"]]
            info["jackknife_class"] = _EVENT_NAMES[info["jackknife_class"]]
            for key, arr in info.items():
                out[key] = arr
                out["_" + key] = stepped.copy()
        z = self.core.z.copy()  # one copy; the named states are its columns
        out["state"] = {k: v for k, v in self.core.true_state_of(z).items()}
        out["state"].update({"_" + k: self._all.copy() for k in list(out["state"])})
        out["_state"] = self._all.copy()
        out["episode_draw"] = {k: v.copy() for k, v in self._draws.items()}
        out["episode_draw"].update({"_" + k: self._all.copy() for k in self._draws})
        out["_episode_draw"] = self._all.copy()
        out["t"] = self.core.t * self.config.dt
        out["_t"] = self._all.copy()
        return out

    @staticmethod
    def termination_name(code: int) -> str:
        """Name of a termination code (:class:`~trailer_env.envs.layout.Termination`)."""
        return V2_TERMINATION_NAMES[int(code)]


def _check_seed(seed: Any) -> None:
    """A reset seed: ``None`` or an integer >= 0 (Gymnasium's own check raises its ``Error``)."""
    if seed is None:
        return
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, (bool, np.bool_)):
        raise InputTypeError(f"seed={seed!r} must be None or an integer >= 0")
    if seed < 0:
        raise ValueError(f"seed={seed!r} must be None or an integer >= 0")


def _masked(infos: dict[str, Any], mask: np.ndarray, copy: bool = True) -> dict[str, Any]:
    """Vector ``infos`` with ``_key`` masks ``mask`` (the finished sub-envs): new dicts, with
    copies of the arrays (``copy``) or the arrays themselves."""
    out: dict[str, Any] = {}
    for k, v in infos.items():
        if isinstance(v, dict):
            out[k] = _masked(v, mask, copy)
        else:
            out[k] = v.copy() if copy and isinstance(v, np.ndarray) else v
        out["_" + k] = mask.copy()
    return out


#: names by code, as object arrays (indexing one with codes gives a new array of names)
_EVENT_NAMES = np.array([jk.EVENT_NAMES[e] for e in sorted(jk.EVENT_NAMES)], dtype=object)
