"""The ``evaluate`` subcommand of ``trailer-env``: its parser and its handler, which runs one
episode of a controller (a seed or a named scenario, optional reset options) and writes its report
(:mod:`agents.benchmark.episode_report`) and, on request, an animated GIF.

Gymnasium, the evaluation and the controllers' loaders are imported when the subcommand runs, not
when the parser is built.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from agents._cli_args import _add_vecnormalize, _env_id, _gif_path, _seed
from agents.benchmark.scenarios import TEST_SEED_BASE
from agents.controllers.registry import CONTROLLERS
from trailer_env._io import json_text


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
    p.add_argument(
        "--controller", required=True, help=f"{', '.join(CONTROLLERS)}, or a PPO run dir / model zip"
    )
    p.add_argument(
        "--seed",
        type=_seed,
        default=None,
        help=f"reset seed (default: the scenario's seed with --scenario, as bench runs it; else "
        f"{TEST_SEED_BASE}, the first test seed)",
    )
    p.add_argument("--scenario", default=None, help="a benchmark scenario name (uses its options)")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--json", action="store_true", help="print the episode metrics as JSON")
    p.add_argument(
        "--options",
        default=None,
        help='reset options as a JSON object, e.g. \'{"speed": 22, "brake": [5, 4, "drive", 1.0]}\' '
        "(over a scenario's options)",
    )
    _add_vecnormalize(p)
    p.add_argument("--gif", type=_gif_path, default=None, help="also write an animated GIF (PATH.gif)")
    p.add_argument(
        "--gif-every", type=int, default=None, help="a GIF frame every K steps (default 2; with --gif)"
    )
    p.set_defaults(handler=run_evaluate)
    return p


def run_evaluate(args: argparse.Namespace) -> int:
    """Handler of ``evaluate``."""
    import gymnasium as gym

    from agents.benchmark.episode_report import write_report
    from agents.benchmark.evaluation import measure, run_episode, unwrapped
    from agents.benchmark.gif import FrameRecorder, parse_options, write_gif
    from agents.benchmark.scenarios import check_scenario
    from agents.loading import load_controller

    sc = None if args.scenario is None else check_scenario(args.scenario, args.env)
    user_options = None if args.options is None else parse_options(args.options)
    if args.gif_every is not None and args.gif is None:
        raise ValueError(f"--gif-every {args.gif_every} needs --gif PATH.gif (no GIF is written without it)")
    gif_every = 2 if args.gif_every is None else args.gif_every
    if gif_every < 1:
        raise ValueError(f"--gif-every {gif_every} must be a positive integer")
    ctrl = load_controller(args.controller, args.env, vecnormalize=args.vecnormalize)
    env = gym.make(args.env, render_mode=None if args.gif is None else "rgb_array")
    if args.gif is not None:
        env = FrameRecorder(env, gif_every)
    u = unwrapped(env)
    options = None
    seed = args.seed if args.seed is not None else sc.seed if sc is not None else TEST_SEED_BASE
    if sc is not None:
        options = sc.options(u.config)
    if user_options is not None:
        options = {**(options or {}), **user_options}
    rec = run_episode(env, ctrl, seed, options)
    metrics = measure(env, rec)
    out: Path = args.out
    meta = {
        "env_id": args.env,
        "controller": args.controller,
        "seed": seed,
        "scenario": args.scenario,
        "options": None if args.options is None else json.loads(args.options),
    }
    title = f"{args.env} | {args.controller} | " + (args.scenario or f"seed {seed}")
    write_report(env, rec, metrics, out, title, meta)
    if args.json:
        sys.stdout.write(json_text(metrics))
    else:
        print(
            f"{metrics['termination']} after {metrics['length']} steps, return {metrics['return']:.2f}, "
            f"RMS offset {metrics['rms_lateral_offset']:.3f} m, peak articulation "
            f"{metrics['peak_articulation_deg']:.2f} deg"
        )
        print(f"wrote {out / 'episode.csv'}, metrics.json, timeseries.png, trajectory.png")
    if isinstance(env, FrameRecorder):
        write_gif(args.gif, env.frames, gif_every * u.config.dt)
        if not args.json:
            print(f"wrote {args.gif} ({len(env.frames)} frames)")
    env.close()
    return 0
