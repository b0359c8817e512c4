"""Golden values: the behaviour lock of the registered v0 ids.

Stored digests (``tests/envs/golden/v0.<cpu level>.json``, one per floating-point platform,
see :mod:`golden_store`) of whole episodes of test seeds
20_000_000..20_000_004 on both v0 ids, under the LQR and under a fixed random action sequence,
through the single env and the native vector env, and of the ``aggregate.json`` of a small
``trailer-env bench`` run.  Every refactor and speed-up must leave them green: v0 is published
and its numbers must not move (Gymnasium's versioning: a change of dynamics, reward or spaces
is a new id).

Each digest is the SHA-256 of a canonical JSON text of the recorded values (floats by their
shortest round-trip repr, so bit-exact).  Observations, rewards and flags are digested apart
from the infos, so that a change of info conventions shows as exactly that.

Record this platform (only in a commit that says why)::

    python tests/envs/test_golden.py --write

The AVX-512 record (``v0.x86_64-v4.json``) is the original one, from before records were kept
per platform (an AVX2 machine cannot reproduce its linear-model bits: the matrix exponential's
OpenBLAS kernels differ); ``v0.x86_64-v3.json`` was recorded from the same code on an AVX2
machine, and agrees with it on the nonlinear id bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from golden_store import check_episode, check_run, close, expected, records, write

import trailer_env  # noqa: F401  (registers the ids)

V0_IDS = ("trailer_env/TractorTrailer-v0", "trailer_env/TractorTrailerNonlinear-v0")
SEEDS = tuple(20_000_000 + k for k in range(5))
RANDOM_ACTION_SEED = 12345
VECTOR_STEPS = 320  #: past the 300-step time limit, so autoresets are covered
BENCH_ARGS = ("--controllers", "zero,pd,lqr", "--episodes", "3", "--no-plots", "--no-progress")


def _canon(x: Any) -> Any:
    """JSON-ready, exact: floats as repr strings, arrays as dtype + nested lists."""
    if isinstance(x, dict):
        return {str(k): _canon(v) for k, v in sorted(x.items(), key=lambda kv: str(kv[0]))}
    if isinstance(x, (list, tuple)):
        return [_canon(v) for v in x]
    if isinstance(x, np.ndarray):
        return {"dtype": str(x.dtype), "shape": list(x.shape), "v": _canon(x.tolist())}
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return repr(float(x))
    return x


def digest(x: Any) -> str:
    """SHA-256 of the canonical JSON of ``x``."""
    text = json.dumps(_canon(x), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def random_actions(n: int, shape: tuple[int, ...]) -> np.ndarray:
    """The fixed random action sequence (float32 in [-1, 1])."""
    return np.random.default_rng(RANDOM_ACTION_SEED).uniform(-1, 1, (n, *shape)).astype(np.float32)


def _controller(env_id: str, policy: str) -> Any:
    """The controller of ``policy`` (``lqr``, ``esc``), or ``None`` for the random actions."""
    if policy == "random":
        return None
    cfg = gym.make(env_id).unwrapped.config
    if policy == "lqr":
        from agents.controllers.lqr import LQRController

        return LQRController(cfg)
    from agents.controllers.esc import ESCController

    return ESCController(cfg)


def single_episode(env_id: str, policy: str, seed: int) -> dict[str, Any]:
    """Digests of one single-env episode (``policy``: ``lqr``, ``esc`` or ``random``)."""
    env = gym.make(env_id)
    ctrl = _controller(env_id, policy)
    acts = random_actions(300, env.action_space.shape)
    obs, info = env.reset(seed=seed)
    obs_log, Rw, F, info_log = [obs], [], [], [info]
    for t in range(300):
        a = ctrl.predict(obs, deterministic=True)[0] if ctrl is not None else acts[t]
        obs, r, term, trunc, info = env.step(a)
        obs_log.append(obs)
        Rw.append(r)
        F.append((term, trunc))
        info_log.append(info)
        if term or trunc:
            break
    env.close()
    return {
        "length": len(Rw),
        "return": repr(math.fsum(Rw)),
        "end": info_log[-1].get("termination"),
        "obs": digest(np.array(obs_log)),
        "rewards": digest(Rw),
        "flags": digest(F),
        "infos": digest(info_log),
    }


def vector_run(env_id: str, policy: str) -> dict[str, Any]:
    """Digests of ``VECTOR_STEPS`` steps of the native vector env over the five seeds."""
    n = len(SEEDS)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    ctrl = _controller(env_id, policy)
    acts = random_actions(VECTOR_STEPS, venv.action_space.shape)
    obs, info = venv.reset(seed=SEEDS[0])
    obs_log, Rw, F, info_log = [obs], [], [], [info]
    for t in range(VECTOR_STEPS):
        a = ctrl.predict(obs, deterministic=True)[0] if ctrl is not None else acts[t]
        obs, r, term, trunc, info = venv.step(a)
        obs_log.append(obs)
        Rw.append(r)
        F.append((term, trunc))
        info_log.append(info)
    venv.close()
    return {
        "return": repr(float(np.sum(Rw))),
        "obs": digest(np.array(obs_log)),
        "rewards": digest(Rw),
        "flags": digest(F),
        "infos": digest(info_log),
    }


def bench_aggregate(env_id: str) -> dict[str, Any]:
    """Digest of ``aggregate.json`` of ``trailer-env bench`` (3 test seeds, every scenario), and
    each controller's mean return."""
    exe = Path(sys.executable).with_name("trailer-env")
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [str(exe), "bench", "--env", env_id, *BENCH_ARGS, "--out", tmp],
            check=True,
            capture_output=True,
            text=True,
        )
        agg = json.loads(Path(tmp, "aggregate.json").read_text())
    returns = {
        k: repr(v["return_mean"]) for k, v in agg.items() if isinstance(v, dict) and "return_mean" in v
    }
    return {"digest": digest(agg), "returns": returns}


