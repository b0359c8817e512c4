"""PPO-Lagrangian on ``info["cost"]``: a learned multiplier prices the safety cost in the reward.

The constrained problem is the one of Safety-Gymnasium and OmniSafe (Ray, Achiam and Amodei
2019, "Benchmarking Safe Exploration in Deep Reinforcement Learning"):

    maximise  J_r(pi)  subject to  J_c(pi) <= d,

with ``J_c`` the expected sum of ``info["cost"]`` over an episode and ``d`` the cost limit
(``train.py --cost-limit``).  Its Lagrangian ``J_r - lambda (J_c - d)`` is maximised over the
policy and minimised over ``lambda >= 0``: PPO ascends it with the reward
``r - lambda c`` (:class:`LagrangianVecEnv`, below ``VecNormalize``), and after every rollout the
multiplier takes a projected gradient step on the measured episode cost
(:meth:`LagrangianVecEnv.update`, :class:`LagrangeUpdate`):

    lambda <- max(0, lambda + lr * (J_c - d) / max(d, 1)).

The step is scaled by the limit so that one ``--lagrange-lr`` serves limits from 1 to 100
(a relative constraint violation).  ``J_c`` is the mean cost of the episodes that ended in
the rollout (no update while none has).  The episode statistics (``info["episode"]``) stay
the env's own return; the cost of each finished episode is in ``info["episode_cost"]``.

Both written here rather than taken from OmniSafe or Safety-Gymnasium, which pin an older
Gymnasium; :func:`tests.agents.test_lagrangian` checks them on a problem whose answer is
known in closed form.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from trailer_env._io import atomic_write

__all__ = ["LagrangianVecEnv", "LagrangeUpdate", "load_history", "HISTORY_FILE"]

#: the multiplier's history in a run directory (one row per update; resumed from its last row)
HISTORY_FILE = "lagrange.json"


class LagrangianVecEnv(VecEnvWrapper):
    """SB3 vec-env wrapper: reward ``r - lambda * info["cost"]``, ``lambda`` by dual ascent.

    :param venv: a VecEnv whose step infos carry ``"cost"`` on every step (the trailer-env
        adapter does with ``info_keys=("cost",)``)
    :param cost_limit: ``d >= 0``, the allowed expected cost per episode
    :param lr: the multiplier's step size ``> 0`` (relative to ``max(d, 1)``)
    :param multiplier: the starting ``lambda >= 0``
    """

    def __init__(self, venv: Any, cost_limit: float, lr: float = 0.05, multiplier: float = 0.0):
        super().__init__(venv)
        for name, x, ok, allowed in (
            ("cost_limit", cost_limit, lambda v: v >= 0.0, ">= 0"),
            ("lr", lr, lambda v: v > 0.0, "> 0"),
            ("multiplier", multiplier, lambda v: v >= 0.0, ">= 0"),
        ):
            if not (isinstance(x, int | float) and math.isfinite(x) and ok(x)):
                raise ValueError(f"{name}={x!r}: must be finite and {allowed}")
        self.cost_limit, self.lr, self.multiplier = float(cost_limit), float(lr), float(multiplier)
        self._ep_cost = np.zeros(self.num_envs)
        self._finished: list[float] = []

    def reset(self) -> Any:
        self._ep_cost[:] = 0.0
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        try:
            cost = np.array([float(d["cost"]) for d in infos], dtype=np.float64)
        except KeyError:
            raise KeyError(
                "LagrangianVecEnv needs info['cost'] on every step (the env's safety cost); "
                "the trailer-env SB3 adapter gives it with info_keys=('cost',)"
            ) from None
        self._ep_cost += cost
        for i in np.nonzero(dones)[0]:
            infos[i]["episode_cost"] = float(self._ep_cost[i])
            self._finished.append(float(self._ep_cost[i]))
            self._ep_cost[i] = 0.0
        shaped = np.asarray(rewards, dtype=np.float64) - self.multiplier * cost
        return obs, shaped.astype(np.float32), dones, infos

    def update(self) -> dict[str, float] | None:
        """One dual step on the episodes finished since the last; ``None`` when none has.

        :return: ``{"episodes", "episode_cost", "multiplier"}`` after the step
        """
        if not self._finished:
            return None
        jc = float(np.mean(self._finished))
        n = len(self._finished)
        self._finished = []
        step = self.lr * (jc - self.cost_limit) / max(self.cost_limit, 1.0)
        self.multiplier = max(0.0, self.multiplier + step)
        return {"episodes": float(n), "episode_cost": jc, "multiplier": self.multiplier}


class LagrangeUpdate(BaseCallback):
    """Calls :meth:`LagrangianVecEnv.update` at the end of every rollout (before PPO's update
    uses it: the multiplier acts on the next rollout's rewards), logs ``lagrange/*`` to the
    run's logger (TensorBoard) and appends a row to ``history_path`` (atomic rewrite).

    :param upto: a resumed run's step count: the history's rows up to it are kept and the
        multiplier restarts from the last of them (rows after the checkpoint are dropped)
    """

    def __init__(self, wrapper: LagrangianVecEnv, history_path: Path | None = None, upto: int | None = None):
        super().__init__()
        self.wrapper, self.history_path = wrapper, history_path
        rows = load_history(history_path)
        if upto is not None:
            rows = [r for r in rows if r.get("num_timesteps", 0.0) <= upto]
        self.history: list[dict[str, float]] = rows
        if rows:
            wrapper.multiplier = float(rows[-1]["multiplier"])

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        stats = self.wrapper.update()
        if stats is None:
            return
        for key, value in stats.items():
            self.logger.record(f"lagrange/{key}", value)
        self.history.append({"num_timesteps": float(self.num_timesteps), **stats})
        if self.history_path is not None:
            atomic_write(self.history_path, json.dumps(self.history, indent=1))


def load_history(path: Path | None) -> list[dict[str, float]]:
    """The rows of a run's ``lagrange.json`` (empty if there is none); ``ValueError`` if it is
    not a list of rows."""
    if path is None or not Path(path).exists():
        return []
    try:
        rows = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a multiplier history ({exc})") from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and "multiplier" in r for r in rows):
        raise ValueError(f"{path}: not a multiplier history (expected a list of rows with 'multiplier')")
    return rows
