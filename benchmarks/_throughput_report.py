"""The report of :mod:`throughput`: its targets (measured against goal, met or not), the speed
table of ``docs/perf.md`` rendered from a run's results, the lines it prints for the machine's
effective cores and the PPO run, and the note of the reset path a v1 nonlinear measurement ran.
"""

from __future__ import annotations

from _tasks import ids
from _throughput_env import TARGET_ID


def target(name: str, measured: float, goal: float, unit: str, at_least: bool = True, **extra) -> dict:
    """One target: measured value, target value (same unit), ratio measured / target, met."""
    ratio = measured / goal
    return {
        "name": name,
        "measured": measured,
        "target": goal,
        "unit": unit,
        "ratio": ratio,
        "met": bool(ratio >= 1.0 if at_least else ratio <= 1.0),
        "direction": ">=" if at_least else "<=",
        **extra,
    }


def targets(res: dict) -> list[dict]:
    """The targets of :data:`TARGET_ID` from the results of this run (and the shipped run's log)."""
    v1, cart = TARGET_ID, res["single"]["CartPole-v1"]
    p = res["ppo"]
    out = [
        target(
            "1 single env step (gym.make), 0.8 x CartPole-v1 (interleaved pairs)",
            res["single_pairs"]["ratio"],
            0.8,
            "x CartPole-v1",
            peer=cart,
        ),
        target("2 vector env N=4096, random actions", res["vector"][v1][4096], 1e6, "env-steps/s"),
        target(
            "3 N=4096 random actions, 0.7 x step only",
            res["vector"][v1][4096],
            0.7 * res["vector_step_only"][v1][4096],
            "env-steps/s",
            peer=res["vector_step_only"][v1][4096],
        ),
        target(
            f"4a PPO train.py defaults, this run ({p['steps']} steps)",
            p["env_steps_per_s"],
            30e3,
            "env-steps/s",
        ),
    ]
    if res.get("shipped_run") is not None:
        s = res["shipped_run"]
        out.append(
            target(
                f"4a PPO train.py defaults, shipped run ({s['steps']} steps, its log)",
                s["env_steps_per_s"],
                30e3,
                "env-steps/s",
                source=s["file"],
            )
        )
    out += [
        target(
            "4b PPO env + base controller share of wall time",
            100 * (p["env_share"] + p["base_controller_share"]),
            5.0,
            "%",
            at_least=False,
        ),
        target(
            f"5 oracle CPU per episode, one core ({res['oracle']['episodes']} ep.)",
            res["oracle"]["cpu_s_per_episode"],
            3.0,
            "s",
            at_least=False,
        ),
    ]
    return out


def _fmt(x: float) -> str:
    return f"{x:9.0f}" if abs(x) >= 100 else f"{x:9.2f}"


def _k(x: float) -> str:
    """A rate in thousands or millions (``72.5k``, ``1.02M``)."""
    return f"{x / 1e6:.2f}M" if x >= 1e6 else (f"{x / 1e3:.1f}k" if x >= 1e3 else f"{x:.0f}")


def _at(d: dict, n: int) -> float:
    """``d[n]`` of a measurement dict, read back from JSON (string keys) or not."""
    return d[n] if n in d else d[str(n)]


