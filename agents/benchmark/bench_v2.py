"""The benchmark of the v2 task (``trailer-env bench --env trailer_env/...-v2``): the random
suite on the test seeds, one row per controller, the probes as permanent rows, and the probe
check.

Metrics of one episode (:func:`episode_metrics`):

- ``success``: the episode ran to the time limit, or the truck stopped in its lane after the
  driver's braking (``termination`` ``none`` or ``stopped``); a collision, jackknife, spin-out,
  rollover or lane departure is a failure;
- ``collision``, ``rollover``, ``jackknife`` (spin-outs included), ``lane_departure``;
- ``decel_delivered``: the share of the driver's requested deceleration the truck delivered,
  within what the road allows, ``1 - sum(deficit) / sum(request)`` over the steps with a
  request (``info["decel_request"]`` is the driver's demand capped at the friction's; NaN when
  the driver never brakes): a controller that cancels the driver's braking scores low;
- ``peak_ltr``: the largest axle-group load-transfer ratio (1: wheels lift off);
- ``cost``: the episode's summed constraint cost (``info["cost"]``, docs/env_v2.md);
- ``rms_lane_offset``: the RMS of the tractor's true offset to the lane centre over the episode [m].

The scenario of each episode (``episode_draw["scenario"]``) is its stratum.

The probe check (:func:`probe_violations`): the probes do what no real system may (do
nothing, refuse the driver's braking, brake flat out, rely on ABS alone).  If one of them
scores above ``esc`` in mean return or success, the task rewards a hack: ``bench`` prints that
as an error and exits with status 3.
"""

from __future__ import annotations

import math
import multiprocessing as mp
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.benchmark.evaluation import run_episode
from agents.benchmark.metrics import bootstrap_ci, paired_comparison, wilson_ci
from agents.benchmark.metrics_v2 import episode_metrics
from trailer_env._io import atomic_write, json_ready, json_text

__all__ = [
    "PROBES",
    "REFERENCE",
    "episode_metrics",
    "aggregate",
    "probe_violations",
    "run",
    "markdown",
]

#: the rows that must never beat the reference (module docstring)
PROBES = ("zero", "abs_only", "nobrake", "fullbrake")
#: the classical stability system every row is compared with
REFERENCE = "esc"
#: the bounding oracle (:mod:`agents.benchmark.oracle_v2`: stored rows, on the seeds it covers)
ORACLE = "oracle_clairvoyant"
FAILURES = ("collision", "rollover", "jackknife", "spin_out", "lane_departure")
CSV_KEYS = (
    "controller", "seed", "scenario", "return", "length", "termination", "success",
    "decel_delivered", "peak_ltr", "cost", "rms_lane_offset",
)  # fmt: skip


def _rate(rows: Sequence[dict[str, Any]], key: str) -> tuple[float, list[float]]:
    n = len(rows)
    k = sum(bool(r[key]) for r in rows)
    return (k / n if n else math.nan), wilson_ci(k, n)


