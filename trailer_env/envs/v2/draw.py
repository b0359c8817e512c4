"""Episode draws of the v2 task: what still jackknifes, swings, sways or rolls a truck with ABS,
each episode well posed by construction.

Every episode is one **scenario** (``docs/env_v2.md`` gives each one's source and its real-world
share next to the drawn one):

============== ========================================================================
cruise          a quiet drive on a gentle road (no event): the baseline
hazard_stop     a stopped vehicle or a queue ahead: the driver brakes to a stop, any road
hazard_in_bend  the same in a bend, on a wet, snowy or icy road (braking at the limit in a bend)
slow_vehicle    a slower vehicle ahead: the driver slows to its speed
exit_ramp       a tight bend (a highway exit) entered too fast: the J-turn situation
split_mu_stop   a hazard stop with the left wheels on a slippery strip
retarder_ice    the retarder used on snow or ice
lane_change     an evasive lane change on a slippery road, the van empty or light
gust            a side gust on an empty or light van
sway            a rear-heavy load above its sway critical speed
============== ========================================================================

and each episode draws the state of the truck's ABS (working; inoperative on the trailer or the
drive tandem; absent) at shares over-sampled against roadside-inspection rates.

**Well posed**: the hazard's distance is the stopping distance with working ABS at the road's
friction (reaction included) times a factor above 1 (``hazard_check_bends``, v3: at the friction
the lane's sharpest bend leaves for braking); the exit ramp's bend is far enough ahead to
slow to its safe speed at 0.6 of the truck's deceleration capacity; a gust stays below what the
trailer's tyres can hold; bends of the base road stay within 0.3 of the friction and half the
rollover threshold.  The feasibility figures are in the episode record (``info["episode_draw"]``).

All uniforms of a draw come from one ``rng.random(N_UNIFORMS)`` call, so that every setting and
option leaves the stream of the others unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trailer_env.envs.config import InputTypeError, is_real
from trailer_env.envs.episode import choice as _choice
from trailer_env.envs.episode import uniform as _uniform
from trailer_env.physics.airbrakes import ABS_STATES
from trailer_env.physics.built import (
    FRICTION_CLASSES,
    BuiltTruck,
    Group,
    Load,
    load_from_density,
    sliding_friction,
)
from trailer_env.physics.params import G
from trailer_env.physics.road import constant_curvature, random_curvature, single_sine_lane_change
from trailer_env.physics.srt import rollover_threshold
from trailer_env.physics.truck import Payload
from trailer_env.physics.yawroll_params import YawRollVehicle, yawroll_vehicle

SCENARIOS = (
    "cruise",
    "hazard_stop",
    "hazard_in_bend",
    "slow_vehicle",
    "exit_ramp",
    "split_mu_stop",
    "retarder_ice",
    "lane_change",
    "gust",
    "sway",
)
BRAKING_SCENARIOS = frozenset({"hazard_stop", "hazard_in_bend", "slow_vehicle", "split_mu_stop"})
MU_CLASSES = tuple(FRICTION_CLASSES)  #: dry, wet, snow, ice
ABS_NAMES = tuple(ABS_STATES)  #: ok, trailer_fault, drive_fault, none
LOAD_CLASSES = ("empty", "light", "normal", "laden_high", "rear")
N_UNIFORMS = 40

#: friction class shares per scenario (dry, wet, snow, ice)
MU_MIX = {
    "cruise": (0.5, 0.3, 0.1, 0.1),
    "hazard_stop": (0.3, 0.35, 0.2, 0.15),
    "hazard_in_bend": (0.0, 0.45, 0.3, 0.25),
    "slow_vehicle": (0.3, 0.35, 0.2, 0.15),
    "exit_ramp": (0.65, 0.35, 0.0, 0.0),
    "split_mu_stop": (0.5, 0.5, 0.0, 0.0),
    "retarder_ice": (0.0, 0.0, 0.4, 0.6),
    "lane_change": (0.0, 0.35, 0.35, 0.3),
    "gust": (0.2, 0.3, 0.25, 0.25),
    "sway": (0.6, 0.4, 0.0, 0.0),
}
#: load class shares per scenario (empty, light, normal, laden_high, rear)
LOAD_MIX = {
    "cruise": (0.2, 0.25, 0.4, 0.1, 0.05),
    "hazard_stop": (0.25, 0.25, 0.35, 0.1, 0.05),
    "hazard_in_bend": (0.3, 0.3, 0.3, 0.1, 0.0),
    "slow_vehicle": (0.25, 0.25, 0.35, 0.1, 0.05),
    "exit_ramp": (0.0, 0.0, 0.3, 0.7, 0.0),
    "split_mu_stop": (0.25, 0.25, 0.4, 0.1, 0.0),
    "retarder_ice": (0.4, 0.3, 0.3, 0.0, 0.0),
    "lane_change": (0.6, 0.4, 0.0, 0.0, 0.0),
    "gust": (0.6, 0.4, 0.0, 0.0, 0.0),
    "sway": (0.0, 0.0, 0.0, 0.0, 1.0),
}
#: ABS state shares (ok, trailer_fault, drive_fault, none): braking and ice scenarios
#: over-sample faults against the roadside rates (docs/env_v2.md)
ABS_MIX_BRAKING = (0.45, 0.25, 0.2, 0.1)
ABS_MIX_OTHER = (0.8, 0.1, 0.05, 0.05)


@dataclass
class Episode:
    """One drawn v2 episode: the vehicle, the road and every event, with its record."""

    scenario: str
    vehicle: YawRollVehicle
    mu: float
    mu_slide: float
    left_share: float
    speed: float
    road: np.ndarray
    abs_ok: tuple[float, float, float]
    hazard: tuple[float, float, float, float, float, float]  #: kind, t0, gap, speed, react, margin
    retarder: tuple[float, float, float]  #: t0, duration, force
    gust: tuple[float, float, float]  #: t0, duration, force
    a_cap: float
    srt: float
    ey0: float
    epsi0: float
    psi0: float
    bias: float
    record: dict[str, Any]


def deceleration_capacity(
    veh: YawRollVehicle, mu: float, eta: float, left_share: float = 1.0, a_lat: float = 0.0
) -> float:
    """[m/s^2] the steady deceleration of the truck braked flat out with working ABS: every side
    at the lesser of its brake force and ``eta`` of its friction, at the loads the deceleration
    itself transfers (the plant's quasi-static pitch balance, solved by fixed point).  In a
    bend that asks ``a_lat`` [m/s^2] the tyres carry the cornering force first: the braking
    share is what the friction circle leaves, ``sqrt((eta mu_mean)^2 - (a_lat / g)^2)``."""
    p, b = veh.planar, veh.built
    m = p.m1 + p.m2
    lt, l1 = p.e + p.h, p.a + p.b
    zcg1, zcg2, z5 = veh.tractor.cg_height, veh.trailer.cg_height, b.fifth_wheel_height
    fmax = [b.brakes.force(g, b.brakes.full_pressure) for g in b.groups]
    grip = eta * mu * 0.5 * (1.0 + left_share)  # the sides' mean share of the load
    if a_lat > 0.0:
        grip = math.sqrt(max(grip * grip - (a_lat / G) ** 2, 0.0))
    a, fzt = 0.0, veh.static[Group.TRAILER]
    for _ in range(60):
        fxt = min(fmax[2], grip * fzt)  # the trailer tandem's braking force
        fx5 = fxt - p.m2 * a  # the tractor's push on the trailer
        fz5 = (p.m2 * G * p.h + p.m2 * a * zcg2 + z5 * fx5) / lt
        fzt = max(p.m2 * G - fz5, 0.0)
        fzf = (p.m1 * G * p.b + p.m1 * a * zcg1 + (p.b - p.d) * fz5 - z5 * fx5) / l1
        fzr = p.m1 * G + fz5 - fzf
        total = min(fmax[0], grip * max(fzf, 0.0)) + min(fmax[1], grip * max(fzr, 0.0)) + fxt
        a_new = total / m
        if abs(a_new - a) < 1e-10:
            break
        a = a_new
    return a


def _redraw(u: float, mix: Any, k: int, allowed: list[bool]) -> int:
    """The class drawn instead of class ``k`` (drawn from the shares ``mix`` with the uniform
    ``u``) where ``k`` may not be: one of the ``allowed`` classes, in their shares, with the same
    uniform (its place within ``k``'s interval), so that every other class stays as drawn."""
    kept = [q if ok else 0.0 for q, ok in zip(mix, allowed, strict=True)]
    within = min(max((u - sum(mix[:k])) / mix[k], 0.0), 1.0 - 1e-12)
    return _choice(within, [q / sum(kept) for q in kept]) if sum(kept) > 0.0 else 0


def _payload(u: np.ndarray, cls: str, built: BuiltTruck) -> tuple[Payload, float]:
    """``(payload, freight density)`` of a load class from three uniforms and one for density."""
    t = built.truck.trailer
    deck_lo, deck_hi = t.deck_front, t.deck_rear
    if cls == "empty":
        return Payload(0.0, 0.5 * (deck_lo + deck_hi), t.deck_length), 250.0
    mass = {"light": (1000.0, 5000.0), "normal": (5000.0, 21000.0), "laden_high": (15000.0, 21000.0),
            "rear": (5000.0, 21000.0)}[cls]  # fmt: skip
    m = _uniform(u[0], *mass)
    cg_range = (12.5, 14.5) if cls == "rear" else (5.5, 8.5)
    cg = _uniform(u[1], *cg_range)
    # the longest slab centred on the cg that fits the deck, then a share of it
    room = 2.0 * min(cg - deck_lo, deck_hi - cg)
    length = max(0.5, _uniform(u[2], 0.25, 1.0) * room)
    lo_rho, hi_rho = (150.0, 220.0) if cls == "laden_high" else (150.0, 500.0)
    rho = math.exp(_uniform(u[3], math.log(lo_rho), math.log(hi_rho)))  # log-uniform
    return Payload(m, cg, length), rho


def draw_episode(
    rng: np.random.Generator, cfg: Any, built: BuiltTruck, n_grid: int, fixed: dict[str, Any] | None = None
) -> Episode:
    """Draw one v2 episode from ``rng`` (module docstring); ``cfg`` is the env configuration,
    ``fixed`` the reset options (checked here, each naming its allowed values)."""
    fx = dict(fixed or {})
    u = rng.random(N_UNIFORMS)
    road_seed = int(rng.integers(2**63 - 1))
    scenario = _opt_choice(fx, "scenario", SCENARIOS) or SCENARIOS[_choice(u[0], cfg.scenario_probs)]
    load_cls = LOAD_CLASSES[_choice(u[1], LOAD_MIX[scenario])]
    payload, rho = _payload(u[2:6], load_cls, built)
    if any(k in fx for k in ("payload_mass", "payload_cg", "payload_length", "freight_density")):
        t = built.truck.trailer
        mass = _opt_float(fx, "payload_mass", payload.mass, 0.0, t.max_payload, "kg")
        cg = _opt_float(fx, "payload_cg", payload.cg, t.deck_front, t.deck_rear, "m behind the kingpin")
        length = _opt_float(fx, "payload_length", payload.length, 0.1, t.deck_length, "m")
        rho = _opt_float(fx, "freight_density", rho, 50.0, 3000.0, "kg/m^3")
        payload = Payload(mass, cg, length)
        load_cls = "custom"
    veh = yawroll_vehicle(built, load_from_density(built, payload, rho))
    mu_mix = MU_MIX[scenario]
    mu_k = _choice(u[6], mu_mix)
    if load_cls == "rear" and FRICTION_CLASSES[MU_CLASSES[mu_k]][0] < cfg.rear_load_mu_min:
        # the sway check (linear tyres) cannot vouch for a rear load where the tandem saturates
        allowed = [FRICTION_CLASSES[c][0] >= cfg.rear_load_mu_min for c in MU_CLASSES]
        mu_k = _redraw(u[6], mu_mix, mu_k, allowed)
    mu_cls = MU_CLASSES[mu_k]
    mu0, _ = FRICTION_CLASSES[mu_cls]
    mu = mu0 * (1.0 + cfg.mu_jitter * (2.0 * u[7] - 1.0))
    if "mu" in fx:
        mu = _opt_float(fx, "mu", mu, 0.05, 1.5, "")
        mu_cls = "custom"
    mu_slide = sliding_friction(mu)
    abs_mix = (
        ABS_MIX_BRAKING if scenario in BRAKING_SCENARIOS or scenario == "retarder_ice" else ABS_MIX_OTHER
    )
    abs_name = ABS_NAMES[_choice(u[8], abs_mix)]
    if scenario == "retarder_ice" and abs_name in ("ok", "trailer_fault"):
        abs_name = "drive_fault" if u[9] < 0.5 else abs_name  # the tandem the retarder brakes
    if scenario == "hazard_in_bend" and abs_name == "none" and mu < cfg.bend_no_abs_mu_min:
        # no ABS at all, braking in a bend on snow or ice: no stability system sees a wheel lock
        # there and the oracle stops none of them (docs/env_v3.md); a fault of one group instead
        faults = [n in ("trailer_fault", "drive_fault") for n in ABS_NAMES]
        abs_name = ABS_NAMES[_redraw(u[8], abs_mix, ABS_NAMES.index("none"), faults)]
    abs_name = _opt_choice(fx, "abs_state", ABS_NAMES) or abs_name
    abs_ok = ABS_STATES[abs_name]
    left_share = _uniform(u[10], 0.15, 0.4) if scenario == "split_mu_stop" else 1.0
    left_share = _opt_float(fx, "left_friction_share", left_share, 0.05, 1.0, "")
    eta = built.brakes.abs_efficiency
    a_cap = deceleration_capacity(veh, mu, eta, left_share)
    srt, _ = rollover_threshold(veh)
    lo_u, hi_u = cfg.speed_range
    speed = _uniform(u[11], lo_u, hi_u)
    speed_fixed = "speed" in fx
    speed = _opt_float(fx, "speed", speed, 3.0, 40.0, "m/s")
    # ------------------------------------------------------------------ road
    ds = cfg.road_ds
    length = n_grid * ds
    # base road: bends within 0.3 of the friction and half the rollover threshold at this speed
    kmax = min(cfg.kappa_max, 0.3 * mu * G / speed**2, 0.5 * srt * G / speed**2)
    road = random_curvature(np.random.default_rng(road_seed), length, ds, kmax)[:n_grid]
    hazard = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    retarder = (0.0, 0.0, 0.0)
    gust = (0.0, 0.0, 0.0)
    # "none" is a value that compares equal to itself (no NaN): inf for distances, radii,
    # speeds and times that do not occur, 0 for forces and ratios of events that do not occur
    rec_extra: dict[str, float] = {"hazard_gap": math.inf, "stop_distance": 0.0, "gap_ratio": math.inf,
                                   "bend_radius": math.inf, "safe_speed": math.inf, "bend_distance": math.inf,
                                   "gust_ratio": 0.0, "critical_speed": math.inf}  # fmt: skip
    react = min(max(1.25 * math.exp(0.3 * (2.0 * u[12] - 1.0) * 1.5), 0.7), 2.5)  # Green 2000: median 1.25 s
    if scenario in ("hazard_stop", "hazard_in_bend", "split_mu_stop", "slow_vehicle"):
        t0 = _uniform(u[13], 3.0, 12.0)
        margin = _uniform(u[14], 5.0, 10.0)
        factor = _uniform(u[15], cfg.hazard_factor_range[0], cfg.hazard_factor_range[1])
        u_lead = speed * _uniform(u[16], 0.3, 0.7) if scenario == "slow_vehicle" else 0.0
        if scenario == "hazard_in_bend":  # a bend from where the braking starts
            s_brake = speed * (t0 + react * _uniform(u[17], 0.0, 1.0))
            radius = _uniform(u[18], *cfg.bend_radius_range)
            kappa = min(1.0 / radius, cfg.bend_lateral_max * mu * G / speed**2)
            sign = 1.0 if u[19] < 0.5 else -1.0
            k0 = int(s_brake / ds)
            road[k0:] = sign * kappa
            rec_extra.update(bend_radius=1.0 / kappa)
        if cfg.hazard_check_bends and not any(k in fx for k in ("hazard", "curvature", "lane_shift")):
            # the braking shares the tyres with the lane's sharpest bend at the drawn speed (the
            # most it asks before the braking slows the truck); a hazard or road of the reset
            # options keeps the road's friction (the regulatory tests set their own distances)
            a_cap = deceleration_capacity(veh, mu, eta, left_share, float(np.max(np.abs(road))) * speed**2)
        stop = speed * react + (speed**2 - u_lead**2) / (2.0 * a_cap) + margin
        gap = factor * stop
        hazard = (2.0 if scenario == "slow_vehicle" else 1.0, t0, gap, u_lead, react, margin)
        rec_extra.update(hazard_gap=gap, stop_distance=stop, gap_ratio=factor)
    elif scenario == "exit_ramp":
        radius = _uniform(u[13], 60.0, 150.0)
        a_safe = 0.8 * min(0.8 * srt * G, 0.85 * mu * G)  # dynamic threshold about 0.8 of static
        u_safe = math.sqrt(a_safe * radius)
        if not speed_fixed:
            speed = min(max(speed, u_safe * _uniform(u[14], 1.2, 1.45)), 35.0)
        dist = speed * 1.5 + (speed**2 - u_safe**2) / (2.0 * 0.6 * a_cap) + 20.0
        k0 = int(dist / ds)
        sign = 1.0 if u[15] < 0.5 else -1.0
        n_arc = int(radius * math.radians(_uniform(u[16], 90.0, 180.0)) / ds)
        ramp = int(20.0 / ds)  # a 20 m transition
        road[:] = 0.0
        road[k0 : k0 + ramp] = sign / radius * np.linspace(0.0, 1.0, ramp)
        road[k0 + ramp : k0 + ramp + n_arc] = sign / radius
        rec_extra.update(bend_radius=radius, safe_speed=u_safe, bend_distance=dist)
    elif scenario == "retarder_ice":
        # an engine brake or driveline retarder of 250-500 hp at 15-25 m/s: 10-25 kN at the drive tandem
        force = _uniform(u[13], 10e3, 25e3)
        retarder = (_uniform(u[14], 2.0, 10.0), _uniform(u[15], 4.0, 12.0), force)
    elif scenario == "lane_change":
        t_lc = _uniform(u[13], 2.5, 4.0)
        s0 = speed * _uniform(u[14], 4.0, 12.0)
        width = 3.65 * (1.0 if u[15] < 0.5 else -1.0)
        n = int(speed * t_lc / ds)
        if cfg.lane_change_demand_max > 0.0:
            # stretched to the length L at which the peak lateral acceleration on the lane,
            # |W| pi^2 U^2 / (2 L^2), is the given share of mu g (the random numbers are the same)
            share = cfg.lane_change_demand_max * mu * G
            n = max(n, math.ceil(math.pi * speed * math.sqrt(abs(width) / (2.0 * share)) / ds))
        k0 = int(s0 / ds)
        x = np.arange(n) / n
        # the lane centre y = W/2 (1 - cos(pi x)) over L: curvature ~ y''
        L = n * ds
        road[:] = 0.0
        road[k0 : k0 + n] = width * math.pi**2 / (2.0 * L * L) * np.cos(math.pi * x)
    elif scenario == "gust":
        # below what the trailer's tyres alone can hold, and at most a storm gust on the van's side
        cap = mu * G * veh.planar.m2
        force = min(_uniform(u[13], 0.5, 0.9) * cap, cfg.gust_force_max) * (1.0 if u[14] < 0.5 else -1.0)
        gust = (_uniform(u[15], 2.0, 15.0), _uniform(u[16], 1.0, 4.0), force)
        rec_extra.update(gust_ratio=abs(force) / (mu * G * veh.planar.m2))
    elif scenario == "sway":
        from trailer_env.physics.linear_roll import sway_speed

        crit = sway_speed(veh, u_max=45.0)
        if crit is not None and not speed_fixed:
            speed = min(
                crit * _uniform(u[13], cfg.sway_speed_factor_range[0], cfg.sway_speed_factor_range[1]), 33.0
            )
        rec_extra.update(critical_speed=math.inf if crit is None else crit)
    if "lane_shift" in fx:
        if "curvature" in fx:
            raise ValueError("options curvature and lane_shift both replace the road; give one")
        start, shift, span = _lane_shift_option(fx["lane_shift"])
        road = single_sine_lane_change(length, ds, start, shift, span)[:n_grid]
        rec_extra.update(bend_radius=span**2 / (2.0 * math.pi * abs(shift)), bend_distance=start)
    if "curvature" in fx:
        kappa = _opt_float(fx, "curvature", 0.0, -0.05, 0.05, "1/m")
        road = constant_curvature(length, ds, kappa, 30.0)[:n_grid]
        rec_extra.update(
            bend_radius=math.inf if kappa == 0 else 1.0 / abs(kappa),
            bend_distance=30.0 if kappa else math.inf,
        )
    if "hazard" in fx:
        hazard = _hazard_option(fx["hazard"], speed, a_cap)
        stop = (
            speed * hazard[4] + (speed**2 - hazard[3] ** 2) / (2.0 * a_cap) + hazard[5] if hazard[0] else 0.0
        )
        rec_extra.update(
            hazard_gap=hazard[2] if hazard[0] else math.inf,
            stop_distance=stop,
            gap_ratio=hazard[2] / stop if hazard[0] else math.inf,
        )
    if "gust" in fx:
        gust = _event_option(fx["gust"], "gust", 2e5)
        rec_extra.update(gust_ratio=abs(gust[2]) / (mu * G * veh.planar.m2) if gust[1] > 0 else 0.0)
    if "retarder" in fx:
        retarder = _event_option(fx["retarder"], "retarder", 1e5)
    if retarder[2] < 0:
        raise ValueError(f"option retarder force {retarder[2]!r} N must be >= 0 (it brakes the drive tandem)")
    ey0 = _opt_float(
        fx, "ey0", _uniform(u[20], *cfg.ey0_range), -0.5 * cfg.lane_limit, 0.5 * cfg.lane_limit, "m"
    )
    epsi0 = _opt_float(fx, "epsi0", _uniform(u[21], *cfg.epsi0_range), -0.2, 0.2, "rad")
    psi0 = _opt_float(fx, "psi0", _uniform(u[22], *cfg.psi0_range), -0.3, 0.3, "rad")
    bias = cfg.articulation_bias_max * (2.0 * u[23] - 1.0)
    record = {
        "scenario": scenario,
        "load_class": load_cls,
        "mu_class": mu_cls,
        "abs_state": abs_name,
        "speed": speed,
        "mu": mu,
        "mu_slide": mu_slide,
        "left_friction_share": left_share,
        "payload_mass": payload.mass,
        "payload_cg": payload.cg,
        "payload_length": payload.length,
        "payload_height": veh.load.height,
        "freight_density": rho,
        "trailer_mass": veh.planar.m2,
        "trailer_cg_height": veh.trailer.cg_height,
        "srt": srt,
        "decel_capacity": a_cap,
        "reaction_time": hazard[4] if hazard[0] > 0 else 0.0,
        "hazard_kind": ("none", "stopped", "slower")[int(hazard[0])],
        "hazard_start": hazard[1] if hazard[0] > 0 else math.inf,
        "hazard_speed": hazard[3] if hazard[0] > 0 else 0.0,
        "retarder_force": retarder[2] if retarder[1] > 0 else 0.0,
        "gust_force": gust[2] if gust[1] > 0 else 0.0,
        **rec_extra,
        # the peak lateral acceleration the lane asks on its centre at the drawn speed, in mu g
        "lane_demand": float(np.max(np.abs(road))) * speed * speed / (mu * G),
    }
    record = {k: v if isinstance(v, str) else float(v) for k, v in record.items()}  # one type per key
    return Episode(
        scenario, veh, mu, mu_slide, left_share, speed, road, abs_ok, hazard, retarder, gust, a_cap, srt,
        ey0, epsi0, psi0, bias, record,
    )  # fmt: skip


#: the keys of ``info["episode_draw"]`` of the v2 ids, every one present in every episode with
#: the same type (inf or 0 where a quantity does not apply: see :func:`draw_episode`), in this order
RECORD_KEYS = (
    "scenario", "load_class", "mu_class", "abs_state", "speed", "mu", "mu_slide", "left_friction_share",
    "payload_mass", "payload_cg", "payload_length", "payload_height", "freight_density", "trailer_mass",
    "trailer_cg_height", "srt", "decel_capacity", "reaction_time", "hazard_kind", "hazard_start",
    "hazard_speed",
    "retarder_force", "gust_force", "hazard_gap", "stop_distance", "gap_ratio", "bend_radius", "safe_speed",
    "bend_distance", "gust_ratio", "critical_speed", "lane_demand",
)  # fmt: skip


def _opt_float(fx: dict[str, Any], key: str, default: float, lo: float, hi: float, unit: str) -> float:
    """Option ``key`` as a finite float in ``[lo, hi]`` (``default`` when absent)."""
    if key not in fx:
        return float(default)
    v = fx[key]
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise InputTypeError(
            f"option {key}={v!r} ({type(v).__name__}) must be a number in [{lo:g}, {hi:g}] {unit}".rstrip()
        )
    x = float(v)
    if not (math.isfinite(x) and lo <= x <= hi):
        raise ValueError(f"option {key}={v!r} must be a finite number in [{lo:g}, {hi:g}] {unit}".rstrip())
    return x


def _opt_choice(fx: dict[str, Any], key: str, choices: tuple[str, ...]) -> str | None:
    """Option ``key`` as one of ``choices`` (``None`` when absent)."""
    if key not in fx:
        return None
    v = fx[key]
    if v not in choices:
        raise ValueError(f"option {key}={v!r}; choose one of {list(choices)}")
    return str(v)


def _event_option(v: Any, name: str, force_max: float) -> tuple[float, float, float]:
    """``gust``/``retarder`` option: ``None`` or ``(start [s], duration [s], force [N])``."""
    if v is None:
        return (0.0, 0.0, 0.0)
    if not isinstance(v, (tuple, list)):
        raise InputTypeError(f"option {name}={v!r} must be None or (start [s], duration [s], force [N])")
    if len(v) != 3:
        raise ValueError(f"option {name}={v!r} must be None or (start [s], duration [s], force [N])")
    bad = [x for x in v if not is_real(x)]
    if bad:
        raise InputTypeError(
            f"option {name}={v!r}: {bad[0]!r} is not a number; start, duration and force must be numbers"
        )
    start, dur, force = (float(x) for x in v)
    if not (math.isfinite(start) and 0.0 <= start <= 600.0 and math.isfinite(dur) and 0.0 < dur <= 600.0):
        raise ValueError(f"option {name}={v!r}: start in [0, 600] s, duration in (0, 600] s")
    if not (math.isfinite(force) and abs(force) <= force_max):
        raise ValueError(f"option {name}={v!r}: |force| must be at most {force_max:g} N")
    return start, dur, force


def _lane_shift_option(v: Any) -> tuple[float, float, float]:
    """``lane_shift`` option: ``(start [m], shift [m], span [m])`` of
    :func:`~trailer_env.physics.road.single_sine_lane_change`."""
    if not isinstance(v, (tuple, list)) or len(v) != 3:
        raise (ValueError if isinstance(v, (tuple, list)) else InputTypeError)(
            f"option lane_shift={v!r} must be (start [m], shift [m], span [m])"
        )
    bad = [x for x in v if not is_real(x)]
    if bad:
        raise InputTypeError(f"option lane_shift={v!r}: {bad[0]!r} is not a number")
    start, shift, span = (float(x) for x in v)
    if not (0.0 <= start <= 2000.0 and 0.0 < abs(shift) <= 7.3 and 10.0 <= span <= 1000.0):
        raise ValueError(
            f"option lane_shift={v!r}: start in [0, 2000] m, |shift| in (0, 7.3] m (two lanes), "
            "span in [10, 1000] m"
        )
    return start, shift, span


def _hazard_option(v: Any, speed: float, a_cap: float) -> tuple[float, float, float, float, float, float]:
    """``hazard`` option: ``None`` or ``(kind, start [s], gap [m], speed [m/s], reaction [s],
    margin [m])`` with ``kind`` ``"stopped"`` or ``"slower"`` (the last three may be left out:
    0, 1.25 s, 5 m)."""
    if v is None:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if not isinstance(v, (tuple, list)) or not 3 <= len(v) <= 6:
        raise (ValueError if isinstance(v, (tuple, list)) else InputTypeError)(
            f"option hazard={v!r} must be None or (kind, start, gap[, speed[, reaction[, margin]]])"
        )
    kind = {"stopped": 1.0, "slower": 2.0}.get(v[0])
    if kind is None:
        raise ValueError(f"option hazard kind {v[0]!r}; choose 'stopped' or 'slower'")
    bad = [x for x in v[1:] if not is_real(x)]
    if bad:
        raise InputTypeError(
            f"option hazard={v!r}: {bad[0]!r} is not a number; start, gap, speed, reaction and margin "
            "must be numbers"
        )
    rest = [float(x) for x in v[1:]] + [0.0, 1.25, 5.0][len(v) - 3 :]
    start, gap, lead, react, margin = rest
    if not (0.0 <= start <= 600.0 and 0.0 < gap <= 5000.0 and 0.0 <= lead < 40.0 and 0.0 <= react <= 5.0):
        raise ValueError(f"option hazard={v!r}: start in [0, 600] s, gap in (0, 5000] m, "
                         "speed in [0, 40) m/s, "
                         "reaction in [0, 5] s")  # fmt: skip
    if kind == 1.0 and lead != 0.0:
        raise ValueError(f"option hazard={v!r}: a stopped hazard has speed 0")
    if not 0.0 <= margin < gap:
        raise ValueError(f"option hazard margin {margin!r} m must be in [0, gap)")
    return kind, start, gap, lead, react, margin


def group_names() -> tuple[str, ...]:
    """The axle groups in the order of the per-group arrays."""
    return tuple(g.name.lower() for g in Group)


__all__ = ["Episode", "Load", "RECORD_KEYS", "SCENARIOS", "deceleration_capacity", "draw_episode"]