def compute() -> dict[str, Any]:
    """Every golden value (about a minute on one core)."""
    out: dict[str, Any] = {}
    for env_id in V0_IDS:
        e: dict[str, Any] = {}
        for policy in ("lqr", "random"):
            e[f"single/{policy}"] = {str(s): single_episode(env_id, policy, s) for s in SEEDS}
            e[f"vector/{policy}"] = vector_run(env_id, policy)
        e["bench"] = bench_aggregate(env_id)
        out[env_id] = e
    return out


@pytest.mark.parametrize("env_id", V0_IDS)
@pytest.mark.parametrize("policy", ["lqr", "random"])
def test_single_env_episodes_match_golden(env_id, policy):
    values, exact = expected("v0")
    want = values[env_id][f"single/{policy}"]
    for s in SEEDS:
        check_episode(single_episode(env_id, policy, s), want[str(s)], exact, f"{env_id} {policy} seed {s}")


@pytest.mark.parametrize("env_id", V0_IDS)
@pytest.mark.parametrize("policy", ["lqr", "random"])
def test_vector_env_matches_golden(env_id, policy):
    values, exact = expected("v0")
    got, want = vector_run(env_id, policy), values[env_id][f"vector/{policy}"]
    check_run(got, want, exact)


@pytest.mark.parametrize("env_id", V0_IDS)
def test_bench_aggregate_matches_golden(env_id):
    values, exact = expected("v0")
    got, want = bench_aggregate(env_id), values[env_id]["bench"]
    if exact:  # the original record holds the digest alone
        assert got["digest"] == (want if isinstance(want, str) else want["digest"])
    else:
        assert got["returns"].keys() == want["returns"].keys()
        for name, r in want["returns"].items():
            assert close(got["returns"][name], r), (name, got["returns"][name], r)


@pytest.mark.parametrize("env_id", V0_IDS)
def test_every_recorded_platform_agrees_within_the_tolerance(env_id):
    """The records of other CPUs (the AVX-512 original among them) against this run: the same
    lengths and ends, returns within ``RTOL`` (what a user on another machine gets)."""
    recs = records("v0")
    assert len(recs) >= 2
    for policy in ("lqr", "random"):
        got = {s: single_episode(env_id, policy, s) for s in SEEDS}
        for key, values in recs.items():
            for s in SEEDS:
                check_episode(
                    got[s], values[env_id][f"single/{policy}"][str(s)], False, f"{key} {policy} {s}"
                )


def test_an_unrecorded_platform_is_held_to_the_reference_record(monkeypatch):
    import golden_store

    monkeypatch.setattr(golden_store, "PLATFORM", "riscv64 numpy 9.9")
    values, exact = golden_store.expected("v0")
    ref = [v for k, v in records("v0").items() if k.startswith(golden_store.REFERENCE + " ")]
    assert not exact and ref == [values]


def test_digest_sees_the_last_bit():
    """The oracle can fail: one ulp in one observation changes the digest."""
    x = np.linspace(0, 1, 7)
    y = x.copy()
    y[3] = np.nextafter(y[3], 2.0)
    assert digest(x) != digest(y) and digest(x) == digest(x.copy())


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python tests/envs/test_golden.py --write")
    print(f"wrote {write('v0', compute())}")


def test_exact_check_compares_the_recorded_digests():
    """A platform's record may leave a digest out (its note says why): the others are still
    compared bit for bit, and a record without the observations is refused."""
    got = {"obs": "a", "return": "1.0", "infos": "x", "length": 3}
    check_episode(got, {"obs": "a", "return": "1.0", "length": 3}, True, "without infos")
    with pytest.raises(AssertionError):
        check_episode(got, {"obs": "b", "return": "1.0", "length": 3}, True, "other obs")
    with pytest.raises(AssertionError, match="without"):
        check_episode(got, {"return": "1.0"}, True, "no obs")
    check_run(got, {"obs": "a", "return": "1.0"}, True)
