"""The ``trailer-env`` console script (:func:`main`).

Its subcommands: the physics ones of :mod:`trailer_env.cli` (analyze, simulate, figures,
inertia, pbs, compile) and those of this module: ``bench`` (the fixed benchmark), ``evaluate`` (one-episode
reports) and ``train`` (PPO training, ``train.py``'s arguments).  The controllers and the
suite are imported lazily, so the physics subcommands do not need the agents' dependencies.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import trailer_env
from trailer_env import cli as physics_cli
from trailer_env.envs import warmup


def _env_id(text: str) -> str:
    if text in trailer_env.ENV_IDS:
        return text
    for full in trailer_env.ENV_IDS:  # also accept the id without the namespace
        if full.split("/")[-1] == text:
            return full
    raise argparse.ArgumentTypeError(
        f"unknown env id {text!r}; choose one of {', '.join(trailer_env.ENV_IDS)}"
    )


def _name_list(text: str) -> list[str]:
    items = [s.strip() for s in text.split(",")]
    if not text.strip() or any(not s for s in items):
        raise argparse.ArgumentTypeError(
            f"bad list {text!r}: expected comma-separated names, e.g. zero,pd,lqr"
        )
    return items


def _episodes(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"episodes {text!r} is not an integer") from None
    if not 0 <= n <= 1_000_000:
        raise argparse.ArgumentTypeError(f"episodes {text!r} is out of range: allowed [0, 1000000]")
    return n


def _seed(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed {text!r} is not an integer") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"seed {text!r} must be >= 0")
    return n


# ---------------------------------------------------------------------------------------------
# bench
# ---------------------------------------------------------------------------------------------
def add_bench_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``bench --env ID --controllers zero,pd,lqr[,ppo] --episodes N [--scenarios ...] --out DIR``.

    Also ``--json``, ``--no-plots``, ``--no-progress``.
    """
    p = subparsers.add_parser(
        "bench",
        help="run the fixed benchmark (held-out test seeds + scripted scenarios)",
        description="Run controllers on the documented test seeds (20_000_000 + k) and the named "
        "scenarios; write episodes.csv, aggregate.json, aggregate.md, suite.json and "
        "plots to DIR.",
    )
    p.add_argument("--env", required=True, type=_env_id, help=f"env id: {', '.join(trailer_env.ENV_IDS)}")
    p.add_argument(
        "--controllers",
        default=["zero", "pd", "lqr"],
        type=_name_list,
        help="comma-separated: zero, pd, lqr, esc, oracle, oracle_clairvoyant (nonlinear ids), ppo, "
        "or paths to PPO run dirs / model zips",
    )
    p.add_argument(
        "--episodes",
        type=_episodes,
        default=None,
        help="random test episodes (default 100 on the v0 ids, 1000 on the v1 ids)",
    )
    p.add_argument(
        "--scenarios",
        default=None,
        type=_name_list,
        help="comma-separated scenario names, 'all' (default: all that apply) or 'none'",
    )
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument(
        "--split",
        choices=("test", "validation"),
        default="test",
        help="random-suite seeds: test (20_000_000 + k, the published tables) or validation "
        "(10_000_000 + k, for model and hyperparameter choice; no jackknife suite)",
    )
    p.add_argument("--json", action="store_true", help="also print aggregate.json alone on stdout")
    p.add_argument(
        "--no-plots",
        action="store_true",
        help="skip the PNG plots (and remove bars.png, returns_box.png of an earlier run in DIR)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="worker processes, one controller each at a time (default 1; results do not depend on it)",
    )
    p.add_argument(
        "--no-jackknife-suite",
        action="store_true",
        help="skip the scripted jackknife suite (run by default on the nonlinear v1 id)",
    )
    p.add_argument(
        "--no-oracle-run",
        action="store_true",
        help="oracle / oracle_clairvoyant: only reuse stored results (error, naming the command "
        "that regenerates them, when they do not cover every test episode)",
    )
    p.add_argument(
        "--no-oracle-reuse",
        action="store_true",
        help="oracle / oracle_clairvoyant: run every episode, ignoring stored results",
    )
    p.set_defaults(handler=run_bench)
    return p


