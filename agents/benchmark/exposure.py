"""What a task exposes a controller to: how its episodes end under a reference controller.

``python -m agents.benchmark.exposure --env trailer_env/TractorTrailerNonlinear-v1 --controller lqr
--episodes 1000`` runs the controller (steering only, ``actuation="steer"``, on an id with brake
channels, unless ``--all-channels``) on the test seeds ``20_000_000 + k``
(:func:`agents.benchmark.scenarios.test_seeds`) and prints the Markdown table of
``docs/env.md`` ("Exposure"): the share of episodes that end in each way, with 95 % Wilson
intervals, overall and per load class, friction class and braking event.  ``--env-kwargs JSON``
passes env settings to every episode (for example v2's ``{"trailer_offset": "lane"}``).

Ways an episode ends (``outcome``):

* ``jackknife`` / ``trailer_swing`` / ``sway``: the articulation limit, by its class;
* ``spin_out``: the tractor's body slip limit;
* ``unstable_departure``: a lane departure with the articulation error above
  :data:`UNSTABLE_ARTICULATION` or an axle group locked at that moment (a swinging or
  jackknifing trailer, or a sliding locked tandem, leaves the lane before the articulation
  limit: the instability ended the episode);
* ``understeer_departure``: a lane departure to the outside of the lane's curve with the steering
  at its limit (:func:`understeer`): the truck cannot follow the lane at its speed however much
  it steers, FMVSS 136's "severe understeer" (``docs/sources.md#esc-mandate``), a loss of
  directional control and counted as an instability;
* ``offtracking_departure``: any other lane departure (slow offtracking or lane keeping);
* ``rollover`` (v2: every axle group lifted its wheels) and ``collision`` (v2: the truck reached
  the hazard ahead faster than ``collision_speed``);
* ``stopped`` (braked below ``stop_speed``) and ``none`` (ran to the time limit).

On the v2 ids the reference is the steering-only LQR on the truck's own ABS (``abs_only``: every
brake channel neutral, so no ``actuation`` restriction is needed), and the table groups the
episodes by scenario instead of by v1's braking event.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from typing import Any

import gymnasium as gym
import numpy as np

import trailer_env  # noqa: F401  (registers the ids)
from agents.benchmark.evaluation import run_episode, unwrapped
from agents.benchmark.scenarios import test_seeds

UNSTABLE_ARTICULATION = math.radians(5.0)  #: [rad] articulation error that marks an unstable departure
OUTCOMES = (
    "none",
    "jackknife",
    "trailer_swing",
    "sway",
    "spin_out",
    "unstable_departure",
    "understeer_departure",
    "offtracking_departure",
    "rollover",
    "collision",
    "stopped",
)
INSTABILITY = ("jackknife", "trailer_swing", "sway", "spin_out", "unstable_departure", "understeer_departure",
               "rollover")  # fmt: skip
STEER_LIMIT_SHARE = 0.99  #: |steer command| / steer_cmd_max at or above which the steering is at its limit


def outcome(info: dict[str, Any], understeer: bool = False) -> str:
    """The way an episode ended, from its last single-env info (module docstring); ``understeer``:
    :func:`understeer` of its last step."""
    term = info["termination"]
    if term == "jackknife":
        cls = info["jackknife_class"]
        return {"tractor_jackknife": "jackknife", "trailer_swing": "trailer_swing", "sway": "sway"}.get(
            cls, "jackknife"
        )
    if term == "lane_departure":
        if abs(info["articulation_error"]) > UNSTABLE_ARTICULATION or info.get("locked", 0) > 0:
            return "unstable_departure"
        return "understeer_departure" if understeer else "offtracking_departure"
    return str(term)


def understeer(env: Any, info: dict[str, Any]) -> bool:
    """Whether the single env ``env`` (after the step that gave ``info``) is at its steering limit,
    ``|steer command| >= STEER_LIMIT_SHARE * steer_cmd_max``, with the unit further from the lane
    centre (the tractor cg or the trailer axle) on the outside of the lane's curve at the tractor.
    False on a straight lane and on the ids without a road (v0)."""
    u = unwrapped(env)
    core, cfg = u.core, u.config
    K = getattr(core, "K", None)
    if K is None or not hasattr(cfg, "road_ds"):
        return False
    if abs(info["steer_command"]) < STEER_LIMIT_SHARE * cfg.steer_cmd_max:
        return False
    from trailer_env.physics.sim import Z
    from trailer_env.physics.yawroll_params import YS

    S, EY = (YS.S, YS.EY) if core.z.shape[1] == len(YS) else (Z.S, Z.EY)
    z = core.z[0]
    kappa = float(np.interp(z[S], cfg.road_ds * np.arange(K.shape[1]), K[0]))
    ey, toff = float(z[EY]), float(info["trailer_offset"])
    far = ey if abs(ey) >= abs(toff) else toff
    return kappa * far < 0.0  # + left: outside of a left-hand curve (kappa > 0) is to the right


def run(
    env_id: str, controller: Any, seeds: list[int], env_kwargs: dict[str, Any] | None = None
) -> list[dict]:
    """One episode per seed (:func:`agents.benchmark.evaluation.run_episode`): ``[{seed, outcome,
    return, length, draw}]``."""
    env = gym.make(env_id, **(env_kwargs or {}))
    rows = []
    try:
        for s in seeds:
            rec = run_episode(env, controller, s)
            last = rec["infos"][-1]
            rows.append(
                {
                    "seed": s,
                    "outcome": outcome(last, understeer(env, last)),
                    "return": sum(rec["rewards"].tolist()),  # sequential sum, as accumulated
                    "length": len(rec["rewards"]),
                    "draw": rec["infos"][0]["episode_draw"],
                }
            )
    finally:
        env.close()
    return rows


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion ``k / n``."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def _brake_kind(draw: dict[str, Any]) -> str:
    from trailer_env.envs.episode import brake_event

    b = brake_event(draw)
    if not b:
        return "no braking"
    lock = b.get("lock_axle")
    where = "in a bend" if b.get("in_bend") else "on the road"
    return f"{lock} lock {where}" if lock else f"braking {where}"


def table(rows: list[dict]) -> str:
    """Markdown table: outcome shares overall and per group (module docstring)."""
    groups: dict[str, list[dict]] = {"all episodes": rows}
    v2 = "scenario" in rows[0]["draw"]
    last = ("scenario", lambda d: d["scenario"]) if v2 else ("braking", _brake_kind)
    for key, fn in (
        ("load", lambda d: d["load_class"]),
        ("friction", lambda d: d["mu_class"]),
        last,
    ):
        for r in rows:
            groups.setdefault(f"{key}: {fn(r['draw'])}", []).append(r)
    head = "| episodes | n | instability % [95 % CI] | " + " | ".join(o for o in OUTCOMES) + " |"
    lines = [head, "|" + "---|" * (3 + len(OUTCOMES))]
    for name, rs in groups.items():
        c = Counter(r["outcome"] for r in rs)
        n = len(rs)
        k = sum(c[o] for o in INSTABILITY)
        lo, hi = wilson(k, n)
        cells = " | ".join(f"{100 * c[o] / n:.1f}" for o in OUTCOMES)
        lines.append(f"| {name} | {n} | {100 * k / n:.1f} [{100 * lo:.1f}, {100 * hi:.1f}] | {cells} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from agents.controllers.registry import CONTROLLERS
    from agents.loading import load_controller

    ap = argparse.ArgumentParser(
        prog="python -m agents.benchmark.exposure", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--env", default="trailer_env/TractorTrailerNonlinear-v1", choices=trailer_env.ENV_IDS)
    ap.add_argument("--controller", default="lqr", help=f"{', '.join(CONTROLLERS)} or a model path")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--all-channels", action="store_true", help="do not restrict the env to steering")
    ap.add_argument(
        "--env-kwargs", default=None, metavar="JSON",
        help='env settings, e.g. \'{"trailer_offset": "lane"}\' (default: the registered id\'s)',
    )  # fmt: skip
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes {args.episodes} must be >= 1")
    from agents._cli_args import env_settings_or_exit

    kwargs = env_settings_or_exit(ap, args.env_kwargs, args.env)
    env = gym.make(args.env, **kwargs)
    v2 = trailer_env.tasks.drives_yawroll(args.env)  # abs_only: brake channels neutral, the truck's ABS
    if not args.all_channels and not v2 and unwrapped(env).config.actuation != "steer":
        kwargs["actuation"] = "steer"
    env.close()
    ctrl = load_controller(args.controller, args.env, env_kwargs=kwargs)
    rows = run(args.env, ctrl, test_seeds(args.env, args.episodes), kwargs)
    sys.stdout.write(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