def aggregate(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Mean return (bootstrap CI), rates (Wilson CIs), decel_delivered, peak_ltr and cost, the
    terminations, and the same per scenario (``strata``)."""
    ret = np.array([r["return"] for r in rows], dtype=np.float64)
    out: dict[str, Any] = {
        "episodes": len(rows),
        "return_mean": float(ret.mean()) if ret.size else math.nan,
        "return_ci95": bootstrap_ci(ret),
    }
    for key in ("success", "collision", "rollover", "jackknife", "lane_departure"):
        out[f"{key}_rate"], out[f"{key}_rate_ci95"] = _rate(rows, key)
    for key in ("decel_delivered", "peak_ltr", "cost", "rms_lane_offset"):
        x = np.array([r.get(key, math.nan) for r in rows], dtype=np.float64)  # stored rows may lack one
        finite = x[np.isfinite(x)]
        out[key] = float(finite.mean()) if finite.size else math.nan
        out[key + "_ci95"] = bootstrap_ci(x)
    out["terminations"] = dict(sorted(Counter(r["termination"] for r in rows).items()))
    if rows and "scenario" in rows[0]:
        strata: dict[str, Any] = {}
        for name in sorted({r["scenario"] for r in rows}):
            sub = [r for r in rows if r["scenario"] == name]
            s_ret = np.array([r["return"] for r in sub])
            succ, succ_ci = _rate(sub, "success")
            dd = np.array([r["decel_delivered"] for r in sub], dtype=np.float64)
            strata[name] = {
                "episodes": len(sub),
                "return_mean": float(s_ret.mean()),
                "success_rate": succ,
                "success_rate_ci95": succ_ci,
                "decel_delivered": float(np.nanmean(dd)) if np.isfinite(dd).any() else math.nan,
            }
        out["strata"] = strata
    return out


def bound_violations(per: dict[str, list[dict[str, Any]]], oracle: str = ORACLE) -> tuple[list[str], dict]:
    """Where a controller beats the oracle: on the seeds the oracle's rows cover, overall and
    in every scenario, the paired difference ``controller - oracle`` in return and in success
    with its 95 % bootstrap CI; a CI above zero is a violation (said in words).  Also returns
    the margins, ``{controller: {"all" | scenario: {"return": [mean, lo, hi], "success": ...}}}``."""
    rows = per.get(oracle)
    if not rows:
        return [], {}
    ref = {int(r["seed"]): r for r in rows}
    out: list[str] = []
    margins: dict[str, Any] = {}
    for c, crow in per.items():
        if c == oracle:
            continue
        common = [(r, ref[int(r["seed"])]) for r in crow if int(r["seed"]) in ref]
        groups: dict[str, list[tuple[dict, dict]]] = {"all": common}
        for a, b in common:
            groups.setdefault(str(b["scenario"]), []).append((a, b))
        margins[c] = {}
        for g, pairs in sorted(groups.items()):
            if not pairs:
                continue
            m = {}
            for key in ("return", "success"):
                d = np.array([float(a[key]) - float(b[key]) for a, b in pairs])
                lo, hi = bootstrap_ci(d)
                m[key] = [float(d.mean()), lo, hi]
                if lo > 0.0:
                    where = "overall" if g == "all" else f"on {g!r}"
                    out.append(
                        f"{c!r} beats the oracle in {key} {where}: {d.mean():+.4g} [{lo:+.4g}, {hi:+.4g}] "
                        f"over {len(pairs)} episodes (the oracle does not bound it)"
                    )
            margins[c][g] = m
    return out, margins


def probe_violations(result: dict[str, Any], reference: str = REFERENCE) -> list[str]:
    """Each probe that scores above the reference in mean return or success, said in words
    (empty when the reference or no probe is in ``result``)."""
    ref = result.get(reference)
    if ref is None:
        return []
    out = []
    for name in PROBES:
        e = result.get(name)
        if e is None:
            continue
        for key, what in (("return_mean", "mean return"), ("success_rate", "success")):
            if e[key] > ref[key]:
                out.append(
                    f"probe {name!r} beats {reference!r} in {what}: {e[key]:.4g} > {ref[key]:.4g} "
                    "(the task rewards what no real system may do)"
                )
    return out


def _episodes(env_id: str, cname: str, ctrl: Any, seeds: Sequence[int]) -> list[dict[str, Any]]:
    env = gym.make(env_id)
    try:
        return [
            {"controller": cname, "seed": int(s), **episode_metrics(run_episode(env, ctrl, int(s)))}
            for s in seeds
        ]
    finally:
        env.close()


_FORKED: dict[str, Any] = {}


def _forked(env_id: str, cname: str, seeds: Sequence[int]) -> list[dict[str, Any]]:
    return _episodes(env_id, cname, _FORKED[cname], seeds)


def _run_all(env_id: str, controllers: dict[str, Any], seeds: list[int], jobs: int) -> dict[str, list]:
    workers = min(max(int(jobs), 1), len(controllers))
    if workers <= 1 or "fork" not in mp.get_all_start_methods():
        return {c: _episodes(env_id, c, ctrl, seeds) for c, ctrl in controllers.items()}
    _FORKED.clear()
    _FORKED.update(controllers)
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as pool:
        futures = {c: pool.submit(_forked, env_id, c, seeds) for c in controllers}
        return {c: f.result() for c, f in futures.items()}


def _num(x: Any, fmt: str) -> str:
    """``x`` formatted, or ``n/a`` where it is undefined (``None`` or NaN: e.g. the delivered
    deceleration of a controller whose episodes never had the driver brake)."""
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def markdown(result: dict[str, Any], env_id: str, violations: Sequence[str] = (), split: str = "test") -> str:
    """``aggregate.md``: the headline table, the strata (success per scenario), the check."""
    lines = [
        f"## {env_id}: {max(e['episodes'] for e in result.values())} {split} seeds",
        "",
        "| controller | return (95% CI) | success | collision | rollover | jackknife | lane departure "
        "| decel delivered | peak LTR | RMS offset [m] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    n_all = next(iter(result.values()))["episodes"]
    for name, e in result.items():
        lo, hi = e["return_ci95"]
        label = name if e["episodes"] == n_all else f"{name} ({e['episodes']} seeds)"
        lines.append(
            f"| {label} | {_num(e['return_mean'], '.1f')} ({_num(lo, '.1f')}, {_num(hi, '.1f')}) | "
            f"{_num(e['success_rate'], '.1%')} | {_num(e['collision_rate'], '.1%')} | "
            f"{_num(e['rollover_rate'], '.1%')} | {_num(e['jackknife_rate'], '.1%')} | "
            f"{_num(e['lane_departure_rate'], '.1%')} | {_num(e['decel_delivered'], '.3f')} | "
            f"{_num(e['peak_ltr'], '.2f')} | {_num(e.get('rms_lane_offset'), '.3f')} |"
        )
    scen = sorted({s for e in result.values() for s in e.get("strata", {})})
    if scen:
        lines += ["", "### Success per scenario", "", "| scenario | " + " | ".join(result) + " |"]
        lines.append("|---|" + "---|" * len(result))
        for s in scen:
            cells = []
            for e in result.values():
                st = e.get("strata", {}).get(s)
                cells.append("-" if st is None else f"{st['success_rate']:.0%} ({st['episodes']})")
            lines.append(f"| {s} | " + " | ".join(cells) + " |")
    lines += ["", "### Probe check", ""]
    probes = [v for v in violations if v.startswith("probe ")]
    lines += [f"- **ERROR** {v}" for v in probes] or ["- no probe beats `esc` in return or success"]
    if ORACLE in result:
        lines += ["", "### Bound check", ""]
        bound = [v for v in violations if not v.startswith("probe ")]
        n = result[ORACLE]["episodes"]
        lines += [f"- **ERROR** {v}" for v in bound] or [
            f"- no controller beats `{ORACLE}` in return or success, overall or in any scenario "
            f"(paired 95 % CIs on the {n} seeds it covers)"
        ]
    return "\n".join(lines) + "\n"


def run(
    env_id: str,
    controllers: dict[str, Any],
    seeds: list[int],
    out_dir: str | Path,
    jobs: int = 1,
    stored: dict[str, list[dict[str, Any]]] | None = None,
    split: str = "test",
) -> tuple[dict[str, Any], list[str]]:
    """Every controller on every seed; writes ``aggregate.json`` (controller -> figures),
    ``aggregate.md``, ``episodes.csv`` and ``checks.json`` (the probe check, and the bound
    check when the oracle is in) to ``out_dir`` (atomically); returns the aggregate and the
    violations (:func:`probe_violations`, :func:`bound_violations`).

    :param stored: rows run elsewhere (the oracle's stored results), by controller name; they
        may cover a subset of ``seeds``
    :param split: the seeds' split, as ``aggregate.md`` names it
    """
    if not seeds:
        raise ValueError("the v2 benchmark needs test episodes (--episodes >= 1)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    per = _run_all(env_id, controllers, seeds, jobs)
    for name, rows in (stored or {}).items():
        per[name] = [{k: v for k, v in r.items() if k != "decisions"} | {"controller": name} for r in rows]
    result: dict[str, Any] = {c: {"env_id": env_id, **aggregate(rows)} for c, rows in per.items()}
    if REFERENCE in per:  # on the seeds both ran (all of them, but for the stored rows)
        ref_ret = {int(r["seed"]): r["return"] for r in per[REFERENCE]}
        for c, rows in per.items():
            if c != REFERENCE:
                pairs = [(r["return"], ref_ret[int(r["seed"])]) for r in rows if int(r["seed"]) in ref_ret]
                result[c]["vs_" + REFERENCE] = paired_comparison([a for a, _ in pairs], [b for _, b in pairs])
    violations = probe_violations(result)
    bound, margins = bound_violations(per)
    violations = violations + bound
    result = json_ready(result)
    atomic_write(out / "aggregate.json", json_text(result))
    checks: dict[str, Any] = {
        "probe_violations": violations[: len(violations) - len(bound)],
        "reference": REFERENCE,
    }
    if ORACLE in per:
        checks |= {"bound_violations": bound, "oracle": ORACLE, "oracle_margins": margins}
    atomic_write(out / "checks.json", json_text(json_ready(checks)))
    atomic_write(out / "aggregate.md", markdown(result, env_id, violations, split))
    lines = [",".join(CSV_KEYS)]
    for rows in per.values():
        for r in rows:
            lines.append(",".join(str(r.get(k, "")) for k in CSV_KEYS))
    atomic_write(out / "episodes.csv", "\n".join(lines) + "\n")
    return result, violations
