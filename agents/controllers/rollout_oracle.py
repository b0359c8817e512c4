"""A clairvoyant rollout planner over a portfolio of policies: the v2 task's bounding oracle.

The rollout algorithm of dynamic programming (Bertsekas, *Rollout, Policy Iteration, and
Distributed Reinforcement Learning*, 2020, ch. 2; "rollout with multiple base heuristics"):
every ``every`` steps the planner copies the env (``copy.deepcopy`` of the bound env: the true
state, the episode's whole future draw and the sensors' generators, so a copy replays the
original step for step: ``tests/envs/test_copies.py``), drives each copy to the end of the
episode with one policy of the portfolio, and follows for the next ``every`` steps the policy
whose continuation ends best.  "Best" is lexicographic: first a success (the episode runs to
its time limit, or stops in lane where the driver brakes for a hazard:
:func:`trailer_env.envs.v2.layout.is_success`), then the return from now on.

Why it bounds.  The continuation of the policy chosen at one decision is again a candidate at
the next, and it replays exactly (the policies are deterministic and memoryless, the copies
exact), so the outcome the planner can still reach never gets worse from one decision to the
next; at the first decision it is at least the outcome of every policy of the portfolio driven
alone.  Per episode, the planner therefore succeeds whenever any policy of the portfolio does,
and when its success equals a policy's its return is at least that policy's: it bounds every
policy of its portfolio episode by episode, not only on average.  It does better than each
where switching helps (a probe's hard braking for the first seconds, then ``esc``, ...).
``clairvoyant``: the copies know the future the controllers do not (the hazard, the gusts,
the faults).

Cost: ``len(portfolio)`` rollouts of the episode's remaining steps per decision (the chosen
policy's continuation is reused, not re-run), single-env steps with each policy's ``predict``.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from trailer_env.envs.v2.layout import is_success

__all__ = ["RolloutOracle", "DEFAULT_PORTFOLIO", "PORTFOLIOS"]

#: the policies of the v2 oracle: ``esc``, the first v2 release's PPO policies (their models
#: pinned in ``agents/models/oracle_v2/``: :func:`agents.benchmark.oracle_v2.portfolio_member`),
#: the probes, and ``slowdown`` (``esc`` braking at full automatic deceleration: slowing the
#: truck now, which the planner follows for the first seconds of an episode whose lane or bend
#: ahead asks it)
DEFAULT_PORTFOLIO = ("esc", "ppo", "ppo_seed2", "ppo_seed3", "ppo_lagrangian", "ppo_linear",
                     "abs_only", "fullbrake", "nobrake", "zero", "slowdown")  # fmt: skip
#: the oracle's portfolio per task version: v2's is :data:`DEFAULT_PORTFOLIO`; v3's adds
#: ``esc_lamp`` (the classical rule that passes suite runs no member of v2's portfolio passes:
#: ``docs/oracle.md``), and its learned members are the v3 release's PPO policies on that rule,
#: pinned in ``agents/models/oracle_v3/``
PORTFOLIOS: dict[int, tuple[str, ...]] = {
    2: DEFAULT_PORTFOLIO,
    3: ("esc", "esc_lamp", *DEFAULT_PORTFOLIO[1:]),
}


class RolloutOracle:
    """``predict`` of the rollout planner (module docstring); needs :meth:`bind` after each reset.

    :param policies: ``{name: policy}`` with SB3's ``predict``, deterministic and memoryless (the
        same observation gives the same action whatever came before); the order breaks ties
    :param every: steps between decisions (>= 1)
    """

    def __init__(self, policies: dict[str, Any], every: int = 20):
        if not policies:
            raise ValueError("RolloutOracle needs at least one policy")
        if not (isinstance(every, int) and every >= 1):
            raise ValueError(f"every={every!r}: steps between decisions must be an integer >= 1")
        self.policies = dict(policies)
        self.names = tuple(self.policies)
        self.every = int(every)
        self._env: Any = None
        self._steps = 0
        self._choice = self.names[0]
        #: the decisions of the bound episode: ``(step, chosen policy, its success, its return to go)``
        self.decisions: list[tuple[int, str, bool, float]] = []
        #: the chosen continuation: its success and its rewards from the decision on
        self._kept: tuple[bool, np.ndarray] | None = None
        self._since = 0

    def bind(self, env: Any) -> None:
        """Plan on ``env`` (just reset) for its episode."""
        self._env = env
        self._steps = 0
        self._choice = self.names[0]
        self.decisions = []
        self._kept = None
        self._since = 0

    def _rollout(self, name: str, obs: np.ndarray) -> tuple[bool, np.ndarray]:
        """Drive a copy of the bound env to the episode's end with policy ``name``."""
        env = copy.deepcopy(self._env)
        policy = self.policies[name]
        shape = env.action_space.shape
        rewards, term = [], "none"
        while True:
            action, _ = policy.predict(obs, deterministic=True)
            action = np.clip(np.asarray(action, dtype=np.float32).reshape(shape), -1, 1)
            obs, reward, terminated, truncated, info = env.step(action)
            rewards.append(float(reward))
            if terminated or truncated:
                term = str(info.get("termination", "none"))
                break
        return is_success(term, info["episode_draw"]["hazard_kind"] != "none"), np.asarray(rewards)

    def _decide(self, obs: np.ndarray) -> None:
        best_name, best, best_score = None, None, None
        for name in self.names:
            if name == self._choice and self._kept is not None:
                # the last decision's continuation replays exactly: its remaining rewards
                outcome = (self._kept[0], self._kept[1][self._since :])
            else:
                outcome = self._rollout(name, obs)
            score = (outcome[0], float(np.sum(outcome[1])))
            if best_score is None or score > best_score:
                best_name, best, best_score = name, outcome, score
        assert best_name is not None and best is not None and best_score is not None
        self._choice = best_name
        self.decisions.append((self._steps, best_name, best_score[0], best_score[1]))
        self._kept, self._since = best, 0

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """SB3 protocol; one observation (the planner drives one bound env)."""
        if self._env is None:
            raise RuntimeError("RolloutOracle.predict before bind(env): bind it to the env after each reset")
        obs = np.asarray(observation, dtype=np.float32)
        if self._steps % self.every == 0:
            self._decide(obs)
        action, _ = self.policies[self._choice].predict(obs, deterministic=True)
        self._steps += 1
        self._since += 1
        return np.asarray(action, dtype=np.float32), state
