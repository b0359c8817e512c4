"""Bad input to the agents' commands and loaders: each case is one clear line naming the value.

A table of cases (:data:`CASES`): a label, the ``trailer-env`` arguments (``train``,
``evaluate``, ``bench``, ``sweep``) or a loader call, the expected exit code (2: bad input) or
exception type, and a regex the error line must match, naming the bad value.  ``{name}`` in an
argument is the path of the tiny model ``name`` (``tests/agents/tiny_models.py``), ``{tmp}`` the
test's directory.  :func:`classify` sorts an outcome into clear / unclear / silent / crash;
every case must be clear, within seconds, and a ``train`` case must fail before training
(no run directory).
"""

from __future__ import annotations

import contextlib
import io
import re
import time
from pathlib import Path
from typing import Any

import pytest

import trailer_env
from agents import cli
from agents.loading import load_controller

V1 = trailer_env.ids(1, "linear")[0]  # the tiny models' id
V0 = trailer_env.ids(0, "linear")[0]
V2 = trailer_env.ids(2, "nonlinear")[0]
#: the smallest training run (the bad input must stop it before it starts)
TINY = ["--total-timesteps", "64", "--num-envs", "2", "--n-steps", "32", "--batch-size", "64",
        "--eval-episodes", "1", "--out-dir", "{tmp}/runs"]  # fmt: skip
EVAL = ["evaluate", "--env", V1, "--out", "{tmp}/ev"]
BENCH = ["bench", "--env", V1, "--episodes", "1", "--scenarios", "none", "--no-plots", "--no-progress",
         "--out", "{tmp}/bench"]  # fmt: skip
SWEEP = ["sweep", "--storage", "{tmp}/sweeps", "--quiet", *TINY[:-2]]

