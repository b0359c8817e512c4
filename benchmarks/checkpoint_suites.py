"""The regulatory and jackknife suites at every saved checkpoint of training runs: how the
share of the feasible suite runs passed moves with training, against ``esc`` and the oracle.

Usage::

    python benchmarks/checkpoint_suites.py RUN_DIR [RUN_DIR ...] --label NAME [--label ...] \\
        --env trailer_env/TractorTrailerNonlinear-v3 --jobs 2 --json OUT.json [--split validation]

Each run directory is ``train.py``'s (its ``checkpoints/`` saved with ``--checkpoint-freq``).
The levels are read from the published results of the split (``esc`` and
``oracle_clairvoyant``), so ``gap_closed`` is the split's own: ``--split test`` (default) runs
the regulatory tests and the jackknife suite against ``docs/benchmark/<env>/regulatory/
regulatory.json``; these are test cases, so it measures and chooses nothing
(``docs/training.md``). ``--split validation`` runs the jackknife suite's validation cases
(``regulatory_v2.JACKKNIFE_VALIDATION``) against ``docs/benchmark/<env>/regulatory_validation/
regulatory.json``: for choosing a recipe or a checkpoint without the test cases.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from checkpoint_curves import checkpoint_steps  # noqa: E402

#: the published results each split's levels are read from, under ``docs/benchmark/<env>/``
SPLIT_DIRS = {"test": "regulatory", "validation": "regulatory_validation"}


def levels_path(env_id: str, split: str) -> Path:
    """The published suite results (``esc`` and the oracle) of ``split`` on ``env_id``."""
    return ROOT / "docs" / "benchmark" / env_id.split("/")[-1] / SPLIT_DIRS[split] / "regulatory.json"


def passes(result: dict[str, Any]) -> tuple[int, int, int]:
    """Feasible runs passed, feasible runs, jackknifes and spin-outs among them, over both suites."""
    runs = [x for r in result.values() for x in r["runs"] if x.get("feasible", True)]
    jk = sum(x["termination"] in ("jackknife", "spin_out") for x in runs)
    return sum(bool(x["pass"]) for x in runs), len(runs), jk


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="train.py run directories")
    ap.add_argument("--label", action="append", default=[], help="one name per run, in order")
    ap.add_argument("--env", default="trailer_env/TractorTrailerNonlinear-v3", help="the suites' env id")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    ap.add_argument(
        "--split",
        choices=tuple(SPLIT_DIRS),
        default="test",
        help="test: the regulatory tests and the jackknife suite (measures only); validation: the "
        "jackknife suite's validation cases (for choosing)",
    )
    args = ap.parse_args(argv)
    if args.label and len(args.label) != len(args.runs):
        ap.error(f"--label given {len(args.label)} times for {len(args.runs)} runs")
    labels = args.label or [p.name for p in args.runs]
    for run in args.runs:
        try:
            checkpoint_steps(run)
        except ValueError as exc:
            ap.error(f"{exc} (train with --checkpoint-freq)")
    from agents.benchmark import regulatory_v2 as reg
    from agents.loading import load_checkpoint
    from trailer_env._io import atomic_write, json_text

    published = levels_path(args.env, args.split)
    if not published.is_file():
        ap.error(
            f"no published {args.split} suite for {args.env} ({published.relative_to(ROOT)}; "
            "benchmarks/republish_v2.py --task v3 writes it)"
        )
    levels = json.loads(published.read_text())
    e_ok, n, _ = passes(levels["esc"])
    o_ok = passes(levels["oracle_clairvoyant"])[0]
    pool = {
        f"{lb}@{s}": load_checkpoint(run, s, args.env)
        for lb, run in zip(labels, args.runs, strict=True)
        for s in checkpoint_steps(run)
    }
    result = reg.run_suite(pool, jobs=args.jobs, tests=reg.SPLITS[args.split], env_id=args.env)
    print(f"feasible {args.split} suite runs passed, of {n}: esc {e_ok}, oracle {o_ok}")
    out: dict[str, Any] = {"env_id": args.env, "split": args.split, "runs": n, "esc": e_ok, "oracle": o_ok,
                           "checkpoints": {}}  # fmt: skip
    for name, r in result.items():
        ok, m, jk = passes(r)
        closed = (ok - e_ok) / (o_ok - e_ok) if o_ok != e_ok else None
        out["checkpoints"][name] = {"passed": ok, "runs": m, "jackknifes": jk, "gap_closed": closed}
        print(f"  {name:32s} {ok:4d} / {m}  jackknifes {jk:3d}  gap_closed {closed:+.2f}")
    if args.json:
        atomic_write(args.json, json_text(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
