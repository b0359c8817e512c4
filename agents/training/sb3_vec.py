"""Stable-baselines3 ``VecEnv`` adapter for the native batched :class:`TractorTrailerVectorEnv`.

SB3 expects its own vector-env conventions (``dones = terminated | truncated``, a list of
info dicts, ``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` for the
sub-envs that finished, ``info["episode"] = {"r", "l", "t"}`` for the Monitor-style episode
statistics behind ``ep_rew_mean``).  The native env resets finished sub-envs in the same
step (``info["final_obs"]``), which is exactly SB3's autoreset convention, so the adapter
only translates the bookkeeping: no per-env Python loop over physics, one batched step.
:class:`ResidualVecEnv` makes the agent's action a correction to a base controller's
(:mod:`agents.controllers.residual`), below ``VecNormalize`` so that the base sees the raw
observation.

    >>> from agents.training.sb3_vec import make_sb3_vec_env
    >>> venv = make_sb3_vec_env("trailer_env/TractorTrailer-v0", num_envs=8)
    >>> venv.seed(1000); obs = venv.reset()       # sub-env i seeded 1000 + i
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

import trailer_env  # noqa: F401  (registers the ids)
from agents.controllers.residual import channel_scales, compose
from trailer_env.envs.env import TractorTrailerVectorEnv

__all__ = ["SB3VecEnvAdapter", "make_sb3_vec_env", "ResidualVecEnv"]

#: sub-envs from which :func:`make_sb3_vec_env` steps them threaded (kernel alone on 2 cores,
#: threaded against serial: 1.3x at 16, 1.85x at 64)
THREADED_MIN = 16


class SB3VecEnvAdapter(VecEnv):
    """Wrap a Gymnasium ``VectorEnv`` with same-step autoreset (``TractorTrailerVectorEnv``) as an
    SB3 ``VecEnv``.

    :param venv: the batched env (``gym.make_vec(id, num_envs, vectorization_mode="vector_entry_point")``
        or a :class:`~trailer_env.envs.env.TractorTrailerVectorEnv`).
    :param trailer_offset_weight: training-reward shaping ``w >= 0``: the reward handed to the
        learner is the env's reward minus ``w * min((trailer_offset / lane_limit)^2, 1)`` (the
        trailer axle's counterpart of the env's lane term).  The episode statistics
        (``info["episode"]``, ``ep_rew_mean``) stay the env's own return.
    :param info_keys: per-step info arrays of the env copied into every sub-env's info dict on
        every step, as floats (e.g. ``("cost",)`` for :mod:`agents.training.lagrangian`)
    """

    def __init__(
        self,
        venv: gym.vector.VectorEnv,
        trailer_offset_weight: float = 0.0,
        info_keys: Sequence[str] = (),
    ):
        if not (np.isfinite(trailer_offset_weight) and trailer_offset_weight >= 0.0):
            raise ValueError(f"trailer_offset_weight={trailer_offset_weight!r} must be finite and >= 0")
        self.trailer_offset_weight = float(trailer_offset_weight)
        self.info_keys = tuple(info_keys)
        self.venv = venv
        self._actions: np.ndarray | None = None
        n = int(venv.num_envs)
        self._ep_ret = np.zeros(n)
        self._ep_len = np.zeros(n, dtype=np.int64)
        self._t0 = time.time()
        #: the native env, unwrapped, with same-step autoreset: stepped by its lean step (no info
        #: dicts built); None for any other vector env
        self._native = (
            venv
            if isinstance(venv, TractorTrailerVectorEnv) and venv.autoreset_mode == AutoresetMode.SAME_STEP
            else None
        )
        super().__init__(n, venv.single_observation_space, venv.single_action_space)

    # --------------------------------------------------------------------------- core API
    def reset(self) -> VecEnvObs:
        seeds = self._seeds if all(s is not None for s in self._seeds) else None
        options = self._options[0] if self._options and self._options[0] else None
        # one seed per sub-env: TractorTrailerVectorEnv.reset takes a list (gymnasium's stub: an int)
        obs, infos = self.venv.reset(seed=seeds, options=options)  # type: ignore[arg-type]
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._ep_ret[:] = 0.0
        self._ep_len[:] = 0
        self._reset_seeds()
        self._reset_options()
        return np.asarray(obs, dtype=np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        self._actions = np.clip(a, -1.0, 1.0)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        if self._native is not None:  # the native step without the info dicts (same bits)
            keys: tuple[str, ...] = ("termination",)
            if self.trailer_offset_weight > 0.0:
                keys += ("trailer_offset",)
            keys += tuple(k for k in self.info_keys if k not in keys)
            obs, reward, terminated, truncated, final, info = self._native.step_arrays(self._actions, keys)
        else:
            obs, reward, terminated, truncated, info = self.venv.step(self._actions)
            final = info.get("final_obs")
        self._actions = None
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        dones = terminated | truncated
        reward = np.asarray(reward, dtype=np.float64)
        self._ep_ret += reward
        self._ep_len += 1
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key in self.info_keys:
            values = np.asarray(info[key], dtype=np.float64).tolist()
            for d, v in zip(infos, values, strict=True):
                d[key] = v
        term_codes = info.get("termination")
        for i in np.nonzero(dones)[0]:
            d = infos[i]
            d["terminal_observation"] = np.asarray(final[i], dtype=np.float32)
            d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            d["episode"] = {
                "r": float(self._ep_ret[i]),
                "l": int(self._ep_len[i]),
                "t": round(time.time() - self._t0, 6),
            }
            if term_codes is not None:
                d["termination"] = str(term_codes[i])
            self._ep_ret[i] = 0.0
            self._ep_len[i] = 0
        learner_reward = reward
        if self.trailer_offset_weight > 0.0:
            limit = self._target().config.lane_limit
            toff = np.asarray(info["trailer_offset"], dtype=np.float64)
            learner_reward = reward - self.trailer_offset_weight * np.minimum((toff / limit) ** 2, 1.0)
        return np.asarray(obs, dtype=np.float32), learner_reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    # ------------------------------------------------------------------ minimal attribute API
    def _target(self) -> Any:
        return getattr(self.venv, "unwrapped", self.venv)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        n = len(list(self._get_indices(indices)))
        if attr_name == "render_mode":
            return [None] * n
        value = getattr(self._target(), attr_name)  # AttributeError if missing (SB3 relies on it)
        return [value] * n

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self._target(), attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        n = len(list(self._get_indices(indices)))
        result = getattr(self._target(), method_name)(*method_args, **method_kwargs)
        return [result] * n

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self) -> Sequence[np.ndarray | None]:
        raise NotImplementedError("rendering is not supported by the batched env adapter")

    def render(self, mode: str | None = None) -> np.ndarray | None:
        raise NotImplementedError(
            "rendering is not supported by the batched env adapter; "
            "use a single env with render_mode='rgb_array'"
        )


def make_sb3_vec_env(
    env_id: str,
    num_envs: int = 8,
    trailer_offset_weight: float = 0.0,
    info_keys: Sequence[str] = (),
    **env_kwargs: Any,
) -> SB3VecEnvAdapter:
    """SB3 ``VecEnv`` over the native batched env of ``env_id`` (see :class:`SB3VecEnvAdapter`).

    The sub-envs step on numba's threads from :data:`THREADED_MIN` of them (unless
    ``env_kwargs`` says ``threaded``): this module has imported torch (through SB3) before any
    env steps, which is the import order a threaded step needs (``docs/env.md``).  On 2 cores
    the step kernel alone runs 1.85x faster at 64 sub-envs, the same bits."""
    env_kwargs.setdefault("threaded", True if num_envs >= THREADED_MIN else None)
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_kwargs)
    return SB3VecEnvAdapter(venv, trailer_offset_weight=trailer_offset_weight, info_keys=info_keys)


class ResidualVecEnv(VecEnvWrapper):
    """SB3 vec-env wrapper: the agent's action is a correction to ``base``'s action
    (:func:`agents.controllers.residual.compose`, ``scale`` on the steer channel and
    ``brake_scale`` on the brake channels: :func:`~agents.controllers.residual.channel_scales`)."""

    def __init__(self, venv: Any, base: Any, scale: float, brake_scale: float = 0.0):
        super().__init__(venv)
        self.base = base
        self.scale = channel_scales(scale, brake_scale, int(np.prod(venv.action_space.shape)))
        self._obs: Any = None  # the wrapped VecEnv's observation (an array for our Box space)

    def reset(self) -> np.ndarray:
        obs = cast(np.ndarray, self.venv.reset())  # a Box observation space: one array
        self._obs = obs
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        base, _ = self.base.predict(self._obs)
        self.venv.step_async(compose(base, actions, self.scale))

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = cast(np.ndarray, obs)  # after an autoreset: the new episode's first observation
        return obs, rewards, dones, infos
