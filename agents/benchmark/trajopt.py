"""Clairvoyant trajectory optimisation with CasADi and IPOPT over the exact v2/v3 plant: the
gradient-based oracle that the rollout planner (:mod:`agents.controllers.rollout_oracle`) is
compared with (``benchmarks/nmpc_oracle_v3.py``, ``docs/oracle.md``).

An episode of a v2 or later id is deterministic given its seed and its actions: the whole
future draw (road, hazard, gusts, faults, sensor noise) is fixed at reset, so a sequence of
actions replays to the same rewards in any process.  A clairvoyant optimiser can therefore plan
the whole episode at once; a receding horizon adds nothing, since nothing it would re-plan for
is unknown.  :func:`optimise` solves

    max_d  R(d)   subject to   c_b(d) <= 0 for every block b,   -radius <= d <= radius

over ``d``, one correction per action channel and block of ``block`` steps.  ``R`` is the
episode's return on the true plant (:class:`PlanEvaluator`: every row of the natively batched
vector env is reset with the episode's seed, so row ``i`` runs plan ``i``), and ``c_b`` the
block's worst termination margin (:data:`MARGINS`) plus its safety share (:data:`SAFETY`).
The corrections act in one of two ways:

* open loop: the row takes ``clip(warm + B d, -1, 1)``, a plan of actions held whatever
  happens (``warm``: a planner's or a policy's recorded actions);
* closed loop (``feedback``): the row takes ``clip(feedback(obs, t) + B d, -1, 1)``, a policy
  (or a :class:`Schedule` of them: the rollout planner's decisions) answering on the row's own
  observations, so a correction early in the episode is corrected for later.

IPOPT (interior point, limited-memory BFGS Hessian) takes the gradients from one batched
evaluation of ``1 + n`` plans, forward differences of step ``fd_step`` in each variable; a plan
that fails where the warm start succeeds is an evaluation error, and IPOPT shortens its step.

Why single shooting on the env and not multiple shooting on a model: the plant's state is more
than the yaw-roll state (brake chambers' dead times, the ABS's wheel states, the faults, the
episode's stop and termination logic) and the v2 right-hand side branches on it, so it cannot
be a CasADi expression without writing the plant a second time; its gradient through the
batched env is exact to the finite-difference error, and the shooting is over the true plant,
not a model of it.  The closed loop does for the long horizon what multiple shooting does in
a model: it keeps a correction's effect from growing unchecked to the episode's end.

The result bounds its warm start by construction: :func:`optimise` returns the best plan it
evaluated (first a success, then the return, as the planner ranks), the warm start included.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from agents.benchmark.evaluation import run_episode
from trailer_env.envs.v2.layout import is_success
from trailer_env.physics.jackknife import JackknifeCriteria
from trailer_env.physics.yawroll_params import YD, YS

#: the termination margins of a step, each at most 0 inside its limit: the worse axle's lane
#: offset as a share of ``lane_limit``, minus 1; ``|psi - psi_ss|`` as a share of the jackknife
#: test's 30 deg, minus 1; the least of the three groups' ``|LTR|``, minus 1 (the rollover test:
#: every group's inner wheels lifted);
#: ``(GAP_MARGIN - hazard gap) / 10 m`` (the gap to a hazard ahead, 50 m where there is none)
MARGINS = ("lane", "articulation", "rollover", "hazard_gap")
GAP_MARGIN = 1.0  #: [m] the least gap to a hazard the plan keeps
#: what the optimiser keeps from each limit, in the units of :data:`MARGINS`
SAFETY = (0.05, 0.1, 0.05, 0.0)
#: IPOPT's options (a limited-memory BFGS Hessian: the objective has no second derivatives here)
IPOPT_OPTIONS: dict[str, Any] = {"hessian_approximation": "limited-memory", "print_level": 0, "sb": "yes"}
#: the margin a failure holds for the rest of the episode, at least (its kind's limit crossed)
VIOLATION = 0.1
#: the margin each failure crosses
_FAILED = {"lane_departure": 0, "jackknife": 1, "spin_out": 1, "rollover": 2, "collision": 3}

__all__ = [
    "PlanEvaluator",
    "Feedback",
    "Schedule",
    "MARGINS",
    "SAFETY",
    "Outcome",
    "Result",
    "blocks",
    "block_margins",
    "apply",
    "pad",
    "optimise",
    "record_plan",
]


#: a closed loop's base: ``feedback(obs, t)``, the actions ``(n, n_act)`` for the rows'
#: observations ``obs`` at step ``t``
Feedback = Callable[[np.ndarray, int], np.ndarray]


class Schedule:
    """The feedback of a policy schedule: from each ``(step, name)`` on, policy ``name``.

    With the rollout planner's decisions (:attr:`RolloutOracle.decisions`) it is the planner's
    episode as a closed loop: the same policies over the same windows, so a correction is
    answered by the policy in charge, where an open-loop plan would hold its actions."""

    def __init__(self, policies: dict[str, Any], decisions: list[tuple[int, str]]):
        if not decisions or decisions[0][0] != 0:
            raise ValueError(f"decisions={decisions[:1]!r}...: a schedule starts at step 0")
        unknown = sorted({name for _, name in decisions} - set(policies))
        if unknown:
            raise ValueError(f"decisions name policies {unknown} that are not in {sorted(policies)}")
        self.policies, self.decisions = policies, [(int(k), str(n)) for k, n in decisions]

    def name(self, t: int) -> str:
        """The policy in charge at step ``t``."""
        current = self.decisions[0][1]
        for step, name in self.decisions:
            if step > t:
                break
            current = name
        return current

    def __call__(self, obs: np.ndarray, t: int) -> np.ndarray:
        action, _ = self.policies[self.name(t)].predict(obs, deterministic=True)
        return np.asarray(action, dtype=np.float32)


@dataclass(frozen=True)
class Outcome:
    """One plan's episode: success (the benchmark's rule), return, termination, steps."""

    success: bool
    ret: float
    termination: str
    length: int

    @property
    def score(self) -> tuple[bool, float]:
        """The planner's ranking: first a success, then the return."""
        return (self.success, self.ret)


