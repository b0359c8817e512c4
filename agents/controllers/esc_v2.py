"""The classical stability system of the v2 task: what truck makers ship on top of the truck's ABS.

The functions of the tractor ESC and trailer roll-stability systems of Bendix, WABCO and
Knorr-Bremse (``docs/sources.md``, "Stability control"), as rules on the observation only, behind
the ``predict`` protocol.  The truck's own ABS (in the vehicle) keeps every working group short
of lock; like those systems this one does nothing for a group whose ABS is faulty (an ABS
malfunction disables the stability functions that rely on it), and it never reduces the
driver's braking.

Steering
    :class:`agents.controllers.lqr.LQRController` (nominal load, gain-scheduled on the speed).

(a) Yaw stability control
    Reference yaw rate from the steering angle, ``r_ref = G_r(u) delta`` with ``G_r`` the
    steady yaw-rate gain of the linear model of the nominal vehicle
    (:func:`trailer_env.physics.linear.steady_state_gains`), as truck ESCs compute it from the
    steering-angle sensor.  A yaw-rate error beyond ``max(yaw_deadband, yaw_share |r_ref|)``
    brakes the tractor's wheels of one side in proportion (``yaw_brake``, + yaws left) and cuts
    the engine's and the retarder's torque: oversteer, the start of a tractor jackknife, is
    braked on the outside; the trailer is braked to stretch the combination while the
    articulation error grows beyond ``error_threshold`` or its rate exceeds ``rate_threshold``.

(b) Roll stability control
    A lateral acceleration beyond ``rsc_threshold`` (0.7 of a laden van's static threshold)
    cuts the engine's torque and asks an automatic deceleration rising to ``rsc_decel`` over
    ``rsc_span`` beyond it (the FMVSS 136 functions: torque reduction, service brakes).  Its
    predictive part (the curve-speed control of map- or camera-based systems) reads the lane
    preview: for every previewed point the deceleration that brings the truck to the speed at
    which that curvature gives ``curve_ay`` is asked, at most ``auto_decel_max``.

(c) Trailer sway damping
    An articulation rate beyond ``sway_rate`` while the articulation error oscillates asks an
    automatic deceleration (slowing below the sway speed) and brakes the trailer.

(d) Collision mitigation (only with the forward radar, ``forward_sensor=True``)
    The AEBS / collision-mitigation function of truck radars (Bendix Wingman, WABCO OnGuard;
    UN R131, ``docs/sources.md`` "Forward sensor").  From the radar's range ``d`` and closing
    speed ``w`` it computes the deceleration that stops the closing short of the hazard,
    ``a_need = w^2 / (2 max(d - cm_standoff, 1))``.  Above ``cm_need`` it asks that deceleration
    (times ``cm_gain``) before the driver reacts, at most ``cm_partial`` while the time to
    collision ``d / w`` exceeds ``cm_ttc`` (R131's emergency braking phase starts at a TTC of
    3 s or less), at most ``auto_decel_max`` below it; the engine's torque is cut meanwhile.
    It only adds pressure (the driver's own braking passes in full).  Without the radar's
    entries in the observation this function is off and ``esc`` is as it always was.

(e) Degraded mode under an ABS lamp (off in ``esc``; ``lamp_curve_ay``)
    While either ABS malfunction lamp is lit, the predictive curve-speed control of (b) aims at
    ``lamp_curve_ay`` instead of ``curve_ay``: a group without ABS locks under the driver's
    full application, so a bend is entered at the speed from which a stop in it keeps the
    lane.  No shipped truck ESC does this (an ABS fault switches the stability functions that
    rely on it off); it is the rule a driver is told to follow with the lamp on, measured as a
    classical reference in ``benchmarks/esc_lamp_v3.py`` (``docs/benchmark.md``).

Tuning: thresholds from ``docs/sources.md`` (RSC trigger, yaw deadband), gains chosen on the
tuning seeds ``1_000_000 + k`` of ``trailer_env/TractorTrailerNonlinear-v2`` only.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.controllers.base import Controller
from agents.controllers.esc import ESCController, articulation_error, nominal_steady_articulation
from agents.controllers.lqr import LQRController
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.physics.params import G

DEFAULTS: dict[str, float] = {
    "yaw_deadband": np.radians(1.5),
    "yaw_share": 0.15,
    "yaw_gain": 4.0,
    "yaw_max": 0.4,
    "error_threshold": np.radians(3.0),
    "error_span": np.radians(10.0),
    "rate_threshold": np.radians(10.0),
    "rate_span": np.radians(20.0),
    "trailer_max": 0.6,
    "rsc_threshold": 0.25 * G,
    "rsc_span": 0.1 * G,
    "rsc_decel": 0.75,
    "sway_rate": np.radians(4.0),
    "sway_decel": 0.4,
    "curve_ay": 0.2 * G,
    "curve_margin": 1.2,
    "cm_standoff": 15.0,
    "cm_need": 1.0,
    "cm_gain": 1.0,
    "cm_partial": 3.0,
    "cm_ttc": 3.0,
}


#: [m/s^2] the reference ``esc_lamp``'s curve-speed target while an ABS lamp is lit (module
#: docstring, (e)): the best mean return of 0.15 / 0.1 / 0.05 / 0.03 g on 300 tuning seeds of
#: ``trailer_env/TractorTrailerNonlinear-v3`` (``benchmarks/esc_lamp_v3.py``)
LAMP_CURVE_AY = 0.05 * G


class StabilityV2(Controller):
    """LQR steering plus yaw, roll and sway control on the v2 channels (module docstring).

    :param env_config: the env's configuration (a v2 id's)
    :param kwargs: any key of :data:`DEFAULTS`
    :param rsc: roll stability control on (the ablations switch functions off)
    :param ysc: yaw stability control on
    :param sway: trailer sway damping on
    :param cm: collision mitigation on (it acts only where the observation has the radar's entries)
    :param lamp_curve_ay: [m/s^2] the curve-speed target while an ABS lamp is lit (module
        docstring, (e)); ``None`` (``esc``): ``curve_ay`` always
    """

    def __init__(
        self,
        env_config: TrailerEnvConfig | None = None,
        rsc: bool = True,
        ysc: bool = True,
        sway: bool = True,
        cm: bool = True,
        lqr_kwargs: dict[str, Any] | None = None,
        lamp_curve_ay: float | None = None,
        **kwargs: float,
    ):
        super().__init__(env_config)
        unknown = sorted(set(kwargs) - set(DEFAULTS))
        if unknown:
            raise TypeError(
                f"StabilityV2() got unexpected keyword argument(s) {unknown}; valid: {sorted(DEFAULTS)}"
            )
        self.p = {**DEFAULTS, **{k: float(v) for k, v in kwargs.items()}}
        if any(not np.isfinite(v) or v < 0 for v in self.p.values()):
            raise ValueError(f"StabilityV2 settings must be finite and >= 0: {self.p}")
        if "decel_request" not in self.action_index:
            raise ValueError("StabilityV2 needs the v2 channels (a trailer_env/...-v2 id)")
        if lamp_curve_ay is not None and not (0.0 < float(lamp_curve_ay) <= self.p["curve_ay"]):
            raise ValueError(
                f"lamp_curve_ay={lamp_curve_ay!r} m/s^2 must be in (0, curve_ay = {self.p['curve_ay']:.3f}]"
            )
        self.lamp_curve_ay = None if lamp_curve_ay is None else float(lamp_curve_ay)
        self.functions = {"rsc": rsc, "ysc": ysc, "sway": sway, "cm": cm and "hazard_range" in self.idx}
        self.lqr = LQRController(self.config, **(lqr_kwargs or {}))
        from trailer_env.physics.linear import steady_state_gains

        self._speeds = np.arange(2.0, 46.0, 1.0)
        self._yaw_gain = np.array(
            [steady_state_gains(self.lqr.vehicle, u).yaw_rate_per_steer for u in self._speeds]
        )
        self.l_eff, self.q = nominal_steady_articulation(self.config)

    def articulation_error(self, obs: np.ndarray) -> np.ndarray:
        """``psi - psi_ss(kappa_0, u)`` [rad] with the nominal vehicle's steady articulation."""
        return articulation_error(obs, self.idx, self.l_eff, self.q)

    def act(self, obs: np.ndarray) -> np.ndarray:
        p, i, j = self.p, self.idx, self.action_index
        a = np.tile(self.neutral, (obs.shape[0], 1))
        a[:, j["steer"]] = self.lqr.act(obs)
        u = obs[:, i["speed"]]
        decel = np.zeros(obs.shape[0])
        trailer = np.zeros(obs.shape[0])
        cut = np.zeros(obs.shape[0])
        e = self.articulation_error(obs)
        rate = obs[:, i["psi_rate"]]
        if self.functions["ysc"]:
            r_ref = np.interp(u, self._speeds, self._yaw_gain) * obs[:, i["delta"]]
            r_ref = np.clip(r_ref, -0.85 * G / np.maximum(u, 1.0), 0.85 * G / np.maximum(u, 1.0))
            r_err = obs[:, i["yaw_rate"]] - r_ref
            band = np.maximum(p["yaw_deadband"], p["yaw_share"] * np.abs(r_ref))
            excess = np.maximum(np.abs(r_err) - band, 0.0)
            a[:, j["yaw_brake"]] = np.clip(
                -p["yaw_gain"] * np.sign(r_err) * excess, -p["yaw_max"], p["yaw_max"]
            )
            cut = np.maximum(cut, (excess > 0.0) * 1.0)
            growing = e * rate > 0.0
            by_err = np.where(growing, (np.abs(e) - p["error_threshold"]) / p["error_span"], 0.0)
            by_rate = (np.abs(rate) - p["rate_threshold"]) / p["rate_span"]
            trailer = np.maximum(trailer, p["trailer_max"] * np.clip(np.maximum(by_err, by_rate), 0.0, 1.0))
        if self.functions["rsc"]:
            over = (np.abs(obs[:, i["ay"]]) - p["rsc_threshold"]) / p["rsc_span"]
            level = np.clip(over, 0.0, 1.0)
            decel = np.maximum(decel, p["rsc_decel"] * level)
            cut = np.maximum(cut, (over > 0.0) * 1.0)
            # predictive: the deceleration to each previewed curvature's speed for curve_ay
            need = np.zeros(obs.shape[0])
            target: float | np.ndarray = p["curve_ay"]
            if self.lamp_curve_ay is not None:
                lit = (obs[:, i["abs_lamp_tractor"]] > 0.5) | (obs[:, i["abs_lamp_trailer"]] > 0.5)
                target = np.where(lit, self.lamp_curve_ay, p["curve_ay"])
            for k, t in enumerate(self.config.preview_times):
                if t <= 0.0:
                    continue
                kap = np.abs(obs[:, i[f"kappa_{k}"]])
                v2 = target / np.maximum(kap, 1e-6)
                dist = np.maximum(u * t, 1.0)
                need = np.maximum(need, p["curve_margin"] * (u * u - v2) / (2.0 * dist))
            auto = self.config.auto_decel_max
            decel = np.maximum(decel, np.clip(need / auto, 0.0, 1.0))
            cut = np.maximum(cut, (need > 0.0) * 1.0)
        if self.functions["sway"]:
            swaying = (np.abs(rate) > p["sway_rate"]) & (e * rate < 0.0)  # swinging back: an oscillation
            decel = np.maximum(decel, p["sway_decel"] * swaying)
            trailer = np.maximum(trailer, 0.3 * swaying)
            cut = np.maximum(cut, 1.0 * swaying)
        if self.functions["cm"]:
            need = self.collision_decel(obs)
            decel = np.maximum(decel, need / self.config.auto_decel_max)
            cut = np.maximum(cut, (need > 0.0) * 1.0)
        a[:, j["decel_request"]] = decel
        a[:, j["trailer_brake"]] = trailer
        a[:, j["torque_cut"]] = cut
        return a

    def collision_decel(self, obs: np.ndarray) -> np.ndarray:
        """[m/s^2] the collision mitigation's deceleration request (module docstring, (d)); 0
        where the radar sees no hazard closing in or the need is below ``cm_need``."""
        p, i = self.p, self.idx
        d = obs[:, i["hazard_range"]].astype(np.float64)
        w = obs[:, i["hazard_closing_speed"]].astype(np.float64)
        seen = (d < self.config.forward_sensor_range) & (w > 0.0)
        need = np.where(seen, w * w / (2.0 * np.maximum(d - p["cm_standoff"], 1.0)), 0.0)
        ttc = np.where(seen, d / np.maximum(w, 1e-6), np.inf)
        cap = np.where(ttc <= p["cm_ttc"], self.config.auto_decel_max, p["cm_partial"])
        return np.where(need > p["cm_need"], np.minimum(p["cm_gain"] * need, cap), 0.0)


def stability_system(env_config: TrailerEnvConfig, env_id: str | None = None) -> Controller:
    """The registry's ``esc``: :class:`StabilityV2` on the v2 plant, the v1 system
    (:class:`agents.controllers.esc.ESCController`) on the planar one."""
    if env_config.plant == "yawroll":
        return StabilityV2(env_config)
    return ESCController(env_config)


def lamp_rule(env_config: TrailerEnvConfig, env_id: str | None = None) -> StabilityV2:
    """The registry's ``esc_lamp``: ``esc`` slowing for bends to :data:`LAMP_CURVE_AY` while an
    ABS lamp is lit (module docstring, (e)); a classical reference, not a shipped ESC."""
    if env_config.plant != "yawroll":
        raise ValueError("esc_lamp needs the v2 plant and channels (a trailer_env/...-v2 or later id)")
    return StabilityV2(env_config, lamp_curve_ay=LAMP_CURVE_AY)