def speed_table(res: dict) -> str:
    """The README's speed table (markdown), from a run's results (``--out`` JSON)."""
    (v1l, v1), (v0l, v0) = ids(1), ids(0)
    single, cart = res["single"], res["single"]["CartPole-v1"]
    vec, so = res["vector"], res["vector_step_only"]
    ns = (1, 64, 1024, 4096)
    p, o, integ = res["ppo"], res["oracle"], res["integrator"]
    ceiling = res["machine"]["cpus"] / (21 * res["rhs_ns"] * 1e-9)
    #: effective cores at the start and the end of the run (None in older runs)
    eff = res["machine"].get("capacity", {}).get("effective_cores")
    eff_end = res["machine"].get("capacity_end", {}).get("effective_cores", eff)
    r4, s4, n2 = _at(vec[v1], 4096), _at(so[v1], 4096), res["v1_step_only_nsub2_4096"]
    pr = res["single_pairs"]
    cap = p.get("learner_cap_env_steps_per_s")
    ppo_ratio = f"{p['env_steps_per_s'] / 30e3:.2f} of the 30k target; env {100 * p['env_share']:.1f} %"
    ppo_ratio += " of wall time (target 5 %)" + (f"; with an env that cost nothing {_k(cap)}" if cap else "")
    rows = [
        (
            "single env `step` through `gym.make`, v1 nonlinear / linear",
            f"{_k(single[v1])} / {_k(single[v1l])} steps/s",
            f"{single[v1] / cart:.2f} / {single[v1l] / cart:.2f} x CartPole-v1 ({_k(cart)} in the same run); "
            f"back to back: {pr['ratio']:.2f} x (median of {len(pr['pairs'])} pairs); target 0.8 x",
        ),
        (
            "single env, v0 nonlinear / linear",
            f"{_k(single[v0])} / {_k(single[v0l])} steps/s",
            f"{single[v0] / cart:.2f} / {single[v0l] / cart:.2f} x CartPole-v1",
        ),
        (
            "vector env, v1 nonlinear, N = 1 / 64 / 1024 / 4096, random actions (resets included)",
            " / ".join(_k(_at(vec[v1], n)) for n in ns) + " env-steps/s",
            f"{r4 / 1e6:.2f} of the 1M target at N = 4096",
        ),
        (
            "same, step only (no episode ends in the window)",
            " / ".join(_k(_at(so[v1], n)) for n in ns) + " env-steps/s",
            f"random / step only at N = 4096: {r4 / s4:.2f} (target 0.7)",
        ),
        (
            "v1 nonlinear step only, N = 4096, `n_substeps=2` (h = 0.05 s)",
            f"{_k(n2)} env-steps/s",
            f"{n2 / s4:.2f} x the default h = {integ['h']:g} s",
        ),
        (
            "vector env, v0 nonlinear / linear, N = 4096, random actions",
            f"{_k(_at(vec[v0], 4096))} / {_k(_at(vec[v0l], 4096))} env-steps/s",
            f"step only {_k(_at(so[v0], 4096))} / {_k(_at(so[v0l], 4096))}",
        ),
        (
            "one compiled right-hand side of the nonlinear plant (v0)",
            f"{res['rhs_ns']:.0f} ns",
            f"21 per step: physics alone caps {res['machine']['cpus']} cores at {_k(ceiling)} env-steps/s"
            + (
                f" ({_k(ceiling * min(eff, eff_end) / res['machine']['cpus'])}-"
                f"{_k(ceiling * max(eff, eff_end) / res['machine']['cpus'])} at this run's effective cores)"
                if eff
                else ""
            ),
        ),
        (
            f"PPO, `train.py` defaults ({p['num_envs']} envs, plain PPO), this run ({p['steps']} steps)",
            f"{_k(p['env_steps_per_s'])} env-steps/s",
            ppo_ratio,
        ),
    ]
    if res.get("shipped_run"):
        sr = res["shipped_run"]
        rows.append(
            (
                "PPO, the shipped main v1 run (its `eval.json`)",
                f"{_k(sr['env_steps_per_s'])} env-steps/s over {sr['steps'] / 1e6:.1f}M steps",
                f"{sr['env_steps_per_s'] / 30e3:.2f} of the 30k target (a second run beside it)",
            )
        )
    rows += [
        (
            f"oracle (horizon {o['horizon']}, {o['samples']} samples), one core",
            f"{o['cpu_s_per_episode']:.2f} CPU s per episode ({o['episodes']} episodes)",
            "target 3 s",
        ),
        (
            "peak memory of the v1 nonlinear vector env at N = 4096",
            f"{res['peak_memory_mib_4096'][v1]:.1f} MiB",
            "",
        ),
        ("`import trailer_env`", f"{res['import_s']:.2f} s", ""),
    ]
    lines = ["| figure | measured | ratio / target |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    lines.append("")
    lines.append(
        f"Integrator of v1: RK4, dt = {integ['dt']:g} s, n_substeps = {integ['n_substeps']} "
        f"(h = {integ['h']:g} s). Platform: {res['platform']}, {res['machine']['cpus']} cores"
        + (
            f" ({eff:.2f} effective at the start of the run, {eff_end:.2f} at its end: `--capacity-only`,"
            " one busy process per core against one alone)"
            if eff
            else ""
        )
        + f", {res['date'][:10]}, median of {res['repeats']}."
    )
    return "\n".join(lines)


def _reset_note(paths: frozenset[str], label: str = "reset") -> str:
    """``reset: compiled`` (or ``python``, ``unknown``, several joined by ``/``): the reset paths
    of a figure's v1 nonlinear measurements (:func:`_throughput_env.take_reset_paths`); ``""``
    for a figure without any."""
    return f"{label}: {'/'.join(sorted(paths))}" if paths else ""


def _reset_suffix(paths: frozenset[str], label: str = "reset") -> str:
    """:func:`_reset_note` as the last column of a printed line (``""`` without a note)."""
    note = _reset_note(paths, label)
    return f"  {note}" if note else ""


def _print_capacity(c: dict, when: str = "") -> None:
    """The line of :func:`parallel_capacity`'s figures."""
    print(
        f"effective cores{' ' + when if when else ''}: {c['effective_cores']:.2f} of {c['cpus']} "
        f"(a CPU-bound loop {c['alone_s']:.3f} s alone, {c['together_s']:.3f} s with one process per "
        "core at once)"
    )


def _print_ppo(p: dict, reset: frozenset[str] = frozenset()) -> None:
    """The line of :func:`ppo_env_share`'s figures (and its reset path, on the v1 nonlinear id)."""
    print(
        f"PPO default config ({p['num_envs']} envs, residual {p['residual']}, {p['steps']} steps): "
        f"{p['env_steps_per_s']:.0f} env-steps/s, env share {100 * p['env_share']:.1f} % "
        f"(+ base controller {100 * p['base_controller_share']:.1f} %) of {p['wall_s']:.1f} s; "
        f"with an env that cost nothing: {p['learner_cap_env_steps_per_s']:.0f} env-steps/s (learner's cap); "
        f"updates ({p['update_threads']} torch threads) {p['update_s']:.2f} s, rollouts without the env "
        f"{p['wall_s'] - p['update_s'] - p['env_s'] - p['base_controller_s']:.2f} s" + _reset_suffix(reset)
    )
