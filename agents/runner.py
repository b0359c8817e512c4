"""The benchmark runner: episodes of every controller on the test seeds and scenarios, and the files.

:func:`run_benchmark` runs every controller on the same seeds and scenarios
(:mod:`agents.scenarios`) with single envs, records every step, measures each episode with
:func:`agents.metrics.episode_metrics` and writes ``episodes.csv``, ``aggregate.json``,
``aggregate.md``, ``suite.json`` and plots (:mod:`agents.report`; when ``lqr`` is among the
controllers, every other one also gets ``vs_lqr``: the paired comparison of returns on the
same seeds, :func:`agents.metrics.paired_comparison`) (every file through a temporary file
and ``os.replace``).  Deterministic: the same arguments give the same numbers.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import trailer_env
from agents.evaluation import run_episode, unwrapped
from agents.metrics import aggregate, episode_metrics, paired_comparison
from agents.report import PLOT_FILES, episodes_csv, markdown, write_plots
from agents.scenarios import (
    PAIRED_REFERENCE,
    SCENARIOS,
    TEST_SEED_BASE,
    check_scenario,
    scenario_names,
    test_seeds,
)
from trailer_env._io import atomic_write as _atomic_write


def measure(env: gym.Env, record: dict[str, Any]) -> dict[str, Any]:
    """:func:`agents.metrics.episode_metrics` of a recorded episode of ``env``."""
    u = unwrapped(env)
    return episode_metrics(
        record["obs"],
        record["actions"],
        record["rewards"],
        record["infos"],
        u.obs_index,
        u.config.dt,
        u.core.full.d,
    )


def _clean(x: Any) -> Any:
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def atomic_write(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`trailer_env._io.atomic_write`)."""
    _atomic_write(path, data)


def dumps(obj: Any) -> str:
    """The canonical JSON text of the benchmark files (strict JSON: NaN -> null)."""
    return json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n"


def run_benchmark(
    env_id: str,
    controllers: dict[str, Any],
    episodes: int,
    scenarios: list[str] | None,
    out_dir: str | Path,
    progress: bool = True,
    plots: bool = True,
) -> dict[str, Any]:
    """Run every controller on the test seeds and scenarios; write the files; return the aggregate.

    :param controllers: ``{name: predict object}`` (e.g. from :func:`load_controller`)
    :param episodes: number of random test episodes (seeds :func:`test_seeds`)
    :param scenarios: scenario names (``None``: every scenario that applies to ``env_id``)
    :returns: ``{controller: {..., "scenarios": {name: metrics}}}`` (also ``aggregate.json``)
    """
    if env_id not in trailer_env.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {list(trailer_env.ENV_IDS)}")
    if not controllers:
        raise ValueError("no controllers given")
    seeds = test_seeds(env_id, episodes)
    names = scenario_names(env_id) if scenarios is None else list(scenarios)
    for n in names:
        check_scenario(n, env_id)
    if episodes == 0 and not names:
        raise ValueError("nothing to run: --episodes 0 and no scenarios (give episodes >= 1 or scenarios)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    env = gym.make(env_id)
    cfg = unwrapped(env).config
    scen_opts = {n: SCENARIOS[n].options(cfg) for n in names}
    rows: list[dict[str, Any]] = []
    result: dict[str, Any] = {}
    bar = tqdm(
        total=len(controllers) * (len(seeds) + len(names)),
        file=sys.stderr,
        disable=not progress,
        desc=env_id.split("/")[-1],
        unit="ep",
    )
    try:
        for cname, ctrl in controllers.items():
            test_rows = []
            for s in seeds:
                m = measure(env, run_episode(env, ctrl, s))
                test_rows.append(m)
                rows.append({"controller": cname, "kind": "test", "scenario": "", "seed": s, **m})
                bar.update(1)
            entry: dict[str, Any] = {
                "env_id": env_id,
                "test_seeds": {"first": seeds[0] if seeds else None, "count": len(seeds)},
            }
            entry.update(aggregate(test_rows))
            entry["scenarios"] = {}
            for n in names:
                sc = SCENARIOS[n]
                m = measure(env, run_episode(env, ctrl, sc.seed, scen_opts[n]))
                rows.append({"controller": cname, "kind": "scenario", "scenario": n, "seed": sc.seed, **m})
                entry["scenarios"][n] = m
                bar.update(1)
            result[cname] = entry
    finally:
        bar.close()
        env.close()
    ref = PAIRED_REFERENCE if PAIRED_REFERENCE in result else None
    if ref is not None:
        ret = {c: [r["return"] for r in rows if r["controller"] == c and r["kind"] == "test"] for c in result}
        for cname in result:
            if cname != ref:
                result[cname]["vs_" + ref] = paired_comparison(ret[cname], ret[ref])
    result = _clean(result)
    suite = {
        "env_id": env_id,
        "test_seeds": seeds,
        "test_seed_base": TEST_SEED_BASE[env_id],
        "controllers": list(controllers),
        "scenarios": {
            n: {
                "seed": SCENARIOS[n].seed,
                "description": SCENARIOS[n].description,
                "source": SCENARIOS[n].source,
                "options": {
                    k: (
                        v
                        if k != "road"
                        else f"{len(v)} curvature samples every "
                        f"{cfg.road_ds:g} m, max |kappa| {np.abs(v).max():.5f} 1/m"
                    )
                    for k, v in scen_opts[n].items()
                },
            }
            for n in names
        },
    }
    atomic_write(out / "aggregate.json", dumps(result))
    atomic_write(out / "suite.json", dumps(suite))
    atomic_write(out / "episodes.csv", episodes_csv(rows))
    atomic_write(out / "aggregate.md", markdown(result, env_id))
    if plots:
        write_plots(result, rows, out)
    else:  # no stale plots of an earlier run beside the new results
        for name in PLOT_FILES:
            (out / name).unlink(missing_ok=True)
    return result
