"""Episode draws of the v1 task: jackknife-prone episodes that are still well posed.

v0 draws every quantity from a uniform range (``BatchCore.reset_one``); almost no v0 episode
comes near a jackknife.  The v1 draw (:func:`draw_episode`, config ``draws="stratified"``) is
built around the known jackknife mechanisms (docs/sources.md#jackknife): braking that locks an axle, braking
in bends on low friction, empty and lightly loaded trailers, and rear loads driven above their
own sway speed.  Draws, in this order, all from the episode's generator ``rng``:

1. **load class** (empty, light, normal, rear) with ``load_class_probs``; then the payload
   mass, its cg (behind the kingpin) and its extent (a slab centred on the cg that fits on
   the deck), which fix mass, cg and yaw inertia together (:mod:`trailer_env.physics.truck`);
2. **friction class** (dry, wet, snow, ice: ``mu_classes`` with ``mu_class_probs``) and a
   multiplicative jitter ``1 +- mu_jitter``;
3. **speed**, uniform in ``speed_range``; for a rear load with a sway (oscillatory) critical
   speed inside the range, ``speed_factor`` times that speed instead (above it);
4. the **road** seed, then the random road whose bends are limited to
   ``lateral_accel_fraction`` of ``mu g`` and to a steady trailer-axle offtracking of at most
   ``lane_limit - steady_margin`` (checked with :func:`~trailer_env.physics.steady.steady_turn`
   at the episode's vehicle, speed and friction; sharper bends are flattened);
5. the initial offset, heading error and articulation;
6. the **gust** (on/off, start, duration, signed peak force);
7. the driver's **braking event** (on/off, in a bend or anywhere, start, duration, the base
   pressure on every axle group, whether one group gets a panic application beyond lock-up
   and which: the drive tandem or the trailer tandem);
8. the hitch-angle sensor **bias**.

Every quantity is drawn whether or not it is used, so that one setting does not shift the
draws of the others.  No draw is rejected for its outcome: every episode can be survived by
construction (bends within the steady offtracking margin, locks that the anti-lock release
channel can undo, sway loads that braking can slow below their critical speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trailer_env.physics import road as road_mod
from trailer_env.physics import steady
from trailer_env.physics import truck as trk
from trailer_env.physics._jitable import HAVE_NUMBA, jitable
from trailer_env.physics._linjit import coefficients, lazy_njit
from trailer_env.physics.brakes import LOCK_PRESSURE
from trailer_env.physics.linear import critical_speed
from trailer_env.physics.params import G, VehicleParams
from trailer_env.physics.road import random_curvature

LOAD_CLASSES = ("empty", "light", "normal", "rear")
MU_CLASS_NAMES = ("dry", "wet", "snow", "ice")
AXLE_GROUPS = ("front", "drive", "trailer")
MIN_PAYLOAD_LENGTH = 0.5  #: [m] shortest payload slab (a concentrated load)
BRAKE_KEYS = ("brake_start", "brake_duration", "brake_pressure", "lock_axle", "brake_in_bend")
NONE = "none"  #: the value of a name key (``lock_axle``, ``critical_mode``) where there is none
#: ``gust`` without one: it never starts, lasts 0 s, pushes 0 N.  "None" is a value that
#: compares equal to itself (never NaN: Gymnasium's checker compares infos with ``==``)
NO_EVENT = (math.inf, 0.0, 0.0)
#: the braking keys of an episode without braking (every episode's keys have one type)
NO_BRAKE: dict[str, Any] = {
    "brake_start": math.inf,
    "brake_duration": 0.0,
    "brake_pressure": (0.0, 0.0, 0.0),
    "lock_axle": NONE,
    "brake_in_bend": False,
}
BEND_FLATTEN = 0.8  #: bends that fail the offtracking check are scaled by this until they pass
#: at most this many flattenings (0.8**200 = 4e-20: the road is straight to every bit that matters);
#: then the road is made straight.  A valid configuration needs a few (tests/envs/test_env.py)
MAX_FLATTEN = 200
_N_BEFORE_ROAD, _N_AFTER_ROAD = 8, 15  #: uniforms drawn before and after the road seed
#: (speed [m/s], curvature [1/m]) of the steady turn with linear tyres whose articulation gives
#: the env's steady-articulation coefficient (``reset.steady_articulation_coefficient``)
REFERENCE_TURN = (20.0, 1e-3)
_REF_SPEED, _REF_KAPPA = REFERENCE_TURN


@dataclass(frozen=True)
class BrakeEvent:
    """The driver's braking: target pressures per axle group (1 = lock-up) from ``start``."""

    start: float  #: [s]
    duration: float  #: [s]
    pressure: tuple[float, float, float]  #: (front, drive, trailer) targets
    lock_axle: str | None  #: the group given a panic application beyond lock-up, if any
    in_bend: bool  #: started at the entry of the sharpest bend