class PlanEvaluator:
    """Episodes of ``env_id`` on one ``seed``, one per plan, ``rows`` plans at a time.

    :param env_id: a v2 or later id (its native vector env steps the rows together)
    :param seed: the episode's seed (every row is reset with it)
    :param rows: the largest batch :meth:`evaluate` takes at once (larger ones run in chunks)
    """

    def __init__(self, env_id: str, seed: int, rows: int = 64, env_kwargs: dict[str, Any] | None = None):
        if not (isinstance(rows, int) and rows >= 1):
            raise ValueError(f"rows={rows!r}: the batch size must be an integer >= 1")
        self.env_id, self.seed, self.rows = env_id, int(seed), rows
        self._kwargs = dict(env_kwargs or {})
        self._envs: dict[int, Any] = {}
        probe = self._env(1)
        _, info = probe.reset(seed=[self.seed])
        self._lane = float(probe.config.lane_limit)
        self._articulation = float(JackknifeCriteria().error_limit)
        self._gap = GAP_MARGIN
        self.hazard = bool(info["episode_draw"]["hazard_kind"][0] != "none")
        self.horizon = int(probe.max_episode_steps)
        self.n_act = int(probe.single_action_space.shape[0])
        #: plans evaluated so far (rows stepped, counting each plan once)
        self.evaluations = 0

    def _env(self, n: int) -> Any:
        if n not in self._envs:
            env = gym.make_vec(
                self.env_id, num_envs=n, vectorization_mode="vector_entry_point", **self._kwargs
            )
            self._envs[n] = env.unwrapped
        return self._envs[n]

    def evaluate(self, plans: np.ndarray, feedback: Feedback | None = None) -> list[Outcome]:
        """The outcome of each plan (``(n, T, n_act)``, ``T <= horizon``; a plan shorter than
        the episode holds its last action).  Actions outside [-1, 1] are an error, not clipped
        (``feedback``: :meth:`evaluate_margins`)."""
        return self.evaluate_margins(plans, feedback)[0]

    def evaluate_margins(
        self, plans: np.ndarray, feedback: Feedback | None = None
    ) -> tuple[list[Outcome], np.ndarray]:
        """:meth:`evaluate` and the termination margins of every step (:data:`MARGINS`: ``(n,
        horizon, 4)``, at most 0 where the step is inside the limit; a row that ended holds
        its last step's margins to the time limit).

        :param feedback: ``None`` (each plan is the actions), or ``feedback(obs, t)``, the
            actions of a policy on the rows' observations at step ``t``: then each plan is a
            correction, and the row takes ``clip(feedback + plan, -1, 1)`` (a closed loop)"""
        plans = np.asarray(plans, dtype=np.float32)
        if plans.ndim != 3 or plans.shape[2] != self.n_act or not (1 <= plans.shape[1] <= self.horizon):
            raise ValueError(
                f"plans of shape {plans.shape}: expected (n, T, {self.n_act}) with 1 <= T <= {self.horizon}"
            )
        if not np.all(np.isfinite(plans)) or np.abs(plans).max() > 1.0:
            raise ValueError("plans: every action must be finite and within [-1, 1]")
        out: list[Outcome] = []
        margins = []
        for lo in range(0, len(plans), self.rows):
            o, m = self._run(plans[lo : lo + self.rows], feedback)
            out.extend(o)
            margins.append(m)
        return out, np.concatenate(margins)

    def _run(self, plans: np.ndarray, feedback: Feedback | None) -> tuple[list[Outcome], np.ndarray]:
        n, steps = len(plans), plans.shape[1]
        env = self._env(n)
        obs, _ = env.reset(seed=[self.seed] * n)
        ret, alive = np.zeros(n), np.ones(n, dtype=bool)
        term, length = np.full(n, "none", dtype=object), np.zeros(n, dtype=np.int64)
        margins = np.zeros((n, self.horizon, len(MARGINS)))
        keys = ("termination", "trailer_offset", "articulation_error", "hazard_gap")
        z, diag = env.core.z, env.core.arrays.diag

        def offset_and_lift() -> np.ndarray:  # every row's tractor offset and least |LTR|, now
            return np.stack([z[:, YS.EY], np.abs(diag[:, YD.LTR : YD.LTR + 3]).min(axis=1)], axis=1)

        for t in range(self.horizon):
            # a row that ends is reset by the step: its lane offset and lift are the last state's
            before = offset_and_lift()
            action = plans[:, min(t, steps - 1)]
            if feedback is not None:
                base = np.asarray(feedback(obs, t), dtype=np.float32).reshape(n, self.n_act)
                action = np.clip(base + action, -1.0, 1.0)
            obs, r, terminated, truncated, _, arrays = env.step_arrays(action, keys)
            ey, lift = np.where((terminated | truncated)[:, None], before, offset_and_lift()).T
            step = np.stack(
                [
                    np.maximum(np.abs(ey), np.abs(arrays["trailer_offset"])) / self._lane - 1.0,
                    np.abs(arrays["articulation_error"]) / self._articulation - 1.0,
                    lift - 1.0,
                    (self._gap - np.minimum(arrays["hazard_gap"], 50.0)) / 10.0,
                ],
                axis=1,
            )
            margins[alive, t] = step[alive]
            ret += np.where(alive, r, 0.0)
            length += alive
            done = (terminated | truncated) & alive
            ended = done & terminated
            term[ended] = arrays["termination"][ended]
            # a failure's own margin is violated, whatever the last step showed
            for i in np.nonzero(ended)[0]:
                kind = _FAILED.get(str(term[i]))
                if kind is not None:
                    margins[i, t, kind] = max(margins[i, t, kind], VIOLATION)
            margins[done, t + 1 :] = margins[done, t][:, None]
            alive &= ~done
            if not alive.any():
                break
        self.evaluations += n
        outcomes = [
            Outcome(is_success(str(term[i]), self.hazard), float(ret[i]), str(term[i]), int(length[i]))
            for i in range(n)
        ]
        return outcomes, margins


