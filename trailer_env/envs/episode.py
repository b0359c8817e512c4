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

from trailer_env.envs.record import (  # noqa: F401 - the record's names, re-exported
    AXLE_GROUPS,
    LOAD_CLASSES,
    LOCKS,
    MODES,
    MU_CLASS_NAMES,
    N_AFTER_ROAD,
    N_BEFORE_ROAD,
    N_REC,
    NO_BRAKE,
    NO_EVENT,
    NONE,
    Rec,
)
from trailer_env.envs.record import record as _record
from trailer_env.physics import road as road_mod
from trailer_env.physics import steady
from trailer_env.physics import truck as trk
from trailer_env.physics._jitable import HAVE_NUMBA, jitable
from trailer_env.physics._linjit import coefficients, lazy_njit
from trailer_env.physics.brakes import LOCK_PRESSURE
from trailer_env.physics.linear import critical_speed
from trailer_env.physics.mathfn import pow2
from trailer_env.physics.params import G, VehicleParams
from trailer_env.physics.road import random_curvature

MIN_PAYLOAD_LENGTH = 0.5  #: [m] shortest payload slab (a concentrated load)
BRAKE_KEYS = ("brake_start", "brake_duration", "brake_pressure", "lock_axle", "brake_in_bend")
BEND_FLATTEN = 0.8  #: bends that fail the offtracking check are scaled by this until they pass
#: at most this many flattenings (0.8**200 = 4e-20: the road is straight to every bit that matters);
#: then the road is made straight.  A valid configuration needs a few (tests/envs/test_env.py)
MAX_FLATTEN = 200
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

    def row(self) -> np.ndarray:
        """The draw as a record row (:class:`~trailer_env.envs.record.Rec`), the row the
        compiled reset fills."""
        r = np.zeros(N_REC)
        p, v, g, b = self.payload, self.vehicle, self.gust, self.brake
        r[Rec.CLS] = LOAD_CLASSES.index(self.load_class)
        r[Rec.MASS], r[Rec.CG], r[Rec.LEN] = p.mass, p.cg, p.length
        r[Rec.M2], r[Rec.E], r[Rec.I2], r[Rec.H] = v.m2, v.e, v.I2, v.h
        r[Rec.CF], r[Rec.CR], r[Rec.CT] = v.C_f, v.C_r, v.C_t
        r[Rec.MU_K], r[Rec.MU], r[Rec.SPEED] = MU_CLASS_NAMES.index(self.mu_class), self.mu, self.speed
        r[Rec.CRIT] = math.nan if self.critical_speed is None else self.critical_speed
        r[Rec.MODE] = MODES.index(self.critical_mode)
        r[Rec.SHARPEST], r[Rec.OFFTRACK] = self.sharpest_bend, self.steady_offtracking
        r[Rec.FLATTENED] = self.bends_flattened
        r[Rec.EY0], r[Rec.EPSI0], r[Rec.PSI0] = self.ey0, self.epsi0, self.psi0
        if g is not None:
            r[Rec.GUST_ON], r[Rec.GUST_START], r[Rec.GUST_DUR], r[Rec.GUST_FORCE] = 1.0, *g
        if b is not None:
            r[Rec.BRAKE_ON], r[Rec.BRAKE_START], r[Rec.BRAKE_DUR] = 1.0, b.start, b.duration
            r[Rec.P_FRONT], r[Rec.P_DRIVE], r[Rec.P_TRAILER] = b.pressure
            r[Rec.LOCK], r[Rec.IN_BEND] = LOCKS.index(b.lock_axle), b.in_bend
        r[Rec.BIAS] = self.articulation_bias
        return r

    def info(self) -> dict[str, Any]:
        """The draw as plain numbers (``info["episode_draw"]``): the record of :meth:`row`
        (:func:`trailer_env.envs.record.record`), every key with one type in every episode
        (inf, 0, ``"none"`` or ``False`` where there is no such quantity)."""
        return _record(self.row())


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


@jitable
def choice(u, probs):
    """Index drawn with probabilities ``probs`` from the uniform ``u`` (one ``rng.random()``)."""
    acc = 0.0
    for k in range(len(probs)):
        acc += probs[k]
        if u < acc:
            return k
    return len(probs) - 1


def _uniform(u: float, lo_hi: tuple[float, float]) -> float:
    """``lo + (hi - lo) u``: with ``u = rng.random()`` the bits of ``rng.uniform(lo, hi)``."""
    return uniform(u, lo_hi[0], lo_hi[1])


