"""Figures: root locus (thesis Fig. 3-1), manoeuvre trajectories (Figs B-1..B-4), the figure set.

matplotlib is imported lazily inside the functions (the physics modules never import it).
Figures are built on :class:`matplotlib.figure.Figure` with an explicit Agg canvas, never through
``pyplot``: they render without a display and leave the user's pyplot backend untouched.  PNGs
are written atomically (temporary file in the same directory, then :func:`os.replace`).

:func:`make_figures` writes the whole set.  More figures (e.g. a nonlinear-versus-linear
comparison) are added by appending a builder ``(out_dir: Path) -> list[Path]`` to
:data:`EXTRA_FIGURES` (or with :func:`register_figure`), or by passing ``extra=`` to
:func:`make_figures`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trailer_env._io import atomic_path, atomic_write
from trailer_env.analysis.manoeuvres import Trajectory, run_linear_manoeuvre
from trailer_env.analysis.similitude import froude_speed, similitude_table
from trailer_env.physics import linear
from trailer_env.physics.params import VehicleParams
from trailer_env.physics.presets import get_preset

DPI = 110
FigureBuilder = Callable[[Path], list[Path]]
EXTRA_FIGURES: list[FigureBuilder] = []  #: builders run by :func:`make_figures` after the set


def register_figure(builder: FigureBuilder) -> FigureBuilder:
    """Append ``builder`` to :data:`EXTRA_FIGURES` (usable as a decorator).

    :param builder: ``(out_dir) -> list of written paths``
    """
    EXTRA_FIGURES.append(builder)
    return builder


def _new_figure(**kwargs: Any) -> Any:
    """A :class:`~matplotlib.figure.Figure` attached to an Agg canvas."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("plotting needs matplotlib; install it with `pip install matplotlib`") from exc
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: str | os.PathLike) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically; return the path."""
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    return path


# ---------------------------------------------------------------------------------------------
# Root locus
# ---------------------------------------------------------------------------------------------
def plot_root_locus(params: VehicleParams, speeds: Sequence[float], path: str | os.PathLike) -> Path:
    """Eigenvalues of ``A`` (thesis Eq. 3.2) in the complex plane versus speed (thesis Fig. 3-1).

    Points are coloured by speed; stable ones are dots, unstable ones (Re > 0) crosses.  The
    critical speed (:func:`~trailer_env.physics.linear.critical_speed`) is annotated at the root that
    crosses the imaginary axis.  Top left: all roots; top right: zoom on the slow modes; bottom:
    the real parts versus speed.

    :param params: vehicle parameters
    :param speeds: forward speeds [m/s], each > 0
    :param path: PNG file to write
    :return: the path written
    """
    U = np.asarray(speeds, dtype=float)
    if U.ndim != 1 or U.size < 2 or not np.all(np.isfinite(U)) or np.any(U <= 0):
        raise ValueError(f"speeds must be at least two finite values > 0 m/s, got {speeds!r}")
    lam = linear.root_locus(params, U)  # (n, 4)
    cs = linear.critical_speed(params, u_min=float(U.min()), u_max=float(U.max()))
    speed_grid = np.repeat(U[:, None], lam.shape[1], axis=1)
    unstable = lam.real > 1e-9

    fig = _new_figure(figsize=(11, 8.2), layout="constrained")
    grid = fig.add_gridspec(2, 2, height_ratios=[1.35, 1])
    ax_all, ax_zoom = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_re = fig.add_subplot(grid[1, :])
    # zoom on the two right-most roots at each speed (the modes that go unstable)
    slow = np.sort(lam, axis=1)[:, -2:]  # np.sort on complex sorts by real part
    w = 1.15 * float(np.percentile(np.abs(slow), 90))
    for ax in (ax_all, ax_zoom):
        kw = dict(c=speed_grid[~unstable], cmap="viridis", vmin=U.min(), vmax=U.max())
        sc = ax.scatter(lam.real[~unstable], lam.imag[~unstable], s=14, marker="o", **kw, label="stable")
        if unstable.any():
            ax.scatter(
                lam.real[unstable],
                lam.imag[unstable],
                s=36,
                marker="x",
                c=speed_grid[unstable],
                cmap="viridis",
                vmin=U.min(),
                vmax=U.max(),
                label="unstable (Re > 0)",
            )
        ax.axvline(0.0, color="0.3", lw=0.8)
        ax.axhline(0.0, color="0.7", lw=0.6)
        ax.set_xlabel("Re(λ) [1/s]")
        ax.set_ylabel("Im(λ) [rad/s]")
        ax.grid(alpha=0.3)
        if cs.speed is not None and cs.eigenvalue is not None:
            ax.plot(
                [0.0],
                [cs.eigenvalue.imag],
                marker="*",
                ms=14,
                color="crimson",
                zorder=5,
                label=f"critical: U_c = {cs.speed:.2f} m/s ({cs.mode})",
            )
    ax_zoom.set_xlim(-w, 0.6 * w)
    ax_zoom.set_ylim(-w, w)
    ax_all.set_title(f"{params.name}: eigenvalues of A, U = {U.min():.3g}–{U.max():.3g} m/s")
    ax_zoom.set_title("zoom on the slow modes")
    ax_all.legend(loc="upper left", fontsize=8)
    if cs.speed is not None and cs.eigenvalue is not None:
        ax_zoom.annotate(
            f"U_c = {cs.speed:.2f} m/s\n{cs.mode}: real root crosses 0"
            if cs.mode == "divergent"
            else f"U_c = {cs.speed:.2f} m/s\n{cs.mode}",
            xy=(0.0, cs.eigenvalue.imag),
            xytext=(0.15 * w, 0.35 * w),
            fontsize=9,
            arrowprops=dict(arrowstyle="->", color="crimson"),
        )
    # real parts versus speed: which root crosses zero, and where
    re_sorted = np.sort(lam.real, axis=1)
    for k in range(re_sorted.shape[1]):
        ax_re.plot(U, re_sorted[:, k], "-", color="0.4", lw=1.0)
        ax_re.scatter(U, re_sorted[:, k], c=U, cmap="viridis", s=10, vmin=U.min(), vmax=U.max())
    ax_re.axhline(0.0, color="0.3", lw=0.8)
    if cs.speed is not None:
        ax_re.axvline(
            cs.speed, color="crimson", lw=1.0, ls="--", label=f"U_c = {cs.speed:.2f} m/s ({cs.mode})"
        )
        ax_re.legend(loc="lower right", fontsize=8)
    ax_re.set_ylim(-2.5 * w, 1.2 * max(w * 0.6, float(re_sorted.max())))
    ax_re.set_xlabel("forward speed U [m/s]")
    ax_re.set_ylabel("Re(λ) [1/s] (sorted)")
    ax_re.set_title("real parts of the eigenvalues versus speed", fontsize=10)
    ax_re.grid(alpha=0.3)
    fig.colorbar(sc, ax=[ax_all, ax_zoom], label="forward speed U [m/s]", shrink=0.95, pad=0.01)
    return _save(fig, path)


# ---------------------------------------------------------------------------------------------
# Trajectories
# ---------------------------------------------------------------------------------------------
def plot_trajectory(traj: Trajectory, path: str | os.PathLike, title: str | None = None) -> Path:
    """Top-down global paths of tractor cg, hitch and trailer cg, and psi and delta versus time.

    The first panel has equal axes; if the path is long and narrow (a lane change) a second
    panel repeats it with the lateral scale exaggerated.  Thin grey lines join tractor cg, hitch
    and trailer cg at eight instants (the combination's "skeleton").

    :param traj: a simulated manoeuvre
    :param path: PNG file to write
    :param title: figure title (default: preset, manoeuvre, speed, steer)
    :return: the path written
    """
    span_x = float(np.ptp(np.concatenate([traj.X, traj.x_trailer])))
    span_y = float(np.ptp(np.concatenate([traj.Y, traj.y_trailer])))
    narrow = span_y < 0.15 * max(span_x, 1e-9)
    fig = _new_figure(figsize=(9, 8.8 if narrow else 8.5), layout="constrained")
    axes = fig.subplots(3 if narrow else 2, 1, height_ratios=[1.1, 1.5, 1.2] if narrow else [2.4, 1])
    series = (
        (traj.X, traj.Y, "tractor cg", "C0", "-"),
        (traj.x_hitch, traj.y_hitch, "hitch", "C1", "--"),
        (traj.x_trailer, traj.y_trailer, "trailer cg", "C2", "-"),
    )
    idx = np.linspace(0, traj.t.size - 1, 8).round().astype(int)
    for ax in axes[:-1]:
        for x, y, label, color, ls in series:
            ax.plot(x, y, ls, color=color, lw=1.4, label=label)
        for i in idx:
            ax.plot(
                [traj.X[i], traj.x_hitch[i], traj.x_trailer[i]],
                [traj.Y[i], traj.y_hitch[i], traj.y_trailer[i]],
                "-",
                color="0.55",
                lw=0.8,
            )
            ax.plot([traj.X[i]], [traj.Y[i]], "o", color="C0", ms=3)
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Y [m]")
        ax.grid(alpha=0.3)
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].legend(loc="best", fontsize=8)
    if narrow:
        axes[1].set_title("same paths, lateral scale exaggerated", fontsize=9)
    ax_t = axes[-1]
    ax_t.plot(traj.t, np.degrees(traj.articulation), color="C3", label="articulation ψ")
    ax_t.set_xlabel("t [s]")
    ax_t.set_ylabel("articulation ψ [deg]", color="C3")
    ax_t.grid(alpha=0.3)
    ax_s = ax_t.twinx()
    ax_s.plot(traj.t, np.degrees(traj.steer), color="k", lw=1.0, ls=":", label="steer δ")
    ax_s.set_ylabel("steer δ [deg]")
    peak = math.degrees(float(np.max(np.abs(traj.steer))))
    if peak > 0:  # symmetric limits on both axes: zero steer and zero articulation line up
        ax_s.set_ylim(-1.15 * peak, 1.15 * peak)
    psi_peak = math.degrees(float(np.max(np.abs(traj.articulation))))
    if psi_peak > 0:
        ax_t.set_ylim(-1.15 * psi_peak, 1.15 * psi_peak)
    lines = ax_t.get_lines() + ax_s.get_lines()
    ax_t.legend(lines, [ln.get_label() for ln in lines], loc="lower right", fontsize=8)
    if title is None:
        title = (
            f"{traj.preset}, {traj.model} model: {traj.manoeuvre} at {float(traj.speed[0]):g} m/s, "
            f"steer {math.degrees(float(np.max(np.abs(traj.steer)))):g} deg"
        )
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)


# ---------------------------------------------------------------------------------------------
# The figure set
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ManoeuvreFigure:
    """One of the thesis's Appendix B figures, regenerated with the corrected model."""

    name: str  #: e.g. "B-1"
    manoeuvre: str
    speed: float  #: [m/s]
    steer_deg: float  #: [deg]
    duration: float  #: [s]
    t0: float = 0.5  #: [s] start of the steer input
    preset: str = "thesis-mack"

    @property
    def filename(self) -> str:
        """PNG file name."""
        return f"fig_{self.name}_{self.manoeuvre.replace('-', '_')}_{self.speed:g}ms.png"


THESIS_B_FIGURES = (
    ManoeuvreFigure("B-1", "lane-change", 4.0, 7.0, 10.0),
    ManoeuvreFigure("B-2", "lane-change", 15.0, 0.5, 10.0),
    ManoeuvreFigure("B-3", "lane-change", 25.0, 0.5, 10.0),
    ManoeuvreFigure("B-4", "constant-turn", 15.0, 7.0, 20.0),
)  #: thesis Appendix B, Figs B-1..B-4 (the thesis's speeds and steer angles)

ROOT_LOCUS_SPEEDS_FULL = tuple(np.linspace(2.0, 30.0, 57))  #: [m/s] for thesis-mack


def make_figures(out_dir: str | os.PathLike, extra: Iterable[FigureBuilder] = ()) -> list[Path]:
    """Write the figure set into ``out_dir`` and return the paths written.

    Root loci of ``thesis-mack`` (2-30 m/s) and ``thesis-scale-1-14`` (the Froude-scaled speeds),
    Figs B-1..B-4 (:data:`THESIS_B_FIGURES`), ``similitude.md`` (thesis-mack at 15 m/s), then
    every builder in :data:`EXTRA_FIGURES` and ``extra``.

    :param out_dir: output directory (created if missing)
    :param extra: more figure builders ``(out_dir) -> list[Path]``
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    full, scale = get_preset("thesis-mack"), get_preset("thesis-scale-1-14")
    written = [plot_root_locus(full, ROOT_LOCUS_SPEEDS_FULL, out / "root_locus_thesis-mack.png")]
    scale_speeds = [froude_speed(u, full, scale) for u in ROOT_LOCUS_SPEEDS_FULL]
    written.append(plot_root_locus(scale, scale_speeds, out / "root_locus_thesis-scale-1-14.png"))
    for spec in THESIS_B_FIGURES:
        traj = run_linear_manoeuvre(
            get_preset(spec.preset),
            spec.manoeuvre,
            spec.speed,
            math.radians(spec.steer_deg),
            spec.duration,
            t0=spec.t0,
        )
        title = (
            f"Fig. {spec.name} (corrected linear model), {spec.preset}: {spec.manoeuvre} "
            f"at {spec.speed:g} m/s, steer {spec.steer_deg:g} deg"
        )
        written.append(plot_trajectory(traj, out / spec.filename, title=title))
    md = out / "similitude.md"
    table = similitude_table(full, scale, 15.0)
    written.append(atomic_write(md, table.markdown))
    for builder in [*EXTRA_FIGURES, *extra]:
        written.extend(Path(p) for p in builder(out))
    return written


# ---------------------------------------------------------------------------------------------
# Nonlinear comparisons
# ---------------------------------------------------------------------------------------------
def plot_nonlinear_comparison(out_dir: Path) -> list[Path]:
    """Fig. B-4 (15 m/s, 7 deg constant turn) linear vs saturating tyres, and a drive-axle lock.

    :param out_dir: output directory
    """
    from trailer_env.analysis.nonlinear_manoeuvres import BrakingScenario, run_nonlinear_manoeuvre

    out = Path(out_dir)
    mack = get_preset("thesis-mack")
    written = []
    lin = run_linear_manoeuvre(mack, "constant-turn", 15.0, math.radians(7.0), 20.0, t0=0.5)
    runs = [("linear model", lin)] + [
        (
            f"nonlinear, {tyre}, mu={mu:g}",
            run_nonlinear_manoeuvre(
                mack, "constant-turn", 15.0, math.radians(7.0), 20.0, tyre=tyre, mu=mu, t0=0.5
            ),
        )
        for tyre, mu in (("fiala", 0.8), ("magic", 0.8), ("fiala", 0.3))
    ]
    fig = _new_figure(figsize=(11, 4.5), dpi=DPI)
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for label, tr in runs:
        ax1.plot(tr.X, tr.Y, label=label)
        ay = np.gradient(tr.states[:, 0], tr.t) + tr.speed * tr.states[:, 1]
        ax2.plot(tr.t, ay / 9.81, label=label)
    ax1.set(xlabel="X [m]", ylabel="Y [m]", title="tractor cg path, 15 m/s, 7 deg step steer")
    ax1.set_aspect("equal", adjustable="datalim")
    ax2.set(xlabel="t [s]", ylabel="tractor lateral acceleration [g]", title="lateral acceleration")
    ax1.legend(fontsize=8)
    ax2.grid(True)
    written.append(_save(fig, out / "nonlinear_B-4_comparison.png"))
    # jackknife under braking
    fig = _new_figure(figsize=(11, 4.5), dpi=DPI)
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for label, brk in (
        ("no braking", None),
        ("drive axle locked at 3 s", BrakingScenario("drive", 3.0, 1.0)),
        ("trailer axle locked at 3 s", BrakingScenario("trailer", 3.0, 1.0)),
    ):
        tr = run_nonlinear_manoeuvre(
            mack, "constant-turn", 25.0, math.radians(1.0), 8.0, tyre="fiala", mu=0.3, braking=brk, t0=0.0
        )
        ax1.plot(tr.t, np.degrees(tr.articulation), label=label)
        ax2.plot(tr.X, tr.Y, label=label)
    ax1.axhline(30, color="k", ls=":", lw=1)
    ax1.axhline(-30, color="k", ls=":", lw=1)
    ax1.set(
        xlabel="t [s]",
        ylabel="articulation psi [deg]",
        ylim=(-120, 120),
        title="25 m/s, 1 deg steer, mu = 0.3, Fiala tyres",
    )
    ax1.legend(fontsize=8)
    ax1.grid(True)
    ax2.set(xlabel="X [m]", ylabel="Y [m]", title="tractor cg path")
    ax2.set_aspect("equal", adjustable="datalim")
    written.append(_save(fig, out / "nonlinear_jackknife_braking.png"))
    return written


register_figure(plot_nonlinear_comparison)
