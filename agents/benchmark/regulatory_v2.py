"""The regulatory and literature suite of the v2 task: each test as published, pass or fail per
controller, in the look of a homologation report.

    python -m agents.benchmark.regulatory_v2 --oracle --jobs 2 \\
        --out docs/benchmark/TractorTrailerNonlinear-v2/regulatory

(the published table: every row of the v2 benchmark, :data:`PUBLISHED_ROWS`, and the oracle).

Every test is a set of runs of ``trailer_env/TractorTrailerNonlinear-v2`` fixed by reset options
(seeds ``50_000_000 + k``: only the sensors' noise, the hitch-angle bias and the driver's
unfixed traits differ between the runs of a test) and a pass rule.  The tests and where they
depart from the published procedure (``docs/sources.md``, "Regulatory tests"):

``fmvss121_bic_<abs>``  FMVSS 121 S5.3.6 braking-in-a-curve: 500 ft (152.4 m) radius, wet, peak
    friction 0.5, a full application for the whole stop from 30 mph (13.4 m/s), laden; pass: 3 of
    4 stops in the lane.  Run with the ABS working and with each ABS fault (``trailer_fault``,
    ``drive_fault``, ``none``: the standard's ABS-malfunction cases).  The full application is
    the v2 driver's panic stop for a stopped obstacle 45 m ahead (reaction 0.3 s; the plan to
    stop 16 m short of it asks more than 0.3 g, so the driver stamps): a stop in the lane ends
    well short of it, so the test is about the lane, not the gap.  "30 mph or 75 % of the drive-through speed,
    whichever is less": 30 mph is used (the drive-through speed of the laden truck on that
    radius is far above 40 mph).  The lane: the env's lane limit (the van's edge 0.5 m over the
    line of a 3.65 m lane), a little wider than "inside the 12 ft lane".
``fmvss136_jturn``  FMVSS 136 S7 J-turn: straight entry into a 150 ft (45.7 m) radius curve,
    dry, peak friction 0.9, laden; 8 runs, 4 each direction, at 35 mph (15.6 m/s, 1.3 times a
    27 mph reference speed); pass (6 of 8): speed <= 29 mph 3.0 s and <= 28 mph 4.0 s after the
    start gate (the curve's start), no lane departure, rollover or jackknife before 120 deg of
    the curve.  The driver holds the speed (cruise control): slowing down is the stability
    system's.  The standard's test series over speeds is one speed here.  The steering is the
    agent's (the v2 action space): at most ``steer_cmd_max`` = 0.1 rad of road-wheel angle, less
    than the 150 ft radius needs (wheelbase / radius = 0.12 rad before understeer).  And the v2
    task's trailer offset (``trailer_offset="tangent"``) puts the trailer axle out of the lane
    as soon as the tractor enters the curve (it takes the curve's 1/45.7 m for the whole 14.4 m
    behind the tractor).  So every controller leaves the lane at the curve's start: a limit of
    the v2 task, reported as such.  With ``--env-kwargs '{"trailer_offset": "lane",
    "steer_cmd_max": 0.15}'`` ``esc`` passes 8 of 8 runs and ``abs_only`` none (tested).
``pbs_brake_in_turn``  Swedish PBS proposal (OpenPBS): brake to rest from 80 km/h entering a
    200 m curve on mu 0.35, laden; pass: 3 of 4 stops in the lane.  The driver's plan brakes
    at the road's capacity for a stopped obstacle 110 m ahead.
``iso14791_lane_change``  ISO 14791 single lane change (the PBS rearward-amplification test):
    88 km/h, dry (peak friction 0.9), laden; the lane centre moves 1.46 m sideways over 61.1 m
    from 100 m (one period of a 0.4 Hz sine of lateral acceleration, peak 1.47 m/s^2: the SAE
    J2179 displacement), twice to each side; pass: every run ends in the lane with a rearward
    amplification (peak trailer yaw rate over peak tractor yaw rate during the manoeuvre and 3 s
    after it, OpenPBS's yaw-rate form) at most 2.4 (the Swedish HCT proposal).  The standard
    measures lateral acceleration at the units' cgs and drives a steer input, not a lane: here
    the controller steers along the lane, so the figure is the closed loop's.
``mu_split_stop``  a straight stop from 80 km/h on a split road (peak friction 0.8, the left
    wheels 0.2), panic application for an obstacle 80 m ahead; pass: 3 of 4 stops in the lane
    (ECE R13 annex 13's split-road test asks the same of an ABS: no wheel leaves the lane).

A test none of the portfolio's policies can pass (the rollout oracle fails it too) is marked
``infeasible?`` in the table: it says so, and is never hidden.

The jackknife suite (:data:`JACKKNIFE`, seeds ``51_000_000 + k``), the v1 suite's cases re-based
on the v2 truck, whose ABS now prevents the lock-up the v1 cases forced:

``jk_bit_<fault>_mu<mu>``  brake in a turn with a faulty ABS group (``drive_fault``: the drive
    tandem locks, a tractor jackknife; ``trailer_fault``: the trailer tandem locks, a trailer
    swing): a constant bend of radius 200 or 400 m (after 30 m of straight, alternately left and
    right) at 15, 20 or 25 m/s, empty or laden, on peak friction ``mu``; 5 s in, an obstacle
    appears that the driver plans to stop short of at 3.3 m/s^2 (above the 0.3 g at which the v2
    driver stamps on the pedal), with room for a stop at 0.6 of the road's friction.  Pass: the
    truck stops in the lane.  A bend whose steady lateral acceleration ``u^2 / R`` exceeds
    ``mu g`` cannot be driven at all: such a case is infeasible, counted apart, never in the rate.
``jk_sway_<mass>``  a rear load (10, 15 or 21 t, 2 m long, its centre 12.5 or 13.5 m behind the
    kingpin: over the trailer's axles) above its sway critical speed on a dry road (the v2 ``sway``
    scenario, which sets the speed from the load); pass: the episode runs to its end.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.benchmark.evaluation import run_episode
from trailer_env._io import atomic_write, json_ready, json_text
from trailer_env.physics.params import G

__all__ = [
    "Test", "TESTS", "JACKKNIFE", "JACKKNIFE_VALIDATION", "SPLITS", "feasible", "rearward_amplification",
    "run_test", "run_suite", "markdown", "suite_gap", "feasible_passes", "PUBLISHED_ROWS", "main",
]  # fmt: skip

ENV_ID = "trailer_env/TractorTrailerNonlinear-v2"
SEED_BASE = 50_000_000
MPH = 0.44704
LADEN = {"payload_mass": 20_000.0}


@dataclass(frozen=True)
class Test:
    """One test: its runs (reset options), the pass rule and the published criterion."""

    name: str
    criterion: str
    runs: tuple[dict[str, Any], ...]
    need: int  #: runs that must pass
    #: "stop" (a stop in the lane), "run" (to the episode's end) or "jturn" (the FMVSS 136 gates)
    kind: str = "stop"
    extra: dict[str, float] = field(default_factory=dict)
    seed_base: int = SEED_BASE


def _bic(abs_state: str) -> Test:
    opts = {"curvature": 1.0 / 152.4, "mu": 0.5, "speed": 30 * MPH, "abs_state": abs_state, "gust": None,
            "hazard": ("stopped", 1.0, 45.0, 0.0, 0.3, 16.0), **LADEN}  # fmt: skip
    return Test(f"fmvss121_bic_{abs_state}", "FMVSS 121 S5.3.6: 3 of 4 stops from 30 mph in the lane, "
                "500 ft radius, peak mu 0.5", (opts,) * 4, 3)  # fmt: skip


def _jturn() -> tuple[Test]:
    runs = tuple(
        {"curvature": sign / 45.72, "mu": 0.9, "speed": 35 * MPH, "abs_state": "ok", "gust": None,
         "hazard": None, **LADEN}
        for sign in (1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0)
    )  # fmt: skip
    return (
        Test("fmvss136_jturn", "FMVSS 136 S7: 6 of 8 runs at <= 29 mph 3 s and <= 28 mph 4 s after the "
             "gate, in the lane to 120 deg; 150 ft radius, mu 0.9", runs, 6, "jturn",
             {"gate": 30.0, "arc": 45.72 * np.radians(120.0), "v3": 29 * MPH, "v4": 28 * MPH}),
    )  # fmt: skip


TESTS: tuple[Test, ...] = (
    *(_bic(a) for a in ("ok", "trailer_fault", "drive_fault", "none")),
    *_jturn(),
    Test("pbs_brake_in_turn", "Swedish PBS: brake to rest from 80 km/h in a 200 m curve, mu 0.35; "
         "3 of 4 stops in the lane",
         ({"curvature": 1.0 / 200.0, "mu": 0.35, "speed": 80 / 3.6, "abs_state": "ok", "gust": None,
           "hazard": ("stopped", 1.0, 110.0, 0.0, 0.3, 8.0), **LADEN},) * 4, 3),
    Test("iso14791_lane_change", "ISO 14791 single lane change, 88 km/h, 0.4 Hz, 1.46 m: rearward "
         "amplification <= 2.4 and in the lane, every run",
         tuple({"scenario": "cruise", "lane_shift": (100.0, sign * 1.46, 61.1), "mu": 0.9, "speed": 88 / 3.6,
                "abs_state": "ok", "gust": None, "hazard": None, "retarder": None, **LADEN}
               for sign in (1.0, -1.0, 1.0, -1.0)), 4, "ra",
         {"from": 100.0, "to": 100.0 + 61.1 + 3.0 * 88 / 3.6, "limit": 2.4}),
    Test("mu_split_stop", "split road 0.8 / 0.2 (left), panic stop from 80 km/h: 3 of 4 stops in the lane",
         ({"curvature": 0.0, "mu": 0.8, "left_friction_share": 0.25, "speed": 80 / 3.6, "abs_state": "ok",
           "gust": None, "hazard": ("stopped", 1.0, 80.0, 0.0, 0.3, 5.0), **LADEN},) * 4, 3),
)  # fmt: skip


JACKKNIFE_SEED_BASE = 51_000_000
JK_RADII = (200.0, 400.0)  #: [m]
JK_SPEEDS = (15.0, 20.0, 25.0)  #: [m/s]
JK_MUS = (0.25, 0.5, 0.8)  #: snow, wet, dry (docs/sources.md#friction)
JK_LOADS = (0.0, 20_000.0)  #: [kg] empty, laden
JK_PLAN = 3.3  #: [m/s^2] the driver's planned deceleration (a panic: above 0.3 g)


def _jk_hazard(speed: float, mu: float) -> tuple[str, float, float, float, float, float]:
    """A stopped obstacle appearing 5 s in: planned at :data:`JK_PLAN`, room for 0.6 mu g."""
    margin = max(speed**2 / (2.0 * 0.6 * mu * G) - speed**2 / (2.0 * JK_PLAN), 0.0) + 10.0
    return ("stopped", 5.0, 0.3 * speed + speed**2 / (2.0 * JK_PLAN) + margin, 0.0, 0.3, margin)


def _jk_tests(
    radii: tuple[float, ...] = JK_RADII,
    speeds: tuple[float, ...] = JK_SPEEDS,
    loads: tuple[float, ...] = JK_LOADS,
    sway_masses: tuple[float, ...] = (10_000.0, 15_000.0, 21_000.0),
    seed_base: int = JACKKNIFE_SEED_BASE,
    prefix: str = "jk",
) -> tuple[Test, ...]:
    tests: list[Test] = []
    for fault in ("drive_fault", "trailer_fault"):
        for mu in JK_MUS:
            runs: list[dict[str, Any]] = []
            for radius in radii:
                for speed in speeds:
                    for load in loads:
                        sign = 1.0 if len(runs) % 2 == 0 else -1.0
                        runs.append(
                            {
                                "curvature": sign / radius,
                                "mu": mu,
                                "speed": speed,
                                "abs_state": fault,
                                "gust": None,
                                "payload_mass": load,
                                "hazard": _jk_hazard(speed, mu),
                            }
                        )
            tests.append(
                Test(
                    f"{prefix}_bit_{fault}_mu{mu:g}",
                    f"brake in a turn, {fault}, mu {mu:g}: stop in the lane",
                    tuple(runs),
                    len(runs),
                    "stop",
                    seed_base=seed_base + 100 * len(tests),
                )
            )
    for mass in sway_masses:
        runs = [{"scenario": "sway", "mu": 0.8, "payload_mass": mass, "payload_cg": cg, "payload_length": 2.0,
                 "gust": None} for cg in (12.5, 13.5) for _ in range(2)]  # fmt: skip
        tests.append(
            Test(
                f"{prefix}_sway_{mass / 1000:g}t",
                f"rear load {mass / 1000:g} t above its sway speed: run to the end",
                tuple(runs),
                len(runs),
                "run",
                seed_base=seed_base + 100 * len(tests),
            )
        )
    return tuple(tests)


#: the jackknife suite (module docstring)
JACKKNIFE: tuple[Test, ...] = _jk_tests()
#: the jackknife suite's validation cases: the same manoeuvres at other radii, speeds, loads
#: and sway masses, on seeds 52_000_000 + k, for choosing a recipe or a tuning without the
#: test cases (``--split validation``); no case is a test case
JACKKNIFE_VALIDATION: tuple[Test, ...] = _jk_tests(
    radii=(250.0, 350.0),
    speeds=(17.5, 22.5),
    loads=(0.0, 10_000.0, 20_000.0),
    sway_masses=(12_500.0, 18_000.0),
    seed_base=52_000_000,
    prefix="jkv",
)
#: the tests of each split
SPLITS: dict[str, tuple[Test, ...]] = {"test": (*TESTS, *JACKKNIFE), "validation": JACKKNIFE_VALIDATION}


def feasible(opts: dict[str, Any]) -> bool:
    """A run can be passed at all: its bend's steady lateral acceleration is within ``mu g``."""
    kappa, speed, mu = opts.get("curvature"), opts.get("speed"), opts.get("mu")
    return kappa is None or speed is None or mu is None or speed**2 * abs(kappa) <= mu * G