@dataclass(frozen=True)
class EpisodeDraw:
    """Everything an episode of the v1 task is made of, plus its feasibility figures."""

    load_class: str
    payload: trk.Payload
    vehicle: VehicleParams
    mu_class: str
    mu: float
    speed: float
    road: np.ndarray  #: curvature samples every ``road_ds`` metres
    road_seed: int
    ey0: float
    epsi0: float
    psi0: float
    gust: tuple[float, float, float] | None  #: (start [s], duration [s], peak force [N])
    brake: BrakeEvent | None
    articulation_bias: float  #: [rad]
    critical_speed: float | None  #: [m/s] of the linear model at this load (None: stable)
    critical_mode: str | None
    sharpest_bend: float  #: [1/m] largest |curvature| of the road
    steady_offtracking: float  #: [m] steady trailer-axle offset on the sharpest bend
    bends_flattened: int  #: how many times the road's bends were scaled to be feasible
    #: [rad] steady articulation of ``vehicle`` on the :data:`REFERENCE_TURN` with linear tyres,
    #: when the compiled road stage computed it on the way (``None``: not computed)
    reference_articulation: float | None = None

    def info(self) -> dict[str, Any]:
        """The draw as plain numbers (``info["episode_draw"]``): every key with one type in
        every episode (inf, 0, ``"none"`` or ``False`` where there is no such quantity)."""
        b = self.brake
        crit = math.inf if self.critical_speed is None else self.critical_speed
        return {
            "load_class": self.load_class,
            "payload_mass": self.payload.mass,
            "payload_cg": self.payload.cg,
            "payload_length": self.payload.length,
            "trailer_mass": self.vehicle.m2,
            "trailer_e": self.vehicle.e,
            "trailer_h": self.vehicle.h,
            "trailer_I2": self.vehicle.I2,
            "mu_class": self.mu_class,
            "mu": self.mu,
            "speed": self.speed,
            "gust": NO_EVENT if self.gust is None else self.gust,
            "gust_per_trailer_mass": 0.0 if self.gust is None else self.gust[2] / self.vehicle.m2,
            **brake_info(b),
            "articulation_bias": self.articulation_bias,
            "critical_speed": crit,
            "critical_mode": NONE if self.critical_mode is None else self.critical_mode,
            "above_critical_speed": self.speed > crit,  # False without one (inf)
            "sharpest_bend": self.sharpest_bend,
            "steady_offtracking": self.steady_offtracking,
            "bends_flattened": self.bends_flattened,
        }


def brake_info(b: BrakeEvent | None) -> dict[str, Any]:
    """The driver's braking as flat info keys (:data:`NO_BRAKE` when there is none), so that
    every episode's draw has the same keys and types (batching clients and Gymnasium's vector
    infos need that)."""
    if b is None:
        return dict(NO_BRAKE)
    return {
        "brake_start": b.start,
        "brake_duration": b.duration,
        "brake_pressure": b.pressure,
        "lock_axle": NONE if b.lock_axle is None else b.lock_axle,
        "brake_in_bend": b.in_bend,
    }


def brake_event(draw: dict[str, Any]) -> dict[str, Any] | None:
    """The braking of a draw record (``info["episode_draw"]``) as one dict, or ``None``
    (``lock_axle`` ``None`` without a lock; records of either convention: ``None``, or inf and
    ``"none"``, for what there is not)."""
    start = draw.get("brake_start")
    if start is None or start != start or start == math.inf:
        return None
    lock = draw.get("lock_axle")
    return {
        "start": start,
        "duration": draw["brake_duration"],
        "pressure": draw["brake_pressure"],
        "lock_axle": None if lock == NONE else lock,
        "in_bend": draw.get("brake_in_bend"),
    }


def _choice(u: float, probs: tuple[float, ...]) -> int:
    """Index drawn with probabilities ``probs`` from the uniform ``u`` (one ``rng.random()``)."""
    acc = 0.0
    for k, p in enumerate(probs):
        acc += p
        if u < acc:
            return k
    return len(probs) - 1


def _uniform(u: float, lo_hi: tuple[float, float]) -> float:
    """``lo + (hi - lo) u``: with ``u = rng.random()`` the bits of ``rng.uniform(lo, hi)``."""
    return lo_hi[0] + (lo_hi[1] - lo_hi[0]) * u


