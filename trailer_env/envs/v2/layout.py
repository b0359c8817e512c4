"""The contracts of the v2 task, each defined once: observation, action channels, result slots,
termination codes, and the named columns of the per-episode arrays of its compiled step.

The v2 task (``trailer_env/TractorTrailerNonlinear-v2``) runs the yaw-roll plant of
:mod:`trailer_env.physics.yawroll` with the truck's own air brakes and ABS
(:mod:`trailer_env.physics.airbrakes`), a driver whose braking has a reason (a hazard ahead,
:mod:`trailer_env.envs.v2.driver`) and a stability system with the authority a truck's ESC has.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any, NamedTuple, cast

import numpy as np


class ObsSpec(NamedTuple):
    """One observation entry; ``preview`` entries expand to ``name_k`` per preview time;
    ``sensor`` entries are present only with ``forward_sensor=True`` (the forward radar)."""

    name: str
    unit: str
    low: float
    high: float
    description: str
    preview: bool = False
    sensor: bool = False


#: What a truck's brake and stability ECU has (no friction, load, heights or hazard distance).
OBSERVATION: tuple[ObsSpec, ...] = (
    ObsSpec(
        "ey", "m", -10.0, 10.0, "lateral offset of the tractor cg to the lane centre (+ left; lane camera)"
    ),
    ObsSpec("epsi", "rad", -math.pi, math.pi, "tractor heading error to the lane (lane camera)"),
    ObsSpec("yaw_rate", "rad/s", -5.0, 5.0, "tractor yaw rate"),
    ObsSpec("ay", "m/s²", -50.0, 50.0, "tractor lateral acceleration"),
    ObsSpec("speed", "m/s", 0.0, 50.0, "forward speed (wheel speeds)"),
    ObsSpec(
        "kappa", "1/m", -0.05, 0.05, "lane curvature at each of `preview_times` ahead (distance `U t`)", True
    ),
    ObsSpec("delta", "rad", -0.7, 0.7, "road-wheel angle (steering-angle sensor)"),
    ObsSpec("psi", "rad", -math.pi, math.pi, "articulation (hitch-angle sensor, noisy and biased)"),
    ObsSpec("psi_rate", "rad/s", -10.0, 10.0, "articulation rate (hitch-angle sensor, noisy)"),
    ObsSpec("ax", "m/s²", -20.0, 20.0, "longitudinal acceleration"),
    ObsSpec("driver_pedal", "-", 0.0, 1.0, "the driver's treadle: share of a full application"),
    ObsSpec("driver_decel", "m/s²", 0.0, 10.0, "the deceleration the driver's treadle asks for"),
    ObsSpec(
        "pressure_steer_left", "-", 0.0, 1.5, "chamber pressure after the ABS, share of a full application"
    ),
    ObsSpec("pressure_steer_right", "-", 0.0, 1.5, "the same, steer axle right"),
    ObsSpec("pressure_drive_left", "-", 0.0, 1.5, "the same, drive tandem left"),
    ObsSpec("pressure_drive_right", "-", 0.0, 1.5, "the same, drive tandem right"),
    ObsSpec("pressure_trailer_left", "-", 0.0, 1.5, "the same, trailer tandem left"),
    ObsSpec("pressure_trailer_right", "-", 0.0, 1.5, "the same, trailer tandem right"),
    ObsSpec("abs_steer", "-", 0.0, 1.0, "1 while the ABS holds a steer-axle wheel"),
    ObsSpec("abs_drive", "-", 0.0, 1.0, "1 while the ABS holds a drive-tandem wheel"),
    ObsSpec("abs_trailer", "-", 0.0, 1.0, "1 while the ABS holds a trailer-tandem wheel"),
    ObsSpec("abs_lamp_tractor", "-", 0.0, 1.0, "tractor ABS malfunction lamp (FMVSS 121 S5.1.6.2)"),
    ObsSpec("abs_lamp_trailer", "-", 0.0, 1.0, "trailer ABS malfunction lamp (S5.2.3.3)"),
    ObsSpec("drive_force", "-", 0.0, 1.0, "engine drive force, share of the engine's at this speed"),
    ObsSpec("retarder", "-", 0.0, 1.0, "retarder force, share of the retarder's maximum"),
    ObsSpec(
        "hazard_range",
        "m",
        0.0,
        250.0,
        "forward radar: distance to the hazard ahead within `forward_sensor_range`, else that range",
        sensor=True,
    ),
    ObsSpec(
        "hazard_closing_speed",
        "m/s",
        -50.0,
        50.0,
        "forward radar: own speed minus the hazard's when it is within range, else 0",
        sensor=True,
    ),
)

ObsEntry: Any = cast(Any, IntEnum)("ObsEntry", [(e.name.upper(), k) for k, e in enumerate(OBSERVATION)])


def _present(e: ObsSpec, forward_sensor: bool) -> bool:
    """Is entry ``e`` part of the observation (the sensor entries only with the forward sensor)?"""
    return forward_sensor or not e.sensor


def obs_offsets(n_preview: int, forward_sensor: bool = False) -> np.ndarray:
    """Index of each entry of :data:`OBSERVATION` in the observation vector (int64; -1 where
    the entry is not part of this observation)."""
    out, pos = [], 0
    for e in OBSERVATION:
        if not _present(e, forward_sensor):
            out.append(-1)
            continue
        out.append(pos)
        pos += n_preview if e.preview else 1
    return np.array(out, dtype=np.int64)


def _expanded(n_preview: int, forward_sensor: bool) -> list[tuple[str, ObsSpec]]:
    out: list[tuple[str, ObsSpec]] = []
    for e in OBSERVATION:
        if _present(e, forward_sensor):
            out += [(f"{e.name}_{k}", e) for k in range(n_preview)] if e.preview else [(e.name, e)]
    return out


def obs_names(n_preview: int, forward_sensor: bool = False) -> list[str]:
    """The observation's entry names in order (preview entries as ``kappa_k``)."""
    return [name for name, _ in _expanded(n_preview, forward_sensor)]