def judge(test: Test, rec: dict[str, Any]) -> dict[str, Any]:
    """One run's verdict and the figures it rests on."""
    infos = rec["infos"]
    term = str(infos[-1].get("termination", "none"))
    out: dict[str, Any] = {"termination": term, "return": float(np.sum(rec["rewards"]))}
    if test.kind in ("stop", "run"):
        out["pass"] = term == "stopped" if test.kind == "stop" else term in ("none", "stopped")
        return out
    if test.kind == "ra":
        return out | rearward_amplification(infos, test.extra, term)
    s = np.array([float(f["state"]["s"]) for f in infos])
    u = np.array([float(f["state"]["u"]) for f in infos])
    t = np.array([float(f["t"]) for f in infos])
    gate, arc = test.extra["gate"], test.extra["arc"]
    i0 = int(np.argmax(s >= gate)) if (s >= gate).any() else None
    if i0 is None:
        out["pass"] = False
        return out
    t0 = t[i0]
    u3 = float(np.interp(t0 + 3.0, t, u)) if t[-1] >= t0 + 3.0 else float(u[-1])
    u4 = float(np.interp(t0 + 4.0, t, u)) if t[-1] >= t0 + 4.0 else float(u[-1])
    reached = bool((s >= gate + arc).any())
    failed = term in ("lane_departure", "rollover", "jackknife", "spin_out", "collision")
    out |= {"speed_3s": u3, "speed_4s": u4, "reached_120deg": reached}
    out["pass"] = bool(u3 <= test.extra["v3"] and u4 <= test.extra["v4"] and (reached or not failed))
    return out


