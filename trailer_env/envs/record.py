"""The v1 episode record (``info["episode_draw"]``), written once: its keys, their types, and the
number row both v1 resets fill.

A v1 episode's draw is a row of numbers laid out by :class:`Rec` (names as indices: the load and
friction class, the sway mode and the locked group as codes; a quantity there is none of as
NaN or an off flag).  The Python draw fills one from its
:class:`~trailer_env.envs.episode.EpisodeDraw` (``EpisodeDraw.row``), the compiled reset
(:mod:`trailer_env.envs.compiled.reset`) one per sub-env.  From rows, :func:`columns` builds the
records of many sub-envs key by key (the vector env's infos) and :func:`record` the record of
one (the same values: ``tests/envs/test_compiled_reset.py``), with the keys and value types of
:data:`SCHEMA`: so the two resets and the vector env's infos cannot disagree on a key, its
order or its type.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any

import numpy as np

LOAD_CLASSES = ("empty", "light", "normal", "rear")
MU_CLASS_NAMES = ("dry", "wet", "snow", "ice")
AXLE_GROUPS = ("front", "drive", "trailer")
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
N_BEFORE_ROAD, N_AFTER_ROAD = 8, 15  #: uniforms the v1 draw takes before and after the road seed
MODES = (None, "oscillatory", "divergent")  #: codes of ``Rec.MODE``
LOCKS = (None, "drive", "trailer")  #: codes of ``Rec.LOCK``
REAR = LOAD_CLASSES.index("rear")


class Rec(IntEnum):
    """Columns of an episode's record row."""

    CLS = 0  #: load class (index of ``LOAD_CLASSES``)
    MASS = 1  #: payload [kg]
    CG = 2  #: payload cg [m behind the kingpin]
    LEN = 3  #: payload extent [m]
    M2 = 4
    E = 5
    I2 = 6
    H = 7
    CF = 8
    CR = 9
    CT = 10
    MU_K = 11  #: friction class (index of ``MU_CLASS_NAMES``)
    MU = 12
    SPEED = 13  #: the uniform speed draw, then (the compiled finish) the episode's speed
    FACTOR = 14  #: the sway-speed factor
    INVALID = 15  #: 1: the load or the vehicle fails a check (the Python path raises its error)
    CRIT = 16  #: critical speed [m/s] of a rear load (NaN: none, or not a rear load)
    MODE = 17  #: code of ``MODES``
    SHARPEST = 18
    OFFTRACK = 19
    FLATTENED = 20
    EY0 = 21
    EPSI0 = 22
    PSI0 = 23
    GUST_ON = 24
    GUST_START = 25
    GUST_DUR = 26
    GUST_FORCE = 27
    BRAKE_ON = 28
    BRAKE_START = 29
    BRAKE_DUR = 30
    P_FRONT = 31
    P_DRIVE = 32
    P_TRAILER = 33
    LOCK = 34  #: code of ``LOCKS``
    IN_BEND = 35
    BIAS = 36
    CRIT_GIVEN = 37  #: 0: the compiled finish searches the critical speed; 1: given; -1: left to Python
    W = 38  #: the uniforms drawn after the road seed, W .. W + N_AFTER_ROAD - 1


N_REC = int(Rec.W) + N_AFTER_ROAD

#: the record's keys in their order, each with the one type of its value in every episode
SCHEMA: dict[str, type] = {
    "load_class": str,
    "payload_mass": float,
    "payload_cg": float,
    "payload_length": float,
    "trailer_mass": float,
    "trailer_e": float,
    "trailer_h": float,
    "trailer_I2": float,
    "mu_class": str,
    "mu": float,
    "speed": float,
    "gust": tuple,
    "gust_per_trailer_mass": float,
    "brake_start": float,
    "brake_duration": float,
    "brake_pressure": tuple,
    "lock_axle": str,
    "brake_in_bend": bool,
    "articulation_bias": float,
    "critical_speed": float,
    "critical_mode": str,
    "above_critical_speed": bool,
    "sharpest_bend": float,
    "steady_offtracking": float,
    "bends_flattened": int,
}
#: the keys that are one column of the row, as it is
_PLAIN = {
    "payload_mass": Rec.MASS,
    "payload_cg": Rec.CG,
    "payload_length": Rec.LEN,
    "trailer_mass": Rec.M2,
    "trailer_e": Rec.E,
    "trailer_h": Rec.H,
    "trailer_I2": Rec.I2,
    "mu": Rec.MU,
    "speed": Rec.SPEED,
    "articulation_bias": Rec.BIAS,
    "sharpest_bend": Rec.SHARPEST,
    "steady_offtracking": Rec.OFFTRACK,
    "bends_flattened": Rec.FLATTENED,
}
_MODE_NAMES = tuple(NONE if m is None else m for m in MODES)
_LOCK_NAMES = tuple(NONE if m is None else m for m in LOCKS)
_SCALAR = {float: float, int: int, bool: bool, str: str, tuple: tuple}