#: ``(label, argv or callable, exit code or exception type, regex of the error line)``
CASES: list[tuple[str, Any, Any, str]] = [
    # issue 32: a model trained under VecNormalize whose statistics are not beside it
    ("evaluate: model without its statistics", [*EVAL, "--controller", "{nostats}"], 2,
     r"nostats/ppo\.zip.*no VecNormalize statistics.*--vecnormalize none"),
    ("bench: model without its statistics", [*BENCH, "--controllers", "mine={nostats}"], 2,
     r"nostats/ppo\.zip.*no VecNormalize statistics"),
    # a setting the training's evaluation cannot honour fails before training
    ("train: esc base without brake channels",
     ["train", "--env-id", V1, "--env-kwargs", '{"actuation": "steer"}', "--residual", "esc", *TINY], 2,
     r"--residual 'esc'.*brake channels.*actuation"),
    ("train: esc base on a v0 id", ["train", "--env-id", V0, "--residual", "esc", *TINY], 2,
     r"--residual 'esc'.*brake channels.*TractorTrailer-v0"),
    # an unreachable Ray cluster
    ("sweep: unreachable address", [*SWEEP, "--address", "127.0.0.1:1"], 2,
     r"--address '127\.0\.0\.1:1'.*(nothing listens|cannot connect)"),
    ("sweep: no CPUs per trial", [*SWEEP, "--cpus-per-trial", "0"], 2, r"--cpus-per-trial 0(\.0)? .*> 0"),
    ("sweep: CPUs per trial not a number", [*SWEEP, "--cpus-per-trial", "many"], 2,
     r"--cpus-per-trial 'many'"),
    ("sweep: no local CPUs", [*SWEEP, "--num-cpus", "0"], 2, r"--num-cpus 0"),
    ("sweep: a seed twice", [*SWEEP, "--seeds", "1,1"], 2, r"seeds '1,1'"),
    ("sweep: grid value of the wrong type", [*SWEEP, "--grid", "learning_rate=abc"], 2,
     r"--grid 'learning_rate=abc'"),
    ("sweep: seeds in the grid", [*SWEEP, "--grid", "seed=1,2"], 2, r"--grid 'seed=1,2'.*--seeds"),
    # an algorithm this loader does not know
    ("evaluate: model of an unknown algorithm",
     [*EVAL, "--controller", "{unknown_algo}", "--vecnormalize", "none"], 2,
     r"unknown_algo\.zip.*my_lab\.algorithms\.policies.*PPO, A2C, SAC, TD3"),
    # esc where there are no brake channels: it would be the LQR under another label
    ("evaluate: esc on a v0 id", ["evaluate", "--env", V0, "--controller", "esc", "--out", "{tmp}/e"], 2,
     r"'esc'.*brake channels.*TractorTrailer-v0.*lqr"),
    ("bench: esc on a v0 id", ["bench", "--env", V0, "--controllers", "lqr,esc", "--episodes", "1",
                                "--out", "{tmp}/b"], 2, r"'esc'.*brake channels.*TractorTrailer-v0"),
    # evaluate's options
    ("evaluate: GIF path without .gif", [*EVAL, "--controller", "lqr", "--gif", "{tmp}/anim.txt"], 2,
     r"--gif '.*anim\.txt'.*\.gif"),
    ("evaluate: --gif-every without --gif", [*EVAL, "--controller", "lqr", "--gif-every", "3"], 2,
     r"--gif-every 3 .*--gif"),
    ("evaluate: --gif-every 0", [*EVAL, "--controller", "lqr", "--gif", "{tmp}/a.gif", "--gif-every", "0"],
     2, r"--gif-every 0"),
    ("evaluate: unknown env id", ["evaluate", "--env", "Nope-v9", "--controller", "lqr", "--out", "{tmp}/e"],
     2, r"unknown env id 'Nope-v9'"),
    ("evaluate: negative seed", [*EVAL, "--controller", "lqr", "--seed", "-1"], 2, r"seed '-1'"),
    ("evaluate: options not JSON", [*EVAL, "--controller", "lqr", "--options", "{speed: 3"], 2,
     r"--options '\{speed: 3'"),
    ("evaluate: unknown scenario", [*EVAL, "--controller", "lqr", "--scenario", "moon-landing"], 2,
     r"moon-landing"),
    ("evaluate: missing model path", [*EVAL, "--controller", "{tmp}/missing.zip"], 2,
     r"unknown controller '.*missing\.zip'"),
    ("evaluate: empty model file", [*EVAL, "--controller", "{empty}"], 2, r"empty\.zip.*(empty|not a zip)"),
    ("evaluate: corrupt model file", [*EVAL, "--controller", "{corrupt}"], 2, r"corrupt\.zip.*not a zip"),
    ("evaluate: truncated model zip", [*EVAL, "--controller", "{truncated}"], 2,
     r"truncated\.zip.*(not a zip|truncated|corrupt)"),
    ("evaluate: zip that is not an SB3 model", [*EVAL, "--controller", "{notsb3}"], 2,
     r"notsb3\.zip.*not a stable-baselines3 model"),
    ("evaluate: model of another id", ["evaluate", "--env", V0, "--controller", "{sac}", "--vecnormalize",
                                        "none", "--out", "{tmp}/e"], 2, r"sac\.zip.*incompatible with.*v0"),
    ("evaluate: missing statistics file",
     [*EVAL, "--controller", "{sac}", "--vecnormalize", "{tmp}/none.pkl"], 2,
     r"--vecnormalize: '.*none\.pkl' does not exist"),
    ("evaluate: corrupt statistics file", [*EVAL, "--controller", "{sac}", "--vecnormalize", "{bad_pkl}"],
     2, r"bad_vecnormalize\.pkl"),
    ("evaluate: --vecnormalize on a named controller", [*EVAL, "--controller", "lqr", "--vecnormalize",
                                                         "none"], 2, r"--vecnormalize .*lqr"),
    ("evaluate: oracle on a linear id", [*EVAL, "--controller", "oracle"], 2,
     r"'oracle' is for the nonlinear"),
    # bench
    ("bench: negative episodes", [*BENCH, "--episodes", "-1"], 2, r"episodes '-1'"),
    ("bench: unknown scenario", [*BENCH, "--scenarios", "moon-landing"], 2, r"moon-landing"),
    ("bench: unknown controller", [*BENCH, "--controllers", "lqr,nope"], 2, r"unknown controller 'nope'"),
    ("bench: scenarios on a v2 id", ["bench", "--env", V2, "--scenarios", "all", "--episodes", "1",
                                     "--out", "{tmp}/b"], 2, r"v2 and later ids have no scripted scenarios"),
    ("bench: unknown split", [*BENCH, "--split", "train"], 2, r"'train'"),
    # train.py flags
    ("train: no steps", ["train", *TINY, "--total-timesteps", "0"], 2, r"--total-timesteps 0"),
    ("train: learning rate nan", ["train", *TINY, "--learning-rate", "nan"], 2, r"--learning-rate nan"),
    ("train: bad layer list", ["train", *TINY, "--net-arch", "64,x"], 2, r"--net-arch '64,x'"),
    ("train: unknown env setting", ["train", *TINY, "--env-kwargs", '{"nope": 1}'], 2, r"'nope'"),
    ("train: env settings not an object", ["train", *TINY, "--env-kwargs", "[1, 2]"], 2,
     r"--env-kwargs must be a JSON object.*\[1, 2\]"),
    ("train: bad actuation", ["train", *TINY, "--env-kwargs", '{"actuation": "wings"}'], 2, r"wings"),
    ("train: unknown device", ["train", *TINY, "--device", "tpu"], 2, r"--device 'tpu'"),
    ("train: missing resume dir", ["train", *TINY, "--resume", "{tmp}/nowhere"], 2, r"--resume '.*nowhere'"),
    ("train: missing hyperparams file", ["train", *TINY, "--hyperparams-yaml", "{tmp}/h.yml"], 2, r"h\.yml"),
    ("train: no sub-envs", ["train", *TINY, "--num-envs", "0"], 2, r"--num-envs 0"),
    ("train: batch size not dividing", ["train", *TINY, "--batch-size", "48"], 2, r"--batch-size 48"),
    ("train: unknown residual base", ["train", *TINY, "--residual", "pd"], 2, r"--residual 'pd'"),
    # the loader itself (agents.loading.load_controller, behind evaluate and bench)
    ("load: empty zip", lambda p: load_controller(str(p["empty"]), V1), ValueError, r"empty\.zip"),
    ("load: truncated zip", lambda p: load_controller(str(p["truncated"]), V1), ValueError,
     r"truncated\.zip"),
    ("load: zip that is not an SB3 model", lambda p: load_controller(str(p["notsb3"]), V1), ValueError,
     r"notsb3\.zip.*not a stable-baselines3 model"),
    ("load: model without its statistics", lambda p: load_controller(str(p["nostats"]), V1), ValueError,
     r"no VecNormalize statistics.*vec_normalize\.pkl"),
    ("load: a directory without a model", lambda p: load_controller(str(p["empty"].parent / "sb3docs"), V1),
     ValueError, r"sb3docs has no model\.zip"),
]  # fmt: skip


