"""A candidate portfolio for the v3 oracle, measured on the jackknife suite's validation cases
before the v3 results are re-made with it.

Usage::

    python benchmarks/oracle_candidate_v3.py [--add NAME[=PATH] ...] [--episodes N] [--jobs 2] [--out DIR]

The candidate is the published v3 portfolio (``oracle_v2.portfolio``, its learned members
pinned in ``agents/models/oracle_v3/``) plus each ``--add``. That is a registered
controller (``esc_lamp``) or a ``train.py`` run directory or model zip under a label. It runs on
the 80 validation cases (``regulatory_v2.JACKKNIFE_VALIDATION``) beside every added member alone.
Every run is compared with the published oracle's (``docs/benchmark/
TractorTrailerNonlinear-v3/regulatory_validation/regulatory.json``). The question: does the
candidate pass every run any of its members passes, as a bound must? It runs on validation
cases only, so it chooses nothing on a test case. With ``--episodes N`` the candidate and the
added members also run on the first ``N`` validation seeds of the random suite (``10_000_000 +
k``). There each member is paired with the candidate, and the candidate with the published
oracle's stored validation rows (``oracle_clairvoyant_validation.json``). Writes
``oracle_candidate.json`` and ``oracle_candidate.md`` to ``--out``. The measurement published
in ``docs/training/oracle_candidate_v3/`` added ``esc_lamp`` and three PPO runs on it to the
first v3 portfolio (v2's names, ``rollout_oracle.DEFAULT_PORTFOLIO``, over the first v3
release's models), with ``--episodes 200``: 19 min on 2 cores.  It led to the published v3
portfolio, which holds ``esc_lamp`` and those runs, shipped (``docs/oracle.md``).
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

from agents.benchmark import regulatory_v2 as reg  # noqa: E402

ENV_ID = "trailer_env/TractorTrailerNonlinear-v3"
STORED = ROOT / "docs" / "benchmark" / "TractorTrailerNonlinear-v3"
PUBLISHED = STORED / "regulatory_validation" / "regulatory.json"


def compare(result: dict[str, dict[str, Any]], published: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Per row: feasible runs passed, and the runs it passes that the candidate oracle fails
    (``over_candidate``) and that the published oracle fails (``over_published``)."""
    cand = reg.feasible_passes(result["oracle_candidate"])
    pub = reg.feasible_passes(published["oracle_clairvoyant"])
    out: dict[str, Any] = {"runs": len(cand), "published_oracle": sum(pub.values())}
    for name, r in result.items():
        mine = reg.feasible_passes(r)
        out[name] = {
            "passed": sum(mine.values()),
            "over_candidate": sum(p and not cand[k] for k, p in mine.items()),
            "over_published": sum(p and not pub[k] for k, p in mine.items()),
        }
    return out


def random_suite(oracle: Any, added: dict[str, Any], episodes: int, jobs: int) -> dict[str, Any]:
    """The candidate and the added members on the first ``episodes`` validation seeds, paired
    with the candidate; the candidate paired with the published oracle's stored rows."""
    import numpy as np

    from agents.benchmark import bench_v2
    from agents.benchmark.metrics import paired_comparison
    from agents.benchmark.scenarios import EVAL_SEED_BASE

    seeds = [EVAL_SEED_BASE + k for k in range(episodes)]
    per = bench_v2._run_all(ENV_ID, {"oracle_candidate": oracle, **added}, seeds, jobs)
    stored = json.loads((STORED / "oracle_clairvoyant_validation.json").read_text())["episodes"]
    pub = {int(e["seed"]): e for e in stored}
    pub_rows = [pub[s] for s in seeds]
    cand = per["oracle_candidate"]
    rows: dict[str, Any] = {}
    for name, eps in per.items():
        e: dict[str, Any] = {
            "return_mean": float(np.mean([r["return"] for r in eps])),
            "success_rate": float(np.mean([bool(r["success"]) for r in eps])),
        }
        if name != "oracle_candidate":
            e["vs_candidate"] = paired_comparison([r["return"] for r in eps], [r["return"] for r in cand])
            pairs = list(zip(eps, cand, strict=True))
            e["success_only_it"] = sum(bool(a["success"]) and not b["success"] for a, b in pairs)
            e["success_only_candidate"] = sum(bool(b["success"]) and not a["success"] for a, b in pairs)
        rows[name] = e
    rows["oracle_candidate"]["vs_published"] = paired_comparison(
        [r["return"] for r in cand], [float(r["return"]) for r in pub_rows]
    )
    return {
        "episodes": episodes,
        "rows": rows,
        "published_oracle": {
            "return_mean": float(np.mean([float(r["return"]) for r in pub_rows])),
            "success_rate": float(np.mean([bool(r["success"]) for r in pub_rows])),
        },
    }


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
    rnd = res.get("random")
    if rnd:
        lines += [
            "",
            f"On the first {rnd['episodes']} validation seeds of the random suite (the published oracle: "
            f"{rnd['published_oracle']['return_mean']:.1f}, {rnd['published_oracle']['success_rate']:.1%}):",
            "",
            "| row | return | success | - the candidate, paired | successes only it / only the candidate |",
            "|---|---|---|---|---|",
        ]
        for name, e in rnd["rows"].items():
            if "vs_candidate" in e:
                v = e["vs_candidate"]
                lo, hi = v["mean_diff_ci95"]
                paired = f"{v['mean_diff']:+.1f} [{lo:+.1f}, {hi:+.1f}]"
                only = f"{e['success_only_it']} / {e['success_only_candidate']}"
            else:
                paired = only = ""
            lines.append(
                f"| `{name}` | {e['return_mean']:.1f} | {e['success_rate']:.1%} | {paired} | {only} |"
            )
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
    ap.add_argument(
        "--episodes",
        type=int,
        default=0,
        help="validation seeds of the random suite too (0: none; at most 200)",
    )
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs} must be >= 1")
    if not 0 <= args.episodes <= 200:
        ap.error(f"--episodes {args.episodes} must be in [0, 200] (the published oracle's validation rows)")
    if not args.add:
        ap.error("--add at least one member (without one the candidate is the published oracle)")
    from agents.benchmark.oracle_v2 import portfolio, portfolio_member
    from agents.controllers.rollout_oracle import RolloutOracle
    from agents.loading import load_controller

    added: dict[str, Any] = {}
    for item in args.add:
        label, _, path = item.partition("=")
        if label in portfolio(ENV_ID) or label in added:
            ap.error(f"--add {item!r}: {label!r} is already a member")
        added[label] = load_controller(path or label, ENV_ID)
    members = {n: portfolio_member(n, ENV_ID) for n in portfolio(ENV_ID)} | added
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
        "passes": {
            n: {f"{t}#{k}": p for (t, k), p in reg.feasible_passes(r).items()} for n, r in result.items()
        },
        "seconds": time.perf_counter() - t0,
        "jobs": args.jobs,
    }
    if args.episodes:
        res["random"] = random_suite(oracle, added, args.episodes, args.jobs)
        res["seconds"] = time.perf_counter() - t0
    from trailer_env._io import atomic_write, json_ready, json_text

    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "oracle_candidate.json", json_text(json_ready(res)))
    md = markdown(res)
    atomic_write(args.out / "oracle_candidate.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
