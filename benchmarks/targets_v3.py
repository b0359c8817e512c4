"""The PPO issue's targets on the v3 task, read off the stored v3 tables.

Usage: ``python benchmarks/targets_v3.py [--results DIR] [--out DIR]`` (seconds; it runs no
episode).

Per learned row of the published v3 benchmark (``docs/benchmark/TractorTrailerNonlinear-v3``:
its ``episodes.csv``, ``aggregate.json`` and ``regulatory/regulatory.json``), against ``esc``
on the same 1000 test seeds and the same suite runs:

- return and success above ``esc``'s: the paired 95 % CI of the difference above zero
  (``metrics.paired_comparison``; success as 0/1 per episode, in points);
- collision, jackknife and rollover rates not above ``esc``'s;
- ``decel_delivered`` at least 0.95, RMS lane offset at most 1.2 x ``esc``'s;
- ``gap_closed`` at least 0.5 towards the oracle: on the random suite in mean return, on the
  regulatory + jackknife suites in feasible runs passed.

Beside them, where the lane target stands per scenario: each row's mean RMS lane offset in
each scenario against ``esc``'s, and the scenario's share of the row's excess over the bound
(``n_s / N (rms_s - 1.2 esc_s)``, in mm: they add up to the row's margin to the bound, so a
positive total is a miss, and the scenarios that carry it are the large positive ones).

Writes ``targets.json`` and ``targets.md`` to ``--out`` (default: the results directory).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from agents.benchmark import regulatory_v2 as reg
from agents.benchmark.metrics import gap_closed, paired_comparison
from agents.benchmark.report import read_episodes
from trailer_env._io import atomic_write, json_ready, json_text

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "benchmark" / "TractorTrailerNonlinear-v3"
#: the rows the targets apply to (the shipped nonlinear seeds and PPO-Lagrangian), and the
#: linear one (train linear, test nonlinear), reported beside them
ROWS = ("ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian", "ppo_linear")
REPORTED = ("ppo_linear",)
ORACLE = "oracle_clairvoyant"
DECEL_MIN, RMS_MAX, GAP_MIN = 0.95, 1.2, 0.5
RATES = ("collision_rate", "jackknife_rate", "rollover_rate")


def _column(rows: dict[int, dict[str, str]], seeds: list[int], key: str) -> np.ndarray:
    if key == "success":
        return np.array([rows[s][key] == "True" for s in seeds], dtype=np.float64)
    return np.array([float(rows[s][key]) for s in seeds])


def compute(results: Path) -> dict[str, Any]:
    """The targets of every row of :data:`ROWS` the tables hold."""
    episodes = read_episodes(results / "episodes.csv")
    agg = json.loads((results / "aggregate.json").read_text())
    suites = json.loads((results / "regulatory" / "regulatory.json").read_text())
    seeds = sorted(episodes["esc"])
    esc, oracle = agg["esc"], agg[ORACLE]
    passed = {n: sum(reg.feasible_passes(r).values()) for n, r in suites.items()}
    feasible = len(reg.feasible_passes(suites["esc"]))
    out: dict[str, Any] = {
        "env_id": esc["env_id"],
        "episodes": len(seeds),
        "esc": {
            k: esc[k] for k in ("return_mean", "success_rate", *RATES, "decel_delivered", "rms_lane_offset")
        },
        "oracle": {"return_mean": oracle["return_mean"], "success_rate": oracle["success_rate"]},
        "suites": {"feasible_runs": feasible, "esc": passed["esc"], "oracle": passed[ORACLE]},
        "rows": {},
    }
    for name in ROWS:
        if name not in episodes:
            continue
        a = agg[name]
        ret = paired_comparison(
            _column(episodes[name], seeds, "return"), _column(episodes["esc"], seeds, "return")
        )
        suc = paired_comparison(
            _column(episodes[name], seeds, "success"), _column(episodes["esc"], seeds, "success")
        )
        rms_ratio = a["rms_lane_offset"] / esc["rms_lane_offset"]
        gap = gap_closed(a["return_mean"], esc["return_mean"], oracle["return_mean"])
        suite_gap = gap_closed(passed[name], passed["esc"], passed[ORACLE]) if name in passed else None
        row = {
            "return_vs_esc": [ret["mean_diff"], *ret["mean_diff_ci95"]],
            "success_vs_esc_points": [100 * suc["mean_diff"], *(100 * x for x in suc["mean_diff_ci95"])],
            "rates": {k: a[k] for k in RATES},
            "decel_delivered": a["decel_delivered"],
            "rms_ratio": rms_ratio,
            "gap_closed_random": gap,
            "suites_passed": passed.get(name),
            "gap_closed_suites": suite_gap,
        }
        row["met"] = {
            "return": ret["mean_diff_ci95"][0] > 0,
            "success": suc["mean_diff_ci95"][0] > 0,
            "rates": all(a[k] <= esc[k] for k in RATES),
            "decel_delivered": a["decel_delivered"] >= DECEL_MIN,
            "rms": rms_ratio <= RMS_MAX,
            "gap_closed_random": gap is not None and gap >= GAP_MIN,
            "gap_closed_suites": suite_gap is not None and suite_gap >= GAP_MIN,
        }
        out["rows"][name] = row
        out["rows"][name]["rms_by_scenario"] = _rms_by_scenario(episodes, name, seeds)
    return out


def _rms_by_scenario(episodes: dict[str, dict[int, dict[str, str]]], name: str, seeds: list[int]) -> dict:
    """Per scenario: episodes, mean RMS lane offset of ``esc`` and of the row [m], their ratio,
    and the scenario's share of the row's excess over :data:`RMS_MAX` x ``esc`` [mm]."""
    out: dict[str, dict[str, float]] = {}
    for scenario in sorted({episodes["esc"][s]["scenario"] for s in seeds}):
        ss = [s for s in seeds if episodes["esc"][s]["scenario"] == scenario]
        e = float(_column(episodes["esc"], ss, "rms_lane_offset").mean())
        r = float(_column(episodes[name], ss, "rms_lane_offset").mean())
        out[scenario] = {
            "episodes": len(ss),
            "esc": e,
            "row": r,
            "ratio": r / e,
            "excess_mm": 1000.0 * len(ss) / len(seeds) * (r - RMS_MAX * e),
        }
    return out


def _ci(v: list[float]) -> str:
    return f"{v[0]:+.1f} [{v[1]:+.1f}, {v[2]:+.1f}]"


def _mark(text: str, ok: bool) -> str:
    return text if ok else f"**{text} (missed)**"


def markdown(res: dict[str, Any]) -> str:
    """One column per row, one line per target; a missed target in bold."""
    e, s = res["esc"], res["suites"]
    names = list(res["rows"])
    lines = [
        f"## The PPO issue's targets on {res['env_id']} ({res['episodes']} test seeds, paired with `esc`)",
        "",
        "| target | "
        + " | ".join(f"`{n}`" + (" (reported, not a target row)" if n in REPORTED else "") for n in names)
        + " |",
        "|---|" + "---|" * len(names),
    ]

    def line(label: str, cell: Any) -> None:
        lines.append(f"| {label} | " + " | ".join(cell(res["rows"][n]) for n in names) + " |")

    line("return, CI above 0", lambda r: _mark(_ci(r["return_vs_esc"]), r["met"]["return"]))
    line("success, points, CI above 0", lambda r: _mark(_ci(r["success_vs_esc_points"]), r["met"]["success"]))
    rates = " / ".join(f"{100 * e[k]:.1f}" for k in RATES)
    line(
        f"collision / jackknife / rollover % at most `esc`'s ({rates})",
        lambda r: _mark(" / ".join(f"{100 * r['rates'][k]:.1f}" for k in RATES), r["met"]["rates"]),
    )
    line(
        f"decel delivered at least {DECEL_MIN} (`esc` {e['decel_delivered']:.3f})",
        lambda r: _mark(f"{r['decel_delivered']:.3f}", r["met"]["decel_delivered"]),
    )
    line(
        f"RMS offset at most {RMS_MAX} x `esc`'s ({e['rms_lane_offset']:.3f} m)",
        lambda r: _mark(f"{r['rms_ratio']:.3f} x", r["met"]["rms"]),
    )
    lead = res["oracle"]["return_mean"] - e["return_mean"]
    line(
        f"`gap_closed` at least {GAP_MIN}, random suite (oracle +{lead:.1f} over `esc`)",
        lambda r: _mark(f"{r['gap_closed_random']:.2f}", r["met"]["gap_closed_random"]),
    )
    line(
        f"`gap_closed` at least {GAP_MIN}, suites (feasible runs of {s['feasible_runs']}: "
        f"oracle {s['oracle']}, `esc` {s['esc']})",
        lambda r: (
            "-"
            if r["gap_closed_suites"] is None
            else _mark(f"{r['gap_closed_suites']:.2f} ({r['suites_passed']})", r["met"]["gap_closed_suites"])
        ),
    )
    scenarios = list(res["rows"][names[0]]["rms_by_scenario"]) if names else []
    lines += [
        "",
        f"### RMS lane offset per scenario: ratio to `esc`, and the scenario's share of the excess over "
        f"{RMS_MAX} x `esc` [mm]",
        "",
        "A row meets the lane target when its shares add up to at most 0; the large positive shares",
        "are the scenarios that stand in the way.",
        "",
        "| scenario | episodes | `esc` [m] | " + " | ".join(f"`{n}`" for n in names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for sc in scenarios:
        first = res["rows"][names[0]]["rms_by_scenario"][sc]
        cells = [
            f"{res['rows'][n]['rms_by_scenario'][sc]['ratio']:.2f} x, "
            f"{res['rows'][n]['rms_by_scenario'][sc]['excess_mm']:+.2f}"
            for n in names
        ]
        lines.append(f"| {sc} | {first['episodes']} | {first['esc']:.3f} | " + " | ".join(cells) + " |")
    totals = [
        f"{sum(v['excess_mm'] for v in res['rows'][n]['rms_by_scenario'].values()):+.2f}" for n in names
    ]
    lines.append("| **total** | | | " + " | ".join(totals) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--results", type=Path, default=RESULTS, help="a v3 benchmark's results directory")
    ap.add_argument("--out", type=Path, default=None, help="where to write (default: --results)")
    args = ap.parse_args(argv)
    for need in ("episodes.csv", "aggregate.json", "regulatory/regulatory.json"):
        if not (args.results / need).is_file():
            ap.error(
                f"--results {args.results}: no {need} (make the v3 tables first: republish_v2.py --task v3)"
            )
    res = compute(args.results)
    out = args.out or args.results
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "targets.json", json_text(json_ready(res)))
    md = markdown(res)
    atomic_write(out / "targets.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