def _expand(arg: str, paths: dict[str, Path], tmp: Path) -> str:
    for name, path in {**paths, "tmp": tmp}.items():
        arg = arg.replace("{" + name + "}", str(path))
    return arg


def outcome(case: tuple[str, Any, Any, str], paths: dict[str, Path], tmp: Path) -> tuple[Any, str, float]:
    """Run a case: ``(exit code, or the exception raised, its error text, seconds)``."""
    _, what, _, _ = case
    err = io.StringIO()
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            if callable(what):
                what(paths)
                result: Any = 0
            else:
                result = cli.main([_expand(a, paths, tmp) for a in what])
    except Exception as exc:  # a crash of a CLI case, or the expected exception of a call
        result = exc
        err.write(f"{type(exc).__name__}: {exc}")
    return result, err.getvalue(), time.perf_counter() - t0


def classify(case: tuple[str, Any, Any, str], result: Any, err: str) -> str:
    """``clear`` (the expected code or exception, one error line naming the value), ``unclear``
    (an error, but not that one), ``silent`` (accepted: exit 0) or ``crash`` (a traceback)."""
    _, what, expected, pattern = case
    if callable(what):
        if not isinstance(result, BaseException):
            return "silent"
        lines = [str(result)]
        ok = isinstance(result, expected)
    else:
        if isinstance(result, BaseException) or "Traceback" in err:
            return "crash"
        if result == 0:
            return "silent"
        lines = [ln for ln in err.splitlines() if "error:" in ln]
        ok = result == expected
    one = len(lines) == 1 and "\n" not in lines[0].strip()
    return "clear" if ok and one and re.search(pattern, lines[0]) else "unclear"


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_clear_line_naming_the_value(case, tiny_models, tmp_path):
    result, err, seconds = outcome(case, tiny_models, tmp_path)
    assert classify(case, result, err) == "clear", f"{result!r}: {err[-2000:]}"
    assert seconds < 20, f"{case[0]}: {seconds:.1f} s"
    assert not (tmp_path / "runs").exists(), "a train case must fail before training"