def _payload(mass_u: float, cg_u: float, len_u: float, cfg: Any, truck: trk.Truck, cls: str) -> trk.Payload:
    t = truck.trailer
    if cls == "empty":
        return trk.empty(truck)
    if cls == "light":
        mass = mass_u * cfg.light_payload_max
        cg_range = cfg.normal_cg_range
    elif cls == "normal":
        mass = mass_u * t.max_payload
        cg_range = cfg.normal_cg_range
    else:
        lo, hi = cfg.rear_payload_range
        mass = lo + (hi - lo) * mass_u
        cg_range = cfg.rear_cg_range
    cg = cg_range[0] + (cg_range[1] - cg_range[0]) * cg_u
    room = 2.0 * min(cg - t.deck_front, t.deck_rear - cg)
    length = MIN_PAYLOAD_LENGTH + (room - MIN_PAYLOAD_LENGTH) * len_u
    return trk.Payload(mass, cg, length)


def feasible_road(
    road: np.ndarray, vehicle: VehicleParams, speed: float, mu: float, limit: float
) -> tuple[np.ndarray, float, float, int]:
    """Flatten the road's bends until the steady offtracking of the sharpest is within ``limit``.

    Returns ``(road, sharpest |curvature|, its steady trailer-axle offset, times flattened)``.
    """
    flattened = 0
    while True:
        kmax = float(np.abs(road).max()) if road.size else 0.0
        if kmax == 0.0:
            return road, 0.0, 0.0, flattened
        s = steady.steady_turn(vehicle, speed, kmax, mu=mu)
        if s.feasible and abs(s.trailer_offset) <= limit:
            return road, kmax, abs(s.trailer_offset), flattened
        road = road * BEND_FLATTEN
        flattened += 1
        if flattened >= MAX_FLATTEN:
            return np.zeros_like(road), 0.0, 0.0, flattened


@jitable
def _road_stage_py(seed, length, ds, kmax, coef, l_rear, l_rear_sq, speed, mu, limit):  # pragma: no cover
    """Step 4 of the draw compiled: the random road of ``seed`` made feasible
    (:func:`feasible_road`), its bend-entry time (-1: no bend) and the vehicle's
    :data:`REFERENCE_TURN` articulation, with the bits of the Python calls
    (``tests/envs/test_compiled_draw.py``)."""
    road = road_mod._seeded_curvature_py(seed, length, ds, kmax, 40.0, 250.0, 60.0, 300.0, 20.0, 60.0)
    flattened = 0
    sharpest, offtrack = 0.0, 0.0
    while True:
        k = np.abs(road).max() if road.size else 0.0
        if k == 0.0:
            break
        ok, _, off = steady.steady_turn_compiled(coef, l_rear, l_rear_sq, speed, k, mu)
        if ok and abs(off) <= limit:
            sharpest, offtrack = k, abs(off)
            break
        road = road * BEND_FLATTEN
        flattened += 1
        if flattened >= MAX_FLATTEN:
            road = road * 0.0
            break
    entry = -1.0
    mag = np.abs(road)
    top = mag.max()
    if top > 0.0:
        entry = np.argmax(mag >= 0.5 * top) * ds / speed
    psi_ref = steady.steady_turn_compiled(coef, l_rear, l_rear_sq, _REF_SPEED, _REF_KAPPA, 0.0)[1]
    return road, sharpest, offtrack, flattened, entry, psi_ref


_road_stage = lazy_njit(_road_stage_py)


def _bend_entry_time(road: np.ndarray, ds: float, speed: float) -> float | None:
    """Time [s] at which a vehicle at ``speed`` reaches the sharpest bend (None: no bend)."""
    mag = np.abs(road)
    if mag.max() <= 0.0:
        return None
    k = int(np.argmax(mag >= 0.5 * mag.max()))
    return k * ds / speed


