"""The v2 oracle's stored results: :class:`~agents.controllers.rollout_oracle.RolloutOracle` on
the test (or validation) seeds, run once, stored, reused by ``trailer-env bench``.

    python -m agents.benchmark.oracle_v2 --episodes 1000 --jobs 2      # resumable

writes ``docs/benchmark/<env>/oracle_clairvoyant.json``: the behaviour key, the settings and
one row per episode (the v2 episode metrics of :mod:`agents.benchmark.metrics_v2` and the
planner's decisions).  The file is rewritten atomically after every episode, and a second run
skips the seeds it already holds, so an interrupted run loses at most the episodes in flight.

The key (:func:`behaviour_key`) hashes what the results depend on, not the source text: the
actions of every policy of the portfolio and the env's observations and rewards on a fixed
battery of short episodes, the portfolio's names, the decision interval and the planner's
success rule (its verdict on every termination, with and without a hazard).  Results whose
key differs are stale; ``bench`` says so and names this command.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.benchmark.evaluation import run_episode
from agents.benchmark.metrics_v2 import episode_metrics
from agents.benchmark.scenarios import test_seeds
from agents.controllers.rollout_oracle import DEFAULT_PORTFOLIO, PORTFOLIOS, RolloutOracle
from trailer_env._io import atomic_write, json_ready, json_text
from trailer_env.envs.v2.layout import TERMINATION_NAMES, is_success

__all__ = [
    "DEFAULT_PORTFOLIO",
    "PORTFOLIOS",
    "MODE",
    "PORTFOLIO_MODEL_DIR",
    "PORTFOLIO_MODEL_DIRS",
    "portfolio",
    "portfolio_member",
    "behaviour_key",
    "current_key",
    "stored_path",
    "load_rows",
    "run",
    "main",
]

MODE = "oracle_clairvoyant"
#: the battery of the key: (seed, steps) of short episodes driven by each policy
BATTERY = ((1_000_000, 60), (1_000_001, 60), (1_000_002, 60))
DOCS = Path(__file__).resolve().parents[2] / "docs" / "benchmark"
#: the learned members of the portfolio: the first v2 release's models (trained with MLP 64-64),
#: pinned here so that the stored bound does not move when the shipped baselines are retrained
#: (``docs/oracle.md``, "The portfolio")
PORTFOLIO_MODEL_DIR = Path(__file__).resolve().parents[1] / "models" / "oracle_v2"
#: per task version, the directory of the portfolio's learned members, pinned: v2's are the
#: first v2 release's models; v3's the v3 release on ``esc_lamp`` (the models shipped with it,
#: copied, so that retraining a shipped baseline leaves the stored bound as it is)
PORTFOLIO_MODEL_DIRS: dict[int, Path] = {
    2: PORTFOLIO_MODEL_DIR,
    3: PORTFOLIO_MODEL_DIR.with_name("oracle_v3"),
}


def portfolio_member(name: str, env_id: str) -> Any:
    """The policy ``name`` of the oracle's portfolio on ``env_id``: a learned member (``ppo``,
    ``ppo_seed2``, ...) of the id's version from :data:`PORTFOLIO_MODEL_DIRS` (a version without
    an entry: the shipped models), any other by its registered name."""
    from agents.controllers.ppo import SHIPPED_MODELS, load_shipped
    from agents.loading import load_controller
    from trailer_env.tasks import task_version

    version = task_version(env_id)
    if name in SHIPPED_MODELS.get(version, {}):
        return load_shipped(name, env_id, PORTFOLIO_MODEL_DIRS.get(version))
    return load_controller(name, env_id)


def portfolio(env_id: str) -> tuple[str, ...]:
    """The names of the oracle's portfolio on ``env_id``: ``rollout_oracle.PORTFOLIOS`` of its
    task version (v2's for a later version without an entry)."""
    from trailer_env.tasks import task_version

    version = task_version(env_id)
    if version < 2:
        raise ValueError(f"{env_id!r}: the rollout oracle plans on a v2 or later id")
    return PORTFOLIOS.get(version, PORTFOLIOS[2])


def build(env_id: str, every: int = 20) -> RolloutOracle:
    """The oracle with its task version's portfolio (:func:`portfolio`) on ``env_id``."""
    return RolloutOracle({n: portfolio_member(n, env_id) for n in portfolio(env_id)}, every=every)


def behaviour_key(oracle: RolloutOracle, env_id: str, env_kwargs: dict[str, Any] | None = None) -> str:
    """16 hex digits of the SHA-256 of what the stored results depend on (module docstring);
    ``env_kwargs``: the env's settings where they are not the registered task's (hashed too)."""
    # the planner's success rule, as the table of its verdicts
    rule = [[t, hazard, is_success(t, hazard)] for t in TERMINATION_NAMES for hazard in (False, True)]
    head: dict[str, Any] = {"portfolio": oracle.names, "every": oracle.every, "success": rule}
    if env_kwargs:
        head["settings"] = env_kwargs
    h = hashlib.sha256(json.dumps(head, sort_keys=bool(env_kwargs)).encode())
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        for name, policy in oracle.policies.items():
            for seed, steps in BATTERY:
                obs, _ = env.reset(seed=seed)
                for _ in range(steps):
                    a, _ = policy.predict(obs, deterministic=True)
                    a = np.clip(np.asarray(a, np.float32).reshape(env.action_space.shape), -1, 1)
                    h.update(name.encode() + a.tobytes() + np.asarray(obs, np.float32).tobytes())
                    obs, r, term, trunc, _ = env.step(a)
                    h.update(np.float64(r).tobytes())
                    if term or trunc:
                        break
    finally:
        env.close()
    return h.hexdigest()[:16]


def current_key(env_id: str, every: int = 20, settings: dict[str, Any] | None = None) -> str:
    """The key that results of the default oracle (:func:`build`) deciding every ``every`` steps
    on ``env_id`` with ``settings`` (a stored file's: JSON lists read as tuples) must hold to be
    current."""
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in (settings or {}).items()}
    return behaviour_key(build(env_id, int(every)), env_id, kw or None)


