"""The benchmark of the v2 task (``trailer-env bench --env trailer_env/...-v2``): the random
suite on the test seeds, one row per controller, the probes as permanent rows, and the probe
check.

Metrics of one episode (:func:`episode_metrics`):

- ``success``: the episode ran to the time limit, or the truck stopped in its lane in an episode
  whose driver brakes for a hazard (:func:`trailer_env.envs.v2.layout.is_success`: the env ends
  every stop as ``stopped``, and a stop on a clear road is no success); a collision, jackknife,
  spin-out, rollover or lane departure is a failure;
- ``collision``, ``rollover``, ``jackknife`` (spin-outs included), ``lane_departure``;
- ``decel_delivered``: the share of the driver's requested deceleration the truck delivered,
  within what the road allows, ``1 - sum(deficit) / sum(request)`` over the steps with a
  request (``info["decel_request"]`` is the driver's demand capped at the friction's; NaN when
  the driver never brakes): a controller that cancels the driver's braking scores low;
- ``peak_ltr``: the largest axle-group load-transfer ratio (1: wheels lift off);
- ``cost``: the episode's summed constraint cost (``info["cost"]``, docs/env_v2.md);
- ``rms_lane_offset``: the RMS of the tractor's true offset to the lane centre over the episode [m].

Strata (:data:`STRATA`): the episodes are grouped by scenario (``episode_draw["scenario"]``) and
by stratum, a union of scenarios cut so that none is saturated: in every stratum the
``abs_only`` probe (the truck's own ABS and the LQR's steering) fails in more than 5 % of the
episodes, so every stratum can separate controllers.  ``cruise``, ``gust`` and ``sway`` are
survived by ``abs_only`` in at least 96 % of their episodes and join ``lane_change`` as
``lateral``; ``slow_vehicle`` (97 %) joins ``hazard_stop`` as ``straight_stop``.  On the v3 task
(:data:`V3_STRATA`, :func:`strata_of`) ``lateral`` is saturated (``abs_only`` 96.0 %: its lane
changes are within 0.9 ``mu g``), and it joins ``exit_ramp``, the other scenario whose hazard
is lateral (a bend entered too fast: rollover), as ``lateral_and_ramp``.
:func:`saturated` says which strata of a run break the rule, :func:`headroom` what the oracle
leaves above ``esc`` and above the best learned row in each.

The probe check (:func:`probe_violations`): the probes do what no real system may (do
nothing, refuse the driver's braking, brake flat out, rely on ABS alone).  If one of them
scores above ``esc`` in mean return or success, the task rewards a hack: ``bench`` prints that
as an error and exits with status 3.
"""

from __future__ import annotations

import json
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
    "STRATA",
    "V3_STRATA",
    "strata_of",
    "stratum",
    "aggregate",
    "saturated",
    "headroom",
    "probe_violations",
    "bound_violations",
    "episode_wins",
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
#: the strata of the v2 random suite: stratum -> its scenarios (module docstring); a scenario
#: not named here is a stratum of its own
STRATA: dict[str, tuple[str, ...]] = {
    "lateral": ("cruise", "gust", "sway", "lane_change"),
    "straight_stop": ("slow_vehicle", "hazard_stop"),
    "hazard_in_bend": ("hazard_in_bend",),
    "split_mu_stop": ("split_mu_stop",),
    "exit_ramp": ("exit_ramp",),
    "retarder_ice": ("retarder_ice",),
}
#: the strata of the v3 random suite (module docstring): v2's, with ``lateral`` and
#: ``exit_ramp`` one stratum
V3_STRATA: dict[str, tuple[str, ...]] = {
    "lateral_and_ramp": ("cruise", "gust", "sway", "lane_change", "exit_ramp"),
    "straight_stop": ("slow_vehicle", "hazard_stop"),
    "hazard_in_bend": ("hazard_in_bend",),
    "split_mu_stop": ("split_mu_stop",),
    "retarder_ice": ("retarder_ice",),
}
#: a stratum in which ``abs_only`` succeeds more often than this separates no controller
SATURATION = 0.95
Strata = dict[str, tuple[str, ...]]


def strata_of(env_id: str) -> Strata:
    """The strata of ``env_id``'s random suite: :data:`V3_STRATA` on a v3 (or later) id,
    :data:`STRATA` on v2."""
    from trailer_env.tasks import task_version

    return V3_STRATA if task_version(env_id) >= 3 else STRATA