def draw_episode(
    rng: np.random.Generator, cfg: Any, truck: trk.Truck, road_length: float, horizon: float | None = None
) -> EpisodeDraw:
    """One v1 episode (draw order in the module docstring).

    :param cfg: the env configuration (:class:`~trailer_env.envs.config.TrailerEnvConfig`)
    :param road_length: [m] road to generate
    :param horizon: [s] episode length; not needed by the draws (the event window lies inside
        every episode)
    """
    # the uniforms of steps 1-3, then the road seed, then those of steps 5-8: the bits of one
    # rng.random() call per quantity in this order (rng.random(n) is n such calls)
    u = rng.random(_N_BEFORE_ROAD).tolist()
    # 1. load
    cls = LOAD_CLASSES[_choice(u[0], cfg.load_class_probs)]
    load = _payload(u[1], u[2], u[3], cfg, truck, cls)
    vehicle = trk.loaded_vehicle(truck, load)
    # 2. friction
    mu_k = _choice(u[4], cfg.mu_class_probs)
    mu = cfg.mu_classes[mu_k] * (1.0 + cfg.mu_jitter * (2.0 * u[5] - 1.0))
    # 3. speed
    speed = _uniform(u[6], cfg.speed_range)
    factor = _uniform(u[7], cfg.sway_speed_factor_range)
    crit, mode = None, None
    if cls == "rear":
        cs = critical_speed(vehicle, u_max=cfg.speed_range[1] / cfg.sway_speed_factor_range[0])
        crit, mode = cs.speed, cs.mode
        if crit is not None and cs.mode == "oscillatory":
            speed = min(crit * factor, cfg.speed_range[1])
    # 4. road
    road_seed = int(rng.integers(2**63 - 1))
    kmax = min(cfg.kappa_max, cfg.lateral_accel_fraction * mu * G / speed**2)
    limit = cfg.lane_limit - cfg.steady_margin
    if HAVE_NUMBA:
        l_rear = vehicle.d + vehicle.e + vehicle.h
        road, sharpest, offtrack, flattened, entry_or, psi_ref = _road_stage(
            road_seed,
            road_length,
            cfg.road_ds,
            kmax,
            coefficients(vehicle),
            l_rear,
            l_rear**2,
            speed,
            mu,
            limit,
        )
        entry = None if entry_or < 0.0 else entry_or
        reference_articulation: float | None = psi_ref
    else:
        road = random_curvature(np.random.default_rng(road_seed), road_length, cfg.road_ds, kmax)
        road, sharpest, offtrack, flattened = feasible_road(road, vehicle, speed, mu, limit)
        entry = _bend_entry_time(road, cfg.road_ds, speed)
        reference_articulation = None
    w = rng.random(_N_AFTER_ROAD).tolist()
    # 5. initial state
    ey0, epsi0 = _uniform(w[0], cfg.ey0_range), _uniform(w[1], cfg.epsi0_range)
    psi0 = _uniform(w[2], cfg.psi0_range)
    # 6. gust
    gust_on = w[3] < cfg.gust_probability
    gust = (_uniform(w[4], cfg.event_window), _uniform(w[5], cfg.gust_duration_range),
            (2.0 * w[6] - 1.0) * cfg.gust_force_max)  # fmt: skip
    # 7. braking
    brake_on = w[7] < cfg.brake_probability
    in_bend = w[8] < cfg.brake_in_bend_probability
    start = _uniform(w[9], cfg.event_window)
    duration = _uniform(w[10], cfg.brake_duration_range)
    base = _uniform(w[11], cfg.brake_demand_range)
    lock = w[12] < cfg.lock_probability
    lock_axle = "trailer" if w[13] < cfg.brake_trailer_share else "drive"
    if in_bend and entry is not None:
        start = min(max(entry, cfg.event_window[0]), cfg.event_window[1])
    else:
        in_bend = False
    pressure = [base, base, base]
    if lock:
        pressure[AXLE_GROUPS.index(lock_axle)] = LOCK_PRESSURE
    brake = BrakeEvent(
        start, duration, (pressure[0], pressure[1], pressure[2]), lock_axle if lock else None, in_bend
    )
    # 8. sensor bias
    bias = cfg.articulation_bias + cfg.articulation_bias_max * (2.0 * w[14] - 1.0)
    return EpisodeDraw(
        load_class=cls,
        payload=load,
        vehicle=vehicle,
        mu_class=MU_CLASS_NAMES[mu_k],
        mu=mu,
        speed=speed,
        road=road,
        road_seed=road_seed,
        ey0=ey0,
        epsi0=epsi0,
        psi0=psi0,
        gust=gust if gust_on else None,
        brake=brake if brake_on else None,
        articulation_bias=bias,
        critical_speed=crit,
        critical_mode=mode,
        sharpest_bend=sharpest,
        steady_offtracking=offtrack,
        bends_flattened=flattened,
        reference_articulation=reference_articulation,
    )


def lane_limit(lane_width: float = 3.65, vehicle_width: float = 2.59, tolerance: float = 0.5) -> float:
    """Lane-departure limit on an axle centre's offset [m]: the vehicle's edge ``tolerance``
    beyond the lane line of a ``lane_width`` lane (3.65 m: a US Interstate lane)."""
    if not (lane_width > vehicle_width > 0 and tolerance >= 0):
        raise ValueError(f"lane_width {lane_width!r} must exceed vehicle_width {vehicle_width!r} > 0")
    return 0.5 * lane_width - 0.5 * vehicle_width + tolerance