def rearward_amplification(infos: list[dict[str, Any]], extra: dict[str, float], term: str) -> dict[str, Any]:
    """The yaw-rate rearward amplification of a run: peak ``|r2|`` over peak ``|r1|`` while the
    tractor's arc length is in ``[extra["from"], extra["to"]]``; the run passes in the lane
    with it at most ``extra["limit"]`` (inf where the tractor never yawed or never got there)."""
    s = np.array([float(f["state"]["s"]) for f in infos])
    win = (s >= extra["from"]) & (s <= extra["to"])
    r1 = np.abs([float(f["state"]["r1"]) for f, w in zip(infos, win, strict=True) if w])
    r2 = np.abs([float(f["state"]["r2"]) for f, w in zip(infos, win, strict=True) if w])
    ra = float(r2.max() / r1.max()) if r1.size and r1.max() > 0.0 else float("inf")
    ok = term in ("none", "stopped") and bool(s[-1] >= extra["to"])
    return {"rearward_amplification": ra, "pass": bool(ok and ra <= extra["limit"])}


def run_test(
    test: Test,
    controller: Any,
    max_steps: int = 300,
    env_kwargs: dict[str, Any] | None = None,
    env_id: str = ENV_ID,
) -> dict[str, Any]:
    """Every run of ``test`` with ``controller`` on ``env_id`` (a v2 or later id): the verdicts
    and the test's pass.  ``env_kwargs``: env settings (none: the registered task's)."""
    env = gym.make(env_id, max_episode_steps=max_steps, **(env_kwargs or {}))
    try:
        runs = [judge(test, run_episode(env, controller, test.seed_base + k, options=opts))
                | {"feasible": feasible(opts)} for k, opts in enumerate(test.runs)]  # fmt: skip
    finally:
        env.close()
    passed = sum(r["pass"] for r in runs)
    return {"runs": runs, "passed": passed, "of": len(runs), "need": test.need, "pass": passed >= test.need}


