"""The reset of a :class:`~trailer_env.envs.core.BatchCore`'s envs, as functions of the core.

The Python reset: v0's (:func:`reset_v0`: the draw of :func:`draw_v0`, the reset options of
:mod:`trailer_env.envs.options`, the road, :func:`init_state`) and v1's (:func:`reset_v1`: the
draw of :func:`trailer_env.envs.episode.draw_episode`, its options, the loaded vehicle), both
setting the plant and the initial state with :func:`init_plant`.  The compiled v1 reset of many
sub-envs without options (:func:`trailer_env.envs.compiled.reset.reset_compiled`) calls the same
stage functions.  :meth:`~trailer_env.envs.core.BatchCore.reset_one` and
:meth:`~trailer_env.envs.core.BatchCore.reset_many` choose the path and make the first
observation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from trailer_env.envs import episode as v1draw
from trailer_env.envs.config import InputTypeError
from trailer_env.envs.kernels import OBSERVED_RESULTS, start_row, start_state
from trailer_env.envs.layout import Lin
from trailer_env.envs.options import (
    BRAKE_AXLES,
    brake_option,
    gust_option,
    opt_ey0,
    opt_float,
    opt_scalar,
    override,
    record_options,
    road_option,
    v0_road,
)
from trailer_env.physics import steady
from trailer_env.physics import truck as trk
from trailer_env.physics.linear import discretize, lane_model
from trailer_env.physics.nonlinear import plant_vector
from trailer_env.physics.params import VehicleParams
from trailer_env.physics.payload import Payload, max_payload, trailer_with_payload

if TYPE_CHECKING:
    from trailer_env.envs.core import BatchCore

#: v0's ``brake`` record of an episode without braking (the shape of one with: start [s],
#: duration [s], axle, demand)
V0_NO_BRAKE = (math.inf, 0.0, "none", 0.0)


@dataclass
class EpisodeDraw:
    """The random quantities of one episode (drawn by :func:`draw_v0`, then overridden
    by the reset options)."""

    speed: float
    mass: float
    length: float
    front: float
    params: VehicleParams
    mu: float
    road_seed: int
    ey0: float
    epsi0: float
    psi0: float
    gust_on: bool
    gust: tuple[float, float, float]
    brake_on: bool
    brake: tuple[float, float, str, float]


def draw_v0(core: BatchCore, rng: np.random.Generator) -> EpisodeDraw:
    """Every random quantity of a v0 episode (steps 1-8 below).

    The published numbers of v0 depend on the exact draws from ``rng`` (env ``i``'s
    ``core.rngs[i]``), in this order (every draw is made whatever the options, so options never
    shift the stream):

    1. speed: ``uniform(speed_range)``;
    2. payload, repeated (at most 100 times) while the cg is less than
       ``min_cg_ahead_of_axle`` ahead of the trailer axle: mass fraction
       ``uniform(payload_fraction_range)``, length fraction
       ``uniform(payload_length_fraction_range)``, front position ``random()``;
    3. friction: ``uniform(mu_range)`` (drawn on the linear model too);
    4. road seed: ``integers(2**63 - 1)`` (the road is drawn from its own generator);
    5. ``ey0``, ``epsi0``, ``psi0``: ``uniform`` of their ranges, in this order;
    6. gust: on with ``random() < gust_probability``, then start ``uniform(event_window)``,
       duration ``uniform(gust_duration_range)``, force ``(2 random() - 1) gust_force_max``;
    7. braking, nonlinear model only (no draw at all on the linear model): on with
       ``random() < brake_probability``;
    8. brake axle: ``random() < brake_trailer_share`` (trailer, else drive), start
       ``uniform(event_window)``, duration ``uniform(brake_duration_range)``, demand
       ``uniform(brake_demand_range)``;
    9. sensor noise of the first observation, if noisy: articulation, then articulation
       rate, one ``standard_normal()`` each (drawn by
       :meth:`BatchCore.reset_one <trailer_env.envs.core.BatchCore.reset_one>`).

    ``uniform(lo, hi)`` is ``lo + (hi - lo) * random()``, bit for bit ``rng.uniform``.
    """
    cfg, full = core.cfg, core.full
    L = full.trailer_length
    rand = rng.random

    def uniform(lo_hi: tuple[float, float]) -> float:
        # the draw of rng.uniform(lo, hi), bit for bit (lo + (hi - lo) * next_double), cheaper
        return lo_hi[0] + (lo_hi[1] - lo_hi[0]) * rand()

    speed = uniform(cfg.speed_range)
    mmax = max_payload(full)
    for _ in range(100):  # loads that would put the cg too near the axle are redrawn
        mass = uniform(cfg.payload_fraction_range) * mmax
        length = uniform(cfg.payload_length_fraction_range) * L
        front = rand() * (L - length)
        p = trailer_with_payload(full, Payload(mass, front, length))
        if p.h >= cfg.min_cg_ahead_of_axle:
            break
    mu = uniform(cfg.mu_range)
    road_seed = int(rng.integers(2**63 - 1))
    ey0, epsi0, psi0 = uniform(cfg.ey0_range), uniform(cfg.epsi0_range), uniform(cfg.psi0_range)
    gust_on = rand() < cfg.gust_probability
    gust = (
        uniform(cfg.event_window),
        uniform(cfg.gust_duration_range),
        (-1.0 + 2.0 * rand()) * cfg.gust_force_max,
    )
    brake_on = (not core.linear) and rand() < cfg.brake_probability
    brake_axle = "trailer" if rand() < cfg.brake_trailer_share else "drive"
    brake = (
        uniform(cfg.event_window),
        uniform(cfg.brake_duration_range),
        brake_axle,
        uniform(cfg.brake_demand_range),
    )
    return EpisodeDraw(
        speed, mass, length, front, p, mu, road_seed, ey0, epsi0, psi0, gust_on, gust, brake_on, brake
    )


def reset_v0(core: BatchCore, i: int, opts: dict[str, Any]) -> None:
    """Draw env ``i``'s v0 episode (:func:`draw_v0`), apply the reset options (checked by
    :func:`~trailer_env.envs.options.check_options`) and set the arrays and the episode record."""
    if "payload_cg" in opts:
        raise InputTypeError(
            f"option payload_cg={opts['payload_cg']!r} needs draws='stratified' (the v1 ids); "
            "v0 takes payload_front, payload_length and payload_mass"
        )
    d = override(core, draw_v0(core, core.rngs[i]), opts)
    core.K[i] = v0_road(core, d, opts)
    core.params[i] = d.params
    init_state(core, i, d)
    core.episode[i] = {
        "speed": d.speed,
        "mu": d.mu if not core.linear else math.inf,  # linear tyres: no friction limit
        "payload_mass": d.mass,
        "payload_front": d.front,
        "payload_length": d.length,
        "trailer_mass": d.params.m2,
        "trailer_e": d.params.e,
        "trailer_h": d.params.h,
        "trailer_I2": d.params.I2,
        "gust": tuple(core.gust[i].tolist()) if d.gust_on else v1draw.NO_EVENT,
        "brake": d.brake if d.brake_on else V0_NO_BRAKE,
    }
    for key, arr in core.episode_arrays.items():
        val = core.episode[i][key]
        arr[i] = np.nan if val is None else val


def init_state(core: BatchCore, i: int, d: EpisodeDraw) -> None:
    """Env ``i``'s model (plant vector, ZOH matrices), disturbances and initial state."""
    a = core.arrays
    a.gust[i] = d.gust if d.gust_on else (0.0, 1.0, 0.0)
    b = d.brake
    a.brake[i] = (b[0], b[1], BRAKE_AXLES[b[2]], b[3]) if d.brake_on else (0, 0, 0, 0)
    init_plant(core, i, d.params, d.speed, d.mu, d.ey0, d.epsi0, d.psi0)