# The draw's stages as scalar functions, called by :func:`draw_episode` and by the compiled
# reset (:mod:`trailer_env.envs.compiled.reset`) alike.
@jitable
def uniform(u, lo, hi):
    """``lo + (hi - lo) u``: with ``u = rng.random()`` the bits of ``rng.uniform(lo, hi)``."""
    return lo + (hi - lo) * u


@jitable
def payload_draw(
    cls, mass_u, cg_u, len_u, light_max, max_payload, normal_lo, normal_hi, rear_lo, rear_hi,
    rear_cg_lo, rear_cg_hi, deck_front, deck_rear, deck_length,
):  # fmt: skip
    """Step 1: ``(mass, cg, length)`` of the payload of load class ``cls`` (index of
    ``LOAD_CLASSES``) from three uniforms: the mass in the class's range, the cg in its range
    (``normal_cg_range`` or ``rear_cg_range``), the extent from the shortest slab to what fits
    on the deck about that cg; the empty trailer's is a zero-mass slab over the whole deck."""
    if cls == 0:
        return 0.0, 0.5 * (deck_front + deck_rear), deck_length
    if cls == 1:
        mass, lo, hi = mass_u * light_max, normal_lo, normal_hi
    elif cls == 2:
        mass, lo, hi = mass_u * max_payload, normal_lo, normal_hi
    else:
        mass, lo, hi = rear_lo + (rear_hi - rear_lo) * mass_u, rear_cg_lo, rear_cg_hi
    cg = lo + (hi - lo) * cg_u
    r1, r2 = cg - deck_front, deck_rear - cg
    room = 2.0 * (r2 if r2 < r1 else r1)  # min(r1, r2)
    return mass, cg, MIN_PAYLOAD_LENGTH + (room - MIN_PAYLOAD_LENGTH) * len_u


@jitable
def friction(base, jitter, u):
    """Step 2: the class's friction ``base`` times ``1 +- jitter``."""
    return base * (1.0 + jitter * (2.0 * u - 1.0))


@jitable
def sway_speed(critical, factor, speed_max):
    """Step 3 for a rear load with a sway speed: ``factor`` times it, at most ``speed_max``."""
    x = critical * factor
    return speed_max if speed_max < x else x  # min(x, speed_max)


@jitable
def bend_limit(kappa_max, lateral_accel_fraction, mu, speed):
    """Step 4: the sharpest bend [1/m] the road may have: ``lateral_accel_fraction`` of
    ``mu g`` at ``speed``, at most ``kappa_max``."""
    x = lateral_accel_fraction * mu * G / pow2(speed)
    return x if x < kappa_max else kappa_max  # min(kappa_max, x)


@jitable
def events(
    w, ey0_range_lo, ey0_range_hi, epsi0_lo, epsi0_hi, psi0_lo, psi0_hi, gust_probability,
    window_lo, window_hi, gust_dur_lo, gust_dur_hi, gust_force_max, brake_probability,
    in_bend_probability, brake_dur_lo, brake_dur_hi, demand_lo, demand_hi, lock_probability,
    trailer_share, bias0, bias_max, entry,
):  # fmt: skip
    """Steps 5-8 from the uniforms ``w`` drawn after the road seed and the time ``entry`` [s]
    at which the sharpest bend is reached (negative: the road has none).  Returns ``(ey0, epsi0,
    psi0, gust_on, gust_start, gust_duration, gust_force, brake_on, in_bend, brake_start,
    brake_duration, p_front, p_drive, p_trailer, lock, bias)``, ``lock`` the code of ``LOCKS``
    of the group given a panic application beyond lock-up (0: none)."""
    ey0 = uniform(w[0], ey0_range_lo, ey0_range_hi)
    epsi0 = uniform(w[1], epsi0_lo, epsi0_hi)
    psi0 = uniform(w[2], psi0_lo, psi0_hi)
    gust_on = w[3] < gust_probability
    g_start = uniform(w[4], window_lo, window_hi)
    g_dur = uniform(w[5], gust_dur_lo, gust_dur_hi)
    g_force = (2.0 * w[6] - 1.0) * gust_force_max
    brake_on = w[7] < brake_probability
    in_bend = w[8] < in_bend_probability
    start = uniform(w[9], window_lo, window_hi)
    duration = uniform(w[10], brake_dur_lo, brake_dur_hi)
    base = uniform(w[11], demand_lo, demand_hi)
    lock = w[12] < lock_probability
    lock_k = 2 if w[13] < trailer_share else 1  # LOCKS: trailer, else drive
    if in_bend and entry >= 0.0:
        x = window_lo if window_lo > entry else entry  # min(max(entry, lo), hi)
        start = window_hi if window_hi < x else x
    else:
        in_bend = False
    pf, pd, pt = base, base, base
    if lock:
        if lock_k == 1:
            pd = LOCK_PRESSURE
        else:
            pt = LOCK_PRESSURE
    bias = bias0 + bias_max * (2.0 * w[14] - 1.0)
    return (
        ey0, epsi0, psi0, gust_on, g_start, g_dur, g_force, brake_on, in_bend, start, duration,
        pf, pd, pt, lock_k if lock else 0, bias,
    )  # fmt: skip


