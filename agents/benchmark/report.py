"""The benchmark's reports: ``episodes.csv`` rows, the Markdown tables of ``aggregate.md``, plots."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.benchmark.metrics import NUMERIC_METRICS
from agents.benchmark.scenarios import PAIRED_REFERENCE, SPLIT_SEED_BASE
from trailer_env._io import atomic_write

CSV_COLUMNS = (
    "controller",
    "kind",
    "scenario",
    "seed",
    "return",
    "length",
    "termination",
    "success",
    "safe",
    "jackknife",
    "jackknife_class",
    "lane_departure",
) + tuple(k for k in NUMERIC_METRICS if k != "length")


def episodes_csv(rows: list[dict[str, Any]], stratum: bool = False) -> str:
    """The text of ``episodes.csv``: one row per episode, :data:`CSV_COLUMNS` (and, with
    ``stratum``, a last ``stratum`` column: the v1 ids' test episodes)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = CSV_COLUMNS + (("stratum",) if stratum else ())
    w.writerow(cols)
    for r in rows:
        w.writerow(
            [
                (
                    ""
                    if r.get(c) is None or (isinstance(r.get(c), float) and not math.isfinite(r[c]))
                    else (f"{r[c]:.6g}" if isinstance(r[c], float) else r[c])
                )
                for c in cols
            ]
        )
    return buf.getvalue()


def read_episodes(path: str | Path) -> dict[str, dict[int, dict[str, str]]]:
    """A stored ``episodes.csv`` as ``{controller: {seed: row}}`` (each row the file's strings)."""
    out: dict[str, dict[int, dict[str, str]]] = {}
    with Path(path).open(newline="") as f:
        for r in csv.DictReader(f):
            out.setdefault(r["controller"], {})[int(r["seed"])] = r
    return out


#: aggregate keys that are fractions of episodes, shown in % (not every ``*_rate``: ``steer_rate``
#: is a mean steer rate in 1/s)
PERCENT_KEYS = frozenset({"success_rate", "jackknife_rate", "lane_departure_rate", "spin_out_rate"})


def _ci(entry: dict[str, Any], key: str, nd: int = 2) -> str:
    """``mean [low, high]`` of an aggregate entry; fractions of :data:`PERCENT_KEYS` in %."""
    ci = entry.get(key + "_ci95")
    m = entry.get(key + "_mean" if key == "return" else key)
    if m is None:
        return "n/a"
    scale = 1.0
    if key in PERCENT_KEYS:
        scale, nd = 100.0, 0
    s = f"{m * scale:.{nd}f}"
    if ci and ci[0] is not None:
        s += f" [{ci[0] * scale:.{nd}f}, {ci[1] * scale:.{nd}f}]"
    return s


def _signed(x: float | None, nd: int, scale: float = 1.0, sign: str = "+") -> str:
    """``x * scale`` with ``nd`` decimals (and a sign), "n/a" for None or NaN (no episodes)."""
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x * scale:{sign}.{nd}f}"