def blocks(horizon: int, n_act: int, block: int) -> int:
    """The number of correction variables: one per channel and block of ``block`` steps."""
    if not (isinstance(block, int) and block >= 1):
        raise ValueError(f"block={block!r}: steps per correction must be an integer >= 1")
    return -(-horizon // block) * n_act


def apply(warm: np.ndarray, d: np.ndarray, block: int) -> np.ndarray:
    """``clip(warm + B d, -1, 1)``: ``d`` (blocks x channels, flat) held over each block."""
    steps, n_act = warm.shape
    nb = -(-steps // block)
    corr = np.repeat(np.asarray(d, dtype=np.float64).reshape(nb, n_act), block, axis=0)[:steps]
    return np.clip(warm + corr, -1.0, 1.0).astype(np.float32)


@dataclass
class Result:
    """What :func:`optimise` found: the best plan, its outcome, the warm start's, the cost."""

    plan: np.ndarray
    best: Outcome
    warm: Outcome
    iterations: int
    evaluations: int
    seconds: float
    status: str
    history: list[float] = field(default_factory=list)  #: the objective at each IPOPT iteration


def pad(warm: np.ndarray, horizon: int) -> np.ndarray:
    """A plan over the whole horizon: the warm start's last action held to the time limit."""
    if len(warm) >= horizon:
        return warm[:horizon]
    return np.concatenate([warm, np.repeat(warm[-1:], horizon - len(warm), axis=0)])


def block_margins(margins: np.ndarray, block: int) -> np.ndarray:
    """The worst margin of each block and kind: ``(n, blocks * len(MARGINS))`` from
    :meth:`PlanEvaluator.evaluate_margins`' ``(n, horizon, len(MARGINS))``, plus :data:`SAFETY`."""
    n, steps, kinds = margins.shape
    nb = -(-steps // block)
    held = np.concatenate([margins, np.repeat(margins[:, -1:], nb * block - steps, axis=1)], axis=1)
    worst = held.reshape(n, nb, block, kinds).max(axis=2) + np.asarray(SAFETY)
    return worst.reshape(n, nb * kinds)


def optimise(
    evaluator: PlanEvaluator,
    warm: np.ndarray,
    block: int = 10,
    fd_step: float = 0.02,
    max_iter: int = 30,
    radius: float = 0.5,
    ipopt: dict[str, Any] | None = None,
    feedback: Feedback | None = None,
) -> Result:
    """IPOPT over the block corrections of ``warm`` (module docstring); the best plan evaluated.

    The problem: maximise the return subject to every block's worst termination margin
    (:data:`MARGINS`, :data:`SAFETY`) at most 0, the corrections within ``[-radius, radius]``
    (and within the action box: ``warm + correction`` is clipped to [-1, 1]).

    :param warm: ``(T, n_act)`` actions in [-1, 1]; a plan that ended early (its episode
        terminated) holds its last action to the time limit
    :param fd_step: the forward-difference step of the gradients, in action units
    :param max_iter: IPOPT's iteration limit
    :param radius: the largest correction, in action units (the trust region around ``warm``)
    :param ipopt: IPOPT options over :data:`IPOPT_OPTIONS` (names without the ``ipopt.`` prefix)
    :param feedback: a closed loop's base (:meth:`PlanEvaluator.evaluate_margins`): ``warm``
        and the corrections are then added to its actions (``warm`` zeros: the base alone)
    """
    import casadi as ca

    if not (0.0 < fd_step <= 0.5):
        raise ValueError(f"fd_step={fd_step!r} must be within (0, 0.5] (action units)")
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError(f"max_iter={max_iter!r} must be an integer >= 1")
    if not (fd_step < radius <= 2.0):
        raise ValueError(f"radius={radius!r} must be within (fd_step, 2] (action units)")
    warm = pad(np.asarray(warm, dtype=np.float32), evaluator.horizon)
    n = blocks(evaluator.horizon, evaluator.n_act, block)
    m = n // evaluator.n_act * len(MARGINS)
    start, evals0 = time.perf_counter(), evaluator.evaluations
    best: dict[str, Any] = {}
    cache: dict[bytes, np.ndarray] = {}  #: point -> (-return, constraints)

    def consider(plan: np.ndarray, outcome: Outcome) -> None:
        if not best or outcome.score > best["outcome"].score:
            best.update(outcome=outcome, plan=plan)

    def values(outcomes: list[Outcome], margins: np.ndarray) -> np.ndarray:
        return np.concatenate(
            [-np.array([[o.ret for o in outcomes]]).T, block_margins(margins, block)], axis=1
        )

    def fg(d: np.ndarray) -> np.ndarray:
        key = d.tobytes()
        if key not in cache:
            plan = apply(warm, d, block)
            outcomes, margins = evaluator.evaluate_margins(plan[None], feedback)
            consider(plan, outcomes[0])
            cache[key] = values(outcomes, margins)[0]
            if warm_outcome.success and not outcomes[0].success:
                # a failure where the warm start succeeds is outside the problem's domain: IPOPT
                # takes an evaluation error as a rejected trial and shortens the step
                cache[key] = np.full(1 + m, np.nan)
        return cache[key]

    jacobians: dict[bytes, np.ndarray] = {}  # IPOPT asks for grad f and jac g at the same point

    def jacobian(d: np.ndarray) -> np.ndarray:
        key = d.tobytes()
        if key not in jacobians:
            jacobians.clear()  # one point at a time: the last one is the one asked again
            jacobians[key] = _jacobian(d)
        return jacobians[key]

    def _jacobian(d: np.ndarray) -> np.ndarray:
        points = np.repeat(d[None], n + 1, axis=0)
        points[1:] += fd_step * np.eye(n)
        back = points[1:].diagonal() > radius  # a step that would leave the bounds goes the other way
        idx = np.nonzero(back)[0]
        points[1 + idx, idx] = d[idx] - fd_step
        plans = np.stack([apply(warm, p, block) for p in points])
        outcomes, margins = evaluator.evaluate_margins(plans, feedback)
        for plan, o in zip(plans, outcomes, strict=True):
            consider(plan, o)
        vals = values(outcomes, margins)
        diff = (vals[1:] - vals[0]) / fd_step  # (n, 1 + m)
        # a perturbation that ends the episode where the point runs on says nothing of the
        # return's slope there (it jumps by the rest of the episode): no step along it
        cut = np.array([o.length < outcomes[0].length for o in outcomes[1:]])
        diff[cut, 0] = 0.0
        diff[back] *= -1.0
        return diff.T

    start_outcomes, _ = evaluator.evaluate_margins(warm[None], feedback)
    warm_outcome = start_outcomes[0]
    consider(warm, warm_outcome)
    history: list[float] = []

    class Problem(ca.Callback):
        """``[-return; block margins]`` of a correction, on the true plant."""

        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.construct("episode", {"enable_fd": False})

        def get_n_in(self) -> int:
            return 1

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense(n, 1)

        def get_sparsity_out(self, i: int) -> Any:
            return ca.Sparsity.dense(1 + m, 1)

        def eval(self, arg: list[Any]) -> list[Any]:
            return [fg(np.asarray(arg[0], dtype=np.float64).ravel())]

        def has_jacobian(self) -> bool:
            return True

        def get_jacobian(self, name: str, inames: Any, onames: Any, opts: Any) -> Any:
            self._jac = Jacobian(name, opts)
            return self._jac

    class Jacobian(ca.Callback):
        """Forward differences of :class:`Problem`, from one batched evaluation."""

        def __init__(self, name: str, opts: Any) -> None:
            ca.Callback.__init__(self)
            self.construct(name, opts)

        def get_n_in(self) -> int:
            return 2  # the point, and the problem's value there

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense(n, 1) if i == 0 else ca.Sparsity.dense(1 + m, 1)

        def get_sparsity_out(self, i: int) -> Any:
            return ca.Sparsity.dense(1 + m, n)

        def eval(self, arg: list[Any]) -> list[Any]:
            return [jacobian(np.asarray(arg[0], dtype=np.float64).ravel())]

    class Iterations(ca.Callback):
        """IPOPT's iteration callback: the return at each iterate."""

        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.construct("iterations", {})

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_sparsity_in(self, i: int) -> Any:
            name = ca.nlpsol_out(i)
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(n, 1)
            if name == "f":
                return ca.Sparsity.dense(1, 1)
            if name in ("g", "lam_g"):
                return ca.Sparsity.dense(m, 1)
            return ca.Sparsity(0, 0)

        def eval(self, arg: list[Any]) -> list[Any]:
            history.append(-float(arg[ca.nlpsol_out().index("f")]))
            return [0]

    problem, iterations = Problem(), Iterations()
    x = ca.MX.sym("d", n)
    out = problem(x)
    solver = ca.nlpsol(
        "nmpc",
        "ipopt",
        {"x": x, "f": out[0], "g": out[1:]},
        {
            **{"ipopt." + k: v for k, v in {**IPOPT_OPTIONS, "max_iter": max_iter, **(ipopt or {})}.items()},
            "print_time": False,
            "show_eval_warnings": False,  # the failures the domain excludes (above)
            "iteration_callback": iterations,
        },
    )
    solver(x0=np.zeros(n), lbx=-radius, ubx=radius, ubg=0.0)
    stats = solver.stats()
    return Result(
        plan=best["plan"],
        best=best["outcome"],
        warm=warm_outcome,
        iterations=int(stats.get("iter_count", 0)),
        evaluations=evaluator.evaluations - evals0,
        seconds=time.perf_counter() - start,
        status=str(stats.get("return_status", "")),
        history=history,
    )


def record_plan(env_id: str, seed: int, policy: Any, env_kwargs: dict[str, Any] | None = None) -> np.ndarray:
    """The actions ``policy`` takes in the episode ``seed`` of ``env_id`` (its ``(T, n_act)``
    plan: :func:`~agents.benchmark.evaluation.run_episode`'s ``action_channels``, as applied); a
    policy with ``bind`` (the rollout planner) is bound to the env after the reset."""
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return np.asarray(run_episode(env, policy, int(seed))["action_channels"], dtype=np.float32)
    finally:
        env.close()
