"""Integration of a manoeuvre's equations of motion over its output times: the time grid, and
:func:`integrate_piecewise`, which restarts the solver at each kink or jump of the steer profile
and can stop on a terminal event.

:mod:`trailer_env.analysis.manoeuvres` re-exports the public names.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp

from trailer_env.analysis.steer_profiles import MAX_DURATION, SteerProfile, _check

RTOL, ATOL = 1e-9, 1e-12  #: solve_ivp tolerances


# ---------------------------------------------------------------------------------------------
# Integration
# ---------------------------------------------------------------------------------------------
def time_grid(duration: float, dt: float) -> np.ndarray:
    """Output times ``0, dt, ..., duration`` (``duration`` rounded to a whole number of ``dt``).

    :param duration: [s], in (0, 3600]
    :param dt: sample interval [s], in (0, duration]
    """
    duration = _check("duration", duration, 0.0, MAX_DURATION, lo_open=True, unit="s")
    dt = _check("dt", dt, 0.0, duration, lo_open=True, unit="s")
    n = int(round(duration / dt))
    return np.arange(n + 1) * dt


class Integrated(NamedTuple):
    """Result of :func:`integrate_piecewise`."""

    t: np.ndarray  #: (m,) the output times reached; with a stop, then the stop time
    y: np.ndarray  #: (m, len(y0)) the states at ``t``
    stop_time: float | None  #: [s] when ``stop_when`` reached zero (None: ran to the end)


def integrate_piecewise(
    rhs: Callable[[float, np.ndarray, float], np.ndarray],
    y0: np.ndarray,
    t_eval: np.ndarray,
    profile: SteerProfile,
    *,
    method: str = "DOP853",
    stop_when: Callable[[float, np.ndarray], float] | None = None,
) -> Integrated:
    """Integrate ``ydot = rhs(t, y, delta(t))`` over ``t_eval``, restarting at each breakpoint.

    The profile's jumps and kinks are integration boundaries, so no step straddles them; inside a
    segment the steer is evaluated just left of the segment end (a step at ``t0`` acts from ``t0``
    on).  ``max_step`` is 1/40 of the profile's time scale (at most 1/50 of the run).

    :param rhs: ``(t, y, delta) -> ydot``, must not modify ``y``
    :param y0: initial state
    :param t_eval: increasing output times starting at the initial time
    :param profile: steer input
    :param method: a :func:`scipy.integrate.solve_ivp` method
    :param stop_when: ``(t, y) -> g``, positive at ``y0``: the integration ends where ``g`` reaches
        zero (a terminal :func:`~scipy.integrate.solve_ivp` event), the result then holds the
        output times before it and the stop time with its state
    :return: the output times reached, the states there and the stop time
    """
    t_eval = np.asarray(t_eval, dtype=float)
    t_start, t_end = float(t_eval[0]), float(t_eval[-1])
    max_step = min(profile.time_scale / 40.0, (t_end - t_start) / 50.0)
    edges = [t_start, *sorted(b for b in set(profile.breakpoints) if t_start < b < t_end), t_end]
    out = np.empty((t_eval.size, np.size(y0)))
    y = np.array(y0, dtype=float)
    events = None
    if stop_when is not None:

        def event(t: float, yy: np.ndarray) -> float:
            return stop_when(t, yy)

        event.terminal = True  # type: ignore[attr-defined]
        events = [event]
    for k, (ta, tb) in enumerate(itertools.pairwise(edges)):
        last = k == len(edges) - 2
        mask = (t_eval >= ta) & ((t_eval <= tb) if last else (t_eval < tb))
        t_left = tb - 1e-9 * (tb - ta)

        def seg_rhs(t: float, yy: np.ndarray, _ta: float = ta, _tl: float = t_left) -> np.ndarray:
            return rhs(t, yy, float(profile(min(max(t, _ta), _tl))))

        t_seg = t_eval[mask]
        if t_seg.size == 0 or t_seg[-1] < tb:
            t_seg = np.append(t_seg, tb)  # also report the segment's end state
        sol = solve_ivp(
            seg_rhs,
            (ta, tb),
            y,
            method=method,
            t_eval=t_seg,
            rtol=RTOL,
            atol=ATOL,
            max_step=max_step,
            events=events,
        )
        if not sol.success:
            raise RuntimeError(f"integration failed on [{ta:g}, {tb:g}] s: {sol.message}")
        if sol.status == 1:  # the stop event
            t_stop = float(sol.t_events[0][0])
            n_before = int(np.count_nonzero(t_eval < t_stop))
            n_seg = n_before - int(np.count_nonzero(t_eval < ta))
            idx = np.flatnonzero(mask)[:n_seg]
            out[idx] = sol.y.T[:n_seg]
            t_out = np.append(t_eval[:n_before], t_stop)
            y_out = np.vstack([out[:n_before], sol.y_events[0][0]])
            return Integrated(t_out, y_out, t_stop)
        out[mask] = sol.y.T[: int(mask.sum())]
        y = sol.y[:, -1]
    return Integrated(t_eval, out, None)
