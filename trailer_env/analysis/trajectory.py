"""The result of a simulated manoeuvre: :class:`Trajectory` (body states, global paths of the
tractor, hitch and trailer), its construction from any model's states, the first crossing of a
level, and the CSV file of the paths.

:mod:`trailer_env.analysis.manoeuvres` re-exports the public names.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from trailer_env._io import atomic_path
from trailer_env.physics import kinematics
from trailer_env.physics.linear import LinState
from trailer_env.physics.params import VehicleParams

CSV_COLUMNS = (
    "t",
    "x_tractor",
    "y_tractor",
    "x_hitch",
    "y_hitch",
    "x_trailer",
    "y_trailer",
    "articulation",
)  #: header of :func:`trajectory_to_csv` (SI units, radians)
ARTICULATION_MARKS_DEG = (15.0, 30.0)  #: [deg] |articulation| levels whose crossing times are reported


# ---------------------------------------------------------------------------------------------
# Trajectory
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Trajectory:
    """A simulated manoeuvre, sampled at the times ``t`` (all arrays read-only, SI units).

    ``states`` holds the body-axis state in :class:`~trailer_env.physics.linear.LinState` order
    ``[V1, r1, r2, psi]``; ``X, Y, theta1`` the tractor cg and heading in the global frame;
    hitch and trailer cg follow from thesis Eq. 3.5-3.8.  ``speed`` is the forward speed at each
    sample (constant for the linear model; a model with braking may vary it).
    """

    t: np.ndarray  #: (n,) [s]
    states: np.ndarray  #: (n, 4) [m/s, rad/s, rad/s, rad]
    steer: np.ndarray  #: (n,) front road-wheel angle [rad]
    X: np.ndarray  #: (n,) tractor cg [m]
    Y: np.ndarray  #: (n,) tractor cg [m]
    theta1: np.ndarray  #: (n,) tractor heading [rad]
    x_hitch: np.ndarray  #: (n,) [m]
    y_hitch: np.ndarray  #: (n,) [m]
    x_trailer: np.ndarray  #: (n,) trailer cg [m]
    y_trailer: np.ndarray  #: (n,) trailer cg [m]
    articulation: np.ndarray  #: (n,) psi = theta2 - theta1 [rad]
    speed: np.ndarray  #: (n,) forward speed U [m/s]
    preset: str  #: name of the parameter set
    model: str  #: e.g. "linear"
    manoeuvre: str  #: one of :data:`MANOEUVRES`
    #: why the simulation ended before the requested duration ("" if it did not)
    stop_reason: str = ""
    #: terminal stability event (:class:`trailer_env.physics.jackknife.Event` name, lower case)
    #: when the model classifies one ("" if it does not, "none" if none happened)
    event: str = ""
    event_time: float | None = None  #: [s] time the event's terminal criterion was met

    def __post_init__(self) -> None:
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if n < 1:
            raise ValueError(f"Trajectory: t must be a non-empty 1-D array, got shape {np.shape(self.t)}")
        for name in (
            "t",
            "states",
            "steer",
            "X",
            "Y",
            "theta1",
            "x_hitch",
            "y_hitch",
            "x_trailer",
            "y_trailer",
            "articulation",
            "speed",
        ):
            arr = np.array(getattr(self, name), dtype=float)  # private copy
            want = (n, len(LinState)) if name == "states" else (n,)
            if arr.shape != want:
                raise ValueError(f"Trajectory: {name} has shape {arr.shape}, expected {want}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def theta2(self) -> np.ndarray:
        """Trailer heading ``theta1 + psi`` [rad]."""
        return kinematics.trailer_heading(self.theta1, self.articulation)

    @property
    def yaw_rate(self) -> np.ndarray:
        """Tractor yaw rate r1 [rad/s]."""
        return self.states[:, LinState.R1]

    def articulation_crossing(self, level_deg: float) -> float | None:
        """First time [s] ``|articulation|`` reaches ``level_deg`` (linear interpolation), or None."""
        return crossing_time(self.t, np.abs(self.articulation), math.radians(level_deg))

    def summary(self) -> dict[str, float | str | None]:
        """Headline numbers: final heading, peak |articulation|, final lateral offset, and more.

        Also the times ``|articulation|`` crossed :data:`ARTICULATION_MARKS_DEG` (None: never),
        the stop reason and the classified event (see the fields of the same names).
        """
        marks: dict[str, float | str | None] = {
            f"articulation_{level:g}deg_time_s": self.articulation_crossing(level)
            for level in ARTICULATION_MARKS_DEG
        }
        return {
            "duration_s": float(self.t[-1] - self.t[0]),
            "final_heading_deg": math.degrees(float(self.theta1[-1])),
            "final_articulation_deg": math.degrees(float(self.articulation[-1])),
            "peak_articulation_deg": math.degrees(float(np.max(np.abs(self.articulation)))),
            "peak_yaw_rate_deg_s": math.degrees(float(np.max(np.abs(self.yaw_rate)))),
            "final_x_m": float(self.X[-1]),
            "final_y_m": float(self.Y[-1]),
            "final_trailer_offset_m": float(self.y_trailer[-1] - self.Y[-1]),
            **marks,
            "stop_reason": self.stop_reason,
            "event": self.event,
            "event_time_s": self.event_time,
        }


def crossing_time(t: ArrayLike, values: ArrayLike, level: float) -> float | None:
    """First time ``values`` reaches ``level`` (interpolated between samples), or None if never.

    :param t: increasing sample times (n,) [s]
    :param values: samples (n,)
    :param level: the threshold
    """
    t, v = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    hit = np.flatnonzero(v >= level * (1.0 - 1e-12))  # a stop exactly at the level counts
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0 or v[k] == v[k - 1]:
        return float(t[k])
    return float(t[k - 1] + (level - v[k - 1]) / (v[k] - v[k - 1]) * (t[k] - t[k - 1]))


def trajectory_from_states(
    params: VehicleParams,
    t: np.ndarray,
    states: np.ndarray,
    steer: np.ndarray,
    X: np.ndarray,
    Y: np.ndarray,
    theta1: np.ndarray,
    speed: np.ndarray | float,
    *,
    model: str,
    manoeuvre: str,
    **extra: Any,
) -> Trajectory:
    """Build a :class:`Trajectory` from body states and the tractor's global pose (any model).

    :param params: vehicle parameters (``d`` and ``e`` place hitch and trailer, Eq. 3.5-3.8)
    :param t: sample times (n,) [s]
    :param states: (n, 4) ``[V1, r1, r2, psi]``
    :param steer: (n,) road-wheel angle [rad]
    :param X: (n,) tractor cg [m]
    :param Y: (n,) tractor cg [m]
    :param theta1: (n,) tractor heading [rad]
    :param speed: forward speed [m/s], a float or (n,)
    :param model: model name recorded in the trajectory
    :param manoeuvre: manoeuvre name recorded in the trajectory
    :param extra: the optional fields ``stop_reason``, ``event``, ``event_time``
    """
    states = np.asarray(states, dtype=float)
    psi = states[:, LinState.PSI]
    xh, yh = kinematics.hitch_position(X, Y, theta1, params)  # Eq. 3.5/3.6
    xt, yt = kinematics.trailer_position(X, Y, theta1, psi, params)  # Eq. 3.7/3.8
    return Trajectory(
        t=t,
        states=states,
        steer=steer,
        X=X,
        Y=Y,
        theta1=theta1,
        x_hitch=xh,
        y_hitch=yh,
        x_trailer=xt,
        y_trailer=yt,
        articulation=psi,
        speed=np.broadcast_to(np.asarray(speed, dtype=float), np.shape(t)),
        preset=params.name,
        model=model,
        manoeuvre=manoeuvre,
        **extra,
    )


# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------
def trajectory_to_csv(traj: Trajectory, path: str | os.PathLike) -> Path:
    """Write the global paths as CSV with the columns :data:`CSV_COLUMNS`, atomically.

    The file is written to a temporary file in the target directory and moved into place with
    :func:`os.replace`, so a reader never sees a partial file.

    :param traj: the trajectory
    :param path: output file; its directory must exist
    :return: the path written
    """
    path = Path(path)
    data = np.column_stack(
        [
            traj.t,
            traj.X,
            traj.Y,
            traj.x_hitch,
            traj.y_hitch,
            traj.x_trailer,
            traj.y_trailer,
            traj.articulation,
        ]
    )
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        np.savetxt(fh, data, fmt="%.12g", delimiter=",", header=",".join(CSV_COLUMNS), comments="")
    return path