def default_episodes(env_id: str) -> int:
    """Random test episodes of ``bench`` without ``--episodes``: 100 (v0 ids), 1000 (v1 ids)."""
    return 1000 if env_id in trailer_env.V1_IDS else 100


def run_bench(args: argparse.Namespace) -> int:
    """Handler of ``bench``."""
    from agents.loading import load_controller
    from agents.runner import dumps, run_benchmark
    from agents.scenarios import scenario_names

    scen = args.scenarios
    if scen is not None and scen == ["all"]:
        scen = scenario_names(args.env)
    elif scen is not None and scen == ["none"]:
        scen = []
    names = list(dict.fromkeys(args.controllers))
    controllers = {}
    for name in names:
        label, _, path = name.partition("=")  # LABEL=PATH names a run directory or model
        if path:
            name = path
        elif name.lower() in ("zero", "pd", "lqr", "esc", "oracle", "oracle_clairvoyant", "ppo", "ppo_linear",
                              "ppo_nonlinear"):  # fmt: skip
            label = name
        else:
            label = Path(name).stem
            if label == "model":
                label = Path(name).resolve().parent.name
        controllers[label] = load_controller(name, args.env)
    episodes = default_episodes(args.env) if args.episodes is None else args.episodes
    result = run_benchmark(
        args.env,
        controllers,
        episodes,
        scen,
        args.out,
        progress=not args.no_progress,
        plots=not args.no_plots,
        jackknife_suite=False if args.no_jackknife_suite else None,
        jobs=max(1, args.jobs),
        oracle_reuse=not args.no_oracle_reuse,
        oracle_run=not args.no_oracle_run,
        split=args.split,
    )
    if args.json:
        sys.stdout.write(dumps(result))
    else:
        print((args.out / "aggregate.md").read_text(encoding="utf-8"))
        print(
            f"wrote {args.out / 'aggregate.json'}, aggregate.md, episodes.csv, suite.json"
            + ("" if args.no_plots else ", bars.png, returns_box.png")
        )
    return 0