def stratum(scenario: str, strata: Strata = STRATA) -> str:
    """The stratum of an episode of ``scenario`` in ``strata`` (a scenario not named there is a
    stratum of its own)."""
    for name, scens in strata.items():
        if scenario in scens:
            return name
    return scenario


CSV_KEYS = (
    "controller", "seed", "scenario", "return", "length", "termination", "success",
    "decel_delivered", "peak_ltr", "cost", "rms_lane_offset",
)  # fmt: skip


def _rate(rows: Sequence[dict[str, Any]], key: str) -> tuple[float, list[float]]:
    n = len(rows)
    k = sum(bool(r[key]) for r in rows)
    return (k / n if n else math.nan), wilson_ci(k, n)


def aggregate(rows: Sequence[dict[str, Any]], strata: Strata = STRATA) -> dict[str, Any]:
    """Mean return (bootstrap CI), rates (Wilson CIs), decel_delivered, peak_ltr and cost, the
    terminations, and the same per scenario (``scenarios``) and per stratum of ``strata``."""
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
        out["scenarios"] = _groups(rows, lambda r: str(r["scenario"]))
        out["strata"] = _groups(rows, lambda r: stratum(str(r["scenario"]), strata))
    return out


def _groups(rows: Sequence[dict[str, Any]], key: Any) -> dict[str, Any]:
    """Episodes, mean return, success (Wilson CI) and decel_delivered of each group of rows."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(key(r), []).append(r)
    out: dict[str, Any] = {}
    for name, sub in sorted(groups.items()):
        succ, succ_ci = _rate(sub, "success")
        dd = np.array([r.get("decel_delivered", math.nan) for r in sub], dtype=np.float64)
        out[name] = {
            "episodes": len(sub),
            "return_mean": float(np.mean([r["return"] for r in sub])),
            "success_rate": succ,
            "success_rate_ci95": succ_ci,
            "decel_delivered": float(np.nanmean(dd)) if np.isfinite(dd).any() else math.nan,
        }
    return out


def saturated(result: dict[str, Any], probe: str = "abs_only") -> list[str]:
    """The strata in which ``probe`` succeeds in more than :data:`SATURATION` of the episodes,
    said in words (empty when the probe is not in ``result``)."""
    e = result.get(probe)
    if e is None:
        return []
    return [
        f"stratum {name!r} is saturated: {probe!r} succeeds in {st['success_rate']:.1%} of its "
        f"{st['episodes']} episodes (at most {SATURATION:.0%} separates controllers)"
        for name, st in e.get("strata", {}).items()
        if st["success_rate"] > SATURATION
    ]


def learned(names: Sequence[str]) -> list[str]:
    """The learned rows among ``names``: not the reference, a probe or the oracle."""
    return [n for n in names if n not in (REFERENCE, ORACLE, *PROBES)]


def headroom(
    per: dict[str, list[dict[str, Any]]], oracle: str = ORACLE, strata: Strata = STRATA
) -> dict[str, Any]:
    """Per stratum (and ``all``), on the seeds the oracle's rows cover: the success and mean
    return of the oracle, of ``esc`` and of the best learned row (by success, then return), and
    the oracle's margins over both: ``{stratum: {"episodes", "oracle", "esc", "best_learned",
    "best_learned_name", "oracle_minus_esc", "oracle_minus_best_learned"}}`` (success in
    points of a rate, return per episode).  Empty without the oracle or ``esc``."""
    if oracle not in per or REFERENCE not in per:
        return {}
    seeds = {int(r["seed"]) for r in per[oracle]}

    def figures(name: str) -> dict[str, dict[str, float]]:
        rows = [r for r in per[name] if int(r["seed"]) in seeds]
        groups = _groups(rows, lambda r: stratum(str(r["scenario"]), strata)) | _groups(rows, lambda r: "all")
        return {g: {"success": e["success_rate"], "return": e["return_mean"], "episodes": e["episodes"]}
                for g, e in groups.items()}  # fmt: skip

    fig = {name: figures(name) for name in [oracle, REFERENCE, *learned(list(per))]}
    out: dict[str, Any] = {}
    for g in ["all", *sorted(k for k in fig[oracle] if k != "all")]:
        o, esc = fig[oracle][g], fig[REFERENCE].get(g)
        if esc is None:
            continue
        row: dict[str, Any] = {
            "episodes": o["episodes"],
            "oracle": o,
            "esc": esc,
            "oracle_minus_esc": {k: o[k] - esc[k] for k in ("success", "return")},
        }
        cands = [
            (f[g]["success"], f[g]["return"], n)
            for n, f in fig.items()
            if n not in (oracle, REFERENCE) and g in f
        ]
        if cands:
            succ, ret, name = max(cands)
            row |= {
                "best_learned_name": name,
                "best_learned": fig[name][g],
                "oracle_minus_best_learned": {"success": o["success"] - succ, "return": o["return"] - ret},
            }
        out[g] = row
    return out


def _oracle_pairs(
    per: dict[str, list[dict[str, Any]]], oracle: str
) -> dict[str, list[tuple[dict[str, Any], dict[str, Any]]]]:
    """``{controller: [(its row, the oracle's row) on each seed the oracle covers]}`` for every
    controller but the oracle (empty without the oracle's rows)."""
    ref = {int(r["seed"]): r for r in per.get(oracle) or ()}
    if not ref:
        return {}
    return {
        c: [(r, ref[int(r["seed"])]) for r in rows if int(r["seed"]) in ref]
        for c, rows in per.items()
        if c != oracle
    }


def bound_violations(
    per: dict[str, list[dict[str, Any]]], oracle: str = ORACLE, strata: Strata = STRATA
) -> tuple[list[str], dict]:
    """Where a controller beats the oracle: on the seeds the oracle's rows cover, overall and
    in every scenario and stratum, the paired difference ``controller - oracle`` in return and in success
    with its 95 % bootstrap CI; a CI above zero is a violation (said in words).  Also returns
    the margins, ``{controller: {"all" | scenario: {"return": [mean, lo, hi], "success": ...}}}``."""
    if not per.get(oracle):
        return [], {}
    out: list[str] = []
    margins: dict[str, Any] = {}
    for c, common in _oracle_pairs(per, oracle).items():
        groups: dict[str, list[tuple[dict, dict]]] = {"all": common}
        for a, b in common:
            groups.setdefault(str(b["scenario"]), []).append((a, b))
            g = stratum(str(b["scenario"]), strata)
            if g != str(b["scenario"]):  # a stratum of several scenarios
                groups.setdefault(g, []).append((a, b))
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


def episode_wins(per: dict[str, list[dict[str, Any]]], oracle: str = ORACLE) -> dict[str, dict[str, Any]]:
    """Where a controller does better than the oracle in one episode, on the seeds the oracle's
    rows cover: ``{controller: {"success": [seeds it succeeds in and the oracle fails],
    "return": [seeds of equal success where its return is higher], "episodes": n}}``.  For a
    policy of the oracle's portfolio both lists are empty by construction
    (``docs/oracle.md``); for any other they measure how tight the bound is, episode by episode."""
    out: dict[str, dict[str, Any]] = {}
    for c, pairs in _oracle_pairs(per, oracle).items():
        out[c] = {
            "success": sorted(
                int(a["seed"]) for a, b in pairs if bool(a["success"]) and not bool(b["success"])
            ),
            "return": sorted(
                int(a["seed"])
                for a, b in pairs
                if bool(a["success"]) == bool(b["success"]) and float(a["return"]) > float(b["return"]) + 1e-9
            ),
            "episodes": len(pairs),
        }
    return out


def episode_win_lines(wins: dict[str, dict[str, Any]]) -> list[str]:
    """The bound check's per-episode lines of ``aggregate.md`` (:func:`episode_wins`)."""
    beat = {c: w for c, w in wins.items() if w["success"] or w["return"]}
    if not beat:
        return [
            f"- per episode: no controller succeeds where `{ORACLE}` fails, or returns more at equal success"
        ]
    lines = []
    for c, w in beat.items():
        seeds = ", ".join(f"{s:_}" for s in w["success"][:5]) + (", ..." if len(w["success"]) > 5 else "")
        lines.append(
            f"- per episode, `{c}` (not in the oracle's portfolio): succeeds where `{ORACLE}` fails in "
            f"{len(w['success'])} of {w['episodes']} episodes"
            + (f" ({seeds})" if seeds else "")
            + f"; a higher return at equal success in {len(w['return'])}"
        )
    return lines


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


def _episodes(
    env_id: str, cname: str, ctrl: Any, seeds: Sequence[int], env_kwargs: dict[str, Any] | None = None
) -> list[dict[str, Any]]:
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return [
            {"controller": cname, "seed": int(s), **episode_metrics(run_episode(env, ctrl, int(s)))}
            for s in seeds
        ]
    finally:
        env.close()


_FORKED: dict[str, Any] = {}


def _forked(
    env_id: str, cname: str, seeds: Sequence[int], env_kwargs: dict[str, Any] | None
) -> list[dict[str, Any]]:
    return _episodes(env_id, cname, _FORKED[cname], seeds, env_kwargs)


def _run_all(
    env_id: str,
    controllers: dict[str, Any],
    seeds: list[int],
    jobs: int,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, list]:
    """Every controller's episode metrics on ``seeds`` of ``gym.make(env_id, **env_kwargs)``
    (the registered settings without ``env_kwargs``), in the order of ``seeds``.  Up to ``jobs``
    forked workers, each controller's seeds split over them: a slow controller (an oracle)
    uses every worker, not one.  Every episode depends on its seed only, so the rows are the
    same with any ``jobs``."""
    workers = min(max(int(jobs), 1), len(controllers) * len(seeds))
    if workers <= 1 or "fork" not in mp.get_all_start_methods():
        return {c: _episodes(env_id, c, ctrl, seeds, env_kwargs) for c, ctrl in controllers.items()}
    chunks = [seeds[k::workers] for k in range(min(workers, len(seeds)))]
    _FORKED.clear()
    _FORKED.update(controllers)
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as pool:
        futures = {
            c: [pool.submit(_forked, env_id, c, part, env_kwargs) for part in chunks] for c in controllers
        }
        order = {int(s): k for k, s in enumerate(seeds)}
        out: dict[str, list] = {}
        for c, parts in futures.items():
            rows = [r for f in parts for r in f.result()]
            out[c] = sorted(rows, key=lambda r: order[int(r["seed"])])
        return out


def _num(x: Any, fmt: str) -> str:
    """``x`` formatted, or ``n/a`` where it is undefined (``None`` or NaN: e.g. the delivered
    deceleration of a controller whose episodes never had the driver brake)."""
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def _success_table(result: dict[str, Any], key: str, title: str, order: Sequence[str]) -> list[str]:
    lines = ["", f"### Success per {title}", "", f"| {title} | " + " | ".join(result) + " |"]
    lines.append("|---|" + "---|" * len(result))
    for s in order:
        cells = []
        for e in result.values():
            st = e.get(key, {}).get(s)
            cells.append("-" if st is None else f"{st['success_rate']:.0%} ({st['episodes']})")
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return lines


def headroom_lines(room: dict[str, Any]) -> list[str]:
    """The headroom table of :func:`headroom` (success in points, return per episode)."""
    if not room:
        return []
    lines = [
        "", "### Headroom per stratum (on the oracle's seeds)", "",
        f"| stratum | episodes | `{ORACLE}` | `esc` | best learned | oracle - esc | oracle - best learned |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for g, h in room.items():
        o, esc = h["oracle"], h["esc"]
        cell = lambda f: f"{f['success']:.0%} / {f['return']:.1f}"  # noqa: E731
        best = f"`{h['best_learned_name']}` {cell(h['best_learned'])}" if "best_learned" in h else "-"
        d_esc = h["oracle_minus_esc"]
        d_best = h.get("oracle_minus_best_learned")
        lines.append(
            f"| {g} | {h['episodes']} | {cell(o)} | {cell(esc)} | {best} | "
            f"{100 * d_esc['success']:+.1f} pts / {d_esc['return']:+.1f} | "
            + ("-" if d_best is None else f"{100 * d_best['success']:+.1f} pts / {d_best['return']:+.1f}")
            + " |"
        )
    lines += ["", "Cells: success / mean return; margins in points of success / return per episode."]
    return lines


def markdown(
    result: dict[str, Any],
    env_id: str,
    violations: Sequence[str] = (),
    split: str = "test",
    room: dict[str, Any] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    wins: dict[str, dict[str, Any]] | None = None,
) -> str:
    """``aggregate.md``: the headline table, success per stratum and per scenario, the headroom
    (``room``, :func:`headroom`), the saturation, probe and bound checks (with the per-episode
    ``wins`` over the oracle, :func:`episode_wins`); ``env_kwargs``: the settings the episodes
    ran with, named in the heading."""
    where = f"{env_id} with {json.dumps(env_kwargs, sort_keys=True)}" if env_kwargs else env_id
    lines = [
        f"## {where}: {max(e['episodes'] for e in result.values())} {split} seeds",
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
    present = {s for e in result.values() for s in e.get("strata", {})}
    if present:
        strata = strata_of(env_id)
        order = [g for g in strata if g in present] + sorted(present - set(strata))
        lines += _success_table(result, "strata", "stratum", order)
        if "abs_only" in result:
            lines += ["", *(f"- **saturated** {v}" for v in saturated(result))] if saturated(result) else [
                "", f"In every stratum `abs_only` fails in more than {1 - SATURATION:.0%} of the episodes "
                "(none is saturated)."
            ]  # fmt: skip
        lines += headroom_lines(room or {})
        scen = sorted({s for e in result.values() for s in e.get("scenarios", {})})
        lines += _success_table(result, "scenarios", "scenario", scen)
    lines += ["", "### Probe check", ""]
    probes = [v for v in violations if v.startswith("probe ")]
    lines += [f"- **ERROR** {v}" for v in probes] or ["- no probe beats `esc` in return or success"]
    if ORACLE in result:
        lines += ["", "### Bound check", ""]
        bound = [v for v in violations if not v.startswith("probe ")]
        n = result[ORACLE]["episodes"]
        lines += [f"- **ERROR** {v}" for v in bound] or [
            f"- no controller beats `{ORACLE}` in return or success, overall or in any scenario or stratum "
            f"(paired 95 % CIs on the {n} seeds it covers)"
        ]
        lines += episode_win_lines(wins or {})
    return "\n".join(lines) + "\n"


def run(
    env_id: str,
    controllers: dict[str, Any],
    seeds: list[int],
    out_dir: str | Path,
    jobs: int = 1,
    stored: dict[str, list[dict[str, Any]]] | None = None,
    split: str = "test",
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[dict[str, Any], list[str]]:
    """Every controller on every seed; writes ``aggregate.json`` (controller -> figures),
    ``aggregate.md``, ``episodes.csv`` and ``checks.json`` (the probe check, and the bound
    check when the oracle is in) to ``out_dir`` (atomically); returns the aggregate and the
    violations (:func:`probe_violations`, :func:`bound_violations`).

    :param stored: rows run elsewhere (the oracle's stored results), by controller name; they
        may cover a subset of ``seeds``
    :param split: the seeds' split, as ``aggregate.md`` names it
    :param env_kwargs: env settings for every episode run here (none: the registered task's);
        the stored rows must have run with the same
    """
    if not seeds:
        raise ValueError("the v2 benchmark needs test episodes (--episodes >= 1)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    per = _run_all(env_id, controllers, seeds, jobs, env_kwargs)
    for name, rows in (stored or {}).items():
        per[name] = [{k: v for k, v in r.items() if k != "decisions"} | {"controller": name} for r in rows]
    strata = strata_of(env_id)
    result: dict[str, Any] = {c: {"env_id": env_id, **aggregate(rows, strata)} for c, rows in per.items()}
    if REFERENCE in per:  # on the seeds both ran (all of them, but for the stored rows)
        ref_ret = {int(r["seed"]): r["return"] for r in per[REFERENCE]}
        for c, rows in per.items():
            if c != REFERENCE:
                pairs = [(r["return"], ref_ret[int(r["seed"])]) for r in rows if int(r["seed"]) in ref_ret]
                result[c]["vs_" + REFERENCE] = paired_comparison([a for a, _ in pairs], [b for _, b in pairs])
    violations = probe_violations(result)
    bound, margins = bound_violations(per, strata=strata)
    room = headroom(per, strata=strata)
    wins = episode_wins(per)
    violations = violations + bound
    result = json_ready(result)
    atomic_write(out / "aggregate.json", json_text(result))
    checks: dict[str, Any] = {
        "probe_violations": violations[: len(violations) - len(bound)],
        "reference": REFERENCE,
    }
    if ORACLE in per:
        checks |= {
            "bound_violations": bound,
            "oracle": ORACLE,
            "oracle_margins": margins,
            "episodes_beating_oracle": wins,
            "headroom": room,
        }
    checks["saturated_strata"] = saturated(result)
    atomic_write(out / "checks.json", json_text(json_ready(checks)))
    atomic_write(out / "aggregate.md", markdown(result, env_id, violations, split, room, env_kwargs, wins))
    lines = [",".join(CSV_KEYS)]
    for rows in per.values():
        for r in rows:
            lines.append(",".join(str(r.get(k, "")) for k in CSV_KEYS))
    atomic_write(out / "episodes.csv", "\n".join(lines) + "\n")
    return result, violations
