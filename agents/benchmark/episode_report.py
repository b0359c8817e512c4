"""The one-episode report of ``trailer-env evaluate``: ``episode.csv``, ``metrics.json`` and plots.

:func:`write_report` writes, for one recorded episode (:func:`agents.benchmark.evaluation.run_episode`)
and its metrics (:func:`agents.benchmark.evaluation.measure`): ``episode.csv`` (time, every
observation, the action, the reward, the trailer-axle offset, the articulation error, the true
state, the global positions of :func:`trajectory` and the termination per step),
``metrics.json`` and the plots ``timeseries.png`` and ``trajectory.png``
(:func:`write_plots`), every file atomically.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.benchmark.evaluation import unwrapped
from trailer_env._io import atomic_write, json_text

__all__ = ["trajectory", "episode_events", "episode_csv", "write_plots", "write_report"]


def trajectory(env: Any, infos: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Global ``x, y`` of the tractor cg and the trailer axle, and the lane centre, from the true state.

    Nonlinear model: the state's global ``x, y, theta1``.  Linear model: the road centreline
    (:func:`trailer_env.physics.road.centreline` of the episode's curvature) at arc length ``s``, offset
    by ``ey`` along its normal, tractor heading = lane heading + ``epsi``.  Trailer axle:
    hitch ``d`` behind the tractor cg, then ``e + h`` along the trailer heading ``theta1 + psi``.
    The lane edges (``edge_left_*``, ``edge_right_*``) are the centreline offset by
    ``+- lane_limit`` along its normal, the bounds of the env's lane-departure test.
    """
    from trailer_env.physics.road import centreline

    u = env.unwrapped
    core = u.core
    p = core.full if hasattr(core, "full") else core.params[0]  # v2: the episode's plane parameters
    K = core.K[0]
    ds = u.config.road_ds
    xc, yc, hc = centreline(K, ds)
    sgrid = np.arange(K.size) * ds
    st = [f["state"] for f in infos]
    if "x" in st[0]:
        x = np.array([s["x"] for s in st])
        y = np.array([s["y"] for s in st])
        th = np.array([s["theta1"] for s in st])
    else:
        s = np.array([f["s"] for f in st])
        ey = np.array([f["ey"] for f in st])
        h = np.interp(s, sgrid, hc)
        x = np.interp(s, sgrid, xc) - ey * np.sin(h)
        y = np.interp(s, sgrid, yc) + ey * np.cos(h)
        th = h + np.array([f["epsi"] for f in st])
    psi = np.array([f["psi"] for f in st])
    hx, hy = x - p.d * np.cos(th), y - p.d * np.sin(th)
    l2 = p.e + p.h  # trailer wheelbase (the payload moves e and h, not their sum)
    tx, ty = hx - l2 * np.cos(th + psi), hy - l2 * np.sin(th + psi)
    smax = max(float(np.max([f["s"] for f in st])), 1.0)
    m = sgrid <= smax + 20.0
    lim = float(u.config.lane_limit)
    nx, ny = -np.sin(hc[m]), np.cos(hc[m])  # left normal of the centreline
    return {
        "x": x,
        "y": y,
        "trailer_x": tx,
        "trailer_y": ty,
        "lane_x": xc[m],
        "lane_y": yc[m],
        "edge_left_x": xc[m] + lim * nx,
        "edge_left_y": yc[m] + lim * ny,
        "edge_right_x": xc[m] - lim * nx,
        "edge_right_y": yc[m] - lim * ny,
    }


def episode_events(draw: dict[str, Any]) -> list[tuple[str, float, float]]:
    """``(label, start, end)`` [s] of the gust and the braking of an episode (``info["episode_draw"]``)."""
    events = []
    gust = draw.get("gust")
    if gust is not None and gust[0] == gust[0]:  # None or NaNs: no gust
        start, duration, force = draw["gust"][:3]
        events.append((f"gust {force / 1000:+.1f} kN", float(start), float(start + duration)))
    from trailer_env.envs.episode import brake_event

    b = brake_event(draw) if "brake_start" in draw else draw.get("brake")
    if isinstance(b, dict):  # v1: the pneumatic driver's target pressures per axle group
        groups = [g for g, x in zip(("front", "drive", "trailer"), b["pressure"], strict=True) if x > 0]
        label = f"braking {'+'.join(groups) or 'none'} {max(b['pressure']):.2f}"
        events.append((label, float(b["start"]), float(b["start"] + b["duration"])))
    elif b is not None and b[0] == b[0]:  # v0: None or NaNs, no braking
        start, duration, axle, demand = b[:4]
        events.append((f"braking {axle} {demand:.2f}", float(start), float(start + duration)))
    return events