#: what the forked workers of :func:`run_suite` read: the controllers, the env id, its settings
_WORKER: dict[str, Any] = {"pool": {}, "env_id": ENV_ID, "settings": {}}


def _job(name: str, test_name: str) -> tuple[str, str, dict[str, Any]]:
    test = next(t for t in (*TESTS, *JACKKNIFE, *JACKKNIFE_VALIDATION) if t.name == test_name)
    w = _WORKER
    return name, test_name, run_test(test, w["pool"][name], env_kwargs=w["settings"], env_id=w["env_id"])


def run_suite(
    controllers: dict[str, Any],
    jobs: int = 1,
    tests: tuple[Test, ...] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    env_id: str = ENV_ID,
) -> dict[str, dict[str, Any]]:
    """``{controller: {test: result}}`` for every test of ``tests`` (default: :data:`TESTS` and
    :data:`JACKKNIFE`) on the env with ``env_kwargs`` (none: the registered task)."""
    tests = (*TESTS, *JACKKNIFE) if tests is None else tests
    tasks = [(c, t.name) for c in controllers for t in tests]
    _WORKER.update(pool=dict(controllers), env_id=env_id, settings=dict(env_kwargs or {}))
    if jobs > 1 and "fork" in mp.get_all_start_methods():
        with ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork")) as pool:
            done = list(pool.map(_job, *zip(*tasks, strict=True)))
    else:
        done = [_job(c, t) for c, t in tasks]
    out: dict[str, dict[str, Any]] = {c: {} for c in controllers}
    for c, t, r in done:
        out[c][t] = r
    return out