def _payload(mass_u: float, cg_u: float, len_u: float, cfg: Any, truck: trk.Truck, cls: str) -> trk.Payload:
    t = truck.trailer
    (ncg_lo, ncg_hi), (rear_lo, rear_hi), (rcg_lo, rcg_hi) = (
        cfg.normal_cg_range, cfg.rear_payload_range, cfg.rear_cg_range,
    )  # fmt: skip
    mass, cg, length = payload_draw(
        LOAD_CLASSES.index(cls), mass_u, cg_u, len_u, cfg.light_payload_max, t.max_payload, ncg_lo,
        ncg_hi, rear_lo, rear_hi, rcg_lo, rcg_hi, t.deck_front, t.deck_rear, t.deck_length,
    )  # fmt: skip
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
    u = rng.random(N_BEFORE_ROAD).tolist()
    # 1. load
    cls = LOAD_CLASSES[choice(u[0], cfg.load_class_probs)]
    load = _payload(u[1], u[2], u[3], cfg, truck, cls)
    vehicle = trk.loaded_vehicle(truck, load)
    # 2. friction
    mu_k = choice(u[4], cfg.mu_class_probs)
    mu = friction(cfg.mu_classes[mu_k], cfg.mu_jitter, u[5])
    # 3. speed
    speed = _uniform(u[6], cfg.speed_range)
    factor = _uniform(u[7], cfg.sway_speed_factor_range)
    crit, mode = None, None
    if cls == "rear":
        cs = critical_speed(vehicle, u_max=cfg.speed_range[1] / cfg.sway_speed_factor_range[0])
        crit, mode = cs.speed, cs.mode
        if crit is not None and cs.mode == "oscillatory":
            speed = sway_speed(crit, factor, cfg.speed_range[1])
    # 4. road
    road_seed = int(rng.integers(2**63 - 1))
    kmax = bend_limit(cfg.kappa_max, cfg.lateral_accel_fraction, mu, speed)
    limit = cfg.lane_limit - cfg.steady_margin
    if HAVE_NUMBA:
        l_rear = vehicle.d + vehicle.e + vehicle.h
        road, sharpest, offtrack, flattened, entry_or, psi_ref = _road_stage(
            road_seed, road_length, cfg.road_ds, kmax, coefficients(vehicle), l_rear, pow2(l_rear),
            speed, mu, limit,
        )  # fmt: skip
        entry = None if entry_or < 0.0 else entry_or
        reference_articulation: float | None = psi_ref
    else:
        road = random_curvature(np.random.default_rng(road_seed), road_length, cfg.road_ds, kmax)
        road, sharpest, offtrack, flattened = feasible_road(road, vehicle, speed, mu, limit)
        entry = _bend_entry_time(road, cfg.road_ds, speed)
        reference_articulation = None
    w = rng.random(N_AFTER_ROAD).tolist()
    # 5.-8. initial state, gust, braking, sensor bias
    (ey_lo, ey_hi), (ep_lo, ep_hi), (ps_lo, ps_hi) = cfg.ey0_range, cfg.epsi0_range, cfg.psi0_range
    (ew_lo, ew_hi), (gd_lo, gd_hi) = cfg.event_window, cfg.gust_duration_range
    (bd_lo, bd_hi), (dm_lo, dm_hi) = cfg.brake_duration_range, cfg.brake_demand_range
    (ey0, epsi0, psi0, gust_on, g_start, g_dur, g_force, brake_on, in_bend, start, duration,
     pf, pd, pt, lock, bias) = events(
        w, ey_lo, ey_hi, ep_lo, ep_hi, ps_lo, ps_hi, cfg.gust_probability, ew_lo, ew_hi, gd_lo, gd_hi,
        cfg.gust_force_max, cfg.brake_probability, cfg.brake_in_bend_probability, bd_lo, bd_hi, dm_lo,
        dm_hi, cfg.lock_probability, cfg.brake_trailer_share, cfg.articulation_bias,
        cfg.articulation_bias_max, -1.0 if entry is None else entry,
    )  # fmt: skip
    gust = (g_start, g_dur, g_force)
    brake = BrakeEvent(start, duration, (pf, pd, pt), LOCKS[lock], in_bend)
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
