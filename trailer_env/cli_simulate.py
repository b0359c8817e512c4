"""``trailer-env simulate``: a thesis manoeuvre on the linear or nonlinear model
(:data:`SIMULATORS`, dispatched by :func:`simulate` after :func:`check_simulate_args`), or the
FMVSS j-turn or brake-in-curve stop on the v2 truck as built (:func:`run_simulate_built`); its
parser (:func:`add_simulate_parser`) and handler (:func:`run_simulate`), which write the
trajectory's CSV, plot and summary.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from trailer_env._cli_args import (
    PROG,
    add_preset_arg,
    duration_arg,
    flag_name,
    number_arg,
    speed_arg,
    steer_deg_arg,
    time_step_arg,
)
from trailer_env._io import json_text
from trailer_env.analysis.manoeuvres import (
    ARTICULATION_MARKS_DEG,
    MANOEUVRES,
    MAX_SPEED,
    MAX_STEER,
    Trajectory,
)
from trailer_env.physics.params import VehicleParams
from trailer_env.physics.presets import get_preset

#: defaults of the nonlinear model's ``simulate`` options (``None`` on the command line: not given)
NONLINEAR_DEFAULTS: dict[str, Any] = {"tyre": "fiala", "mu": 0.8, "brake_time": 2.0, "brake_demand": 1.0}
#: the manoeuvres on the truck as built (trailer_env.analysis.built_manoeuvres.MANOEUVRES)
BUILT_MANOEUVRES = ("j-turn", "brake-in-curve")
#: their loads (trailer_env.analysis.built_manoeuvres.LOADS)
BUILT_LOADS = ("empty", "full-cube", "dense")


def _profile_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """Steer-profile options given on the command line (validated by the profile)."""
    return {k: getattr(args, k) for k in ("t0", "period", "ramp") if getattr(args, k, None) is not None}


def _simulate_linear(params: VehicleParams, args: argparse.Namespace) -> Trajectory:
    from trailer_env.analysis.manoeuvres import run_linear_manoeuvre

    return run_linear_manoeuvre(
        params,
        args.manoeuvre,
        args.speed,
        math.radians(args.steer_deg),
        args.duration,
        dt=args.dt,
        **_profile_kwargs(args),
    )


def _simulate_nonlinear(params: VehicleParams, args: argparse.Namespace) -> Trajectory:
    from trailer_env.analysis.nonlinear_manoeuvres import MAX_SPEED as NL_MAX_SPEED
    from trailer_env.analysis.nonlinear_manoeuvres import BrakingScenario, run_nonlinear_manoeuvre
    from trailer_env.physics.nonlinear import PlantConfig

    if args.speed > NL_MAX_SPEED:
        raise ValueError(
            f"speed {args.speed:g} m/s is out of range for the nonlinear model: "
            f"allowed (0, {NL_MAX_SPEED:g}] m/s"
        )
    lock = math.degrees(PlantConfig().steer_max)
    if abs(args.steer_deg) > lock:
        adjusted = math.copysign(lock, args.steer_deg)
        print(
            f"{PROG} simulate: warning: steer angle {args.steer_deg:g} deg adjusted to {adjusted:g} deg "
            f"(the nonlinear model's steering lock, allowed [-{lock:g}, {lock:g}] deg)",
            file=sys.stderr,
        )
        args.steer_deg = adjusted
    opts = {
        k: NONLINEAR_DEFAULTS[k] if getattr(args, k) is None else getattr(args, k) for k in NONLINEAR_DEFAULTS
    }
    braking = None
    if args.brake_axle is not None:
        braking = BrakingScenario(args.brake_axle, opts["brake_time"], opts["brake_demand"])
    return run_nonlinear_manoeuvre(
        params,
        args.manoeuvre,
        args.speed,
        math.radians(args.steer_deg),
        args.duration,
        dt=args.dt,
        tyre=opts["tyre"],
        mu=opts["mu"],
        braking=braking,
        **_profile_kwargs(args),
    )


def check_simulate_args(args: argparse.Namespace) -> None:
    """ValueError for ``simulate`` options that would be ignored or never take effect.

    Options of the nonlinear model given with another model, braking options without
    ``--brake-axle``, a steer start or braking start at or after the end of the run, and a
    duration that is not a whole number of output steps.
    """
    if args.model != "nonlinear":
        given = [
            k
            for k in ("tyre", "mu", "brake_axle", "brake_time", "brake_demand")
            if getattr(args, k) is not None
        ]
        if given:
            verb = "applies" if len(given) == 1 else "apply"
            raise ValueError(
                f"{', '.join(flag_name(k) for k in given)} {verb} only to "
                f"the nonlinear model (--model nonlinear), not --model {args.model}"
            )
    if args.brake_axle is None:
        given = [k for k in ("brake_time", "brake_demand") if getattr(args, k) is not None]
        if given:
            verb = "needs" if len(given) == 1 else "need"
            raise ValueError(
                f"{', '.join(flag_name(k) for k in given)} {verb} --brake-axle (front, drive or trailer)"
            )
    for name in ("t0", "brake_time"):
        value = getattr(args, name)
        if name == "brake_time" and args.brake_axle is not None and value is None:
            value = NONLINEAR_DEFAULTS["brake_time"]
        if value is not None and value >= args.duration:
            raise ValueError(
                f"{flag_name(name)} {value:g} s is not before the end of the run: "
                f"allowed [0, {args.duration:g}) s (--duration)"
            )
    steps = args.duration / args.dt
    if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0):
        raise ValueError(
            f"--duration {args.duration:g} s is not a whole number of --dt {args.dt:g} s steps "
            f"(e.g. --duration {round(steps) * args.dt:g})"
        )


#: ``--model`` name -> ``(params, args) -> Trajectory``; add a model by adding an entry here
#: (its options, e.g. ``--tyre`` or ``--mu``, to :func:`add_simulate_parser`).
SIMULATORS: dict[str, Callable[[VehicleParams, argparse.Namespace], Trajectory]] = {
    "linear": _simulate_linear,
    "nonlinear": _simulate_nonlinear,
}


def simulate(params: VehicleParams, args: argparse.Namespace) -> Trajectory:
    """Dispatch ``simulate`` to the model named by ``args.model``.

    :param params: vehicle parameters
    :param args: parsed ``simulate`` arguments
    """
    try:
        fn = SIMULATORS[args.model]
    except KeyError:
        raise ValueError(f"unknown model {args.model!r}; choose from {', '.join(SIMULATORS)}") from None
    return fn(params, args)


def add_simulate_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``simulate --preset NAME --manoeuvre M --speed U --steer-deg D --duration T --out DIR``."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate a manoeuvre; write trajectory.csv and .png",
        description="Simulate a thesis manoeuvre (Appendix B) and write DIR/trajectory.csv, "
        "DIR/trajectory.png and DIR/summary.json.  Reports when |articulation| crossed 15 and 30 deg; "
        "the linear model stops at its validity bound (|articulation| or tractor body slip 30 deg), "
        "the nonlinear model reports its stability event (jackknife class) and its time.  A "
        "non-finite state stops the run with exit code 1.",
    )
    add_preset_arg(p)
    p.add_argument("--model", default="linear", choices=list(SIMULATORS), help="vehicle model")
    p.add_argument(
        "--manoeuvre",
        required=True,
        choices=[*MANOEUVRES, *BUILT_MANOEUVRES],
        help="a thesis manoeuvre, or on the v2 truck as built (yaw-roll plant, air brakes, ABS) "
        "the FMVSS 136 j-turn or the FMVSS 121 brake-in-curve stop",
    )
    p.add_argument(
        "--speed",
        type=speed_arg,
        required=True,
        help=f"forward speed [m/s]: (0, {MAX_SPEED:g}] linear, (0, 40] nonlinear model",
    )
    p.add_argument(
        "--steer-deg",
        type=steer_deg_arg,
        default=None,
        help=f"steer amplitude [deg], + left, within +-{math.degrees(MAX_STEER):g} (thesis manoeuvres: "
        "required); the nonlinear model adjusts a value beyond its 40 deg steering lock to the lock, "
        "with a warning on stderr",
    )
    p.add_argument("--duration", type=duration_arg, default=10.0, help="simulated time [s]")
    p.add_argument("--dt", type=time_step_arg, default=0.01, help="output sample interval [s]")
    p.add_argument("--t0", type=duration_arg, default=None, help="start of the steer [s]")
    p.add_argument("--period", type=duration_arg, default=None, help="lane change: sine period [s] (2.5)")
    p.add_argument("--ramp", type=duration_arg, default=None, help="constant turn: steer ramp time [s] (0)")
    p.add_argument(
        "--tyre",
        default=None,
        choices=["linear", "fiala", "magic"],
        help=f"nonlinear model: axle tyre model (default {NONLINEAR_DEFAULTS['tyre']})",
    )
    p.add_argument(
        "--mu",
        type=lambda x: number_arg(x, "--mu", 0.05, 1.5, lo_open=False, unit=""),
        default=None,
        help=f"nonlinear model: tyre-road friction [0.05, 1.5] (default {NONLINEAR_DEFAULTS['mu']})",
    )
    p.add_argument(
        "--brake-axle",
        default=None,
        choices=["front", "drive", "trailer"],
        help="nonlinear model: braking scenario, the axle braked from --brake-time on",
    )
    p.add_argument(
        "--brake-time",
        type=duration_arg,
        default=None,
        help=f"with --brake-axle: braking start [s], before the end of the run "
        f"(default {NONLINEAR_DEFAULTS['brake_time']})",
    )
    p.add_argument(
        "--brake-demand",
        type=lambda x: number_arg(x, "--brake-demand", 0.0, 1.0, lo_open=False, unit=""),
        default=None,
        help="with --brake-axle: braking demand, fraction of mu Fz (1 locks the axle) "
        f"(default {NONLINEAR_DEFAULTS['brake_demand']})",
    )
    p.add_argument(
        "--load",
        default=None,
        choices=list(BUILT_LOADS),
        help="j-turn / brake-in-curve: the van's load (default: full-cube for the j-turn, empty for "
        "the brake-in-curve stop, the regulations' worst cases)",
    )
    p.add_argument(
        "--abs-state",
        default=None,
        choices=["ok", "trailer_fault", "drive_fault", "none"],
        help="brake-in-curve: the ABS (default ok)",
    )
    p.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    p.set_defaults(handler=run_simulate)
    return p


def run_simulate_built(args: argparse.Namespace) -> int:
    """``simulate --manoeuvre j-turn|brake-in-curve``: the regulation's run on the v2 truck
    (no stability control, a preview driver; :mod:`trailer_env.analysis.built_manoeuvres`);
    writes manoeuvre.csv, manoeuvre.png (LTR, roll, articulation, lane offsets) and summary.json."""
    from trailer_env._io import atomic_write
    from trailer_env.analysis import built_manoeuvres as bm

    planar = [f"--{k.replace('_', '-')}" for k in ("steer_deg", "t0", "period", "ramp", "tyre", "brake_axle",
              "brake_time", "brake_demand") if getattr(args, k) is not None]  # fmt: skip
    if planar or args.model != "linear":
        raise ValueError(
            f"--manoeuvre {args.manoeuvre} runs the v2 truck's yaw-roll plant with its own driver: "
            f"{', '.join(planar) or '--model ' + args.model} would be ignored"
        )
    res = bm.run(args.manoeuvre, args.speed, args.load, args.mu, args.abs_state, args.duration)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "manoeuvre.csv", bm.csv_text(res.columns))
    atomic_write(args.out / "summary.json", json_text(res.summary))
    png = bm.plot(res.columns, res.title, args.out / "manoeuvre.png")
    s = res.summary
    print(res.title)
    print(
        f"  in lane: {s['in_lane']}, rolled over: {s['rolled_over']}, peak LTR {s['peak_ltr']:.3f}, "
        f"peak articulation {s['peak_articulation_deg']:.3g} deg, end speed {s['end_speed']:.3g} m/s"
    )
    print(f"  wrote {args.out / 'manoeuvre.csv'}\n  wrote {png}\n  wrote {args.out / 'summary.json'}")
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``simulate``."""
    from trailer_env._io import atomic_write
    from trailer_env.analysis.manoeuvres import trajectory_to_csv
    from trailer_env.analysis.plotting import plot_trajectory

    if args.manoeuvre in BUILT_MANOEUVRES:
        return run_simulate_built(args)
    if args.steer_deg is None:
        raise ValueError(f"--manoeuvre {args.manoeuvre} needs --steer-deg")
    if args.load is not None or args.abs_state is not None:
        raise ValueError("--load and --abs-state apply to the j-turn and brake-in-curve manoeuvres only")
    check_simulate_args(args)
    traj = simulate(get_preset(args.preset), args)
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = trajectory_to_csv(traj, args.out / "trajectory.csv")
    png_path = plot_trajectory(traj, args.out / "trajectory.png")
    s = traj.summary()
    json_path = args.out / "summary.json"
    atomic_write(json_path, json_text(s))
    print(
        f"{traj.preset} {traj.model}: {traj.manoeuvre} at {args.speed:g} m/s, steer {args.steer_deg:g} deg, "
        f"{s['duration_s']:g} s"
    )
    print(
        f"  final position ({s['final_x_m']:.4g}, {s['final_y_m']:.4g}) m, "
        f"heading {s['final_heading_deg']:.4g} deg, "
        f"peak |articulation| {s['peak_articulation_deg']:.4g} deg"
    )
    crossings = ", ".join(
        f"{level:g} deg " + _fmt_time(s[f"articulation_{level:g}deg_time_s"])
        for level in ARTICULATION_MARKS_DEG
    )
    print(f"  |articulation| crossed {crossings}")
    if traj.event:
        when = "" if traj.event_time is None else f", its criterion met at {traj.event_time:.3f} s"
        print(f"  stability event: {traj.event}{when}")
    if traj.stop_reason:
        print(f"  stopped: {traj.stop_reason}")
    print(f"  wrote {csv_path}\n  wrote {png_path}\n  wrote {json_path}")
    return 0


def _fmt_time(t: Any) -> str:
    return "never" if t is None else f"at {t:.3f} s"