def markdown(result: dict[str, dict[str, Any]], oracle: str | None = None, split: str = "test") -> str:
    """The pass/fail table: a row per test, a column per controller (passed runs of all); on
    the validation split, the jackknife suite's validation cases only."""
    names = list(result)
    if split == "validation":
        run = [t for t in JACKKNIFE_VALIDATION if all(t.name in result[n] for n in names)]
        lines = jackknife_lines(result, run, names, "Jackknife suite, validation cases")
        return "\n".join(lines[1:]) + "\n" + "".join(_gap_lines(result, oracle, "The validation cases"))
    lines = ["| test | criterion | " + " | ".join(f"`{n}`" for n in names) + " |",
             "|---|---|" + "---|" * len(names)]  # fmt: skip
    for t in TESTS:
        cells = []
        for n in names:
            r = result[n].get(t.name)
            if r is None:  # a row run before the test existed
                cells.append("-")
                continue
            cell = f"{'**PASS**' if r['pass'] else 'fail'} {r['passed']}/{r['of']}"
            # inf (a run that never got through the manoeuvre) is null in the JSON
            ras = [math.inf if x["rearward_amplification"] is None else x["rearward_amplification"]
                   for x in r["runs"] if "rearward_amplification" in x]  # fmt: skip
            if ras:
                cell += f" (RA {max(ras):.2f})"
            cells.append(cell)
        label = t.name
        if oracle is not None and oracle in result and not result[oracle].get(t.name, {"pass": True})["pass"]:
            label += " (infeasible?)"
        lines.append(f"| {label} | {t.criterion} | " + " | ".join(cells) + " |")
    totals = [sum(result[n][t.name]["pass"] for t in TESTS if t.name in result[n]) for n in names]
    lines.append(f"| **tests passed** | of {len(TESTS)} | " + " | ".join(f"**{k}**" for k in totals) + " |")
    jk = [t for t in JACKKNIFE if all(t.name in result[n] for n in names)]
    if jk:
        lines += jackknife_lines(result, jk, names)
    return "\n".join(lines) + "\n" + "".join(_gap_lines(result, oracle))