def episode_csv(env: gym.Env, rec: dict[str, Any], traj: dict[str, np.ndarray]) -> str:
    """The text of ``episode.csv``: one row per step (the reset first), module docstring."""
    u = unwrapped(env)
    lay, dt = u.obs_index, u.config.dt
    obs_names = sorted(lay, key=lay.__getitem__)
    chans = sorted(u.action_index, key=u.action_index.__getitem__)
    # one channel: "action" (v0); several: one column per channel, by name (v1, v2)
    act_cols = ["action"] if len(chans) == 1 else [f"action_{c}" for c in chans]
    acts = np.asarray(rec.get("action_channels", np.asarray(rec["actions"]).reshape(-1, 1)))
    cols = (
        ["t"]
        + obs_names
        + act_cols
        + ["reward", "trailer_offset", "articulation_error"]
        + [f"state_{k}" for k in rec["infos"][0]["state"]]
        + ["x", "y", "trailer_x", "trailer_y", "termination"]
    )
    lines = [",".join(cols)]
    T = len(rec["actions"])
    for k in range(T + 1):
        f = rec["infos"][k]
        row = [f"{k * dt:.6g}"] + [f"{v:.6g}" for v in rec["obs"][k]]
        row += (
            [f"{v:.6g}" for v in acts[k - 1]]
            + [
                f"{rec['rewards'][k - 1]:.6g}",
                f"{f['trailer_offset']:.6g}",
                f"{f['articulation_error']:.6g}",
            ]
            if k
            else [""] * (len(act_cols) + 3)
        )
        row += [f"{v:.6g}" for v in f["state"].values()]
        row += [f"{traj[c][k]:.6g}" for c in ("x", "y", "trailer_x", "trailer_y")]
        row += [f.get("termination", "") if k else ""]
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def write_report(
    env: gym.Env, rec: dict[str, Any], metrics: dict[str, Any], out: Path, title: str, meta: dict[str, Any]
) -> None:
    """``episode.csv``, ``metrics.json`` (``meta`` and the metrics), ``timeseries.png`` and
    ``trajectory.png`` of one recorded episode of ``env`` in ``out`` (created if missing)."""
    u = unwrapped(env)
    out.mkdir(parents=True, exist_ok=True)
    traj = trajectory(env, rec["infos"])
    atomic_write(out / "episode.csv", episode_csv(env, rec, traj))
    atomic_write(out / "metrics.json", json_text({**meta, "metrics": metrics}))
    chans = sorted(u.action_index, key=u.action_index.__getitem__)
    write_plots(rec, metrics, traj, u.obs_index, u.config.dt, float(u.config.lane_limit), out, title, chans)


def write_plots(
    rec: dict[str, Any],
    metrics: dict[str, Any],
    traj: dict[str, np.ndarray],
    lay: dict[str, int],
    dt: float,
    lane_limit: float,
    out: Path,
    title: str,
    channels: list[str] | None = None,
) -> None:
    """``timeseries.png`` (offsets, heading error, articulation, steering over time and, with
    several action ``channels``, every channel but steering; the episode's gust and braking
    shaded) and ``trajectory.png`` (top view) in ``out``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    obs = rec["obs"]
    t = np.arange(obs.shape[0]) * dt
    toff = [math.nan] + [f["trailer_offset"] for f in rec["infos"][1:]]
    others = [(j, c) for j, c in enumerate(channels or []) if c != "steer"]
    acts = rec.get("action_channels")
    panels = 5 if others and acts is not None else 4
    fig, axes = plt.subplots(panels, 1, figsize=(8, 2 * panels), sharex=True)
    axes[0].plot(t, obs[:, lay["ey"]], label="tractor cg")
    axes[0].plot(t, toff, label="trailer axle")
    for sign in (1.0, -1.0):
        axes[0].axhline(
            sign * lane_limit, color="r", ls=":", lw=0.8, label="lane limit" if sign > 0 else None
        )
    axes[0].set_ylabel("offset [m]")
    for k, (label, start, end) in enumerate(episode_events(rec["infos"][0]["episode_draw"])):
        for ax in axes:
            ax.axvspan(start, end, color=f"C{k + 4}", alpha=0.15, label=label if ax is axes[0] else None)
    axes[0].legend(fontsize=8)
    axes[1].plot(t, np.degrees(obs[:, lay["epsi"]]))
    axes[1].set_ylabel("heading error [deg]")
    axes[2].plot(t, np.degrees(obs[:, lay["psi"]]), label="articulation")
    axes[2].plot(
        t,
        [math.nan] + [math.degrees(f["articulation_error"]) for f in rec["infos"][1:]],
        "--",
        label="articulation error",
    )
    axes[2].set_ylabel("[deg]")
    axes[2].legend(fontsize=8)
    axes[3].step(
        t[1:],
        np.degrees(np.array([f["steer_command"] for f in rec["infos"][1:]])),
        where="pre",
        label="command",
    )
    axes[3].plot(t, np.degrees(obs[:, lay["delta"]]), label="road-wheel angle")
    axes[3].set_ylabel("steer [deg]")
    axes[3].legend(fontsize=8)
    if panels == 5:
        for j, c in others:
            axes[4].step(t[1:], np.asarray(acts)[:, j], where="pre", label=c)
        axes[4].set_ylabel("action")
        axes[4].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{title}: {metrics['termination']}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    atomic_write(out / "timeseries.png", buf.getvalue())
    fig, ax = plt.subplots(figsize=(9, 5))
    ax.plot(traj["lane_x"], traj["lane_y"], "k--", lw=0.8, label="lane centre")
    ax.plot(traj["edge_left_x"], traj["edge_left_y"], "k-", lw=0.8, label="lane edges (lane limit)")
    ax.plot(traj["edge_right_x"], traj["edge_right_y"], "k-", lw=0.8)
    ax.plot(traj["x"], traj["y"], label="tractor cg")
    ax.plot(traj["trailer_x"], traj["trailer_y"], label="trailer axle")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    ax.set_title(f"{title}: top view (true state)", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    atomic_write(out / "trajectory.png", buf.getvalue())