def init_plant(
    core: BatchCore, i: int, p: VehicleParams, speed: float, mu: float, ey0: float, epsi0: float, psi0: float
) -> None:
    """Env ``i``'s plant (vector, ZOH matrices) for vehicle ``p``, and its initial state."""
    cfg, a = core.cfg, core.arrays
    core.z[i] = 0.0
    if core.linear:
        A, B = lane_model(p, speed, cfg.steer_tau, yaw_moment=a.Bd.shape[2] > 3)
        a.Ad[i], a.Bd[i] = discretize(A, B, cfg.dt)
        a.Arow[i], a.Brow[i] = A[Lin.V1], B[Lin.V1]
        core.lin[i, [Lin.EY, Lin.EPSI, Lin.PSI]] = (ey0, epsi0, psi0)
        a.P[i] = plant_vector(p, core.plant_cfg.replace(tyre="linear"), mu)
    else:
        a.P[i] = plant_vector(p, core.plant_cfg, mu)
        start_state(core.nl[i], ey0, epsi0, psi0, speed)
    start_row(a, i, speed, OBSERVED_RESULTS)  # the first observation reads no earlier result


def reset_v1(core: BatchCore, i: int, opts: dict[str, Any]) -> None:
    """Draw env ``i``'s v1 episode (:func:`trailer_env.envs.episode.draw_episode`), apply the
    reset options and set the arrays."""
    cfg, a = core.cfg, core.arrays
    assert core.truck is not None
    horizon = (core.max_steps or 300) * cfg.dt
    d = v1draw.draw_episode(core.rngs[i], cfg, core.truck, core.n_grid * cfg.road_ds, horizon)
    info = d.info()
    speed = opt_scalar(opts, "speed", d.speed)
    mu = opt_scalar(opts, "mu", d.mu)
    vehicle, load = d.vehicle, d.payload
    if opts and any(k in opts for k in ("payload_mass", "payload_cg", "payload_length", "payload_front")):
        if "payload_front" in opts:
            raise InputTypeError(
                f"option payload_front={opts['payload_front']!r} is v0's; draws='stratified' "
                "(the v1 ids) takes payload_cg (m behind the kingpin), payload_length and payload_mass"
            )
        load = trk.Payload(
            opt_float(opts, "payload_mass", load.mass, 0.0, core.truck.trailer.max_payload, "kg"),
            opt_float(opts, "payload_cg", load.cg, -5.0, 30.0, "m"),
            opt_float(opts, "payload_length", load.length, 1e-3, core.truck.trailer.deck_length, "m"),
        )
        vehicle = trk.loaded_vehicle(core.truck, load)
        info.update(
            payload_mass=load.mass, payload_cg=load.cg, payload_length=load.length,
            trailer_mass=vehicle.m2, trailer_e=vehicle.e, trailer_h=vehicle.h, trailer_I2=vehicle.I2,
        )  # fmt: skip
    road = d.road
    if opts and ("road" in opts or "curvature" in opts or "kappa_max" in opts):
        road = road_option(core, opts, d.road_seed, speed, mu)
    ey0 = opt_ey0(opts, d.ey0, cfg.lane_limit)
    epsi0 = opt_scalar(opts, "epsi0", d.epsi0)
    psi0 = opt_scalar(opts, "psi0", d.psi0)
    horizon = core._horizon()
    gust = gust_option(opts["gust"], horizon) if "gust" in opts else d.gust
    brake = d.brake
    drv = (0.0, 0.0, 0.0, 0.0, 0.0) if brake is None else (brake.start, brake.duration, *brake.pressure)
    if "brake" in opts:
        drv = brake_option(opts["brake"], horizon)
        scripted = None if drv[1] == 0.0 else v1draw.BrakeEvent(drv[0], drv[1], drv[2:], None, False)
        info.update(v1draw.brake_info(scripted))
        if scripted is not None:  # a scripted panic application: the group beyond lock-up
            locked = [g for g, x in zip(v1draw.AXLE_GROUPS, drv[2:], strict=True) if x >= 1.0]
            info.update(lock_axle=locked[0] if locked else v1draw.NONE, brake_in_bend=False)
    info.update(speed=speed, mu=mu, gust=v1draw.NO_EVENT if gust is None else gust)
    if opts:
        record_options(core, info, d, opts, vehicle, speed, mu, road[: core.n_grid], gust)
    core.K[i] = road[: core.n_grid]
    core.params[i] = vehicle
    a.gust[i] = gust if gust is not None else (0.0, 1.0, 0.0)
    a.brake[i] = 0.0
    a.drv[i] = drv
    a.bias[i] = d.articulation_bias
    a.psi_q[i] = steady_articulation_coefficient(
        vehicle, core.l_eff, d.reference_articulation if vehicle is d.vehicle else None
    )
    init_plant(core, i, vehicle, speed, mu, ey0, epsi0, psi0)
    core.episode[i] = info
    for key, arr in core.episode_arrays.items():
        val = info[key]
        arr[i] = np.nan if val is None else val


def steady_articulation_coefficient(
    p: VehicleParams, l_eff: float, articulation: float | None = None
) -> float:
    """``q`` of the linear model's steady articulation ``psi_ss = (-l_eff + q U^2) kappa``
    (exactly quadratic in the speed: the slip angles grow with ``U^2 kappa``), from the steady
    turn of ``p`` at :data:`~trailer_env.envs.episode.REFERENCE_TURN`; ``articulation``: that
    turn's articulation [rad] when already computed (the v1 draw's ``reference_articulation``)."""
    speed, kappa = v1draw.REFERENCE_TURN
    if articulation is None:
        articulation = steady.steady_turn(p, speed, kappa).articulation
    return steady.articulation_coefficient(articulation, speed, kappa, l_eff)
