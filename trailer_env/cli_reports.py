"""The report subcommands of ``trailer-env``: ``analyze`` (the linear model's eigenvalues,
stability, steady-state gains and critical speed), ``figures`` (the figure set), ``inertia``
(the pendulum inertias of the scale model) and ``pbs`` (PBS-style measures over a truck's
payload range, or its static rollover thresholds); each one's ``add_<name>_parser`` and
``run_<name>`` handler, and the reports behind them (:func:`analyze`, :func:`inertia_report`).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from trailer_env._cli_args import add_preset_arg, number_arg, speed_list_arg
from trailer_env._io import json_ready, json_text
from trailer_env.physics import linear
from trailer_env.physics.params import VehicleParams
from trailer_env.physics.presets import get_preset

THESIS_INERTIA = {"tractor": 0.129, "trailer": 0.98}  #: [kg m^2] printed in thesis Ch. 5 / App. D


def _dump_json(obj: Any) -> None:
    print(json.dumps(json_ready(obj), indent=2, allow_nan=False))


# ---------------------------------------------------------------------------------------------
# analyze
# ---------------------------------------------------------------------------------------------
def analyze(params: VehicleParams, speeds: Sequence[float]) -> dict[str, Any]:
    """Eigenvalues, stability and steady-state gains at each speed, and the critical speed.

    :param params: vehicle parameters
    :param speeds: forward speeds [m/s], each > 0
    :return: the object printed by ``trailer-env analyze --json`` (before NaN -> null)
    """
    cs = linear.critical_speed(params)
    results = []
    for U in speeds:
        gains = linear.steady_state_gains(params, U)
        results.append(
            {
                "speed": float(U),
                "eigenvalues": [[float(z.real), float(z.imag)] for z in linear.eigenvalues(params, U)],
                "stable": linear.is_stable(params, U),
                "articulation_per_steer": gains.articulation_per_steer,
                "yaw_rate_per_steer": gains.yaw_rate_per_steer,
                "lateral_acceleration_per_steer": gains.lateral_acceleration_per_steer,
            }
        )
    out: dict[str, Any] = {
        "preset": params.name,
        "critical_speed": cs.speed,
        "critical_mode": cs.mode,
        "critical_eigenvalue": None if cs.eigenvalue is None else [cs.eigenvalue.real, cs.eigenvalue.imag],
        "results": results,
    }
    from trailer_env.physics import truck

    if params.name in truck.TRUCKS:  # the nominal load above; the payload range here
        out["payload_stability"] = truck.stability_table(truck.TRUCKS[params.name])
    return out


def add_analyze_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``analyze --preset NAME --speeds 4,10,25 [--json]``."""
    p = subparsers.add_parser(
        "analyze",
        help="eigenvalues, stability, steady-state gains, critical speed",
        description="Linear-model analysis (thesis Eq. 3.2) at the given speeds.",
    )
    add_preset_arg(p)
    p.add_argument(
        "--speeds",
        type=speed_list_arg,
        default=[4.0, 10.0, 25.0],
        help="comma-separated speeds in m/s (default: 4,10,25)",
    )
    p.add_argument("--json", action="store_true", help="print JSON (NaN as null)")
    p.set_defaults(handler=run_analyze)
    return p


def _fmt_num(x: float, spec: str = ".4g") -> str:
    return "n/a" if x is None or not math.isfinite(x) else format(x, spec)


def run_analyze(args: argparse.Namespace) -> int:
    """Handler of ``analyze``."""
    report = analyze(get_preset(args.preset), args.speeds)
    if args.json:
        _dump_json(report)
        return 0
    cs = report["critical_speed"]
    print(
        f"preset {report['preset']}: critical speed "
        + (f"{cs:.4g} m/s ({report['critical_mode']})" if cs is not None else "none in 0.5-80 m/s")
    )
    print(
        f"{'U [m/s]':>8} {'stable':>6} {'psi/delta':>10} {'r1/delta':>10} {'ay/delta':>11}  eigenvalues [1/s]"
    )
    print(f"{'':>8} {'':>6} {'[-]':>10} {'[1/s]':>10} {'[m/s^2/rad]':>11}")
    for r in report["results"]:
        eig = ", ".join(f"{re:.4g}{im:+.4g}j" if im else f"{re:.4g}" for re, im in r["eigenvalues"])
        print(
            f"{r['speed']:>8.4g} {'yes' if r['stable'] else 'NO':>6} "
            f"{_fmt_num(r['articulation_per_steer']):>10} {_fmt_num(r['yaw_rate_per_steer']):>10} "
            f"{_fmt_num(r['lateral_acceleration_per_steer']):>11}  {eig}"
        )
    if "payload_stability" in report:
        print(
            "over the payload range (linear model; cg behind the kingpin, h: combined cg ahead of the axle):"
        )
        print(f"{'payload [kg]':>12} {'cg [m]':>7} {'h [m]':>6} {'critical speed':>15}  mode")
        for row in report["payload_stability"]:
            crit = row["critical_speed"]
            text = "stable to 45" if crit is None else f"{crit:.4g} m/s"
            print(
                f"{row['payload_mass']:>12.0f} {row['payload_cg']:>7.2f} {row['trailer_h']:>6.2f} "
                f"{text:>15}  {row['mode'] or '-'}"
            )
    return 0


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------
def add_figures_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``figures --out DIR``."""
    p = subparsers.add_parser(
        "figures",
        help="root loci, Figs B-1..B-4, similitude table",
        description="Write the figure set (plotting.make_figures) into DIR.",
    )
    p.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")
    p.set_defaults(handler=run_figures)
    return p


def run_figures(args: argparse.Namespace) -> int:
    """Handler of ``figures``."""
    from trailer_env.analysis.plotting import make_figures

    for path in make_figures(args.out):
        print(f"wrote {path}")
    return 0


# ---------------------------------------------------------------------------------------------
# inertia
# ---------------------------------------------------------------------------------------------
def inertia_report() -> dict[str, dict[str, float]]:
    """Pendulum results of the scale tractor and trailer (thesis Eq. 5.1, Tables D-2..D-6)."""
    from dataclasses import asdict

    from trailer_env.physics.inertia import scale_tractor_inertia, scale_trailer_inertia

    out = {}
    for name, res in (("tractor", scale_tractor_inertia()), ("trailer", scale_trailer_inertia())):
        row = asdict(res)
        row["thesis_value"] = THESIS_INERTIA[name]
        row["difference_percent"] = 100.0 * (res.inertia - THESIS_INERTIA[name]) / THESIS_INERTIA[name]
        out[name] = row
    return out


def add_inertia_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``inertia [--json]``."""
    p = subparsers.add_parser(
        "inertia",
        help="scale-model yaw inertias from the pendulum trials",
        description="Thesis Eq. 5.1 on the ten timed trials of Appendix D.",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=run_inertia)
    return p


