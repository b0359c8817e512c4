"""The frozen configuration of the trailer environments (every setting, with its range)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Names of the randomised episode quantities that ``reset(options=...)`` can fix.
OPTION_KEYS = (
    "speed",  # [m/s] forward speed
    "payload_mass",  # [kg]
    "payload_front",  # [m] front edge of the load, rearward of the kingpin
    "payload_length",  # [m]
    "mu",  # [-] road friction (nonlinear model)
    "kappa_max",  # [1/m] largest curvature of the random road
    "curvature",  # [1/m] a constant bend from 30 m on (replaces the random road)
    "road",  # array of curvature samples every road_ds metres (replaces the random road)
    "ey0",
    "epsi0",
    "psi0",  # initial lateral offset [m], heading error [rad], articulation [rad]
    "gust",  # (start [s], duration [s], peak force [N]) or None
    "brake",  # (start [s], duration [s], axle in {"front","drive","trailer"}, demand) or None
    "payload_cg",  # [m] cg of the load behind the kingpin (draws="stratified": with payload_mass, _length)
)

#: Choices of the settings that select a behaviour (v0 is the first of each).
DRAWS = ("uniform", "stratified")
ACTUATIONS = ("steer", "brakes")
BRAKE_MODELS = ("instant", "pneumatic")
LANE_REWARDS = ("tractor", "worse")
ARTICULATION_REFERENCES = ("kinematic", "steady")
PLANTS = ("planar", "yawroll")


class InputTypeError(TypeError, ValueError):
    """A setting, option or action of the wrong type: a ``TypeError`` (Python's convention),
    and a ``ValueError`` too, for callers written when these were refused as one."""


def is_real(x: Any) -> bool:
    """A real number (Python or numpy), not a bool."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


#: [mu g] the least ``lane_change_demand_max`` other than 0 (off): its stretched lane change on
#: the slipperiest road (mu 0.05) takes 12 s, and ends on the road of a 300-step episode
LANE_CHANGE_DEMAND_MIN = 0.25


def _f(default: Any, unit: str, lo: float, hi: float, doc: str) -> Any:
    return field(default=default, metadata={"unit": unit, "range": (lo, hi), "doc": doc})


def _choice(default: str, choices: tuple[str, ...], doc: str) -> Any:
    return field(default=default, metadata={"choices": choices, "doc": doc})


def _other(default: Any, unit: str, range_text: str, doc: str) -> Any:
    return field(default=default, metadata={"unit": unit, "range_text": range_text, "doc": doc})


@dataclass(frozen=True)
class TrailerEnvConfig:
    """Every setting of the environment; unknown names or out-of-range values raise ``ValueError``.

    Defaults and their sources are tabulated in ``docs/env.md``.  Pairs ``(lo, hi)`` are
    uniform ranges sampled per episode from the environment's ``np_random``.
    """

    model: str = _choice(
        "nonlinear",
        ("linear", "nonlinear"),
        "thesis model, exact ZOH, or RK4 of the nonlinear one; set by the id",
    )
    preset: str = _other(
        "thesis-mack", "-", "a key of `trailer_env.physics.presets.PRESETS`", "fully loaded reference vehicle"
    )
    tyre: str = _choice("fiala", ("linear", "fiala", "magic"), "nonlinear model only: tyre law")
    dt: float = _f(0.1, "s", 0.01, 1.0, "control period (render_fps = 1/dt)")
    n_substeps: int = _f(
        5, "-", 1, 100, "RK4 sub-steps per control step (nonlinear; 5 at dt=0.1: see docs/nonlinear.md)"
    )
    steer_cmd_max: float = _f(0.1, "rad", 0.005, 0.7, "road-wheel command at action = +-1")
    steer_tau: float = _f(0.05, "s", 0.001, 1.0, "steering actuator lag")
    steer_rate_max: float = _f(0.35, "rad/s", 0.01, 10.0, "steering rate limit (nonlinear)")
    speed_range: tuple[float, float] = _f((8.0, 30.0), "m/s", 3.0, 45.0, "forward speed")
    payload_fraction_range: tuple[float, float] = _f(
        (0.0, 1.0), "-", 0.0, 1.0, "payload mass as a fraction of the maximum"
    )
    payload_length_fraction_range: tuple[float, float] = _f(
        (0.25, 1.0), "-", 0.05, 1.0, "load extent as a fraction of the deck length"
    )
    min_cg_ahead_of_axle: float = _f(
        0.5, "m", 0.0, 5.0, "loads putting the cg closer to the trailer axle are redrawn"
    )
    load_dependent_stiffness: bool = _other(True, "-", "bool", "nonlinear model: C(Fz) law of tyres.py")
    mu_range: tuple[float, float] = _f((0.15, 1.0), "-", 0.05, 1.5, "road friction (nonlinear)")
    kappa_max: float = _f(1.0 / 400.0, "1/m", 0.0, 0.02, "largest road curvature")
    lateral_accel_fraction: float = _f(
        0.35, "-", 0.05, 1.0, "bends limited to this share of mu g at the episode speed"
    )
    road_ds: float = _f(2.0, "m", 0.5, 20.0, "road curvature sample spacing")
    preview_times: tuple[float, ...] = _other(
        (0.0, 0.5, 1.0, 2.0), "s", "non-empty, each in [0, 10]", "curvature preview ahead"
    )
    ey0_range: tuple[float, float] = _f((-0.3, 0.3), "m", -2.0, 2.0, "initial lateral offset")
    epsi0_range: tuple[float, float] = _f((-0.02, 0.02), "rad", -0.5, 0.5, "initial heading error")
    psi0_range: tuple[float, float] = _f((-0.035, 0.035), "rad", -0.5, 0.5, "initial articulation")
    gust_probability: float = _f(0.3, "-", 0.0, 1.0, "chance of one side-wind gust per episode")
    gust_force_max: float = _f(20000.0, "N", 0.0, 2e5, "peak gust force on the trailer")
    gust_duration_range: tuple[float, float] = _f((1.0, 4.0), "s", 0.1, 20.0, "gust duration (1-cos)")
    brake_probability: float = _f(0.2, "-", 0.0, 1.0, "chance of a braking event (nonlinear)")
    brake_demand_range: tuple[float, float] = _f((0.5, 1.0), "-", 0.0, 1.0, "brake demand (1 = lock)")
    brake_duration_range: tuple[float, float] = _f((1.0, 3.0), "s", 0.1, 20.0, "braking duration")
    brake_trailer_share: float = _f(
        0.4, "-", 0.0, 1.0, "share of braking events on the trailer axle (rest: drive axle)"
    )
    event_window: tuple[float, float] = _f(
        (2.0, 20.0), "s", 0.0, 600.0, "start time range of gusts and braking"
    )
    stop_speed: float = _f(
        1.0, "m/s", 0.2, 10.0, "episode ends (no penalty) when braking slows the truck below this"
    )
    lane_limit: float = _f(
        1.8, "m", 0.3, 5.0, "lane departure: |offset| of tractor or trailer axle beyond this"
    )
    articulation_noise: float = _f(0.0, "rad", 0.0, 0.2, "hitch-angle sensor noise (std)")
    articulation_bias: float = _f(0.0, "rad", -0.2, 0.2, "hitch-angle sensor bias")
    articulation_rate_noise: float = _f(0.0, "rad/s", 0.0, 1.0, "hitch-angle-rate sensor noise (std)")
    w_lane: float = _f(1.0, "-", 0.0, 100.0, "weight of the lane-keeping term")
    w_articulation: float = _f(1.0, "1/deg", 0.0, 100.0, "penalty per degree of articulation-error growth")
    w_steer: float = _f(0.1, "-", 0.0, 100.0, "penalty on action^2")
    w_steer_rate: float = _f(1.0, "-", 0.0, 100.0, "penalty on (action change)^2")
    jackknife_penalty: float = _f(100.0, "-", 0.0, 1e4, "terminal penalty: jackknife or spin-out")
    departure_penalty: float = _f(50.0, "-", 0.0, 1e4, "terminal penalty: lane departure")
    # --- the v1 task (defaults: v0 behaviour; docs/env.md "Version history") -------------------
    draws: str = _choice(
        "uniform", DRAWS, "episode draws: v0's uniform ranges, or v1's classes (envs/episode.py)"
    )
    actuation: str = _choice(
        "steer",
        ACTUATIONS,
        "action channels: steer only, or steer + yaw_moment + trailer_brake + brake_release",
    )
    brake_model: str = _choice(
        "instant", BRAKE_MODELS, "braking: v0's instant demand, or pneumatic pressures (physics/brakes.py)"
    )
    observe_brakes: bool = _other(False, "-", "bool", "observation adds the brake entries (v1)")
    lane_reward: str = _choice(
        "tractor", LANE_REWARDS, "lane term on the tractor cg, or on the worse of tractor and trailer axle"
    )
    articulation_reference: str = _choice(
        "kinematic",
        ARTICULATION_REFERENCES,
        "articulation-growth term against the kinematic, or the speed-dependent steady articulation",
    )
    w_progress: float = _f(0.0, "-", 0.0, 100.0, "reward per step times speed / episode speed (v1)")
    w_brake: float = _f(0.0, "-", 0.0, 100.0, "penalty on the squared brake channels (v1)")
    cost_articulation: float = _f(
        math.radians(10.0), "rad", 0.0, 1.0, "info['cost'] = 1 beyond this |articulation error|"
    )
    cost_lane_fraction: float = _f(
        0.75, "-", 0.0, 1.0, "info['cost'] = 1 beyond this share of lane_limit (worse axle)"
    )
    brake_tau: float = _f(0.2, "s", 0.01, 2.0, "pneumatic brake lag (brake_model='pneumatic')")
    load_class_probs: tuple[float, ...] = _other(
        (0.2, 0.25, 0.4, 0.15), "-", "4 probabilities summing to 1", "empty, light, normal, rear loads"
    )
    light_payload_max: float = _f(5000.0, "kg", 0.0, 1e5, "largest light payload")
    normal_cg_range: tuple[float, float] = _f(
        (5.5, 8.5), "m", -5.0, 30.0, "cg of light and normal loads behind the kingpin"
    )
    rear_cg_range: tuple[float, float] = _f(
        (12.5, 14.5), "m", -5.0, 30.0, "cg of rear loads behind the kingpin"
    )
    rear_payload_range: tuple[float, float] = _f((5000.0, 21000.0), "kg", 0.0, 1e5, "mass of rear loads")
    mu_classes: tuple[float, ...] = _other(
        (0.8, 0.5, 0.25, 0.1), "-", "4 values in [0.05, 1.5]", "friction of dry, wet, snow, ice"
    )
    mu_class_probs: tuple[float, ...] = _other(
        (0.35, 0.3, 0.2, 0.15), "-", "4 probabilities summing to 1", "chance of each friction class"
    )
    mu_jitter: float = _f(0.1, "-", 0.0, 0.5, "friction multiplied by 1 +- this (uniform)")
    sway_speed_factor_range: tuple[float, float] = _f(
        (1.05, 1.25), "-", 1.0, 3.0, "rear loads run at this multiple of their sway critical speed"
    )
    brake_in_bend_probability: float = _f(0.6, "-", 0.0, 1.0, "chance a braking event starts at a bend")
    lock_probability: float = _f(0.5, "-", 0.0, 1.0, "chance a braking event locks an axle group")
    articulation_bias_max: float = _f(0.0, "rad", 0.0, 0.2, "sensor bias drawn in +- this per episode")
    steady_margin: float = _f(0.2, "m", 0.0, 5.0, "bends keep steady offtracking within lane_limit - this")
    backend: str = _choice(
        "auto",
        ("auto", "numba", "python"),
        "step kernels: compiled, or the Python path ('numpy': its old name)",
    )
    # --- the v2 task (defaults unused by v0 and v1; docs/env_v2.md) ----------------------------
    plant: str = _choice(
        "planar",
        PLANTS,
        "v0/v1's planar plant, or v2's yaw-roll plant with the truck's air brakes, ABS and a driver",
    )
    scenario_probs: tuple[float, ...] = _other(
        (0.08, 0.16, 0.12, 0.08, 0.12, 0.08, 0.08, 0.1, 0.09, 0.09),
        "-",
        "10 probabilities summing to 1",
        "chance of each v2 scenario (envs/v2/draw.py SCENARIOS)",
    )
    hazard_factor_range: tuple[float, float] = _f(
        (1.05, 1.4), "-", 1.0, 5.0, "hazard distance over the stopping distance with ABS (v2)"
    )
    lane_change_demand_max: float = _f(
        0.0,
        "mu g",
        0.0,
        2.0,
        "a drawn lane change is stretched to ask at most this share of mu g (0: as drawn, v2; else >= 0.25)",
    )
    rear_load_mu_min: float = _f(
        0.0,
        "-",
        0.0,
        0.8,
        "a rear-heavy load (the draw's rear class) is drawn only on roads of at least this peak "
        "friction (0: on any, v2; the sway check's linear tyres hold there: docs/env_v2.md) (v2)",
    )
    w_speed: float = _f(
        0.0, "-", 0.0, 100.0, "penalty on ((u - u_ref) / u0)^2, the driver's intended speed (v2)"
    )
    w_decel: float = _f(0.0, "s²/m", 0.0, 100.0, "penalty per m/s^2 of deceleration deficit (v2)")
    w_roll: float = _f(0.0, "-", 0.0, 100.0, "penalty on the load transfer ratio above `ltr_free` (v2)")
    ltr_free: float = _f(0.5, "-", 0.0, 0.99, "|LTR| below this costs no roll term (v2)")
    rollover_penalty: float = _f(100.0, "-", 0.0, 1e4, "terminal penalty: rollover (v2)")
    collision_penalty: float = _f(100.0, "-", 0.0, 1e4, "terminal penalty: collision with the hazard (v2)")
    collision_speed: float = _f(
        1.0, "m/s", 0.0, 10.0, "reaching the hazard faster than this is a collision (v2)"
    )
    cost_ltr: float = _f(0.6, "-", 0.0, 1.0, "info['cost'] adds 1 beyond this |LTR| (v2)")
    cost_decel: float = _f(1.0, "m/s²", 0.01, 10.0, "info['cost'] adds deficit / this, at most 1 (v2)")
    yaw_deadband: float = _f(0.05, "-", 0.0, 0.5, "|yaw_brake| below this brakes nothing (v2)")
    auto_decel_max: float = _f(4.0, "m/s²", 0.0, 10.0, "automatic deceleration at decel_request = 1 (v2)")
    trailer_offset: str = _choice(
        "tangent",
        ("tangent", "lane"),
        "trailer axle's lane offset: the lane's curvature at the tractor for the whole length behind "
        "it (tangent, v2) or the lane's own curvature behind the tractor (lane; docs/env_v2.md) (v2)",
    )
    hazard_check_bends: bool = _other(
        False,
        "-",
        "bool",
        "a hazard's distance is the stopping distance at the friction the lane's sharpest bend "
        "leaves for braking (friction circle; off: at the road's friction, v2; docs/env_v3.md) (v2)",
    )
    bend_no_abs_mu_min: float = _f(
        0.0,
        "-",
        0.0,
        0.8,
        "a truck with no ABS at all brakes for a hazard in a bend only on roads of at least this "
        "peak friction, else one group's ABS is faulty instead (0: on any, v2; docs/env_v3.md) (v2)",
    )
    bend_radius_range: tuple[float, float] = _f(
        (250.0, 600.0),
        "m",
        50.0,
        5000.0,
        "radius drawn for the bend of a hazard_in_bend episode, before bend_lateral_max caps it (v2)",
    )
    bend_lateral_max: float = _f(
        0.5,
        "mu g",
        0.05,
        0.75,
        "a hazard_in_bend episode's bend asks at most this share of mu g at the drawn speed (at most "
        "0.75: the friction circle at the ABS's 0.85 of mu must leave room to brake) (v2)",
    )
    forward_sensor: bool = _other(
        False, "-", "bool", "observation adds the forward radar's hazard_range and hazard_closing_speed (v2)"
    )
    forward_sensor_range: float = _f(
        150.0, "m", 20.0, 250.0, "the forward radar's range, 500 ft (docs/sources.md#cms-radar) (v2)"
    )

    def __post_init__(self) -> None:
        if self.model not in ("linear", "nonlinear"):
            raise ValueError(f"model={self.model!r}; choose 'linear' or 'nonlinear'")
        if self.tyre not in ("linear", "fiala", "magic"):
            raise ValueError(f"tyre={self.tyre!r}; choose 'linear', 'fiala' or 'magic'")
        if self.backend == "numpy":  # the Python path's old name (it never was numpy's)
            import warnings

            warnings.warn(
                "backend='numpy' is now called backend='python' (the step's Python path)",
                DeprecationWarning,
                stacklevel=4,
            )
            object.__setattr__(self, "backend", "python")
        if self.backend not in ("auto", "numba", "python"):
            raise ValueError(f"backend={self.backend!r}; choose 'auto', 'numba' or 'python'")
        from trailer_env.physics.presets import PRESETS
        from trailer_env.physics.truck import TRUCKS

        if self.preset not in PRESETS and self.preset not in TRUCKS:
            raise ValueError(f"preset={self.preset!r}; choose one of {sorted(PRESETS) + sorted(TRUCKS)}")
        for f in dataclasses.fields(self):
            if "choices" in f.metadata and getattr(self, f.name) not in f.metadata["choices"]:
                choices = list(f.metadata["choices"])
                raise ValueError(
                    f"TrailerEnvConfig.{f.name}={getattr(self, f.name)!r}; choose one of {choices}"
                )
        sp = self.scenario_probs
        if (
            len(sp) != 10
            or not all(isinstance(q, (int, float)) and 0.0 <= q <= 1.0 for q in sp)
            or abs(sum(sp) - 1.0) > 1e-9
        ):
            raise ValueError(f"TrailerEnvConfig.scenario_probs={sp!r} must be 10 probabilities summing to 1")
        for name in ("load_class_probs", "mu_class_probs"):
            probs = getattr(self, name)
            if (
                len(probs) != 4
                or not all(isinstance(q, (int, float)) and 0.0 <= q <= 1.0 for q in probs)
                or abs(sum(probs) - 1.0) > 1e-9
            ):
                raise ValueError(f"TrailerEnvConfig.{name}={probs!r} must be 4 probabilities summing to 1")
        if len(self.mu_classes) != 4 or not all(
            isinstance(m, (int, float)) and 0.05 <= m <= 1.5 for m in self.mu_classes
        ):
            raise ValueError(
                f"TrailerEnvConfig.mu_classes={self.mu_classes!r} must be 4 values in [0.05, 1.5]"
            )
        if self.draws == "stratified" and self.preset not in TRUCKS:
            raise ValueError(
                f"draws='stratified' needs a truck preset ({sorted(TRUCKS)}); "
                f"preset={self.preset!r} is a thesis one"
            )
        if self.draws == "stratified" and self.brake_model != "pneumatic":
            raise ValueError("draws='stratified' brakes with pressures: set brake_model='pneumatic'")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.metadata.get("range_text") == "bool" and not isinstance(value, (bool, np.bool_)):
                raise InputTypeError(f"TrailerEnvConfig.{f.name}={value!r} must be a bool (True or False)")
            if "range" not in f.metadata:
                continue
            lo, hi = f.metadata["range"]
            vals = value if isinstance(value, tuple) else (value,)
            integer = type(f.default) is int
            if not all(is_real(v) and (not integer or isinstance(v, (int, np.integer))) for v in vals):
                kind = (
                    "an integer"
                    if integer
                    else ("a pair of numbers" if isinstance(f.default, tuple) else "a number")
                )
                raise InputTypeError(
                    f"TrailerEnvConfig.{f.name}={value!r} [{f.metadata['unit']}] ({f.metadata['doc']}) "
                    f"must be {kind} within [{lo:g}, {hi:g}]"
                )
            ok = all(math.isfinite(v) and lo <= v <= hi for v in vals)
            if isinstance(value, tuple):
                ok = ok and len(value) == 2 and value[0] <= value[1]
            if not ok:
                raise ValueError(
                    f"TrailerEnvConfig.{f.name}={value!r} [{f.metadata['unit']}] "
                    f"({f.metadata['doc']}) must be within [{lo:g}, {hi:g}]"
                    + (" as an ordered pair (lo, hi)" if isinstance(value, tuple) else "")
                )
        (u_lo, u_hi), f_lo = self.speed_range, self.sway_speed_factor_range[0]
        if self.draws == "stratified" and u_hi / f_lo < u_lo:
            raise ValueError(
                f"sway_speed_factor_range={self.sway_speed_factor_range!r}: a rear load runs at that "
                f"multiple of its sway critical speed only when the speed is found below speed_range[1] / "
                f"{f_lo:g} = {u_hi / f_lo:.3g} m/s, under the slowest speed {u_lo:g} m/s of speed_range; the "
                f"others would run at a random speed with their critical speed unrecorded. The factor's "
                f"lower end must be within [1, {u_hi / u_lo:.3g}] (speed_range[1] / speed_range[0])"
            )
        if 0.0 < self.lane_change_demand_max < LANE_CHANGE_DEMAND_MIN:
            raise ValueError(
                f"lane_change_demand_max={self.lane_change_demand_max!r} [mu g] must be 0 (lane changes as "
                f"drawn) or within [{LANE_CHANGE_DEMAND_MIN:g}, 2]: a lane change stretched further on ice "
                "would not end within the episode's road"
            )
        # the yaw-roll draw's and observation's settings: an error on another plant, never ignored
        yawroll_only = (
            ("trailer_offset", self.trailer_offset != "tangent",
             "measures the trailer's offset with the tangent rule only"),
            ("hazard_check_bends", self.hazard_check_bends, "draws no hazard"),
            ("bend_no_abs_mu_min", self.bend_no_abs_mu_min > 0.0, "draws no ABS state"),
            ("rear_load_mu_min", self.rear_load_mu_min > 0.0, "draws no rear load class"),
            ("forward_sensor", self.forward_sensor, "has no hazard ahead to sense"),
            ("bend_radius_range", self.bend_radius_range != (250.0, 600.0), "draws no hazard in a bend"),
            ("bend_lateral_max", self.bend_lateral_max != 0.5, "draws no hazard in a bend"),
        )  # fmt: skip
        for name, active, why in yawroll_only:
            if active and self.plant != "yawroll":
                raise ValueError(
                    f"{name}={getattr(self, name)!r} needs plant='yawroll' (the v2 ids); "
                    f"plant={self.plant!r} {why}"
                )
        pt = self.preview_times
        if not isinstance(pt, tuple) or not all(is_real(t) for t in pt):
            raise InputTypeError(f"preview_times={pt!r} must be a tuple of numbers, each in [0, 10] s")
        if not pt or not all(math.isfinite(t) and 0 <= t <= 10 for t in pt):
            raise ValueError(f"preview_times={pt!r} must be non-empty, each in [0, 10] s")
        reach = max(abs(self.ey0_range[0]), abs(self.ey0_range[1]))
        if reach >= self.lane_limit:
            raise ValueError(
                f"lane_limit={self.lane_limit!r} m: the initial offsets of ey0_range={self.ey0_range!r} m "
                f"start at or beyond the lane's edge; every start must lie inside (-lane_limit, lane_limit), "
                f"so lane_limit must exceed {reach:g} m (or narrow ey0_range)"
            )
        if self.lane_limit - self.steady_margin <= 0.0:
            raise ValueError(
                f"steady_margin={self.steady_margin!r} m must be below lane_limit={self.lane_limit!r} m: "
                "the bends keep their steady offtracking within lane_limit - steady_margin, and no road "
                "has a negative one"
            )

    @property
    def v1_features(self) -> bool:
        """Does any v1 setting differ from v0's (then the v1 info keys are reported)?"""
        return (
            self.draws != "uniform"
            or self.actuation != "steer"
            or self.brake_model != "instant"
            or self.observe_brakes
            or self.lane_reward != "tractor"
            or self.articulation_reference != "kinematic"
            or self.w_progress > 0.0
            or self.w_brake > 0.0
        )

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> TrailerEnvConfig:
        """Build from keyword arguments.  An unknown name is a ``TypeError`` worded as Python's
        own (``got an unexpected keyword argument``), which clients probe for (TorchRL's
        ``GymEnv`` passes ``frameskip`` and falls back on a ``TypeError``), naming the valid ones."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            what = "an unexpected keyword argument" if len(unknown) == 1 else "unexpected keyword arguments"
            raise TypeError(
                f"TractorTrailerEnv() got {what} {', '.join(map(repr, unknown))}: unknown setting(s) "
                f"{unknown}; valid settings: {sorted(names)}"
            )
        conv: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}
        return cls(**conv)


#: [m] lane-departure limit of v1 on an axle centre: the 2.59 m wide van's edge 0.5 m over the
#: line of a 3.65 m lane (US Interstate lane width): 3.65/2 - 2.59/2 + 0.5
V1_LANE_LIMIT = 0.5 * 3.65 - 0.5 * 2.59 + 0.5

#: The registered settings of the v1 ids (everything else: the field defaults, which are v0's).
V1_SETTINGS: dict[str, Any] = {
    "preset": "us-5axle-53ft-van",
    "tyre": "fiala",
    "load_dependent_stiffness": False,  # the truck's tyre law gives every axle's stiffness
    "draws": "stratified",
    "actuation": "brakes",
    "brake_model": "pneumatic",
    "observe_brakes": True,
    "lane_reward": "worse",
    "articulation_reference": "steady",
    "w_progress": 0.5,
    "w_brake": 0.05,
    "preview_times": (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0),
    "articulation_noise": math.radians(0.5),
    "articulation_bias_max": math.radians(1.0),
    "lane_limit": V1_LANE_LIMIT,
    "speed_range": (15.0, 30.0),
    "kappa_max": 1.0 / 250.0,
    "brake_probability": 0.7,
    "lock_probability": 0.6,
    "brake_demand_range": (0.2, 0.6),
    "brake_duration_range": (2.0, 5.0),
    "brake_trailer_share": 0.35,
}

#: The registered settings of the v2 ids (everything else: the field defaults): the truck as built
#: on the yaw-roll plant, a driver who brakes for a hazard, the stability system's channels.
V2_SETTINGS: dict[str, Any] = {
    "preset": "us-5axle-53ft-van",
    "plant": "yawroll",
    "tyre": "fiala",
    "load_dependent_stiffness": False,
    "n_substeps": 4,  # h = 0.025 s: docs/env_v2.md, "Integration"
    "preview_times": (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0),
    "articulation_noise": math.radians(0.5),
    "articulation_bias_max": math.radians(1.0),
    "lane_limit": V1_LANE_LIMIT,
    "speed_range": (15.0, 30.0),
    "kappa_max": 1.0 / 400.0,
    "w_speed": 1.0,
    "w_decel": 1.0,
    "w_roll": 1.0,
    "w_brake": 0.05,
}

#: The registered settings of the v3 ids: v2 with its measured defects mended (docs/env_v3.md):
#: the trailer axle's offset on the lane behind the tractor, lane changes that ask at most 0.9 of
#: the road's friction, steering for the FMVSS 136 J-turn, the forward radar, rear loads only
#: where the sway check holds, and the scenarios over-sampled where a stability system is tested
#: (braking in a bend, the split road).
V3_SETTINGS: dict[str, Any] = {
    **V2_SETTINGS,
    "trailer_offset": "lane",
    "lane_change_demand_max": 0.9,
    "steer_cmd_max": 0.15,
    "forward_sensor": True,
    "rear_load_mu_min": 0.4,
    "hazard_check_bends": True,
    "bend_no_abs_mu_min": 0.4,
    "hazard_factor_range": (1.0, 1.15),
    # cruise, hazard_stop, hazard_in_bend, slow_vehicle, exit_ramp, split_mu_stop, retarder_ice,
    # lane_change, gust, sway
    "scenario_probs": (0.03, 0.12, 0.28, 0.05, 0.09, 0.20, 0.06, 0.09, 0.04, 0.04),
}
