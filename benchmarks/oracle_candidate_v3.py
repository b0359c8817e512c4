"""A candidate portfolio for the v3 oracle, measured on the jackknife suite's validation cases
before the v3 results are re-made with it.

Usage::

    python benchmarks/oracle_candidate_v3.py [--add NAME[=PATH] ...] [--jobs 2] [--out DIR]

The candidate is the published v3 portfolio (``rollout_oracle.DEFAULT_PORTFOLIO``, its learned
members pinned in ``agents/models/oracle_v3/``) plus each ``--add``. That is a registered
controller (``esc_lamp``) or a ``train.py`` run directory or model zip under a label. It runs on
the 80 validation cases (``regulatory_v2.JACKKNIFE_VALIDATION``) beside every added member alone.
Every run is compared with the published oracle's (``docs/benchmark/
TractorTrailerNonlinear-v3/regulatory_validation/regulatory.json``). The question: does the
candidate pass every run any of its members passes, as a bound must? It runs on validation
cases only, so it chooses nothing on a test case. Writes ``oracle_candidate.json`` and
``oracle_candidate.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

ENV_ID = "trailer_env/TractorTrailerNonlinear-v3"
PUBLISHED = (
    ROOT / "docs" / "benchmark" / "TractorTrailerNonlinear-v3" / "regulatory_validation" / "regulatory.json"
)


def feasible_runs(result: dict[str, Any]) -> dict[tuple[str, int], bool]:
    """``{(test, run index): passed}`` over the feasible runs of one row's results."""
    return {
        (t, k): bool(x["pass"])
        for t in sorted(result)
        for k, x in enumerate(result[t]["runs"])
        if x["feasible"]
    }


def compare(result: dict[str, dict[str, Any]], published: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Per row: feasible runs passed, and the runs it passes that the candidate oracle fails
    (``over_candidate``) and that the published oracle fails (``over_published``)."""
    cand = feasible_runs(result["oracle_candidate"])
    pub = feasible_runs(published["oracle_clairvoyant"])
    out: dict[str, Any] = {"runs": len(cand), "published_oracle": sum(pub.values())}
    for name, r in result.items():
        mine = feasible_runs(r)
        out[name] = {
            "passed": sum(mine.values()),
            "over_candidate": sum(p and not cand[k] for k, p in mine.items()),
            "over_published": sum(p and not pub[k] for k, p in mine.items()),
        }
    return out


def markdown(res: dict[str, Any]) -> str:
    """The table of :func:`compare` with the candidate's members."""
    c = res["compare"]
    lines = [
        "## A candidate v3 oracle on the jackknife suite's validation cases",
        "",
        f"Portfolio: the published one plus {', '.join(f'`{a}`' for a in res['added'])}. "
        f"Feasible runs: {c['runs']}. The published oracle passes {c['published_oracle']}.",
        "",
        "| row | passed | runs it passes that the candidate fails | that the published oracle fails |",
        "|---|---|---|---|",
    ]
    for name in res["rows"]:
        e = c[name]
        lines.append(f"| `{name}` | {e['passed']} | {e['over_candidate']} | {e['over_published']} |")
    lines += ["", f"{res['seconds'] / 60:.1f} min on {res['jobs']} processes."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument(
        "--add",
        action="append",
        default=[],
        metavar="NAME[=PATH]",
        help="a member to add: a registered controller, or LABEL=PATH of a run directory or model zip",
    )
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs} must be >= 1")
    if not args.add:
        ap.error("--add at least one member (without one the candidate is the published oracle)")
    from agents.benchmark import regulatory_v2 as reg
    from agents.benchmark.oracle_v2 import portfolio_member
    from agents.controllers.rollout_oracle import DEFAULT_PORTFOLIO, RolloutOracle
    from agents.loading import load_controller

    added: dict[str, Any] = {}
    for item in args.add:
        label, _, path = item.partition("=")
        if label in DEFAULT_PORTFOLIO or label in added:
            ap.error(f"--add {item!r}: {label!r} is already a member")
        added[label] = load_controller(path or label, ENV_ID)
    members = {n: portfolio_member(n, ENV_ID) for n in DEFAULT_PORTFOLIO} | added
    oracle = RolloutOracle(members)
    t0 = time.perf_counter()
    result = reg.run_suite(
        {"oracle_candidate": oracle, **added}, args.jobs, reg.JACKKNIFE_VALIDATION, None, ENV_ID
    )
    published = json.loads(PUBLISHED.read_text())
    res = {
        "env_id": ENV_ID,
        "added": list(added),
        "portfolio": list(members),
        "rows": ["oracle_candidate", *added],
        "compare": compare(result, published),
        "passes": {n: {f"{t}#{k}": p for (t, k), p in feasible_runs(r).items()} for n, r in result.items()},
        "seconds": time.perf_counter() - t0,
        "jobs": args.jobs,
    }
    from trailer_env._io import atomic_write, json_ready, json_text

    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "oracle_candidate.json", json_text(json_ready(res)))
    md = markdown(res)
    atomic_write(args.out / "oracle_candidate.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
