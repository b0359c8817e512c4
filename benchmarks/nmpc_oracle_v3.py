"""Which clairvoyant oracle bounds better on v3: the rollout planner, or trajectory optimisation
with CasADi and IPOPT over the true plant (:mod:`agents.benchmark.trajopt`), on the same
episodes.

Usage: ``python benchmarks/nmpc_oracle_v3.py [--hard 10] [--random 10] [--jobs 2] [--max-iter 30]
[--out DIR]`` (resumable: the file is rewritten after every episode and a second run skips the
seeds it holds; about 45 min on 2 cores for the default 20 episodes).

Episodes (the v3 test seeds, where the planner's stored rows are the published bound,
``docs/benchmark/TractorTrailerNonlinear-v3/episodes.csv``): every seed the planner fails, then
the lowest-return ones up to ``--hard`` in all (the episodes where a better bound matters
most), and ``--random`` more drawn from the rest with a fixed generator (the usual episode).

Per episode, five plans, each scored on the true plant:

* ``planner``: the rollout planner's actions, replayed open loop; the replay must give the
  planner's stored return to 1e-9, else the stored table is stale and the script stops;
* ``nmpc_open``: IPOPT over corrections to the planner's actions, held open loop (the issue's
  "warm-started from the best sampled plan", taken literally);
* ``nmpc``: IPOPT over corrections added to the actions of the planner's schedule of policies,
  run as a closed loop (each policy answers a correction in its own window), so that at zero
  correction it is the planner's episode;
* ``esc``: ``esc``'s episode;
* ``nmpc_esc``: IPOPT over corrections to ``esc``'s actions, closed loop: the gradient-based
  optimiser with a classical base instead of the planner, i.e. what it bounds on its own.

``optimise`` returns the best plan it evaluated, so each optimised plan is at least its warm
start (``nmpc`` at least the planner wherever the closed loop replays it, which the summary
counts); the question is by how much, and whether ``nmpc_esc`` reaches the planner.  Then,
per episode, how smooth the return is around the planner's episode (:func:`cliffs`): the plans
one finite-difference step away in one variable that fail where it succeeds, open and closed
loop.  The optimiser's settings (:data:`SETTINGS`) were set by trying them on five of these
test seeds (20,000,010, 20,000,013, 20,000,539, 20,000,593, 20,000,841); nothing here is a
shipped row, and no setting moves the published bound.

Writes ``nmpc.json`` and ``nmpc.md`` to ``--out`` (default
``docs/benchmark/TractorTrailerNonlinear-v3/nmpc``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from agents.benchmark.metrics import paired_comparison
from agents.benchmark.report import read_episodes
from trailer_env._io import atomic_write, json_text

ENV_ID = "trailer_env/TractorTrailerNonlinear-v3"
ROOT = Path(__file__).resolve().parents[1]
STORED = ROOT / "docs" / "benchmark" / "TractorTrailerNonlinear-v3"
#: the optimiser's settings (``agents.benchmark.trajopt.optimise``)
SETTINGS: dict[str, Any] = {"block": 10, "fd_step": 0.02, "max_iter": 30, "radius": 0.3}
PLANS = ("planner", "nmpc_open", "nmpc", "esc", "nmpc_esc")


def choose(episodes: dict[str, dict[int, dict[str, str]]], hard: int, random: int) -> list[int]:
    """The seeds: the planner's failures and lowest returns (``hard`` in all, failures first
    whatever ``hard`` is), then ``random`` of the rest (``numpy.random.default_rng(0)``)."""
    rows = episodes["oracle_clairvoyant"]
    by_return = sorted(rows, key=lambda s: (rows[s]["success"] == "True", float(rows[s]["return"]), s))
    failed = [s for s in by_return if rows[s]["success"] != "True"]
    picked = failed + [s for s in by_return if s not in failed][: max(hard - len(failed), 0)]
    rest = sorted(set(rows) - set(picked))
    extra = np.random.default_rng(0).choice(rest, size=min(random, len(rest)), replace=False)
    return picked + sorted(int(s) for s in extra)


def _plans(seed: int) -> tuple[Any, ...]:
    """The planner's actions and schedule, ``esc``'s feedback, and an evaluator on ``seed``."""
    from agents.benchmark.oracle_v2 import build, portfolio_member
    from agents.benchmark.trajopt import PlanEvaluator, Schedule, record_plan

    oracle = build(ENV_ID)
    t0 = time.perf_counter()
    actions = record_plan(ENV_ID, seed, oracle)
    seconds = time.perf_counter() - t0
    schedule = Schedule(oracle.policies, [(step, name) for step, name, *_ in oracle.decisions])
    esc = portfolio_member("esc", ENV_ID)

    def esc_feedback(obs: np.ndarray, t: int) -> np.ndarray:
        return np.asarray(esc.predict(obs, deterministic=True)[0], dtype=np.float32)

    return actions, schedule, esc_feedback, PlanEvaluator(ENV_ID, seed, rows=256), seconds


def _row(outcome: Any) -> dict[str, Any]:
    return {"success": outcome.success, "return": outcome.ret, "termination": outcome.termination}


def episode(seed: int, stored_return: float, settings: dict[str, Any]) -> dict[str, Any]:
    """The five plans of one episode (module docstring)."""
    from agents.benchmark.trajopt import optimise

    actions, schedule, esc_feedback, evaluator, seconds = _plans(seed)
    zeros = np.zeros((evaluator.horizon, evaluator.n_act), dtype=np.float32)
    out: dict[str, Any] = {"seed": seed, "planner_seconds": seconds}
    runs = (  # the plan, its warm start and feedback, and the name of the warm start's own row
        ("nmpc_open", actions, None, "planner"),
        ("nmpc", zeros, schedule, "planner_closed_loop"),
        ("nmpc_esc", zeros, esc_feedback, "esc"),
    )
    for name, warm, feedback, warm_name in runs:
        res = optimise(evaluator, warm, feedback=feedback, **settings)
        out[warm_name] = _row(res.warm)
        out[name] = {
            **_row(res.best),
            "iterations": res.iterations,
            "evaluations": res.evaluations,
            "seconds": res.seconds,
            "status": res.status,
            "iterates": res.history,
        }
    if abs(out["planner"]["return"] - stored_return) > 1e-9:
        raise RuntimeError(
            f"seed {seed}: the planner's replayed return {out['planner']['return']!r} is not its stored "
            f"{stored_return!r}: the stored v3 tables are stale (benchmarks/republish_v2.py --task v3)"
        )
    return out


def _worse(base: Any, outcomes: list[Any]) -> dict[str, Any]:
    # a failure where the base succeeds, or an earlier failure where it fails
    worse = [o for o in outcomes if not o.success and (base.success or o.length < base.length)]
    ends = Counter(o.termination for o in worse)
    return {"directions": len(outcomes), "failures": len(worse), "terminations": dict(sorted(ends.items()))}


def cliffs(seed: int, settings: dict[str, Any]) -> dict[str, Any]:
    """How smooth the return is around the planner's episode: every one-variable step of
    ``+-fd_step`` (one channel, one block), and how many of those fail where the planner
    succeeds (or fail earlier than it: the return drops by the rest of the episode), as an
    open-loop plan (``open``: the planner's actions held) and in the closed loop (``closed``:
    the planner's schedule of policies answering the step)."""
    from agents.benchmark.trajopt import apply, blocks, pad

    actions, schedule, _, evaluator, _ = _plans(seed)
    warm = pad(actions, evaluator.horizon)
    zeros = np.zeros_like(warm)
    n = blocks(evaluator.horizon, evaluator.n_act, settings["block"])
    steps = [sign * settings["fd_step"] * np.eye(n)[i] for sign in (1.0, -1.0) for i in range(n)]
    out = {}
    for loop, start, feedback in (("open", warm, None), ("closed", zeros, schedule)):
        (base,) = evaluator.evaluate(start[None], feedback)
        plans = np.stack([apply(start, d, settings["block"]) for d in steps])
        out[loop] = _worse(base, evaluator.evaluate(plans, feedback))
    return out


#: the paired comparisons of the summary: ``(a, b)`` is ``a - b`` on the same episodes
PAIRS = (("nmpc_open", "planner"), ("nmpc", "planner"), ("nmpc", "nmpc_open"), ("nmpc_esc", "esc"),
         ("nmpc_esc", "planner"))  # fmt: skip


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per plan: mean return and successes; paired differences of the comparisons that matter."""
    ret = {p: [r[p]["return"] for r in rows] for p in PLANS}
    out: dict[str, Any] = {
        "episodes": len(rows),
        "plans": {
            p: {"return_mean": float(np.mean(ret[p])), "successes": sum(r[p]["success"] for r in rows)}
            for p in PLANS
        },  # fmt: skip
        "seconds": {"planner": float(np.sum([r["planner_seconds"] for r in rows]))},
        "closed_loop_replays_the_planner": sum(r["planner_closed_loop"] == r["planner"] for r in rows),
    }
    for p in ("nmpc_open", "nmpc", "nmpc_esc"):
        out["seconds"][p] = float(np.sum([r[p]["seconds"] for r in rows]))
    if all("cliffs" in r for r in rows):
        out["cliffs"] = {
            loop: {
                "episodes_with_a_cliff": sum(r["cliffs"][loop]["failures"] > 0 for r in rows),
                "failures": sum(r["cliffs"][loop]["failures"] for r in rows),
                "directions": sum(r["cliffs"][loop]["directions"] for r in rows),
            }
            for loop in ("open", "closed")
        }
    for a, b in PAIRS:
        out[f"{a} - {b}"] = paired_comparison(ret[a], ret[b])
    return out


def _ci(c: dict[str, Any]) -> str:
    lo, hi = c["mean_diff_ci95"]
    return f"{c['mean_diff']:+.2f} [{lo:+.2f}, {hi:+.2f}]"


def _cliff(r: dict[str, Any], loop: str) -> str:
    c = r.get("cliffs")
    if c is None:
        return ""
    c = c[loop]
    ends = ", ".join(f"{k} {v}" for k, v in c["terminations"].items())
    return f"{c['failures']}" + (f" ({ends})" if ends else "")


def markdown(res: dict[str, Any]) -> str:
    s = res["summary"]
    lines = [
        "# The rollout planner against IPOPT trajectory optimisation on v3",
        "",
        "Written by `benchmarks/nmpc_oracle_v3.py` (its docstring says how the episodes and the five",
        "plans are chosen). Every plan is scored on the true plant, on the v3 test seed's episode.",
        f"Optimiser settings: `{json.dumps(res['settings'])}`.",
        "",
        f"## Summary ({s['episodes']} episodes)",
        "",
        "| plan | mean return | successes | CPU time [s] |",
        "|---|---|---|---|",
    ]
    for p in PLANS:
        secs = s["seconds"].get(p)
        lines.append(
            f"| `{p}` | {s['plans'][p]['return_mean']:.2f} | {s['plans'][p]['successes']} | "
            f"{'' if secs is None else f'{secs:.0f}'} |"
        )
    lines += [
        "",
        f"The planner's schedule of policies, run as a closed loop in the batch, replays its episode "
        f"exactly in {s['closed_loop_replays_the_planner']} of the {s['episodes']} episodes.",
    ]
    if "cliffs" in s:
        o, c = s["cliffs"]["open"], s["cliffs"]["closed"]
        lines += [
            "",
            f"Around the planner's episode, one step of {res['settings']['fd_step']} in one channel over "
            f"one block makes the episode fail (where the planner succeeds, or earlier where it fails) in "
            f"{o['failures']} of the {o['directions']} plans so made as an open-loop plan "
            f"({o['episodes_with_a_cliff']} of the {s['episodes']} episodes), and in {c['failures']} "
            f"in the closed loop ({c['episodes_with_a_cliff']} episodes).",
        ]
    lines += ["", "| paired | mean [95 % CI] | better / equal / worse |", "|---|---|---|"]
    for a, b in PAIRS:
        c = s[f"{a} - {b}"]
        lines.append(f"| `{a} - {b}` | {_ci(c)} | {c['wins']} / {c['ties']} / {c['losses']} |")
    lines += [
        "",
        "## Episodes",
        "",
        "Returns (a failure's termination in brackets); the last two columns count the one-variable",
        "steps, of 420, that make the episode fail, open loop and closed loop.",
        "",
        "| seed | scenario | planner | nmpc_open | nmpc | esc | nmpc_esc | fail, open | fail, closed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def cell(r: dict[str, Any]) -> str:
        return f"{r['return']:.2f}" + ("" if r["success"] else f" ({r['termination']})")

    for r in res["episodes"]:
        lines.append(
            f"| {r['seed']} | {r['scenario']} | "
            + " | ".join(cell(r[p]) for p in ("planner", "nmpc_open", "nmpc", "esc", "nmpc_esc"))
            + f" | {_cliff(r, 'open')} | {_cliff(r, 'closed')} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hard", type=int, default=10, help="the planner's failures and lowest returns")
    ap.add_argument("--random", type=int, default=10, help="more test seeds, drawn at random")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=STORED / "nmpc")
    ap.add_argument("--max-iter", type=int, default=SETTINGS["max_iter"], help="IPOPT's iteration limit")
    args = ap.parse_args(argv)
    if args.hard < 0 or args.random < 0 or args.jobs < 1:
        ap.error("--hard and --random must be >= 0, --jobs >= 1")
    if args.max_iter < 1:
        ap.error(f"--max-iter {args.max_iter}: IPOPT's iteration limit must be >= 1")
    settings = {**SETTINGS, "max_iter": args.max_iter}
    episodes = read_episodes(STORED / "episodes.csv")
    seeds = choose(episodes, args.hard, args.random)
    path = args.out / "nmpc.json"
    done: dict[int, dict[str, Any]] = {}
    if path.exists():
        old = json.loads(path.read_text())
        if old.get("settings") == settings:
            done = {r["seed"]: r for r in old["episodes"]}
    rows = episodes["oracle_clairvoyant"]
    # a stored episode whose planner is not the stored table's any more is run again
    done = {
        s: r
        for s, r in done.items()
        if s in rows and abs(r["planner"]["return"] - float(rows[s]["return"])) <= 1e-9
    }

    def save() -> dict[str, Any]:
        kept = [done[s] for s in seeds if s in done]
        res = {"env_id": ENV_ID, "settings": settings, "seeds": seeds, "episodes": kept}
        if kept:
            res["summary"] = summary(kept)
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write(path, json_text(res))
        return res

    todo = [s for s in seeds if s not in done]
    print(f"{len(seeds)} episodes, {len(todo)} to run", flush=True)
    ctx = mp.get_context("fork")
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=ctx) as pool:
        futures = {pool.submit(episode, s, float(rows[s]["return"]), settings): s for s in todo}
        for fut in as_completed(futures):
            r = fut.result()
            r["scenario"] = rows[r["seed"]]["scenario"]
            done[r["seed"]] = r
            save()
            print(
                f"{r['seed']}: planner {r['planner']['return']:.2f} nmpc {r['nmpc']['return']:.2f} "
                f"esc {r['esc']['return']:.2f} nmpc_esc {r['nmpc_esc']['return']:.2f}",
                flush=True,
            )
    todo = [s for s in seeds if "cliffs" not in done[s]]
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=ctx) as pool:
        futures = {pool.submit(cliffs, s, settings): s for s in todo}
        for fut in as_completed(futures):
            done[futures[fut]]["cliffs"] = fut.result()
            save()
    res = save()
    atomic_write(args.out / "nmpc.md", markdown(res))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
