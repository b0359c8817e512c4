"""The v2 benchmark against a stored oracle run under env settings: does the oracle still bound?

Usage: ``python benchmarks/oracle_bound_v2.py --oracle FILE --out DIR [--rows a,LABEL=PATH,...] [--jobs 2]``

``FILE`` is the output of ``python -m agents.benchmark.oracle_v2 --env-kwargs JSON --out FILE``:
the rollout oracle's episodes on some test seeds of the v2 task with settings that keep the
observation (``trailer_offset``, ``lane_change_demand_max``, ...).  This script checks that its
behaviour key is current, runs the rows (default: the oracle's whole portfolio but ``slowdown``)
on the same seeds with the same settings, and writes the benchmark's ``aggregate.md``,
``aggregate.json``, ``episodes.csv`` and ``checks.json`` to ``DIR``: the headline table,
success per stratum and scenario, the headroom, the probe check and the bound check (paired
95 % CIs of ``row - oracle``, overall and in every scenario and stratum).  It adds the
episodes the oracle fails, by scenario (an upper bound on what no controller can survive),
and ``gap_closed`` of the learned rows, ``(R - R_esc) / (R_oracle - R_esc)`` of the mean
returns.  Exit status 3 when a probe beats ``esc`` or a row beats the oracle.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import trailer_env  # noqa: F401
from agents.benchmark import bench_v2, oracle_v2
from agents.loading import load_controller
from trailer_env._io import atomic_write

ENV_ID = "trailer_env/TractorTrailerNonlinear-v2"
ROWS = tuple(n for n in oracle_v2.DEFAULT_PORTFOLIO if n != "slowdown")


def load(path: Path) -> dict[str, Any]:
    """The oracle results of ``path``; ``ValueError`` naming the file where they are not the
    current oracle's on ``ENV_ID`` with the settings they record."""
    try:
        data = json.loads(path.read_text())
        settings = {k: tuple(v) if isinstance(v, list) else v for k, v in data.get("settings", {}).items()}
        key, episodes = data["key"], data["episodes"]
    except (OSError, ValueError, KeyError, AttributeError) as exc:
        raise ValueError(f"{path}: not an oracle results file of oracle_v2 ({exc})") from None
    if data.get("env_id") != ENV_ID:
        raise ValueError(f"{path}: results of {data.get('env_id')!r}, not {ENV_ID!r}")
    current = oracle_v2.current_key(ENV_ID, data.get("every", 20), settings)
    if key != current:
        raise ValueError(
            f"{path}: behaviour key {key} is stale (the oracle's is {current}); run oracle_v2 again"
        )
    return {"settings": settings, "episodes": episodes}


def extra_lines(result: dict[str, Any], oracle: list[dict[str, Any]]) -> list[str]:
    """The oracle's failures by scenario (from its episodes) and the learned rows' ``gap_closed``
    (from the aggregate ``result``; module docstring)."""
    fails = Counter(str(r["scenario"]) for r in oracle if not r["success"])
    lines = ["", "### Episodes the oracle fails", ""]
    if fails:
        lines.append(
            f"{sum(fails.values())} of {len(oracle)}: "
            + ", ".join(f"{s} {k}" for s, k in sorted(fails.items()))
        )
    else:
        lines.append(f"none of {len(oracle)}")
    if bench_v2.REFERENCE in result:
        ref = result[bench_v2.REFERENCE]["return_mean"]
        gap = result[bench_v2.ORACLE]["return_mean"] - ref
        lines += ["", "### gap_closed (mean return)", ""]
        for name in bench_v2.learned(list(result)):
            closed = (result[name]["return_mean"] - ref) / gap if abs(gap) > 1e-9 else float("nan")
            lines.append(f"- `{name}`: {closed:.2f}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--oracle", type=Path, required=True, help="oracle_v2's results under settings")
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    ap.add_argument(
        "--rows",
        default=",".join(ROWS),
        help="comma-separated controllers: registered names or LABEL=PATH to a model",
    )
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs} must be >= 1")
    rows = dict(n.split("=", 1) if "=" in n else (n, n) for n in args.rows.split(",") if n)
    if not rows or bench_v2.ORACLE in rows:
        ap.error(f"--rows {args.rows!r}: name the controllers to run (the oracle's rows come from --oracle)")
    try:
        stored = load(args.oracle)
    except ValueError as exc:
        ap.error(str(exc))
    settings = stored["settings"]
    seeds = sorted(int(r["seed"]) for r in stored["episodes"])
    try:
        ctrls = {label: load_controller(what, ENV_ID, env_kwargs=settings) for label, what in rows.items()}
    except (KeyError, ValueError, OSError) as exc:
        ap.error(str(exc))
    result, violations = bench_v2.run(
        ENV_ID, ctrls, seeds, args.out, args.jobs, stored={bench_v2.ORACLE: stored["episodes"]},
        env_kwargs=settings,
    )  # fmt: skip
    text = (
        (args.out / "aggregate.md").read_text().rstrip("\n")
        + "\n"
        + "\n".join(extra_lines(result, stored["episodes"]))
        + "\n"
    )
    atomic_write(args.out / "aggregate.md", text)
    sys.stdout.write(text)
    return 3 if violations else 0


if __name__ == "__main__":
    raise SystemExit(main())
