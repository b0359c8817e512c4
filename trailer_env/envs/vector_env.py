"""The natively batched vector env, :class:`TractorTrailerVectorEnv`: numpy arrays over
``num_envs`` sub-envs of one batch core, with Gymnasium's vector infos and autoreset modes.

The registration (:mod:`trailer_env`) names it as ``trailer_env.envs.env:TractorTrailerVectorEnv``,
which :mod:`trailer_env.envs.env` re-exports.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from trailer_env.envs._inputs import _check_action, _check_seed, _make_config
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
from trailer_env.envs.v2.layout import TERMINATION_NAMES as V2_TERMINATION_NAMES
from trailer_env.physics import jackknife as jk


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