def stored_path(env_id: str, directory: str | Path | None = None) -> Path:
    """``docs/benchmark/<env name>/oracle_clairvoyant.json`` (or under ``directory``)."""
    return Path(directory or DOCS) / env_id.split("/")[-1] / f"{MODE}.json"


def regenerate_command(env_id: str, episodes: int, split: str = "test") -> str:
    """The command that writes (or extends) the stored results."""
    extra = "" if split == "test" else f" --split {split}"
    return f"python -m agents.benchmark.oracle_v2 --env {env_id} --episodes {episodes}{extra} --jobs 2"


def _read(path: Path) -> dict[str, Any] | None:
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not an oracle results file ({exc}); delete it and re-run") from None
    if not isinstance(data, dict) or "key" not in data or not isinstance(data.get("episodes"), list):
        raise ValueError(f"{path}: not an oracle results file (no key or episodes); delete it and re-run")
    return data


def load_rows(
    env_id: str, seeds: list[int], oracle: RolloutOracle | None = None, path: Path | None = None
) -> tuple[list[dict[str, Any]], str]:
    """The stored rows of ``seeds`` that are current (the ones the file holds, in seed order)
    and a note: ``""`` when every seed is there, else what is missing or stale and the command."""
    path = path or stored_path(env_id)
    data = _read(path)
    cmd = regenerate_command(env_id, len(seeds))
    if data is None:
        return [], f"no stored oracle results ({path}); run: {cmd}"
    key = behaviour_key(oracle or build(env_id, int(data.get("every", 20))), env_id)
    if data["key"] != key:
        return [], f"the stored oracle results {path} are stale (key {data['key']}, now {key}); run: {cmd}"
    by_seed = {int(r["seed"]): r for r in data["episodes"]}
    rows = [by_seed[s] for s in seeds if s in by_seed]
    missing = len(seeds) - len(rows)
    note = (
        ""
        if not missing
        else f"the stored oracle results cover {len(rows)} of {len(seeds)} seeds; run: {cmd}"
    )
    return rows, note


_WORKER: dict[str, Any] = {}


