"""Residual policies: a learned correction added to a classical controller's action.

``a = clip(a_base(obs) + scale * a_ppo(obs), -1, 1)`` with ``a_base`` the LQR of
:mod:`agents.lqr`.  PPO then learns what the linear design misses (tyre saturation, load,
braking events) instead of relearning lane keeping from scratch; ``scale`` bounds its
authority.  The wrapper sits *below* ``VecNormalize`` during training (the base controller sees
the raw observation), and :class:`ResidualPolicy` reproduces the composition at evaluation.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

BASES = ("none", "lqr", "esc")


def make_base(name: str, env_config: Any) -> Any | None:
    """The base controller called ``name`` (``none`` gives ``None``)."""
    if name == "none":
        return None
    if name == "lqr":
        from agents.lqr import LQRController

        return LQRController(env_config)
    if name == "esc":  # the classical stability system (v1 brake channels; the LQR on v0)
        from agents.esc import ESCController

        return ESCController(env_config)
    raise ValueError(f"residual base {name!r}; choose one of {BASES}")


def channel_scales(scale: float, brake_scale: float, n_actions: int) -> np.ndarray:
    """Per-channel authority of the correction: ``scale`` on the steer channel (channel 0) and
    ``brake_scale`` on the other (brake) channels of a v1 id; ``brake_scale = 0``: ``scale``
    on every channel."""
    if not (np.isfinite(scale) and 0.0 < scale <= 2.0):
        raise ValueError(f"residual scale {scale!r} must be in (0, 2]")
    if not (np.isfinite(brake_scale) and 0.0 <= brake_scale <= 2.0):
        raise ValueError(f"residual brake scale {brake_scale!r} must be in [0, 2] (0: the steer channel's)")
    out = np.full(int(n_actions), float(scale), np.float32)
    if brake_scale > 0.0:
        out[1:] = float(brake_scale)
    return out


class ResidualVecEnv(VecEnvWrapper):
    """SB3 vec-env wrapper: the agent's action is a correction to ``base``'s action."""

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
        total = np.clip(
            np.asarray(base, np.float32).reshape(actions.shape)
            + self.scale * np.asarray(actions, np.float32),
            -1.0,
            1.0,
        )
        self.venv.step_async(total.astype(np.float32))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = cast(np.ndarray, obs)  # after an autoreset: the new episode's first observation
        return obs, rewards, dones, infos


class ResidualPolicy:
    """``predict`` of base + scale * learned correction (same composition as training)."""

    def __init__(self, learned: Any, base: Any, scale: float, brake_scale: float = 0.0):
        channel_scales(scale, brake_scale, 1)  # checks both
        self.learned, self.base = learned, base
        self.scale, self.brake_scale = float(scale), float(brake_scale)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ):
        obs = np.asarray(observation, dtype=np.float32)
        corr, state = self.learned.predict(
            obs, state=state, episode_start=episode_start, deterministic=deterministic
        )
        base, _ = self.base.predict(obs)
        scale: Any = self.scale
        if self.brake_scale > 0.0:
            scale = channel_scales(self.scale, self.brake_scale, np.shape(corr)[-1])
        out = np.clip(
            np.asarray(base, np.float32).reshape(np.shape(corr)) + scale * np.asarray(corr, np.float32),
            -1.0,
            1.0,
        )
        return out.astype(np.float32), state
