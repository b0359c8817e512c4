"""The reset options of the v0 and v1 ids (``env.reset(options=...)``): their check, their
ranges, the parsers of their values, and where they replace an episode's draw.

:func:`check_options` checks the mapping: known names
(:data:`~trailer_env.envs.config.OPTION_KEYS`), none that contradict each other or cannot apply
to the model.  :data:`RANGES` holds the range of each number option that is the same on every
id (:func:`opt_scalar` reads one; :func:`opt_float` a number in any range); the other options'
parsers check their form (:func:`road_samples`, :func:`gust_option`, :func:`v0_brake_option`,
:func:`brake_option`).  An option replaces the draw of its quantity, never a draw itself (every
draw is made whatever the options, so options never shift the random stream): on v0 through
:func:`override` and :func:`v0_road`, on v1 in the reset (:func:`trailer_env.envs.reset.reset_v1`)
through :func:`road_option`; :func:`record_options` makes v1's episode record describe the
episode driven.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from trailer_env.envs import episode as v1draw
from trailer_env.envs.config import OPTION_KEYS, InputTypeError, is_real
from trailer_env.physics import steady
from trailer_env.physics.brakes import LOCK_PRESSURE
from trailer_env.physics.nonlinear import NLInput
from trailer_env.physics.params import G
from trailer_env.physics.payload import Payload, trailer_with_payload
from trailer_env.physics.road import constant_curvature, random_curvature

if TYPE_CHECKING:
    from trailer_env.envs.core import BatchCore
    from trailer_env.envs.reset import EpisodeDraw
    from trailer_env.physics.params import VehicleParams

_OPTION_SET = frozenset(OPTION_KEYS)
ROAD_OPTIONS = ("road", "curvature", "kappa_max")  #: the options that replace the random road
#: the axles of v0's ``brake`` option and their brake channels
BRAKE_AXLES = {"front": NLInput.BRAKE_FRONT, "drive": NLInput.BRAKE_DRIVE, "trailer": NLInput.BRAKE_TRAILER}
#: ``(lo, hi, unit)`` of the number options whose range is the same on every id (the payload's
#: follows the vehicle); ``ey0`` must also start inside the lane (:func:`opt_ey0`)
RANGES: dict[str, tuple[float, float, str]] = {
    "speed": (1.0, 45.0, "m/s"),
    "mu": (0.05, 1.5, "-"),
    "ey0": (-2.0, 2.0, "m"),
    "epsi0": (-0.5, 0.5, "rad"),
    "psi0": (-0.5, 0.5, "rad"),
    "curvature": (-0.05, 0.05, "1/m"),
    "kappa_max": (0.0, 0.05, "1/m"),
}


def check_options(options: Any, linear: bool) -> dict[str, Any]:
    """The reset options as a dict (checked: a mapping of known names, no two that
    contradict each other, none that cannot apply to the model: ``linear``, the linear one)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise InputTypeError(
            f"reset options must be a dict of option names to values, not {type(options).__name__}: "
            f"{options!r}; valid options: {list(OPTION_KEYS)}"
        )
    opts = dict(options)
    unknown = sorted(set(opts) - _OPTION_SET, key=str)
    if unknown:
        raise InputTypeError(f"unknown reset option(s) {unknown}; valid options: {list(OPTION_KEYS)}")
    roads = [k for k in ROAD_OPTIONS if k in opts]
    if len(roads) > 1:
        a, b = roads[:2]
        raise ValueError(
            f"options {a} and {b} contradict each other ({a}={_short(opts[a])}, {b}={_short(opts[b])}): "
            "road and curvature each replace the random road, kappa_max bounds the random road; "
            f"give at most one of {list(ROAD_OPTIONS)}"
        )
    if linear and "mu" in opts:
        lo, hi, _ = RANGES["mu"]
        raise ValueError(
            f"option mu={opts['mu']!r} cannot apply to the linear model (linear tyres have no friction "
            f"limit): it is an option of the nonlinear ids only (mu in [{lo:g}, {hi:g}])"
        )
    return opts


