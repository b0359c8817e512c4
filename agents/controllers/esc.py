"""Classical stability control (ESC) for the v1 brake channels: LQR steering plus rule-based braking.

The baseline a truck maker would ship for the v1 action channels (``steer``, ``yaw_moment``,
``trailer_brake``, ``brake_release``), behind the same ``predict`` protocol as every other
controller.  It sees only the observation.

Steering
    :class:`agents.controllers.lqr.LQRController` (nominal load, gain-scheduled on the speed), unchanged.

(a) Anti-lock release
    While the driver brakes (``driver_braking``) and a tractor axle's brake utilisation
    saturates (``brake_use_front`` or ``brake_use_drive`` at or above ``use_saturation``) or a
    driver pressure target reaches lock-up (``driver_brake_* >= 1``), the share of the driver's
    pressure let through is ``release = min(1, (1 - lock_margin) / max driver target)``: the
    pressure settles ``lock_margin`` (5 %) short of lock-up, which keeps the axle rolling and
    directionally stable (Bernard & Mikulcik 1974; docs/sources.md#lock-margin).  The release channel acts on
    every axle group, so a locked trailer tandem (trailer swing) is released as well.

(b) Trailer brake to stretch the combination
    The articulation error is the observed articulation minus the steady articulation of the
    observed curvature at the observed speed, as the env's reward computes it
    (:func:`trailer_env.envs.kernels.observe_row`): ``e = psi - (-l_eff + q u^2) kappa_0`` with
    ``q`` of the nominal vehicle (the load is not observed).  When ``|e|`` exceeds
    ``error_threshold`` and grows (``e * psi_rate > 0``), or the articulation rate exceeds
    ``rate_threshold``, the trailer tandem is braked with a pressure rising linearly from 0 to
    ``trailer_max`` over ``error_span`` / ``rate_span`` beyond the thresholds.  Braking the
    trailer pulls it back behind the tractor (stretching).  The rate threshold sits between the
    articulation rates of normal lane changes (below about 10 deg/s) and those of a jackknife
    (35-55 deg/s; docs/sources.md#articulation-rate).  No trailer braking while the trailer
    tandem's own braking saturates (a trailer swing: the release of (a) is the cure there).

(c) Differential-braking yaw moment
    From the tractor's yaw-rate error against the lane model's reference ``r_ref = u kappa_0``:
    ``m = -gain * sign(r_err) * max(|r_err| - deadband, 0)``, saturated at ``+-yaw_max`` (a
    positive command yaws left).  A tractor rotating faster than the road (oversteer, the
    start of a tractor jackknife) is braked on the outer side.

On ids without brake channels (v0, or ``actuation="steer"``) it is the LQR.

Tuning: the few thresholds and gains were chosen on the tuning seeds ``1_000_000 + k``
(``k < 100``) of ``trailer_env/TractorTrailerNonlinear-v1`` only (``docs/benchmark.md``,
"Stability-control baseline"), never on the test seeds (``20_000_000 + k``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.controllers.base import Controller
from agents.controllers.lqr import LQRController, nominal_vehicle
from trailer_env.envs.config import TrailerEnvConfig

__all__ = ["ESCController", "DEFAULTS"]

#: Tuned defaults (tuning seeds only; see the module docstring).
DEFAULTS: dict[str, float] = {
    "lock_margin": 0.05,
    "use_saturation": 0.98,
    "error_threshold": math.radians(3.0),
    "error_span": math.radians(6.0),
    "rate_threshold": math.radians(10.0),
    "rate_span": math.radians(20.0),
    "trailer_max": 0.6,
    "yaw_deadband": 0.015,
    "yaw_gain": 20.0,
    "yaw_max": 0.5,
}


def nominal_steady_articulation(config: TrailerEnvConfig) -> tuple[float, float]:
    """``(l_eff, q)`` of the steady articulation ``psi_ss = (-l_eff + q u^2) kappa`` of the
    nominal vehicle of ``config``'s preset (the env's reference uses the episode's vehicle, whose
    load is not observed); the stability systems of v1 and v2 both use it."""
    from trailer_env.envs.reset import steady_articulation_coefficient
    from trailer_env.physics.presets import get_preset

    full = get_preset(config.preset)
    l_eff = float(full.e + full.h + full.d - full.b)
    return l_eff, float(steady_articulation_coefficient(nominal_vehicle(config.preset), l_eff))


def articulation_error(obs: np.ndarray, idx: dict[str, int], l_eff: float, q: float) -> np.ndarray:
    """``psi - psi_ss(kappa_0, u)`` [rad] of observations ``(n, n_obs)`` laid out by ``idx``."""
    u, kappa = obs[:, idx["speed"]], obs[:, idx["kappa_0"]]
    return obs[:, idx["psi"]] - (-l_eff + q * u * u) * kappa


class ESCController(Controller):
    """LQR steering plus anti-lock release, trailer stretch braking and a yaw moment (module docstring).

    :param env_config: the env's configuration
    :param lock_margin: the driver's pressure is held this share short of lock-up (0.05)
    :param use_saturation: brake utilisation counted as saturated (locked) from this share
    :param error_threshold, error_span: [rad] articulation error where the trailer braking
        starts, and the further error over which it rises to ``trailer_max``
    :param rate_threshold, rate_span: [rad/s] the same for the articulation rate
    :param trailer_max: largest trailer pressure the stretch braking applies (1 = lock-up)
    :param yaw_deadband: [rad/s] yaw-rate error without a yaw moment
    :param yaw_gain: [1/(rad/s)] yaw-moment command per yaw-rate error beyond the deadband
    :param yaw_max: largest yaw-moment command (share of the one-side brake capacity)
    :param lqr_kwargs: passed to :class:`agents.controllers.lqr.LQRController`
    """

    def __init__(
        self,
        env_config: TrailerEnvConfig | None = None,
        lock_margin: float = DEFAULTS["lock_margin"],
        use_saturation: float = DEFAULTS["use_saturation"],
        error_threshold: float = DEFAULTS["error_threshold"],
        error_span: float = DEFAULTS["error_span"],
        rate_threshold: float = DEFAULTS["rate_threshold"],
        rate_span: float = DEFAULTS["rate_span"],
        trailer_max: float = DEFAULTS["trailer_max"],
        yaw_deadband: float = DEFAULTS["yaw_deadband"],
        yaw_gain: float = DEFAULTS["yaw_gain"],
        yaw_max: float = DEFAULTS["yaw_max"],
        lqr_kwargs: dict[str, Any] | None = None,
    ):
        super().__init__(env_config)
        if not (0.0 <= lock_margin < 1.0 and 0.0 < use_saturation <= 1.0):
            raise ValueError("lock_margin must be in [0, 1) and use_saturation in (0, 1]")
        if min(error_threshold, rate_threshold, yaw_deadband) < 0 or min(error_span, rate_span) <= 0:
            raise ValueError("thresholds must be >= 0 and spans > 0")
        if not (0.0 <= trailer_max <= 1.0 and 0.0 <= yaw_max <= 1.0 and yaw_gain >= 0.0):
            raise ValueError("trailer_max and yaw_max must be in [0, 1], yaw_gain >= 0")
        self.lock_margin, self.use_saturation = float(lock_margin), float(use_saturation)
        self.error_threshold, self.error_span = float(error_threshold), float(error_span)
        self.rate_threshold, self.rate_span = float(rate_threshold), float(rate_span)
        self.trailer_max = float(trailer_max)
        self.yaw_deadband, self.yaw_gain, self.yaw_max = float(yaw_deadband), float(yaw_gain), float(yaw_max)
        self.lqr = LQRController(self.config, **(lqr_kwargs or {}))
        self.has_brakes = "yaw_moment" in self.action_index and "driver_braking" in self.idx
        self.l_eff, self.q = nominal_steady_articulation(self.config)

    # ------------------------------------------------------------------------------ rules
    def articulation_error(self, obs: np.ndarray) -> np.ndarray:
        """``psi - psi_ss(kappa_0, u)`` [rad] of observations ``(n, n_obs)`` (signed)."""
        return articulation_error(obs, self.idx, self.l_eff, self.q)

    def release(self, obs: np.ndarray) -> np.ndarray:
        """(a) Share of the driver's pressure let through, in [0, 1] (1: all)."""
        i = self.idx
        targets = obs[:, [i["driver_brake_front"], i["driver_brake_drive"], i["driver_brake_trailer"]]]
        pmax = targets.max(axis=1)
        use = np.maximum(obs[:, i["brake_use_front"]], obs[:, i["brake_use_drive"]])
        sat = (pmax >= 1.0) | (use >= self.use_saturation)
        on = (obs[:, i["driver_braking"]] > 0.5) & sat & (pmax > 0.0)
        share = np.minimum(1.0, (1.0 - self.lock_margin) / np.maximum(pmax, 1e-9))
        return np.where(on, share, 1.0)

    def trailer_brake(self, obs: np.ndarray) -> np.ndarray:
        """(b) Trailer tandem pressure for stretching, in [0, trailer_max]."""
        i = self.idx
        e = self.articulation_error(obs)
        rate = obs[:, i["psi_rate"]]
        growing = e * rate > 0.0
        by_err = np.where(growing, (np.abs(e) - self.error_threshold) / self.error_span, 0.0)
        by_rate = (np.abs(rate) - self.rate_threshold) / self.rate_span
        level = np.clip(np.maximum(by_err, by_rate), 0.0, 1.0)
        level = np.where(obs[:, i["brake_use_trailer"]] >= self.use_saturation, 0.0, level)
        return self.trailer_max * level

    def yaw_moment(self, obs: np.ndarray) -> np.ndarray:
        """(c) Differential-braking command in [-yaw_max, yaw_max] (+ yaws left)."""
        i = self.idx
        r_err = obs[:, i["yaw_rate"]] - obs[:, i["speed"]] * obs[:, i["kappa_0"]]
        excess = np.maximum(np.abs(r_err) - self.yaw_deadband, 0.0)
        return np.clip(-self.yaw_gain * np.sign(r_err) * excess, -self.yaw_max, self.yaw_max)

    def act(self, obs: np.ndarray) -> np.ndarray:
        steer = self.lqr.act(obs)
        if not self.has_brakes:
            return steer
        a = np.tile(self.neutral, (obs.shape[0], 1))
        j = self.action_index
        a[:, j["steer"]] = steer
        a[:, j["brake_release"]] = self.release(obs) - 1.0
        a[:, j["trailer_brake"]] = self.trailer_brake(obs)
        a[:, j["yaw_moment"]] = self.yaw_moment(obs)
        return a