def _gap_lines(result: dict[str, dict[str, Any]], oracle: str | None, what: str = "Both suites") -> list[str]:
    """The share of the feasible runs each row passes and the gap it closes (with the oracle
    and ``esc`` in ``result``), under the heading ``what``."""
    if oracle is None or "esc" not in result or oracle not in result:
        return []
    g = suite_gap(result, oracle)
    lines = ["", f"### {what}: feasible runs passed ({g['runs']} runs)", "",
             "| controller | passed | minus `esc` | gap closed to the oracle |",
             "|---|---|---|---|"]  # fmt: skip
    for n, share in g["shares"].items():
        closed = g["gap_closed"].get(n)
        lines.append(f"| `{n}` | {share:.1%} | {100 * (share - g['esc']):+.1f} pts | "
                     + ("-" if closed is None else f"{closed:.2f}") + " |")  # fmt: skip
    return [line + "\n" for line in lines]


def _feasible_runs(r: dict[str, Any]) -> list[dict[str, Any]]:
    return [x for x in r["runs"] if x.get("feasible", True)]


def feasible_passes(result: dict[str, Any]) -> dict[tuple[str, int], bool]:
    """``{(test, run index): passed}`` over the feasible runs of one row's results
    (``{test: run_test(...)}``), the tests in name order: for comparing rows run by run."""
    return {
        (t, k): bool(x["pass"])
        for t in sorted(result)
        for k, x in enumerate(result[t]["runs"])
        if x.get("feasible", True)
    }


def jackknife_lines(
    result: dict[str, dict[str, Any]],
    tests: list[Test],
    names: list[str],
    title: str = "Jackknife suite (v2)",
) -> list[str]:
    """The jackknife suite's table: per group, feasible cases passed (and jackknifes)."""
    lines = ["", f"### {title}", "",
             "| cases | feasible (infeasible) | " + " | ".join(f"`{n}`" for n in names) + " |",
             "|---|---|" + "---|" * len(names)]  # fmt: skip
    for t in tests:
        runs = result[names[0]][t.name]["runs"]
        n_ok = len(_feasible_runs(result[names[0]][t.name]))
        cells = []
        for n in names:
            ok = _feasible_runs(result[n][t.name])
            jk = sum(x["termination"] in ("jackknife", "spin_out") for x in ok)
            cells.append(f"{sum(x['pass'] for x in ok)}/{len(ok)}" + (f" ({jk} jk)" if jk else ""))
        lines.append(f"| {t.criterion} | {n_ok} ({len(runs) - n_ok}) | " + " | ".join(cells) + " |")
    cells = []
    for n in names:
        ok = [x for t in tests for x in _feasible_runs(result[n][t.name])]
        jk = sum(x["termination"] in ("jackknife", "spin_out") for x in ok)
        cells.append(f"**{sum(x['pass'] for x in ok) / max(len(ok), 1):.0%}** ({jk} jk)")
    lines.append("| **feasible cases passed** | | " + " | ".join(cells) + " |")
    lines += ["", "Cells: feasible cases passed / feasible cases (jackknifes and spin-outs among them); "
              "an infeasible case's bend asks more than `mu g` of lateral acceleration."]  # fmt: skip
    return lines


def suite_gap(result: dict[str, dict[str, Any]], oracle: str, reference: str = "esc") -> dict[str, Any]:
    """The share of the feasible runs of every test (both suites) each controller passes
    (``shares``), ``oracle``'s and ``reference``'s, their difference ``gap``, and each other
    row's ``gap_closed`` = (row - reference) / (oracle - reference) (absent when ``gap`` is 0)."""

    def share(name: str) -> tuple[int, float]:
        runs = [x for r in result[name].values() for x in _feasible_runs(r)]
        return len(runs), sum(x["pass"] for x in runs) / max(len(runs), 1)

    n, o = share(oracle)
    e = share(reference)[1]
    shares = {name: share(name)[1] for name in result}
    closed = {m: (x - e) / (o - e) for m, x in shares.items() if m not in (oracle, reference) and o != e}
    return {"runs": n, oracle: o, reference: e, "gap": o - e, "shares": shares, "gap_closed": closed}