def columns(r: np.ndarray) -> dict[str, Any]:
    """The records of the rows ``r`` (2-D, one row per episode) key by key, in :data:`SCHEMA`'s
    order: an array for a number key, a list for the others."""

    def col(c: int) -> list[Any]:
        return r[:, c].tolist()

    gust_on, brake_on = r[:, Rec.GUST_ON] != 0.0, r[:, Rec.BRAKE_ON] != 0.0
    crit, speed = r[:, Rec.CRIT], r[:, Rec.SPEED]
    gusts = zip(gust_on.tolist(), col(Rec.GUST_START), col(Rec.GUST_DUR), col(Rec.GUST_FORCE), strict=True)
    brakes = list(zip(
        brake_on.tolist(), col(Rec.P_FRONT), col(Rec.P_DRIVE), col(Rec.P_TRAILER), col(Rec.LOCK),
        col(Rec.IN_BEND), strict=True,
    ))  # fmt: skip
    derived = {
        "load_class": [LOAD_CLASSES[int(x)] for x in col(Rec.CLS)],
        "mu_class": [MU_CLASS_NAMES[int(x)] for x in col(Rec.MU_K)],
        "gust": [(s, d, f) if on else NO_EVENT for on, s, d, f in gusts],
        "gust_per_trailer_mass": np.where(gust_on, r[:, Rec.GUST_FORCE] / r[:, Rec.M2], 0.0),
        "brake_start": np.where(brake_on, r[:, Rec.BRAKE_START], np.inf),
        "brake_duration": np.where(brake_on, r[:, Rec.BRAKE_DUR], 0.0),
        "brake_pressure": [(f, d, t) if on else (0.0, 0.0, 0.0) for on, f, d, t, _, _ in brakes],
        "lock_axle": [_LOCK_NAMES[int(k)] if on else NONE for on, _, _, _, k, _ in brakes],
        "brake_in_bend": [bool(b) and on for on, _, _, _, _, b in brakes],
        "critical_speed": np.where(np.isnan(crit), np.inf, crit),
        "critical_mode": [_MODE_NAMES[int(x)] for x in col(Rec.MODE)],
        "above_critical_speed": (speed > crit).tolist(),  # False where there is none (NaN)
    }
    return {key: r[:, _PLAIN[key]] if key in _PLAIN else derived[key] for key in SCHEMA}


def record(row: np.ndarray) -> dict[str, Any]:
    """The record of one row: :func:`columns`' values for it, as Python numbers of
    :data:`SCHEMA`'s types (read from the row's list: a single env builds one at every reset,
    where :func:`columns`' array operations would cost several times more)."""
    r = row.tolist()
    gust_on, brake_on = r[Rec.GUST_ON] != 0.0, r[Rec.BRAKE_ON] != 0.0
    crit, speed = r[Rec.CRIT], r[Rec.SPEED]
    derived = {
        "load_class": LOAD_CLASSES[int(r[Rec.CLS])],
        "mu_class": MU_CLASS_NAMES[int(r[Rec.MU_K])],
        "gust": (r[Rec.GUST_START], r[Rec.GUST_DUR], r[Rec.GUST_FORCE]) if gust_on else NO_EVENT,
        "gust_per_trailer_mass": r[Rec.GUST_FORCE] / r[Rec.M2] if gust_on else 0.0,
        "brake_start": r[Rec.BRAKE_START] if brake_on else math.inf,
        "brake_duration": r[Rec.BRAKE_DUR] if brake_on else 0.0,
        "brake_pressure": (r[Rec.P_FRONT], r[Rec.P_DRIVE], r[Rec.P_TRAILER]) if brake_on else (0.0, 0.0, 0.0),
        "lock_axle": _LOCK_NAMES[int(r[Rec.LOCK])] if brake_on else NONE,
        "brake_in_bend": bool(r[Rec.IN_BEND]) and brake_on,
        "critical_speed": math.inf if crit != crit else crit,
        "critical_mode": _MODE_NAMES[int(r[Rec.MODE])],
        "above_critical_speed": speed > crit,  # False where there is none (NaN)
    }
    return {
        key: _SCALAR[kind](r[_PLAIN[key]]) if key in _PLAIN else derived[key] for key, kind in SCHEMA.items()
    }