def override(core: BatchCore, d: EpisodeDraw, opts: dict[str, Any]) -> EpisodeDraw:
    """v0's draw ``d`` with the scripted reset options applied (and checked as the v1 ones are)."""
    if not opts:
        return d
    cfg = core.cfg
    d.speed = opt_scalar(opts, "speed", d.speed)
    payload = [k for k in ("payload_mass", "payload_front", "payload_length") if k in opts]
    if payload:
        d.mass = opt_float(opts, "payload_mass", d.mass, -math.inf, math.inf, "kg")
        d.length = opt_float(opts, "payload_length", d.length, -math.inf, math.inf, "m")
        d.front = opt_float(opts, "payload_front", d.front, -math.inf, math.inf, "m")
        try:
            d.params = trailer_with_payload(core.full, Payload(d.mass, d.front, d.length))
        except ValueError as exc:
            given = ", ".join(f"{k}={opts[k]!r}" for k in payload)
            raise ValueError(f"option(s) {given}: {exc}") from None
    d.mu = opt_scalar(opts, "mu", d.mu)
    d.ey0 = opt_ey0(opts, d.ey0, cfg.lane_limit)
    d.epsi0 = opt_scalar(opts, "epsi0", d.epsi0)
    d.psi0 = opt_scalar(opts, "psi0", d.psi0)
    horizon = core._horizon()
    if "gust" in opts:
        gust = gust_option(opts["gust"], horizon)
        d.gust_on, d.gust = gust is not None, gust or (0.0, 1.0, 0.0)
    if "brake" in opts:
        b = opts["brake"]
        if b is not None and core.linear:
            raise ValueError(
                f"option brake={b!r} cannot apply to the linear model (constant speed, no braking): "
                "give None, or use the nonlinear id"
            )
        brake = v0_brake_option(b, horizon)
        d.brake_on, d.brake = brake is not None, brake or (0.0, 1.0, "drive", 0.0)
    return d


def v0_road(core: BatchCore, d: EpisodeDraw, opts: dict[str, Any]) -> np.ndarray:
    """The curvature grid of a v0 episode: option ``road`` or ``curvature``, else random."""
    cfg = core.cfg
    if "road" in opts:
        road = road_samples(opts["road"])
        K = np.full(core.n_grid, road[-1])
        K[: min(road.size, core.n_grid)] = road[: core.n_grid]
    elif "curvature" in opts:
        kappa = opt_scalar(opts, "curvature", 0.0)
        K = constant_curvature(core.n_grid * cfg.road_ds, cfg.road_ds, kappa, 30.0)
    else:
        kmax = opt_scalar(
            opts, "kappa_max", min(cfg.kappa_max, cfg.lateral_accel_fraction * d.mu * G / d.speed**2)
        )
        K = random_curvature(np.random.default_rng(d.road_seed), core.n_grid * cfg.road_ds, cfg.road_ds, kmax)
    return K[: core.n_grid]


def road_option(core: BatchCore, opts: dict[str, Any], seed: int, speed: float, mu: float) -> np.ndarray:
    """The road of a v1 episode with the options ``road``, ``curvature`` or ``kappa_max`` (checked)."""
    cfg = core.cfg
    if "road" in opts:
        road = road_samples(opts["road"])
        K = np.full(core.n_grid, road[-1])
        K[: min(road.size, core.n_grid)] = road[: core.n_grid]
        return K
    if "curvature" in opts:
        kappa = opt_scalar(opts, "curvature", 0.0)
        return constant_curvature(core.n_grid * cfg.road_ds, cfg.road_ds, kappa, 30.0)[: core.n_grid]
    kmax = opt_scalar(opts, "kappa_max", 0.0)
    return random_curvature(np.random.default_rng(seed), core.n_grid * cfg.road_ds, cfg.road_ds, kmax)


def record_options(
    core: BatchCore,
    info: dict[str, Any],
    d: v1draw.EpisodeDraw,
    opts: dict[str, Any],
    vehicle: VehicleParams,
    speed: float,
    mu: float,
    road: np.ndarray,
    gust: tuple[float, float, float] | None,
) -> None:
    """The v1 record of an episode with reset options: what is driven, not the draw the
    options replaced (classes ``custom`` where an option set them; the critical speed of a
    scripted load; the sharpest bend, its steady offtracking and the bend-entry braking of
    the road, speed, vehicle and friction driven)."""
    payload = any(k in opts for k in ("payload_mass", "payload_cg", "payload_length"))
    if payload:
        cs = v1draw.critical_speed(vehicle, u_max=45.0)
        info.update(
            load_class="custom",
            critical_speed=math.inf if cs.speed is None else cs.speed,
            critical_mode=v1draw.NONE if cs.mode is None else cs.mode,
        )
    if "mu" in opts:
        info["mu_class"] = "custom"
    crit = info["critical_speed"]
    info["above_critical_speed"] = speed > crit  # False without one (inf)
    info["gust_per_trailer_mass"] = 0.0 if gust is None else gust[2] / vehicle.m2
    new_road = any(k in opts for k in ROAD_OPTIONS)
    if new_road or payload or "speed" in opts or "mu" in opts:
        sharpest = float(np.abs(road).max()) if road.size else 0.0
        offtrack = 0.0
        if sharpest > 0.0:
            turn = steady.steady_turn(vehicle, speed, sharpest, mu=mu)
            offtrack = abs(turn.trailer_offset) if turn.feasible else math.inf
        info.update(sharpest_bend=sharpest, steady_offtracking=offtrack)
        if new_road:
            info["bends_flattened"] = 0
        if "brake" not in opts and d.brake is not None and d.brake.in_bend:
            entry = v1draw._bend_entry_time(road, core.cfg.road_ds, speed)
            lo, hi = core.cfg.event_window
            info["brake_in_bend"] = entry is not None and d.brake.start == min(max(entry, lo), hi)