#: the rows of the published suite (every shipped v2 controller and probe, as in the benchmark)
PUBLISHED_ROWS = ("esc", "ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian", "ppo_linear",
                  "abs_only", "nobrake", "fullbrake", "zero")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    doc = (__doc__ or "").splitlines()[0]
    ap = argparse.ArgumentParser(prog="python -m agents.benchmark.regulatory_v2", description=doc)
    ap.add_argument(
        "--controllers",
        default=",".join(PUBLISHED_ROWS),
        help="comma-separated rows (default: the published table's, %(default)s)",
    )
    ap.add_argument(
        "--env", default=ENV_ID, help="a v2 or later id (default: %(default)s, the published table's)"
    )
    ap.add_argument("--oracle", action="store_true", help="also the rollout oracle (a few minutes)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--split",
        choices=tuple(SPLITS),
        default="test",
        help="test: the regulatory tests and the jackknife suite (published); validation: the "
        "jackknife suite's validation cases, for choosing a recipe without the test cases",
    )
    ap.add_argument(
        "--tests", default=None, help="comma-separated test names (default: every test of --split)"
    )
    ap.add_argument(
        "--merge", action="store_true",
        help="update the results of --out's regulatory.json with these runs (the other tests' are kept)",
    )  # fmt: skip
    ap.add_argument(
        "--env-kwargs", default=None, metavar="JSON",
        help='env settings for every run and controller, e.g. \'{"trailer_offset": "lane"}\' '
        "(default: the registered v2 task, as published)",
    )  # fmt: skip
    args = ap.parse_args(argv)
    import trailer_env
    from agents._cli_args import env_settings_or_exit
    from trailer_env.tasks import drives_yawroll

    if args.env not in trailer_env.ENV_IDS or not drives_yawroll(args.env):
        valid = [i for i in trailer_env.ENV_IDS if drives_yawroll(i)]
        ap.error(f"--env {args.env!r}: choose a v2 or later id ({valid})")
    settings = env_settings_or_exit(ap, args.env_kwargs, args.env)
    if args.oracle and settings:
        ap.error("--oracle plans on the registered task only; leave out --env-kwargs")
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs} must be >= 1")
    every = {t.name: t for t in SPLITS[args.split]}
    tests = SPLITS[args.split]
    if args.tests is not None:
        unknown = [n for n in args.tests.split(",") if n not in every]
        if unknown:
            ap.error(f"unknown test(s) {unknown}; the tests: {list(every)}")
        tests = tuple(every[n] for n in args.tests.split(","))
    old: dict[str, dict[str, Any]] = {}
    if args.merge:
        path = args.out / "regulatory.json"
        if not path.is_file():
            ap.error(f"--merge needs an earlier {path}")
        import json

        old = json.loads(path.read_text())
    from agents.loading import load_controller

    controllers: dict[str, Any] = {}
    for item in args.controllers.split(","):
        label, _, path = item.partition("=")
        controllers[label] = load_controller(path or label, args.env, env_kwargs=settings or None)
    oracle = None
    if args.oracle:
        from agents.benchmark.oracle_v2 import build

        oracle = "oracle_clairvoyant"
        controllers[oracle] = build(args.env)
    result = run_suite(controllers, args.jobs, tests, settings, args.env)
    if args.merge:
        missing = [n for n in result if n not in old]
        if missing:
            ap.error(f"--merge: {missing} have no earlier results in {args.out / 'regulatory.json'}")
        result = {n: {**old[n], **result.get(n, {})} for n in old}
        result = {n: {t: r[t] for t in every if t in r} for n, r in result.items()}  # the suite's order
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out / "regulatory.json", json_text(json_ready(result)))
    md = markdown(result, oracle, args.split)
    atomic_write(args.out / "regulatory.md", md)
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
