"""The fixed benchmark suite: held-out test seeds and the named scripted scenarios.

Test seeds
    ``TEST_SEED_BASE + k`` for ``k < episodes`` (:func:`test_seeds`): 20_000_000,
    20_000_001, ... for every env id (at most 1_000_000 of them).  They are disjoint from

    * the training seeds of ``train.py`` (sub-env ``i`` of a run with ``--seed s`` is seeded
      ``s * 1000 + i``; below 10_000_000 for any ``s < 10_000``);
    * the PD and LQR tuning seeds (1_000_000 + k, inside the training range);
    * the evaluation seeds of ``train.py``'s ``eval.json`` (``EVAL_SEED_BASE + k``,
      10_000_000 + k, :func:`agents.benchmark.evaluation.eval_seeds`, k < 10_000_000).

    Each test episode is ``env.reset(seed=s)`` of a single env: every random quantity
    (speed, load, friction, road, initial state, gust, braking) is drawn from the env's own
    distribution, the same for every controller.

Scenarios (:data:`SCENARIOS`)
    Named scripted manoeuvres, each a ``reset`` options dict (every randomised quantity that
    matters fixed) and a fixed seed, one episode each; parameters and sources in
    :class:`Scenario` ``.description`` / ``.source`` and ``docs/benchmark.md``.

The runner (:mod:`agents.benchmark.runner`) also compares every controller with
:data:`PAIRED_REFERENCE` on the same test seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.benchmark.suites import suites_of
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.physics.linear import critical_speed
from trailer_env.physics.payload import Payload, max_payload, trailer_with_payload
from trailer_env.physics.presets import get_preset
from trailer_env.tasks import TASKS, counterpart, task

TEST_SEED_BASE = 20_000_000  #: the test seeds of every id: ``TEST_SEED_BASE + k``
EVAL_SEED_BASE = 10_000_000  #: the validation seeds (``train.py``'s ``eval.json``): ``EVAL_SEED_BASE + k``
TUNING_SEED_BASE = (
    1_000_000  #: the seeds the classical controllers' gains were chosen on: ``TUNING_SEED_BASE + k``
)
MAX_TEST_EPISODES = 1_000_000
#: every other controller is also compared with this one episode by episode (``vs_lqr``)
PAIRED_REFERENCE = "lqr"


#: seed base of each split of the random suite: ``test`` (the benchmark tables) and
#: ``validation`` (the seeds of ``train.py``'s ``eval.json``, for model and hyperparameter choice)
SPLIT_SEED_BASE = {"test": TEST_SEED_BASE, "validation": EVAL_SEED_BASE}


def test_seeds(env_id: str, n: int, split: str = "test") -> list[int]:
    """The documented held-out seeds of ``env_id``: ``TEST_SEED_BASE + k`` (``split="test"``)
    or the validation seeds ``EVAL_SEED_BASE + k`` (``split="validation"``)."""
    if env_id not in TASKS:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {list(TASKS)}")
    if split not in SPLIT_SEED_BASE:
        raise ValueError(f"split {split!r}; choose one of {', '.join(SPLIT_SEED_BASE)}")
    if not (0 <= int(n) <= MAX_TEST_EPISODES):
        raise ValueError(f"episodes={n!r} must be in [0, {MAX_TEST_EPISODES}]")
    return [SPLIT_SEED_BASE[split] + k for k in range(int(n))]


# ---------------------------------------------------------------------------------------------
# Scenarios
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scenario:
    """A named scripted episode: ``reset(seed=seed, options=options(config))``."""

    name: str
    description: str
    source: str
    build: Callable[[TrailerEnvConfig], dict[str, Any]] = field(repr=False)
    seed: int = 30_000_000
    nonlinear_only: bool = False

    def options(self, config: TrailerEnvConfig) -> dict[str, Any]:
        """The reset options on ``config``'s model (the linear model has no friction: no ``mu``,
        which its env refuses; the episode is the same without it)."""
        opts = self.build(config)
        if config.model == "linear":
            opts.pop("mu", None)
        return opts


QUIET = {"gust": None, "brake": None, "ey0": 0.0, "epsi0": 0.0, "psi0": 0.0, "mu": 0.9}


def _full_load(cfg: TrailerEnvConfig) -> dict[str, float]:
    full = get_preset(cfg.preset)
    return {"payload_mass": max_payload(full), "payload_front": 0.0, "payload_length": full.trailer_length}


def _grid(cfg: TrailerEnvConfig, length: float = 1200.0) -> np.ndarray:
    return np.arange(int(math.ceil(length / cfg.road_ds)) + 1) * cfg.road_ds


# ISO 14791-style single lane change
LC_SPEED = 88.0 / 3.6  #: [m/s] 88 km/h (ISO 14791 / SAE J2179 test speed)
LC_SHIFT = 1.46  #: [m] SAE J2179 lateral displacement (a 3.5 m shift ends every controller's run)
LC_LENGTH = LC_SPEED / 0.4  #: [m] one period of a 0.4 Hz sine at 88 km/h (61.1 m)
LC_START = 100.0  #: [m]


def lane_change_road(cfg: TrailerEnvConfig) -> np.ndarray:
    """Curvature samples of the lane change: ``kappa = 2 pi D / Lc^2 sin(2 pi (s - s0) / Lc)``.

    The centreline's lateral position is ``D ((s - s0)/Lc - sin(2 pi (s - s0)/Lc) / (2 pi))``
    (small angles): a shift of ``D`` over ``Lc`` with zero heading at both ends and a
    single-period sinusoidal lateral acceleration, peak ``2 pi D U^2 / Lc^2``.
    """
    s = _grid(cfg) - LC_START
    on = (s >= 0) & (s <= LC_LENGTH)
    return np.where(on, 2 * math.pi * LC_SHIFT / LC_LENGTH**2 * np.sin(2 * math.pi * s / LC_LENGTH), 0.0)


def bend_road(
    cfg: TrailerEnvConfig, kappa: float, start: float = 30.0, transition: float = 30.0
) -> np.ndarray:
    """A straight of ``start`` m, a clothoid (curvature linear in s) over ``transition`` m, a bend."""
    s = _grid(cfg)
    return kappa * np.clip((s - start) / transition, 0.0, 1.0)


TURN_RADIUS = 250.0  #: [m]
TURN_SPEED = 20.0  #: [m/s] just above the nominal combination's divergent critical speed (19.25 m/s)
LOWMU_RADIUS, LOWMU_SPEED, LOWMU_MU = 500.0, 20.0, 0.25
LOWMU_BRAKE = (6.0, 2.0, "drive", 1.0)  #: start [s], duration [s], axle, demand (1 = lock)
SWAY_PAYLOAD_FRONT_FRACTION = 0.4  #: load over the rear 60% of the deck
SWAY_OVER_CRITICAL = 1.15  #: speed / critical (sway) speed of that configuration
GUST = (5.0, 2.0, 10000.0)  #: start [s], duration [s], peak force [N] (1 - cos pulse)
GUST_SPEED = 25.0


def rear_loaded(cfg: TrailerEnvConfig) -> tuple[Payload, float, float]:
    """``(payload, critical speed, scenario speed)`` of the rear-loaded trailer."""
    full = get_preset(cfg.preset)
    L = full.trailer_length
    load = Payload(
        max_payload(full), SWAY_PAYLOAD_FRONT_FRACTION * L, (1.0 - SWAY_PAYLOAD_FRONT_FRACTION) * L
    )
    cs = critical_speed(trailer_with_payload(full, load))
    if cs.speed is None:
        raise ValueError("rear-loaded configuration has no critical speed below 80 m/s")
    return load, float(cs.speed), round(min(SWAY_OVER_CRITICAL * cs.speed, 45.0), 1)


def _iso_lane_change(cfg: TrailerEnvConfig) -> dict[str, Any]:
    return {**QUIET, **_full_load(cfg), "speed": LC_SPEED, "road": lane_change_road(cfg)}


def _constant_radius(cfg: TrailerEnvConfig) -> dict[str, Any]:
    return {**QUIET, **_full_load(cfg), "speed": TURN_SPEED, "road": bend_road(cfg, 1.0 / TURN_RADIUS)}


def _braking_low_mu(cfg: TrailerEnvConfig) -> dict[str, Any]:
    return {
        **QUIET,
        **_full_load(cfg),
        "speed": LOWMU_SPEED,
        "mu": LOWMU_MU,
        "road": bend_road(cfg, 1.0 / LOWMU_RADIUS),
        "brake": LOWMU_BRAKE,
    }


def _rear_loaded_sway(cfg: TrailerEnvConfig) -> dict[str, Any]:
    load, _, speed = rear_loaded(cfg)
    return {
        **QUIET,
        "payload_mass": load.mass,
        "payload_front": load.front,
        "payload_length": load.length,
        "speed": speed,
        "psi0": 0.02,
        "curvature": 0.0,
    }


def _side_wind(cfg: TrailerEnvConfig) -> dict[str, Any]:
    full = get_preset(cfg.preset)
    return {
        **QUIET,
        "payload_mass": 0.0,
        "payload_front": 0.0,
        "payload_length": full.trailer_length,
        "speed": GUST_SPEED,
        "curvature": 0.0,
        "gust": GUST,
    }


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "iso-lane-change",
            f"single lane change at {LC_SPEED * 3.6:.0f} km/h: the lane centre shifts "
            f"{LC_SHIFT} m over {LC_LENGTH:.1f} m (one period of a 0.4 Hz sinusoidal lateral "
            f"acceleration, peak {2 * math.pi * LC_SHIFT * LC_SPEED**2 / LC_LENGTH**2:.2f} m/s^2) "
            f"starting {LC_START:.0f} m in; full uniform load, mu 0.9, no gust",
            "ISO 14791:2000 (heavy vehicle combinations, lateral stability test methods: single "
            "lane change, 0.4 Hz, 88 km/h) with the SAE J2179 (rearward amplification) lateral "
            "displacement of 1.46 m in 61 m; a full 3.5 m lane width ends every controller's "
            "episode with a trailer-axle lane departure in this model",
            _iso_lane_change,
            seed=30_000_001,
        ),
        Scenario(
            "constant-radius-turn",
            f"{TURN_RADIUS:.0f} m radius at {TURN_SPEED:g} m/s ({TURN_SPEED**2 / TURN_RADIUS:.2f} "
            "m/s^2) after a 30 m straight and a 30 m clothoid entry; full uniform load, mu 0.9",
            "ISO 14792:2011 steady-state circular test, constant-radius method; 250 m at 72 km/h, "
            "above the nominal combination's divergent critical speed (19.25 m/s); tighter "
            "radii (100-200 m) put the crabbing trailer axle of this model out of the lane",
            _constant_radius,
            seed=30_000_002,
        ),
        Scenario(
            "braking-in-curve-low-mu",
            f"{LOWMU_RADIUS:.0f} m bend at {LOWMU_SPEED:g} m/s on mu {LOWMU_MU} "
            f"({LOWMU_SPEED**2 / LOWMU_RADIUS:.2f} m/s^2 = "
            f"{LOWMU_SPEED**2 / LOWMU_RADIUS / (LOWMU_MU * 9.81):.0%} of mu g); drive axle locked "
            f"(demand 1) from {LOWMU_BRAKE[0]:g} s for {LOWMU_BRAKE[1]:g} s; full uniform load",
            "the classic tractor jackknife by drive-axle lock-up on a slippery curve (the case "
            "FMVSS 121 antilock requirements address; Fancher & Winkler, UMTRI); nonlinear "
            "model only",
            _braking_low_mu,
            seed=30_000_003,
            nonlinear_only=True,
        ),
        Scenario(
            "rear-loaded-sway",
            "maximum payload over the rear 60% of the deck (trailer cg 0.23 m ahead of its "
            "axle), straight road, 1.15 x that configuration's critical (sway) speed from "
            "trailer_env.physics.linear.critical_speed (22.05 m/s -> 25.4 m/s), initial articulation "
            "0.02 rad, mu 0.9",
            "trailer sway above the critical speed of a tail-heavy trailer (thesis Ch. 3 root "
            "locus; the oscillatory instability of car-trailer and semitrailer combinations, "
            "e.g. Sharp & Fernandez 2002)",
            _rear_loaded_sway,
            seed=30_000_004,
        ),
        Scenario(
            "side-wind-gust",
            f"empty trailer at {GUST_SPEED:g} m/s on a straight; a 1 - cos side-force pulse of "
            f"{GUST[2] / 1000:g} kN peak on the trailer (at mid-deck) from {GUST[0]:g} s for "
            f"{GUST[1]:g} s; mu 0.9",
            "discrete 1 - cos gust as in crosswind-sensitivity tests (ISO 12021:2010 wind "
            "generator input; EN 14067-6 'Chinese hat' gusts); 10 kN ~ q S C_y of a ~14 m/s "
            "crosswind on a 16 m x 4 m trailer side (the env's random gusts reach 20 kN)",
            _side_wind,
            seed=30_000_005,
        ),
    )
}


def scenario_names(env_id: str) -> list[str]:
    """The scenarios that apply to ``env_id``: on the versions that run them
    (:func:`agents.benchmark.suites.suites_of`; these five are written for the thesis vehicle of
    the v0 ids), the braking one on the nonlinear model only."""
    if not suites_of(env_id).scenarios:
        return []
    linear = task(env_id).model == "linear"
    return [n for n, s in SCENARIOS.items() if not (s.nonlinear_only and linear)]


def check_scenario(name: str, env_id: str) -> Scenario:
    """The scenario ``name``; ValueError if there is none or it does not apply to ``env_id``."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    names = scenario_names(env_id)
    if not names:
        raise ValueError(f"scenario {name!r}: no scenario applies to {env_id} (its version runs none)")
    if name not in names:
        raise ValueError(
            f"scenario {name!r} needs the nonlinear model ({counterpart(env_id, 'nonlinear')}); "
            f"for {env_id} choose from {', '.join(names)}"
        )
    return SCENARIOS[name]