def run_inertia(args: argparse.Namespace) -> int:
    """Handler of ``inertia``."""
    report = inertia_report()
    if args.json:
        _dump_json(report)
        return 0
    print(
        f"{'body':<8} {'m [kg]':>7} {'r_g [m]':>7} {'period [s]':>16} {'I [kg m^2]':>20} "
        f"{'trial spread':>12} {'thesis':>7}"
    )
    for name, r in report.items():
        print(
            f"{name:<8} {r['mass']:>7.3g} {r['r_g']:>7.3g} "
            f"{r['period_mean']:>8.4f} ± {r['period_std']:.4f} "
            f"{r['inertia']:>10.4f} ± {r['inertia_se']:.4f} {r['inertia_trial_std']:>12.4f} "
            f"{r['thesis_value']:>7.3g}"
        )
    print(
        "period: mean ± sample std of the ten trials; I: Eq. 5.1 at the mean period ± standard error; "
        "trial spread: std of the per-trial inertias"
    )
    return 0


# ---------------------------------------------------------------------------------------------
# pbs
# ---------------------------------------------------------------------------------------------
def add_pbs_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``pbs [--preset NAME] [--speed U] [--json FILE]``."""
    from trailer_env.analysis.nonlinear_manoeuvres import MAX_SPEED as NL_MAX_SPEED
    from trailer_env.analysis.pbs_manoeuvres import SPEED
    from trailer_env.physics.truck import TRUCKS

    p = subparsers.add_parser(
        "pbs",
        help="PBS-style rearward amplification, offtracking, yaw damping over the payload range",
        description="The ISO 14791 single lane change (tractor lateral acceleration a 0.4 Hz sine "
        "of 0.15 g) and a pulse steer on the nonlinear model, for each load of a truck preset's "
        "payload grid: rearward amplification, high-speed transient offtracking and yaw damping, "
        "each against its limit (the table of docs/truck.md, printed as Markdown).",
    )
    p.add_argument(
        "--preset", default="us-5axle-53ft-van", choices=list(TRUCKS), help="truck (default: %(default)s)"
    )
    p.add_argument(
        "--speed",
        type=lambda x: number_arg(x, "speed", 0.0, NL_MAX_SPEED, lo_open=True, unit="m/s"),
        default=SPEED,
        help=f"test speed [m/s], (0, {NL_MAX_SPEED:g}] (default {SPEED:.4g} = 88 km/h)",
    )
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the table as JSON")
    p.add_argument(
        "--srt",
        action="store_true",
        help="print the static rollover thresholds of the v2 truck (yaw-roll plant) over its loads "
        "instead, against the PBS limit of 0.35 g (the table of docs/truck.md)",
    )
    p.set_defaults(handler=run_pbs)
    return p


def run_pbs(args: argparse.Namespace) -> int:
    """Handler of ``pbs``."""
    from dataclasses import asdict

    from trailer_env._io import atomic_write
    from trailer_env.analysis import pbs
    from trailer_env.physics.truck import TRUCKS

    if args.srt:
        from trailer_env.analysis import rollover

        srt_rows = rollover.srt_table()
        print(rollover.srt_markdown(srt_rows), end="")
        if args.json is not None:
            atomic_write(
                args.json, json_text({"limit_g": rollover.SRT_LIMIT, "rows": [asdict(r) for r in srt_rows]})
            )
            print(f"wrote {args.json}")
        return 0
    rows = pbs.pbs_table(TRUCKS[args.preset], args.speed)
    print(f"{args.preset} at {args.speed:.4g} m/s ({3.6 * args.speed:.4g} km/h)\n")
    print(pbs.markdown_table(rows), end="")
    if args.json is not None:
        limits = {
            "rearward_amplification": pbs.RA_LIMIT,
            "hsto": pbs.HSTO_LIMIT,
            "yaw_damping": pbs.DAMPING_LIMIT,
        }
        report = {
            "preset": args.preset,
            "speed": args.speed,
            "limits": {k: asdict(t) for k, t in limits.items()},
            "rows": [{**asdict(r), "verdicts": r.verdicts()} for r in rows],
        }
        atomic_write(args.json, json_text(report))
        print(f"wrote {args.json}")
    return 0
