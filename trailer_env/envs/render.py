"""Top-down rendering of the environment (matplotlib, imported only when rendering)."""

from __future__ import annotations

from typing import Any

import numpy as np

from trailer_env.physics.kinematics import body_points
from trailer_env.physics.road import centreline

WINDOW = 60.0  # [m] half-width of the view around the tractor


def _import_mpl():
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover
        raise ImportError("rendering needs matplotlib: pip install matplotlib") from exc
    return Figure, FigureCanvasAgg


def _pose(env: Any) -> tuple[float, float, float, float]:
    """Global (X, Y, theta1, psi) of the tractor cg, also for the linear model (road frame)."""
    core = env.core
    st = {k: float(v[0]) for k, v in core.true_state(np.array([0])).items()}
    if "x" in st:
        return st["x"], st["y"], st["theta1"], st["psi"]
    xr, yr, hr = centreline(core.K[0], core.cfg.road_ds)
    grid = np.arange(xr.size) * core.cfg.road_ds
    x0, y0, h0 = (np.interp(st["s"], grid, a) for a in (xr, yr, hr))
    return x0 - st["ey"] * np.sin(h0), y0 + st["ey"] * np.cos(h0), h0 + st["epsi"], st["psi"]


def render_frame(env: Any, renderer: Any, trail: list) -> tuple[np.ndarray, Any]:
    """An RGB frame (H, W, 3) uint8 of road, lane edges, tractor, trailer and trail."""
    Figure, Canvas = _import_mpl()
    if renderer is None:
        fig = Figure(figsize=(6, 6), dpi=80)
        renderer = (fig, Canvas(fig))
    fig, canvas = renderer
    fig.clear()
    ax = fig.add_axes([0, 0, 1, 1])
    core, p = env.core, env.core.params[0]
    X, Y, th, psi = _pose(env)
    trail.append((X, Y))
    xr, yr, hr = centreline(core.K[0], core.cfg.road_ds)
    half = core.cfg.lane_limit + 0.0
    for off, style in ((0.0, "--"), (half + 1.0, "-"), (-half - 1.0, "-")):
        ax.plot(xr - off * np.sin(hr), yr + off * np.cos(hr), style, color="0.4", lw=1)
    pts = body_points(X, Y, th, psi, p)
    c1, s1 = np.cos(th), np.sin(th)
    th2 = th + psi
    c2, s2 = np.cos(th2), np.sin(th2)

    def box(cx, cy, c, s, length, width, color):
        dx, dy = np.array([1, 1, -1, -1, 1]) * length / 2, np.array([1, -1, -1, 1, 1]) * width / 2
        ax.fill(cx + c * dx - s * dy, cy + s * dx + c * dy, color=color, alpha=0.85)

    w = p.track_width
    box(
        X + c1 * (p.a - p.tractor_length / 2 + 1.2),
        Y + s1 * (p.a - p.tractor_length / 2 + 1.2),
        c1,
        s1,
        p.tractor_length,
        w,
        "tab:red",
    )
    hx, hy = pts["hitch"]
    box(
        hx - c2 * p.trailer_length / 2,
        hy - s2 * p.trailer_length / 2,
        c2,
        s2,
        p.trailer_length,
        p.trailer_width,
        "tab:blue",
    )
    tr = np.array(trail)
    ax.plot(tr[:, 0], tr[:, 1], color="k", lw=1)
    ax.plot(*pts["hitch"], "ko", ms=3)
    ax.set_xlim(X - WINDOW, X + WINDOW)
    ax.set_ylim(Y - WINDOW, Y + WINDOW)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.text(
        0.02,
        0.97,
        f"t = {core.t[0] * core.cfg.dt:5.1f} s   U = {env.core.true_state(np.array([0]))['u'][0]:4.1f} m/s"
        f"   psi = {np.degrees(psi):5.1f} deg",
        transform=ax.transAxes,
        va="top",
        fontsize=9,
    )
    canvas.draw()
    frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    return frame, renderer


def show_frame(frame: np.ndarray) -> None:  # pragma: no cover - needs a display
    """Show a frame in an interactive matplotlib window (``render_mode='human'``)."""
    import matplotlib.pyplot as plt

    plt.figure("trailer-env")
    plt.clf()
    plt.imshow(frame)
    plt.axis("off")
    plt.pause(0.001)


def close_renderer(renderer: Any) -> None:
    """Release the figure of a renderer."""
    renderer[0].clear()
