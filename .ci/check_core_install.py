"""The core install works on its own: run with the python of a venv that has `pip install .`
and no extras.

Checks that torch, stable-baselines3 and matplotlib are not importable, that every registered id
makes, resets and steps through ``gym.make``, that the installed version is
``trailer_env.__version__``, and that the physics subcommands run (:func:`check_cli`).
With ``--no-numba`` numba is hidden from the process first, so the env takes its pure-Python path.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import subprocess
import sys
from pathlib import Path

if "--no-numba" in sys.argv:
    sys.modules["numba"] = None  # type: ignore[assignment]  # import numba now raises ImportError

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import trailer_env  # noqa: E402

#: the physics subcommands, which need nothing beyond the core
PHYSICS_COMMANDS = (["--help"], ["analyze", "--preset", "thesis-mack", "--speeds", "10,25"], ["inertia"])


def check_cli() -> None:
    """The physics subcommands run from ``trailer_env.cli`` and through the ``trailer-env``
    console script (``agents.cli``), which needs no extra to build its parser; ``trailer-env
    train`` says that training needs the ``rl`` extra (exit status 2)."""
    script = str(Path(sys.executable).with_name("trailer-env"))
    for args in PHYSICS_COMMANDS:
        for cmd in ([sys.executable, "-m", "trailer_env.cli", *args], [script, *args]):
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            print(Path(cmd[0]).name, *cmd[1:], "ok")
    proc = subprocess.run([script, "train", "--total-timesteps", "10"], capture_output=True, text=True)
    assert proc.returncode == 2 and "needs the rl extra" in proc.stderr, proc.stderr
    print("trailer-env train without the rl extra: says what to install")


def main() -> int:
    for name in ("torch", "stable_baselines3", "matplotlib"):
        assert importlib.util.find_spec(name) is None, f"{name} is installed in the core venv"
    assert importlib.metadata.version("trailer-env") == trailer_env.__version__
    from trailer_env.physics._jitable import HAVE_NUMBA

    assert HAVE_NUMBA == ("--no-numba" not in sys.argv), HAVE_NUMBA
    for env_id in trailer_env.ENV_IDS:
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        env.action_space.seed(0)
        assert env.observation_space.contains(obs), env_id
        total = 0.0
        for _ in range(5):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert np.isfinite(obs).all() and np.isfinite(reward), env_id
            total += float(reward)
        env.close()
        print(f"{env_id}: reset and 5 steps, return {total:.3f} (numba: {HAVE_NUMBA})")
    if "--no-numba" not in sys.argv:
        check_cli()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