# ---------------------------------------------------------------------------------------------
# evaluate
# ---------------------------------------------------------------------------------------------
def add_evaluate_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``evaluate --env ID --controller NAME|PATH --seed S --out DIR [--scenario NAME]
    [--options JSON] [--gif PATH [--gif-every K]]``."""
    p = subparsers.add_parser(
        "evaluate",
        help="one episode of a controller: time series, trajectory, episode.csv",
        description="Run one episode (reset(seed=S), or a named scenario) and write episode.csv, "
        "metrics.json, timeseries.png and trajectory.png to DIR (and an animated GIF with --gif).",
    )
    p.add_argument("--env", required=True, type=_env_id)
    p.add_argument("--controller", required=True, help="zero, pd, lqr, ppo, or a PPO run dir / model zip")
    p.add_argument("--seed", type=_seed, default=20_000_000, help="reset seed (default 20000000)")
    p.add_argument("--scenario", default=None, help="a benchmark scenario name (uses its options)")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--json", action="store_true", help="print the episode metrics as JSON")
    p.add_argument(
        "--options",
        default=None,
        help='reset options as a JSON object, e.g. \'{"speed": 22, "brake": [5, 4, "drive", 1.0]}\' '
        "(over a scenario's options)",
    )
    p.add_argument("--gif", type=Path, default=None, help="also write an animated GIF of the episode")
    p.add_argument("--gif-every", type=int, default=2, help="a GIF frame every K steps (default 2)")
    p.set_defaults(handler=run_evaluate)
    return p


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
    core, p = u.core, u.core.full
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
    if draw.get("gust") is not None:
        start, duration, force = draw["gust"][:3]
        events.append((f"gust {force / 1000:+.1f} kN", float(start), float(start + duration)))
    from trailer_env.envs.episode import brake_event

    b = brake_event(draw) if "brake_start" in draw else draw.get("brake")
    if isinstance(b, dict):  # v1: the pneumatic driver's target pressures per axle group
        groups = [g for g, x in zip(("front", "drive", "trailer"), b["pressure"], strict=True) if x > 0]
        label = f"braking {'+'.join(groups) or 'none'} {max(b['pressure']):.2f}"
        events.append((label, float(b["start"]), float(b["start"] + b["duration"])))
    elif b is not None:
        start, duration, axle, demand = b[:4]
        events.append((f"braking {axle} {demand:.2f}", float(start), float(start + duration)))
    return events


def run_evaluate(args: argparse.Namespace) -> int:
    """Handler of ``evaluate``."""
    import gymnasium as gym

    from agents.evaluation import run_episode, unwrapped
    from agents.gif import FrameRecorder, parse_options, write_gif
    from agents.loading import load_controller
    from agents.runner import atomic_write, dumps, measure
    from agents.scenarios import check_scenario

    sc = None if args.scenario is None else check_scenario(args.scenario, args.env)
    user_options = None if args.options is None else parse_options(args.options)
    if args.gif is not None and args.gif_every < 1:
        raise ValueError(f"--gif-every {args.gif_every} must be a positive integer")
    ctrl = load_controller(args.controller, args.env)
    env = gym.make(args.env, render_mode=None if args.gif is None else "rgb_array")
    if args.gif is not None:
        env = FrameRecorder(env, args.gif_every)
    u = unwrapped(env)
    options, seed = None, args.seed
    if sc is not None:
        options = sc.options(u.config)
    if user_options is not None:
        options = {**(options or {}), **user_options}
    rec = run_episode(env, ctrl, seed, options)
    metrics = measure(env, rec)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    lay = u.obs_index
    dt = u.config.dt
    traj = trajectory(env, rec["infos"])
    # episode.csv
    obs_names = sorted(lay, key=lay.__getitem__)
    cols = (
        ["t"]
        + obs_names
        + ["action", "reward", "trailer_offset", "articulation_error"]
        + [f"state_{k}" for k in rec["infos"][0]["state"]]
        + ["x", "y", "trailer_x", "trailer_y", "termination"]
    )
    lines = [",".join(cols)]
    T = len(rec["actions"])
    for k in range(T + 1):
        f = rec["infos"][k]
        row = [f"{k * dt:.6g}"] + [f"{v:.6g}" for v in rec["obs"][k]]
        row += (
            [
                f"{rec['actions'][k - 1]:.6g}",
                f"{rec['rewards'][k - 1]:.6g}",
                f"{f['trailer_offset']:.6g}",
                f"{f['articulation_error']:.6g}",
            ]
            if k
            else ["", "", "", ""]
        )
        row += [f"{v:.6g}" for v in f["state"].values()]
        row += [f"{traj[c][k]:.6g}" for c in ("x", "y", "trailer_x", "trailer_y")]
        row += [f.get("termination", "") if k else ""]
        lines.append(",".join(row))
    atomic_write(out / "episode.csv", "\n".join(lines) + "\n")
    atomic_write(
        out / "metrics.json",
        dumps(
            {
                "env_id": args.env,
                "controller": args.controller,
                "seed": seed,
                "scenario": args.scenario,
                "options": None if args.options is None else json.loads(args.options),
                "metrics": metrics,
            }
        ),
    )
    _plots(
        rec,
        metrics,
        traj,
        lay,
        dt,
        float(u.config.lane_limit),
        out,
        f"{args.env} | {args.controller} | " + (args.scenario or f"seed {seed}"),
    )
    if args.json:
        sys.stdout.write(dumps(metrics))
    else:
        print(
            f"{metrics['termination']} after {metrics['length']} steps, return {metrics['return']:.2f}, "
            f"RMS offset {metrics['rms_lateral_offset']:.3f} m, peak articulation "
            f"{metrics['peak_articulation_deg']:.2f} deg"
        )
        print(f"wrote {out / 'episode.csv'}, metrics.json, timeseries.png, trajectory.png")
    if isinstance(env, FrameRecorder):
        write_gif(args.gif, env.frames, args.gif_every * dt)
        if not args.json:
            print(f"wrote {args.gif} ({len(env.frames)} frames)")
    env.close()
    return 0


def _plots(
    rec: dict[str, Any],
    metrics: dict[str, Any],
    traj: dict[str, np.ndarray],
    lay: dict[str, int],
    dt: float,
    lane_limit: float,
    out: Path,
    title: str,
) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from agents.runner import atomic_write

    obs = rec["obs"]
    t = np.arange(obs.shape[0]) * dt
    toff = [math.nan] + [f["trailer_offset"] for f in rec["infos"][1:]]
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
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
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=8)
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


# ---------------------------------------------------------------------------------------------
# train
# ---------------------------------------------------------------------------------------------
def add_train_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``train ...``: listed in the help; :func:`main` hands its arguments to :func:`run_train`."""
    p = subparsers.add_parser(
        "train", help="train PPO (train.py; see trailer-env train --help)", add_help=False
    )
    p.set_defaults(handler=lambda args: run_train([]))
    return p