def _episode(env_id: str, seed: int) -> dict[str, Any]:
    oracle = _WORKER["oracle"]
    if "env" not in _WORKER:  # one env per process, made at its first episode
        _WORKER["env"] = gym.make(env_id, **_WORKER.get("settings", {}))
    env = _WORKER["env"]
    rec = run_episode(env, oracle, seed)
    row = {"controller": MODE, "seed": int(seed), **episode_metrics(rec)}
    row["decisions"] = [[int(t), n] for t, n, _, _ in oracle.decisions]
    return row


def _init(env_id: str, every: int) -> None:
    import torch

    torch.set_num_threads(1)  # one core per worker: the jobs are the parallelism
    _WORKER["oracle"] = build(env_id, every)


def run(
    env_id: str,
    seeds: list[int],
    path: Path,
    every: int = 20,
    jobs: int = 1,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the oracle on the ``seeds`` the file at ``path`` does not hold yet; rewrite the file
    after every episode.  A file of another key is an error (delete it to start over).
    ``env_kwargs``: env settings other than the registered task's (settings that keep the
    observation, so that the portfolio's policies apply; recorded in the file and its key)."""
    settings = dict(env_kwargs or {})
    oracle = build(env_id, every)
    key = behaviour_key(oracle, env_id, settings)
    data = _read(path) or {"key": key, "env_id": env_id, "mode": MODE, "every": every,
                           "portfolio": list(oracle.names), "episodes": []}  # fmt: skip
    if settings:
        data.setdefault("settings", settings)
    _WORKER.pop("env", None)
    _WORKER["settings"] = settings
    if data["key"] != key:
        raise ValueError(
            f"{path} holds results of another oracle (key {data['key']}, now {key}); delete it to start over"
        )
    done = {int(r["seed"]) for r in data["episodes"]}
    todo = [s for s in seeds if s not in done]
    print(f"[oracle_v2] {len(done)} stored, {len(todo)} to run -> {path}", file=sys.stderr)

    def store(row: dict[str, Any]) -> None:
        data["episodes"].append(row)
        data["episodes"].sort(key=lambda r: int(r["seed"]))
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, json_text(json_ready(data)))
        n = len(data["episodes"])
        print(f"[oracle_v2] {n}: seed {row['seed']} {row['scenario']} {row['termination']} "
              f"{row['return']:.1f}", file=sys.stderr, flush=True)  # fmt: skip

    if jobs <= 1:
        _WORKER["oracle"] = oracle
        for s in todo:
            store(_episode(env_id, s))
    else:
        ctx = mp.get_context("fork")
        with ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_init, initargs=(env_id, every)) as pool:
            for fut in as_completed([pool.submit(_episode, env_id, s) for s in todo]):
                store(fut.result())
    return data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m agents.benchmark.oracle_v2", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--env", default="trailer_env/TractorTrailerNonlinear-v2")
    ap.add_argument("--episodes", type=int, default=1000, help="the first N seeds of the split")
    ap.add_argument("--split", choices=("test", "validation"), default="test")
    ap.add_argument("--every", type=int, default=20, help="steps between decisions")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="results file (default: the stored one)")
    ap.add_argument(
        "--env-kwargs", default=None, metavar="JSON",
        help="env settings that keep the observation, e.g. '{\"trailer_offset\": \"lane\"}' (needs --out: "
        "the stored results are the registered task's)",
    )  # fmt: skip
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.every < 1 or args.jobs < 1:
        ap.error("--episodes, --every and --jobs must be >= 1")
    import trailer_env

    if not trailer_env.tasks.drives_yawroll(args.env):
        ap.error(f"--env {args.env}: the rollout oracle's stored results are for the v2 and later ids")
    if args.env_kwargs is not None and args.out is None:
        ap.error("--env-kwargs needs --out (the stored results are the registered task's)")
    from agents._cli_args import env_settings_or_exit

    settings = env_settings_or_exit(ap, args.env_kwargs, args.env)
    if settings:
        mended, task = gym.make(args.env, **settings), gym.make(args.env)
        same = mended.observation_space == task.observation_space
        mended.close()
        task.close()
        if not same:
            ap.error(f"--env-kwargs {settings}: the portfolio's policies need the task's observation")
    path = args.out or stored_path(args.env)
    if args.split != "test" and args.out is None:
        path = path.with_name(f"{MODE}_{args.split}.json")
    run(args.env, test_seeds(args.env, args.episodes, args.split), path, args.every, args.jobs, settings)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