def obs_layout(n_preview: int, forward_sensor: bool = False) -> dict[str, int]:
    """Index of every named observation entry."""
    return {name: k for k, name in enumerate(obs_names(n_preview, forward_sensor))}


def obs_bounds(n_preview: int, forward_sensor: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Finite observation bounds (sensor ranges), float32."""
    ent = [e for _, e in _expanded(n_preview, forward_sensor)]
    return np.array([e.low for e in ent], dtype=np.float32), np.array([e.high for e in ent], dtype=np.float32)


class ActionSpec(NamedTuple):
    """One action channel in ``[-1, 1]``; ``neutral`` leaves the truck to its driver."""

    name: str
    neutral: float
    description: str


#: The stability system's channels (``env.unwrapped.action_index``).  Braking it adds is braking:
#: it slows the truck, and every channel costs effort.
ACTIONS: tuple[ActionSpec, ...] = (
    ActionSpec(
        "steer", 0.0, "road-wheel angle command, `steer_cmd_max` at +-1 (the truck's motion controller)"
    ),
    ActionSpec(
        "yaw_brake",
        0.0,
        "differential braking of the tractor: a > 0 brakes its left wheels with |a| of a full application "
        "(yaws left), a < 0 its right wheels; |a| < `yaw_deadband` does nothing",
    ),
    ActionSpec("trailer_brake", 0.0, "trailer brakes max(a, 0) of a full application (both sides)"),
    ActionSpec("decel_request", 0.0, "automatic deceleration max(a, 0) x `auto_decel_max`, on every wheel"),
    ActionSpec("torque_cut", 0.0, "share max(a, 0) of the engine's drive force and of the retarder removed"),
    ActionSpec(
        "release_tractor",
        0.0,
        "share min(1 + a, 1) of the driver's pressure the tractor's modulator valves let through "
        "(a >= 0 all of it); any release below the road's limit is a deceleration deficit",
    ),
    ActionSpec("release_trailer", 0.0, "the same for the trailer's modulator valves"),
)
Act: Any = cast(Any, IntEnum)("Act", [(a.name.upper(), k) for k, a in enumerate(ACTIONS)])
N_ACT = len(ACTIONS)


def action_index() -> dict[str, int]:
    """Index of every action channel."""
    return {a.name: k for k, a in enumerate(ACTIONS)}


# ------------------------------------------------------------------------ the mirror image
#: The left-right reflection about the lane's centre line.  The truck, its brakes and its
#: sensors are symmetric, so the reflection of a trajectory is a trajectory of the reflected
#: road, load, event and initial state (``tests/envs/test_mirror.py`` checks it on the plant).
#: Entries that change sign under it (``kappa``: every preview entry):
MIRROR_ODD_OBS = ("ey", "epsi", "yaw_rate", "ay", "kappa", "delta", "psi", "psi_rate")
#: entries that trade places with their other side's; every other entry is unchanged (speed,
#: longitudinal acceleration, the treadle, the ABS flags and lamps, engine, retarder, radar)
MIRROR_SWAPPED_OBS = (
    ("pressure_steer_left", "pressure_steer_right"),
    ("pressure_drive_left", "pressure_drive_right"),
    ("pressure_trailer_left", "pressure_trailer_right"),
)
#: action channels that change sign (steering; differential braking left <-> right)
MIRROR_ODD_ACTIONS = ("steer", "yaw_brake")


def mirror_maps(names: list[str] | tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reflection of an observation with entry names ``names`` (:func:`obs_names`):
    ``(perm, sign, action_sign)`` with ``obs[..., perm] * sign`` the reflected observation and
    ``a * action_sign`` the reflected action (float32 signs)."""
    at = {n: k for k, n in enumerate(names)}
    if len(at) != len(names):
        raise ValueError(f"observation names {list(names)} repeat an entry")
    known = {e.name for e in OBSERVATION}
    base = [n.rsplit("_", 1)[0] if n not in known and n.rsplit("_", 1)[0] in known else n for n in names]
    unknown = sorted(set(base) - known)
    if unknown:
        raise ValueError(f"observation entries {unknown} are not v2 entries ({sorted(known)})")
    perm = np.arange(len(names), dtype=np.int64)
    sign = np.array([-1.0 if b in MIRROR_ODD_OBS else 1.0 for b in base], dtype=np.float32)
    for left, right in MIRROR_SWAPPED_OBS:
        if (left in at) != (right in at):
            raise ValueError(f"observation has one of {left!r} and {right!r} but not the other")
        if left in at:
            perm[at[left]], perm[at[right]] = at[right], at[left]
    action_sign = np.array([-1.0 if a.name in MIRROR_ODD_ACTIONS else 1.0 for a in ACTIONS], np.float32)
    return perm, sign, action_sign


class Termination(IntEnum):
    """Termination codes (``info["termination"]``); the first five are the v0/v1 codes."""

    NONE = 0
    JACKKNIFE = 1  #: articulation error beyond the limit, or a non-finite state
    SPIN_OUT = 2  #: tractor body slip beyond the limit
    LANE_DEPARTURE = 3  #: tractor cg or trailer axle beyond ``lane_limit``
    STOPPED = 4  #: at rest in the lane (a success where the driver brakes for a hazard: :func:`is_success`)
    COLLISION = 5  #: reached the hazard ahead faster than ``collision_speed`` above its own speed
    ROLLOVER = 6  #: every axle group has lifted its wheels on one side


TERMINATION_NAMES = tuple(t.name.lower() for t in Termination)
#: terminations that are failures (the rest: none, stopped)
FAILURES = frozenset({Termination.JACKKNIFE, Termination.SPIN_OUT, Termination.LANE_DEPARTURE,
                      Termination.COLLISION, Termination.ROLLOVER})  # fmt: skip


def is_success(termination: str, hazard: bool) -> bool:
    """Whether a v2 episode that ended with ``termination`` succeeded: it ran to its time limit
    (``"none"``), or it stopped in the lane in an episode whose driver brakes for a hazard
    (``hazard``: ``info["episode_draw"]["hazard_kind"] != "none"``).  The env ends every stop in
    the lane as ``"stopped"``; one without a hazard (the truck brought to rest on a clear road,
    which forfeits the rest of the episode at no penalty) is not a success: else stopping would
    be a way out of every hard episode."""
    return termination == "none" or (termination == "stopped" and hazard)


class R(IntEnum):
    """Per-step result slots of the compiled step (info keys: every slot but ``REWARD``)."""

    REWARD_LANE = 0
    REWARD_ARTICULATION = 1
    REWARD_SPEED = 2
    REWARD_DECEL = 3
    REWARD_ROLL = 4
    REWARD_STEER = 5
    REWARD_BRAKE = 6
    REWARD_TERMINAL = 7
    TERMINATION = 8
    TRAILER_OFFSET = 9  #: [m] trailer axle's lateral offset from the lane centre
    ARTICULATION_ERROR = 10  #: [rad] true articulation minus its steady value
    STEER_COMMAND = 11  #: [rad]
    WIND_FORCE = 12  #: [N]
    BRAKING = 13  #: 1.0 while the driver brakes
    COST = 14  #: the safety cost of the step (docs/env_v2.md)
    LTR = 15  #: largest |load transfer ratio| of the three groups
    DECEL_REQUEST = 16  #: [m/s^2] the driver's deceleration request, at most what the road allows
    DECEL_ACHIEVED = 17  #: [m/s^2] over the step
    DECEL_DEFICIT = 18  #: [m/s^2] max(0, request - achieved)
    SPEED_REFERENCE = 19  #: [m/s] the driver's intended speed
    HAZARD_GAP = 20  #: [m] distance from the truck's front to the hazard (inf: none)
    LOCKED = 21  #: bits of locked groups: 1 steer, 2 drive, 4 trailer
    ABS_ACTIVE = 22  #: bits of groups the ABS holds
    REWARD = 23


N_R = len(R)
STEP_INFO: dict[str, int] = {m.name.lower(): int(m) for m in R if m != R.REWARD}


class C(IntEnum):
    """Packed task constants of the v2 step."""

    DT = 0
    NSUB = 1
    STEER_CMD_MAX = 2
    LANE_LIMIT = 3
    W_LANE = 4
    W_ART = 5
    W_SPEED = 6
    W_DECEL = 7
    W_ROLL = 8
    W_STEER = 9
    W_RATE = 10
    W_BRAKE = 11
    JK_PEN = 12
    DEP_PEN = 13
    ROLL_PEN = 14
    COLL_PEN = 15
    STOP_SPEED = 16
    ERR_LIMIT = 17
    ABS_LIMIT = 18
    SPIN_TAN = 19
    DS = 20
    YAW_DEADBAND = 21
    AUTO_DECEL_MAX = 22
    COST_ART = 23
    COST_LANE = 24
    COST_LTR = 25
    COST_DECEL = 26  #: [m/s^2] deficit that costs 1
    LTR_FREE = 27  #: |LTR| below this is free of the roll term
    COLLISION_SPEED = 28
    ALPHA_TRACTOR = 29  #: lag factors of the chambers
    ALPHA_TRAILER = 30
    ABS_ETA = 31
    PEDAL_RATE = 32  #: [Pa per step] the driver's treadle rate
    CRUISE_GAIN = 33  #: [1/s] the cruise control's speed gain
    MAX_STEPS = 34
    DELAY_TRACTOR = 35  #: [steps] the chambers' dead time
    DELAY_TRAILER = 36
    SENSOR_RANGE = 37  #: [m] the forward radar's range (``forward_sensor``)
    TOFF_LANE = 38  #: 1: the trailer axle's offset on the lane behind the tractor (``trailer_offset``)


N_C = len(C)


class EV(IntEnum):
    """Per-episode constants of the driver, the hazard, the road and the truck (one row per env)."""

    U0 = 0  #: [m/s] cruise speed
    HAZ_KIND = 1  #: 0 none, 1 stopped vehicle or queue, 2 slower vehicle
    HAZ_T0 = 2  #: [s] when the hazard becomes relevant
    HAZ_GAP = 3  #: [m] its distance ahead of the truck's front then
    HAZ_SPEED = 4  #: [m/s] its speed
    REACT = 5  #: [s] the driver's brake reaction time
    MARGIN = 6  #: [m] the gap the driver aims to stop (or follow) at
    PANIC = 7  #: [m/s^2] requests above this make the driver stamp (full application)
    A_CAP = 8  #: [m/s^2] the deceleration the truck can reach on this road (ABS at the limit)
    MASS = 9  #: [kg] combination mass (the driver knows the load)
    GAIN = 10  #: [N/Pa] sum of the groups' brake gains
    PUSHOUT = 11  #: [Pa]
    P_FULL = 12  #: [Pa] full application
    RET_T0 = 13  #: retarder use: start [s], duration [s], force [N]
    RET_DUR = 14
    RET_FORCE = 15
    GUST_T0 = 16  #: side gust (1 - cos): start [s], duration [s], peak force [N]
    GUST_DUR = 17
    GUST_FORCE = 18
    ABS_STEER = 19  #: 1 where the group's ABS works
    ABS_DRIVE = 20
    ABS_TRAILER = 21
    FRONT = 22  #: [m] tractor cg to its front
    POWER = 23  #: [W] engine power at the wheels
    GAWR_STEER = 24  #: [N] GAWR weights of the groups (brake sizes)
    GAWR_DRIVE = 25
    GAWR_TRAILER = 26
    PSI_Q = 27  #: steady articulation psi_ss = (-l_eff + q U^2) kappa [s^2/m^2]
    L_EFF = 28  #: [m]
    L_T = 29  #: [m] fifth wheel to trailer tandem
    D = 30  #: [m] tractor cg to fifth wheel
    L_REAR = 31  #: [m] tractor cg to trailer tandem
    BIAS = 32  #: [rad] hitch-angle sensor bias of the episode
    RET_MAX = 33  #: [N] the retarder's maximum (observation scale)


N_EV = len(EV)


class DRV(IntEnum):
    """The driver's state (one row per env)."""

    PHASE = 0  #: 0 cruising, 1 reacting, 2 braking, 3 following a slower vehicle
    HAZ_S = 1  #: [m] arc length of the hazard's rear when it became relevant
    A_PLAN = 2  #: [m/s^2] the deceleration the driver planned at the start of braking
    U_BRAKE = 3  #: [m/s] speed then
    T_BRAKE = 4  #: [s] time then
    A_REQ = 5  #: [m/s^2] the current request
    U_REF = 6  #: [m/s] the intended speed
    PEDAL = 7  #: [Pa] treadle pressure
    DRIVE = 8  #: [N] engine drive force
    RETARDER = 9  #: [N]
    GAP = 10  #: [m] to the hazard
    PANIC = 11  #: 1.0 after a panic application
    U_PREV = 12  #: [m/s] speed at the start of the step


N_DRV = len(DRV)


class BRK(IntEnum):
    """Brake state per env: chamber pressures, lock flags, ABS activity, the pressure the ABS
    lets through (6 sides each) and each side's delay line of commanded pressures."""

    PRESSURE = 0  #: 0..5
    LOCK = 6  #: 6..11
    ACTIVE = 12  #: 12..17
    APPLIED = 18  #: 18..23
    LINE = 24  #: 24.. : LINE_LEN entries per side, the oldest first


LINE_LEN = 4  #: the longest dead time in control steps
N_BRK = int(BRK.LINE) + 6 * LINE_LEN
HISTORY = 200  #: steps of articulation history for the event classification (as v1)
