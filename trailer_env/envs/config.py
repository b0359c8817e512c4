"""The frozen configuration of the trailer environments (every setting, with its range)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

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
)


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
    backend: str = _choice("auto", ("auto", "numba", "numpy"), "step kernels: compiled, or the Python path")

    def __post_init__(self) -> None:
        if self.model not in ("linear", "nonlinear"):
            raise ValueError(f"model={self.model!r}; choose 'linear' or 'nonlinear'")
        if self.tyre not in ("linear", "fiala", "magic"):
            raise ValueError(f"tyre={self.tyre!r}; choose 'linear', 'fiala' or 'magic'")
        if self.backend not in ("auto", "numba", "numpy"):
            raise ValueError(f"backend={self.backend!r}; choose 'auto', 'numba' or 'numpy'")
        from trailer_env.physics.presets import PRESETS

        if self.preset not in PRESETS:
            raise ValueError(f"preset={self.preset!r}; choose one of {sorted(PRESETS)}")
        for f in dataclasses.fields(self):
            if "range" not in f.metadata:
                continue
            lo, hi = f.metadata["range"]
            value = getattr(self, f.name)
            vals = value if isinstance(value, tuple) else (value,)
            ok = all(isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi for v in vals)
            if isinstance(value, tuple):
                ok = ok and len(value) == 2 and value[0] <= value[1]
            if not ok:
                raise ValueError(
                    f"TrailerEnvConfig.{f.name}={value!r} [{f.metadata['unit']}] "
                    f"({f.metadata['doc']}) must be within [{lo:g}, {hi:g}]"
                    + (" as an ordered pair (lo, hi)" if isinstance(value, tuple) else "")
                )
        if not self.preview_times or any(t < 0 or t > 10 for t in self.preview_times):
            raise ValueError(f"preview_times={self.preview_times!r} must be non-empty, each in [0, 10] s")

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> TrailerEnvConfig:
        """Build from keyword arguments, rejecting unknown names with the list of valid ones."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise ValueError(f"unknown setting(s) {unknown}; valid settings: {sorted(names)}")
        conv: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}
        return cls(**conv)