def _short(v: Any) -> str:
    """A short repr of an option's value (arrays by their shape)."""
    if isinstance(v, np.ndarray):
        return f"array of shape {v.shape}"
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def road_samples(v: Any) -> np.ndarray:
    """Option ``road``: a 1-D finite array of at least 2 curvature samples [1/m], ``|kappa| <= 0.05``."""
    try:
        road = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(
            f"option road={_short(v)} must be an array of curvature samples [1/m] (numbers)"
        ) from None
    if road.ndim != 1 or road.size < 2:
        raise ValueError(
            f"option road has shape {road.shape}; it must be a 1-D array of at least 2 curvature "
            "samples [1/m]"
        )
    bad = road[~np.isfinite(road)]
    if bad.size:
        raise ValueError(f"option road has a non-finite sample {bad[0]!r}; every sample must be finite [1/m]")
    if np.abs(road).max() > 0.05:
        raise ValueError(
            f"option road has |curvature| {np.abs(road).max():g} 1/m; allowed: samples in [-0.05, 0.05] 1/m"
        )
    return road


def opt_ey0(opts: dict[str, Any], default: float, lane_limit: float) -> float:
    """Option ``ey0``: an initial offset inside the lane, ``|ey0| < lane_limit`` (and ``<= 2`` m)."""
    x = opt_scalar(opts, "ey0", default)
    if "ey0" in opts and abs(x) >= lane_limit:
        raise ValueError(
            f"option ey0={opts['ey0']!r} m starts outside the lane: the initial offset must lie inside "
            f"(-{lane_limit:g}, {lane_limit:g}) m (|ey0| below lane_limit={lane_limit:g} m)"
        )
    return x


def _number(v: Any, what: str, allowed: str) -> float:
    """``v`` as a float; a ``TypeError`` naming ``what`` and ``allowed`` if it is not a real number."""
    if not is_real(v):
        raise InputTypeError(f"{what}: {v!r} is not a number; {allowed}")
    return float(v)


def opt_float(opts: dict[str, Any], key: str, default: float, lo: float, hi: float, unit: str) -> float:
    """Reset option ``key`` as a float in ``[lo, hi]`` (``default`` when absent)."""
    if key not in opts:
        return float(default)
    v = opts[key]
    if not is_real(v) and not (isinstance(v, np.ndarray) and v.ndim == 0 and is_real(v.item())):
        raise InputTypeError(
            f"option {key}={v!r} ({type(v).__name__}) must be a number in [{lo:g}, {hi:g}] {unit}".rstrip()
        )
    x = float(v)
    if not (math.isfinite(x) and lo <= x <= hi):
        raise ValueError(f"option {key}={v!r} must be a finite number in [{lo:g}, {hi:g}] {unit}")
    return x


def opt_scalar(opts: dict[str, Any], key: str, default: float) -> float:
    """Reset option ``key`` of :data:`RANGES` as a float in its range (``default`` when absent)."""
    lo, hi, unit = RANGES[key]
    return opt_float(opts, key, default, lo, hi, unit)


