"""The steer inputs of the thesis manoeuvres: the step steer of the constant-radius turn, the
single-period sine steer of the lane change, and :class:`SteerProfile`, a profile with the times an
integrator must not step across.

Also the bounds every manoeuvre's inputs are checked against (:data:`MAX_STEER`,
:data:`MAX_DURATION`) and the check itself, shared by the integration and the simulations.
:mod:`trailer_env.analysis.manoeuvres` re-exports the public names.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

MANOEUVRES = ("constant-turn", "lane-change")  #: manoeuvre names accepted everywhere
MAX_STEER = math.pi / 4  #: [rad] bound on |road-wheel angle| (45 deg, beyond any lock angle)
MAX_DURATION = 3600.0  #: [s]


def _check(name: str, value: Any, lo: float, hi: float, *, lo_open: bool = False, unit: str = "") -> float:
    """``float(value)`` if finite and in the range, else a ValueError naming both."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} is not a number") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise ValueError(
            f"{name}={value!r}{' ' + unit if unit else ''} is outside the allowed range "
            f"{bracket}{lo:g}, {hi:g}]"
        )
    return v


# ---------------------------------------------------------------------------------------------
# Steer profiles
# ---------------------------------------------------------------------------------------------
def _scalar_or_array(x: np.ndarray) -> np.ndarray | float:
    return float(x) if x.ndim == 0 else x


def step_steer(t: ArrayLike, amplitude: float, t0: float = 0.0, ramp: float = 0.0) -> np.ndarray | float:
    """Step (optionally ramped) steer for the constant-radius turn (thesis Fig. B-4).

    ``delta(t) = 0`` for ``t < t0``; ``A (t - t0) / ramp`` for ``t0 <= t < t0 + ramp``;
    ``A`` for ``t >= t0 + ramp`` (with ``ramp = 0`` a pure step, ``delta(t0) = A``).

    :param t: time(s) [s], float or array
    :param amplitude: final road-wheel angle ``A`` [rad], + left
    :param t0: start of the steer [s], >= 0
    :param ramp: duration of the linear ramp to ``A`` [s], >= 0
    :return: ``delta`` [rad], a float for a scalar ``t``, else an array shaped like ``t``
    """
    t0 = _check("t0", t0, 0.0, MAX_DURATION, unit="s")
    ramp = _check("ramp", ramp, 0.0, MAX_DURATION, unit="s")
    t = np.asarray(t, dtype=float)
    if ramp > 0.0:
        frac = np.clip((t - t0) / ramp, 0.0, 1.0)
    else:
        frac = (t >= t0).astype(float)
    return _scalar_or_array(float(amplitude) * frac)


def single_sine_steer(
    t: ArrayLike, amplitude: float, period: float = 2.5, t0: float = 0.5
) -> np.ndarray | float:
    """One full sine period of steer, the lane change (thesis Figs B-1..B-3).

    ``delta(t) = A sin(2 pi (t - t0) / T)`` for ``t0 <= t <= t0 + T``, zero elsewhere: left for
    the first half period, right for the second.  The thesis gives no profile; ``T = 2.5 s``
    (0.4 Hz) is the single-period sine steer of ISO 14791's single lane change, the test input
    for rearward amplification.

    :param t: time(s) [s], float or array
    :param amplitude: peak road-wheel angle ``A`` [rad], + left first
    :param period: duration ``T`` of the one sine period [s], > 0
    :param t0: start of the steer [s], >= 0
    :return: ``delta`` [rad], a float for a scalar ``t``, else an array shaped like ``t``
    """
    period = _check("period", period, 0.0, MAX_DURATION, lo_open=True, unit="s")
    t0 = _check("t0", t0, 0.0, MAX_DURATION, unit="s")
    t = np.asarray(t, dtype=float)
    on = (t >= t0) & (t <= t0 + period)
    return _scalar_or_array(np.where(on, float(amplitude) * np.sin(2 * np.pi * (t - t0) / period), 0.0))


@dataclass(frozen=True)
class SteerProfile:
    """A steer input ``delta(t)`` with the times an integrator must not step across."""

    manoeuvre: str  #: one of :data:`MANOEUVRES`
    function: Callable[[ArrayLike], np.ndarray | float]  #: ``t -> delta`` [rad]
    breakpoints: tuple[float, ...]  #: [s] kinks or jumps of the profile
    time_scale: float  #: [s] shortest feature of the profile (``inf`` for a pure step)

    def __call__(self, t: ArrayLike) -> np.ndarray | float:
        """``delta(t)`` [rad]."""
        return self.function(t)


_PROFILE_OPTIONS = {"constant-turn": ("t0", "ramp"), "lane-change": ("period", "t0")}


def steer_profile(manoeuvre: str, amplitude: float, **profile_kwargs: float) -> SteerProfile:
    """The steer input of a named manoeuvre.

    :param manoeuvre: ``"constant-turn"`` (:func:`step_steer`) or ``"lane-change"``
        (:func:`single_sine_steer`)
    :param amplitude: steer amplitude [rad], + left
    :param profile_kwargs: options of the profile function (``t0``, ``ramp`` / ``period``, ``t0``)
    """
    if manoeuvre not in MANOEUVRES:
        raise ValueError(f"unknown manoeuvre {manoeuvre!r}; choose from {', '.join(MANOEUVRES)}")
    amplitude = _check("steer amplitude", amplitude, -MAX_STEER, MAX_STEER, unit="rad")
    allowed = _PROFILE_OPTIONS[manoeuvre]
    bad = sorted(set(profile_kwargs) - set(allowed))
    if bad:
        raise ValueError(
            f"unknown option(s) {', '.join(bad)} for manoeuvre {manoeuvre!r}; allowed: {', '.join(allowed)}"
        )
    if manoeuvre == "constant-turn":
        fn = functools.partial(step_steer, amplitude=amplitude, **profile_kwargs)
        fn(t=0.0)  # validates the options
        t0, ramp = float(profile_kwargs.get("t0", 0.0)), float(profile_kwargs.get("ramp", 0.0))
        return SteerProfile(manoeuvre, fn, (t0, t0 + ramp), ramp if ramp > 0 else math.inf)
    fn = functools.partial(single_sine_steer, amplitude=amplitude, **profile_kwargs)
    fn(t=0.0)
    t0, period = float(profile_kwargs.get("t0", 0.5)), float(profile_kwargs.get("period", 2.5))
    return SteerProfile(manoeuvre, fn, (t0, t0 + period), period)
