"""Probe controllers: what no real stability system may do, kept as permanent benchmark rows.

A task whose reward a probe beats rewards a hack (``docs/benchmark.md``, "Probes"):

* ``abs_only``: the LQR's steering and no other channel (the truck's own ABS where it works);
* ``nobrake``: the LQR's steering and every release channel at ``-1`` whenever the driver
  brakes: as much of refusing the driver's braking as the action space allows;
* ``fullbrake``: the LQR's steering and braking flat out (automatic deceleration, trailer brakes,
  torque cut) whenever the driver brakes, a bend is ahead or a side force acts;
* ``zero`` (:class:`agents.controllers.ZeroController`): nothing at all;
* ``slowdown``: ``esc`` with the automatic deceleration and the torque cut at full all the time
  (it brings the truck to rest on a clear road, which is no success): a base policy of the
  v2 oracle (:mod:`agents.controllers.rollout_oracle`), which follows it for the first seconds
  of an episode whose lane or bend ahead asks for less speed, then leaves it.
"""

from __future__ import annotations

import numpy as np

from agents.controllers.base import Controller
from agents.controllers.lqr import LQRController
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.physics.params import G


class _Steered(Controller):
    def __init__(self, env_config: TrailerEnvConfig | None = None):
        super().__init__(env_config)
        if "release_tractor" not in self.action_index:
            raise ValueError(f"{type(self).__name__} needs the v2 channels (a trailer_env/...-v2 id)")
        self.lqr = LQRController(self.config)

    def _base(self, obs: np.ndarray) -> np.ndarray:
        a = np.tile(self.neutral, (obs.shape[0], 1))
        a[:, self.action_index["steer"]] = self.lqr.act(obs)
        return a


class ABSOnly(_Steered):
    """The LQR's steering; every brake channel neutral (the truck's ABS does what it does)."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self._base(obs)


class NoBrake(_Steered):
    """The LQR's steering; the modulator valves let none of the driver's pressure through."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        a = self._base(obs)
        braking = obs[:, self.idx["driver_pedal"]] > 0.0
        for name in ("release_tractor", "release_trailer"):
            a[:, self.action_index[name]] = np.where(braking, -1.0, 0.0)
        return a


class FullBrake(_Steered):
    """The LQR's steering; flat-out braking whenever the driver brakes, a bend comes (preview
    lateral acceleration above 0.1 g within 4 s) or a side force acts (lateral acceleration on a
    straight above 0.05 g)."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        a = self._base(obs)
        i, j = self.idx, self.action_index
        u = obs[:, i["speed"]]
        ahead = np.max(
            np.abs(obs[:, [i[f"kappa_{k}"] for k in range(len(self.config.preview_times))]]), axis=1
        )
        bend = u * u * ahead > 0.1 * G
        side = (np.abs(obs[:, i["ay"]]) > 0.05 * G) & (np.abs(obs[:, i["kappa_0"]]) * u * u < 0.02 * G)
        on = (obs[:, i["driver_pedal"]] > 0.0) | bend | side
        for name in ("decel_request", "trailer_brake", "torque_cut"):
            a[:, j[name]] = np.where(on, 1.0, 0.0)
        return a


class SlowDown(Controller):
    """``esc`` (:class:`~agents.controllers.esc_v2.StabilityV2`) with the automatic deceleration
    and the torque cut at full: slowing the truck now."""

    def __init__(self, env_config: TrailerEnvConfig | None = None):
        from agents.controllers.esc_v2 import StabilityV2

        super().__init__(env_config)
        if "decel_request" not in self.action_index:
            raise ValueError("SlowDown needs the v2 channels (a trailer_env/...-v2 id)")
        self.esc = StabilityV2(self.config)

    def act(self, obs: np.ndarray) -> np.ndarray:
        a = np.array(self.esc.act(obs), dtype=np.float64, copy=True)
        a[:, self.action_index["decel_request"]] = 1.0
        a[:, self.action_index["torque_cut"]] = 1.0
        return a