def _pval(p: float | None) -> str:
    if p is None or not math.isfinite(p):
        return "n/a"
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def _suite_lines(result: dict[str, Any], env_id: str) -> list[str]:
    """The test-suite table, the jackknife classes and the paired comparison of :func:`markdown`."""
    any_entry = next(iter(result.values()))
    first = any_entry["test_seeds"]["first"]
    val = SPLIT_SEED_BASE["validation"]
    kind = "validation" if first is not None and val <= first < SPLIT_SEED_BASE["test"] else "test"
    lines = [
        f"## {env_id}: {any_entry['episodes']} held-out {kind} episodes "
        f"(seeds {any_entry['test_seeds']['first']} + k)",
        "",
        "Mean [95% bootstrap CI]; rates in %.",
        "",
        "| controller | return | return IQM | success % | jackknife % | lane departure % | "
        "RMS offset [m] | peak articulation [deg] | peak artic. rate [deg/s] | "
        "offtracking [m] | steer rate [1/s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in result.items():
        lines.append(
            f"| {name} | {_ci(e, 'return', 1)} | {_ci(e, 'return_iqm', 1)} | "
            f"{_ci(e, 'success_rate')} | {_ci(e, 'jackknife_rate')} | {_ci(e, 'lane_departure_rate')} | "
            f"{_ci(e, 'rms_lateral_offset', 3)} | {_ci(e, 'peak_articulation_deg', 2)} | "
            f"{_ci(e, 'peak_articulation_rate_deg_s', 2)} | {_ci(e, 'offtracking', 3)} | "
            f"{_ci(e, 'steer_rate', 3)} |"
        )
    classes = {n: e.get("jackknife_classes", {}) for n, e in result.items()}
    if any(classes.values()):
        lines += [
            "",
            "Jackknife classes: "
            + "; ".join(
                f"{n}: " + (", ".join(f"{k} {v}" for k, v in c.items()) or "none") for n, c in classes.items()
            ),
        ]
    key = "vs_" + PAIRED_REFERENCE
    paired = {n: e[key] for n, e in result.items() if key in e}
    if paired:
        lines += [
            "",
            f"### Paired against `{PAIRED_REFERENCE}` (same test seeds)",
            "",
            f"Return difference per episode (controller - {PAIRED_REFERENCE}): mean [95% "
            "paired bootstrap CI], median, episodes better / equal / worse, and the two-sided "
            "sign-test p-value of better against worse.",
            "",
            "| controller | mean difference | median difference | better / equal / worse | "
            "win rate % | sign test p |",
            "|---|---|---|---|---|---|",
        ]
        for name, c in paired.items():
            ci = ", ".join(_signed(x, 1) for x in c["mean_diff_ci95"])
            lines.append(
                f"| {name} | {_signed(c['mean_diff'], 1)} [{ci}] | "
                f"{_signed(c['median_diff'], 2)} | {c['wins']} / {c['ties']} / {c['losses']} | "
                f"{_signed(c['win_rate'], 0, 100.0, '')} | {_pval(c['sign_test_p'])} |"
            )
    return lines


def markdown(result: dict[str, Any], env_id: str) -> str:
    """The Markdown tables of ``aggregate.md`` (test suite, then scenarios)."""
    any_entry = next(iter(result.values()))
    if not any_entry["episodes"]:
        lines = [f"## {env_id}: no held-out test episodes (scenarios only)"]
    else:
        lines = _suite_lines(result, env_id)
    scen = list(any_entry.get("scenarios", {}))
    if scen:
        lines += [
            "",
            "### Scenarios (one scripted episode each)",
            "",
            "| scenario | controller | termination | steps | return | peak offset [m] | "
            "peak articulation [deg] | rearward amplification | offtracking [m] | steer rate [1/s] |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for sn in scen:
            for name, e in result.items():
                m = e["scenarios"][sn]
                ra = m["rearward_amplification"]
                lines.append(
                    f"| {sn} | {name} | {m['termination']}"
                    + (f" ({m['jackknife_class']})" if m["jackknife"] else "")
                    + f" | {m['length']} | {m['return']:.1f} | {m['peak_lateral_offset']:.3f} | "
                    f"{m['peak_articulation_deg']:.2f} | {'n/a' if ra is None else f'{ra:.3f}'} | "
                    f"{m['offtracking']:.3f} | {m['steer_rate']:.3f} |"
                )
    if any("strata" in e for e in result.values()):  # the v1 ids
        from agents.benchmark.bench_v1 import strata_lines

        lines += strata_lines(result)
    return "\n".join(lines) + "\n"


def _save_fig(fig: Any, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    atomic_write(path, buf.getvalue())


PLOT_FILES = ("bars.png", "returns_box.png")  #: the files :func:`write_plots` writes


def write_plots(result: dict[str, Any], rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """``bars.png`` (rates and means with 95% CIs) and ``returns_box.png`` (return per test episode)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(result)
    panels = [
        ("success_rate", "success rate"),
        ("jackknife_rate", "jackknife rate"),
        ("lane_departure_rate", "lane-departure rate"),
        ("rms_lateral_offset", "RMS offset [m]"),
        ("peak_articulation_deg", "peak articulation [deg]"),
        ("offtracking", "offtracking [m]"),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(11, 6))
    for ax, (key, label) in zip(axes.flat, panels, strict=True):
        m = np.array([np.nan if result[n][key] is None else result[n][key] for n in names], float)
        ci = np.array(
            [
                [np.nan, np.nan]
                if not result[n][key + "_ci95"] or result[n][key + "_ci95"][0] is None
                else result[n][key + "_ci95"]
                for n in names
            ],
            float,
        )
        err = np.abs(np.stack([m - ci[:, 0], ci[:, 1] - m]))
        ax.bar(names, m, yerr=np.nan_to_num(err), capsize=4, color=[f"C{k}" for k in range(len(names))])
        ax.set_title(label, fontsize=10)
    env_id = next(iter(result.values()))["env_id"]
    fig.suptitle(f"{env_id}: mean and 95% bootstrap CI over the test seeds")
    fig.tight_layout()
    paths = [out / PLOT_FILES[0]]
    _save_fig(fig, paths[0])
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    data = [[r["return"] for r in rows if r["controller"] == n and r["kind"] == "test"] for n in names]
    if all(len(d) for d in data):
        ax.boxplot(data, tick_labels=names, showmeans=True)
    ax.set_ylabel("episode return")
    ax.set_title(f"{env_id}: returns on the test seeds", fontsize=10)
    fig.tight_layout()
    paths.append(out / PLOT_FILES[1])
    _save_fig(fig, paths[1])
    plt.close(fig)
    return paths