def _event_head(
    v: Any, name: str, form: str, lengths: tuple[int, ...], horizon: float
) -> tuple[float, float]:
    """The ``(start, duration)`` of option ``name`` (a tuple of ``lengths`` entries, ``form``),
    checked: the start within the episode, ``[0, horizon)``, a positive duration."""
    if not isinstance(v, (tuple, list)):
        raise InputTypeError(f"option {name}={v!r} must be None or {form}")
    if len(v) not in lengths:
        raise ValueError(f"option {name}={v!r} has {len(v)} entries; it must be None or {form}")
    start = _number(v[0], f"option {name}={v!r}", f"the start must be a number in [0, {horizon:g}) s")
    dur = _number(v[1], f"option {name}={v!r}", "the duration must be a number > 0 s")
    if not (math.isfinite(start) and 0.0 <= start < horizon):
        raise ValueError(
            f"option {name}={v!r}: start {start!r} s cannot apply, the episode ends at {horizon:g} s; "
            f"the start must be in [0, {horizon:g}) s"
        )
    if not (math.isfinite(dur) and 0.0 < dur <= 600.0):
        raise ValueError(f"option {name}={v!r}: duration {dur!r} s must be in (0, 600] s")
    return start, dur


def gust_option(g: Any, horizon: float) -> tuple[float, float, float] | None:
    """``gust`` option: ``None`` or ``(start [s], duration [s], peak force [N])``."""
    if g is None:
        return None
    form = "(start [s], duration [s], peak force [N])"
    start, dur = _event_head(g, "gust", form, (3,), horizon)
    force = _number(g[2], f"option gust={g!r}", "the peak force must be a number in [-2e5, 2e5] N")
    if not (math.isfinite(force) and abs(force) <= 2e5):
        raise ValueError(f"option gust={g!r}: peak force {force!r} N must be in [-2e5, 2e5] N")
    return start, dur, force


def _axle_demand(b: Any, axles: tuple[str, ...]) -> tuple[str, float]:
    """The ``(axle, demand)`` entries of a ``brake`` option ``(start, duration, axle, demand)``."""
    axle = b[2]
    if axle not in axles:
        raise ValueError(f"option brake={b!r}: axle {axle!r}; choose one of {list(axles)}")
    demand = _number(b[3], f"option brake={b!r}", "the demand must be a number in [0, 1] (1 = lock)")
    if not (math.isfinite(demand) and 0.0 <= demand <= 1.0):
        raise ValueError(f"option brake={b!r}: demand {demand!r} must be in [0, 1] (1 = lock)")
    return axle, demand


def _missing_demand(b: Any, form: str) -> None:
    if len(b) == 3 and isinstance(b[2], str):
        raise ValueError(f"option brake={b!r}: axle {b[2]!r} needs a demand in [0, 1]: {form}")


def v0_brake_option(b: Any, horizon: float) -> tuple[float, float, str, float] | None:
    """``brake`` option of v0's instant brakes: ``None`` or ``(start, duration, axle, demand)``."""
    if b is None:
        return None
    form = "(start [s], duration [s], axle, demand)"
    if isinstance(b, (tuple, list)):
        _missing_demand(b, form)
    start, dur = _event_head(b, "brake", form, (4,), horizon)
    axle, demand = _axle_demand(b, tuple(BRAKE_AXLES))
    return start, dur, axle, demand


def brake_option(b: Any, horizon: float) -> tuple[float, float, float, float, float]:
    """``brake`` option of the pneumatic model: ``None``, ``(start, duration, axle, demand)``
    (the named axle group braked with ``demand``, 1 = a panic application beyond lock-up) or
    ``(start, duration, (p_front, p_drive, p_trailer))`` (target pressures, 1 = lock-up)."""
    if b is None:
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    form = "(start [s], duration [s], axle, demand) or (start [s], duration [s], (pf, pd, pt))"
    if isinstance(b, (tuple, list)):
        _missing_demand(b, form)
    start, dur = _event_head(b, "brake", form, (3, 4), horizon)
    if len(b) == 4:
        axle, demand = _axle_demand(b, v1draw.AXLE_GROUPS)
        p = [0.0, 0.0, 0.0]
        p[v1draw.AXLE_GROUPS.index(axle)] = LOCK_PRESSURE if demand >= 1.0 else demand
        return (start, dur, p[0], p[1], p[2])
    raw = b[2]
    if not isinstance(raw, (tuple, list, np.ndarray)) or len(raw) != 3:
        raise ValueError(
            f"option brake={b!r}: pressures {raw!r} must be three numbers in [0, 2] (1 = lock-up)"
        )
    pressures = tuple(_number(x, f"option brake={b!r}", "pressures must be numbers in [0, 2]") for x in raw)
    if not all(math.isfinite(x) and 0.0 <= x <= 2.0 for x in pressures):
        raise ValueError(
            f"option brake={b!r}: pressures {raw!r} must be three numbers in [0, 2] (1 = lock-up)"
        )
    return (start, dur, pressures[0], pressures[1], pressures[2])