def run_train(rest: Sequence[str]) -> int:
    """``trailer-env train ARGS``: ``train.py``'s arguments (:func:`agents.training.parse_args`).

    :return: the exit code (argparse's for ``--help`` and bad flags, 130 on Ctrl-C, else 0)
    """
    from agents.training import parse_args, train

    try:
        train(parse_args(list(rest), prog=f"{physics_cli.PROG} train"))
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    return 0


# ---------------------------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------------------------
#: the subcommands of this module, after the physics ones of :data:`trailer_env.cli.SUBCOMMANDS`
SUBCOMMANDS: list[tuple[str, physics_cli.AddParser]] = [
    ("bench", add_bench_parser),
    ("evaluate", add_evaluate_parser),
    ("train", add_train_parser),
]


# sweep (agents/sweep.py): seeds x hyperparameter grids on Ray Tune, each trial agents.training.train
def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    from agents.sweep import add_sweep_parser as add

    return add(subparsers)


SUBCOMMANDS.append(("sweep", add_sweep_parser))


def _compile_controllers() -> None:
    """The compiled steering of the LQR (the ESC's, hence the oracle's base policy's) on a
    batch of v1 observations, float32 as the envs give them and float64."""
    import gymnasium as gym

    from agents.controllers import make_controller
    from trailer_env.envs.env import TractorTrailerVectorEnv

    spec = gym.spec(trailer_env.V1_IDS[1])
    venv = TractorTrailerVectorEnv(2, **spec.kwargs)
    obs, _ = venv.reset(seed=0)
    ctrl = make_controller("lqr", venv.config)
    ctrl.predict(obs, deterministic=True)  # one signature per observation dtype, not per id
    ctrl.predict(obs.astype(np.float64), deterministic=True)
    venv.close()


warmup.register_part("agents: LQR steering (ESC, oracle base policy)", _compile_controllers)


def subcommands() -> list[tuple[str, physics_cli.AddParser]]:
    """Every subcommand of ``trailer-env``: the physics ones (as registered now), then these."""
    return [*physics_cli.SUBCOMMANDS, *SUBCOMMANDS]


def build_parser() -> argparse.ArgumentParser:
    """The ``trailer-env`` parser with every subcommand."""
    return physics_cli.build_parser(subcommands())


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``trailer-env``; return the exit code (2 for bad input, 1 if output cannot be written).

    :param argv: arguments without the program name (default: ``sys.argv[1:]``)
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["train"]:  # train owns its arguments (one dataclass, see trailer-env train --help)
        return run_train(argv[1:])
    return physics_cli.main(argv, subcommands())


if __name__ == "__main__":
    sys.exit(main())
