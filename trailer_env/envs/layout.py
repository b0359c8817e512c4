"""The contracts of the environments, each defined once; everything else is generated from here.

* :data:`OBSERVATION`: the observation entries (name, unit, bounds, description), from which
  :func:`obs_layout`, :func:`obs_bounds`, :func:`obs_offsets`, the :class:`ObsEntry` numbers and
  the observation tables of ``docs/env.md`` and of the env docstring are generated;
* :class:`Lin` and :class:`~trailer_env.physics.sim.Z` (re-exported as :data:`Nl`): the columns
  of each model's state array, with the named decodings :data:`LIN_STATE` and :data:`NL_STATE`;
* :class:`C` and :class:`R`: the packed task constants and the per-step result slots of the
  compiled step (:mod:`trailer_env.envs.kernels`); :data:`STEP_INFO` maps result slots to info keys;
* :class:`Termination`: the termination codes, with :data:`TERMINATION_NAMES` derived.

``python -m trailer_env.envs.layout --markdown`` rewrites the generated tables of ``docs/env.md``
(between ``<!-- generated: NAME -->`` and ``<!-- end generated -->``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from enum import IntEnum
from pathlib import Path
from typing import Any, NamedTuple, cast

import numpy as np

from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.physics.linear import LaneState
from trailer_env.physics.sim import Z


# ------------------------------------------------------------------------------ observation
class ObsSpec(NamedTuple):
    """One observation entry; ``preview`` entries expand to ``name_k`` per preview time;
    ``group="brakes"`` entries are present only with ``observe_brakes`` (v1)."""

    name: str
    unit: str
    low: float
    high: float
    description: str
    preview: bool = False
    group: str = "base"


#: The observation entries, in order (bounds are float32 sensor ranges; values are clipped).
OBSERVATION: tuple[ObsSpec, ...] = (
    ObsSpec("ey", "m", -10.0, 10.0, "lateral offset of the tractor cg to the lane centre (+ left)"),
    ObsSpec("epsi", "rad", -math.pi, math.pi, "tractor heading error to the lane"),
    ObsSpec("yaw_rate", "rad/s", -5.0, 5.0, "tractor yaw rate"),
    ObsSpec("ay", "m/s²", -50.0, 50.0, "tractor lateral acceleration"),
    ObsSpec("speed", "m/s", 0.0, 50.0, "forward speed"),
    ObsSpec(
        "kappa", "1/m", -0.05, 0.05, "lane curvature at each of `preview_times` ahead (distance `U t`)", True
    ),
    ObsSpec("delta", "rad", -0.7, 0.7, "road-wheel angle"),
    ObsSpec(
        "psi",
        "rad",
        -math.pi,
        math.pi,
        "articulation (hitch) angle, sensor with `articulation_noise`/`articulation_bias`",
    ),
    ObsSpec("psi_rate", "rad/s", -10.0, 10.0, "articulation rate, sensor with `articulation_rate_noise`"),
    ObsSpec(
        "driver_brake_front",
        "-",
        0.0,
        2.0,
        "driver's brake pressure target, steer axle (1 = lock-up)",
        group="brakes",
    ),
    ObsSpec(
        "driver_brake_drive", "-", 0.0, 2.0, "driver's brake pressure target, drive tandem", group="brakes"
    ),
    ObsSpec(
        "driver_brake_trailer",
        "-",
        0.0,
        2.0,
        "driver's brake pressure target, trailer tandem",
        group="brakes",
    ),
    ObsSpec("driver_braking", "-", 0.0, 1.0, "1 while the driver brakes, else 0", group="brakes"),
    ObsSpec(
        "brake_use_front",
        "-",
        0.0,
        1.0,
        "steer axle braking as a share of its friction (1: locked)",
        group="brakes",
    ),
    ObsSpec(
        "brake_use_drive", "-", 0.0, 1.0, "drive tandem braking as a share of its friction", group="brakes"
    ),
    ObsSpec(
        "brake_use_trailer",
        "-",
        0.0,
        1.0,
        "trailer tandem braking as a share of its friction",
        group="brakes",
    ),
    ObsSpec("ax", "m/s²", -20.0, 20.0, "longitudinal acceleration over the last step", group="brakes"),
)

#: Entry numbers (rows of :data:`OBSERVATION`); an entry's index in the observation vector is
#: ``obs_offsets(n_preview)[entry]`` (the first one for a preview entry).
#: (a functional IntEnum: its members are generated, so type checkers see it as Any)
ObsEntry: Any = cast(Any, IntEnum)("ObsEntry", [(e.name.upper(), k) for k, e in enumerate(OBSERVATION)])
N_OBS_ENTRIES = len(OBSERVATION)


def _n_preview(cfg: TrailerEnvConfig | int) -> int:
    return cfg if isinstance(cfg, int) else len(cfg.preview_times)


def _present(e: ObsSpec, cfg: TrailerEnvConfig | int) -> bool:
    """Is entry ``e`` part of the observation of ``cfg`` (a preview count: the base entries)?"""
    return e.group == "base" or (not isinstance(cfg, int) and cfg.observe_brakes)


def obs_offsets(cfg: TrailerEnvConfig | int) -> np.ndarray:
    """Index of each entry of :data:`OBSERVATION` in the observation vector (int64; -1 where
    the entry is not part of this configuration's observation)."""
    n_prev, pos, out = _n_preview(cfg), 0, []
    for e in OBSERVATION:
        if not _present(e, cfg):
            out.append(-1)
            continue
        out.append(pos)
        pos += n_prev if e.preview else 1
    return np.array(out, dtype=np.int64)


def _expanded(cfg: TrailerEnvConfig | int) -> list[tuple[str, ObsSpec]]:
    n_prev = _n_preview(cfg)
    out: list[tuple[str, ObsSpec]] = []
    for e in OBSERVATION:
        if _present(e, cfg):
            out += [(f"{e.name}_{k}", e) for k in range(n_prev)] if e.preview else [(e.name, e)]
    return out


# ------------------------------------------------------------------------------ actions
class ActionSpec(NamedTuple):
    """One action channel in ``[-1, 1]``; ``neutral`` is the value that leaves the truck alone."""

    name: str
    neutral: float
    description: str
    group: str = "base"


#: The action channels, in order (``actuation="brakes"`` adds the ``brakes`` group, v1).
ACTIONS: tuple[ActionSpec, ...] = (
    ActionSpec("steer", 0.0, "road-wheel angle command, `steer_cmd_max` at +-1"),
    ActionSpec(
        "yaw_moment",
        0.0,
        "differential braking of the tractor: share of the one-side brake capacity, + yaws left",
        "brakes",
    ),
    ActionSpec(
        "trailer_brake", 0.0, "trailer tandem pressure max(a, 0) (1 = lock-up); a <= 0: none", "brakes"
    ),
    ActionSpec(
        "brake_release",
        0.0,
        "share of the driver's pressure let through, min(1 + a, 1): a >= 0 all of it, -1 none",
        "brakes",
    ),
)


def action_index(cfg: TrailerEnvConfig) -> dict[str, int]:
    """Index of every action channel of a configuration (``env.unwrapped.action_index``)."""
    names = [a.name for a in ACTIONS if a.group == "base" or cfg.actuation == "brakes"]
    return {n: k for k, n in enumerate(names)}


def neutral_action(cfg: TrailerEnvConfig) -> np.ndarray:
    """The action that leaves steering centred and the brakes to the driver (float32)."""
    idx = action_index(cfg)
    return np.array([a.neutral for a in ACTIONS if a.name in idx], dtype=np.float32)


def obs_layout(cfg: TrailerEnvConfig | int) -> dict[str, int]:
    """Index of every named observation entry for a configuration (or a preview count)."""
    return {name: k for k, (name, _) in enumerate(_expanded(cfg))}


def obs_bounds(cfg: TrailerEnvConfig | int) -> tuple[np.ndarray, np.ndarray]:
    """Finite observation bounds (sensor ranges), float32."""
    ent = [e for _, e in _expanded(cfg)]
    return np.array([e.low for e in ent], dtype=np.float32), np.array([e.high for e in ent], dtype=np.float32)


# ------------------------------------------------------------------------------ model states
class Lin(IntEnum):
    """Columns of the linear model's state array: the :class:`LaneState` row, then arc length."""

    EY = LaneState.EY
    EPSI = LaneState.EPSI
    V1 = LaneState.V1
    R1 = LaneState.R1
    R2 = LaneState.R2
    PSI = LaneState.PSI
    DELTA = LaneState.DELTA
    S = len(LaneState)  #: arc length along the lane centre [m] (at the constant speed)


N_LANE = len(LaneState)  #: columns advanced by the zero-order hold
N_LIN = len(Lin)
Nl = Z  #: columns of the nonlinear model's (augmented) state array
N_NL = len(Z)

#: True-state names of the linear model's columns (``u`` is the episode's constant speed).
LIN_STATE: dict[str, int] = {
    "ey": Lin.EY,
    "epsi": Lin.EPSI,
    "v": Lin.V1,
    "r1": Lin.R1,
    "r2": Lin.R2,
    "psi": Lin.PSI,
    "delta": Lin.DELTA,
    "s": Lin.S,
}
#: True-state names of the nonlinear model's columns (state order).
NL_STATE: dict[str, int] = {m.name.lower(): int(m) for m in Z}
assert set(LIN_STATE) | {"u"} <= set(NL_STATE)


# ------------------------------------------------------------------------------ task
class C(IntEnum):
    """Indices of the packed task constants."""

    DT = 0
    NSUB = 1
    STEER_CMD_MAX = 2
    STEER_MAX = 3
    LANE_LIMIT = 4
    W_LANE = 5
    W_ART = 6
    W_STEER = 7
    W_RATE = 8
    JK_PEN = 9
    DEP_PEN = 10
    STOP_SPEED = 11
    ERR_LIMIT = 12
    ABS_LIMIT = 13
    SPIN_TAN = 14
    L_EFF = 15
    D = 16
    L_T = 17
    L_REAR = 18
    BIAS = 19
    DS = 20
    LINEAR = 21
    TYRE = 22
    ACTUATION = 23  #: 1: the brake channels act (actuation="brakes")
    PNEUMATIC = 24  #: 1: brake pressures with lag (brake_model="pneumatic")
    OBS_BRAKES = 25  #: 1: the brake observation entries are written
    LANE_WORSE = 26  #: 1: lane term on the worse of tractor cg and trailer axle
    ART_STEADY = 27  #: 1: articulation growth against the speed-dependent steady value
    W_PROGRESS = 28
    W_BRAKE = 29
    COST_ART = 30
    COST_LANE = 31
    BRAKE_ALPHA = 32  #: 1 - exp(-dt / brake_tau)
    TRACK = 33  #: [m] track width (differential braking acts at half of it)


N_C = len(C)


class Termination(IntEnum):
    """Termination codes of a step (``info["termination"]``: the code, or its name)."""

    NONE = 0
    JACKKNIFE = 1  #: articulation limit exceeded, or a non-finite state
    SPIN_OUT = 2  #: tractor body slip limit exceeded (nonlinear model)
    LANE_DEPARTURE = 3  #: tractor cg or trailer axle beyond ``lane_limit``
    STOPPED = 4  #: braking brought the truck below ``stop_speed`` (no penalty)


TERMINATION_NAMES = tuple(t.name.lower() for t in Termination)


class R(IntEnum):
    """Slots of the per-step results of the compiled step (one row per env)."""

    REWARD_LANE = 0
    REWARD_ARTICULATION = 1
    REWARD_STEER = 2
    REWARD_TERMINAL = 3
    TERMINATION = 4  #: a :class:`Termination` code
    TRAILER_OFFSET = 5
    ARTICULATION_ERROR = 6
    STEER_COMMAND = 7
    WIND_FORCE = 8
    BRAKING = 9  #: 1.0 while a braking event acts
    REWARD = 10
    # v1 (reported in info only when a v1 feature is on: V1_STEP_INFO)
    REWARD_PROGRESS = 11
    REWARD_BRAKE = 12
    COST = 13  #: 1.0 when the articulation error or the lane margin crossed its warning threshold
    YAW_MOMENT = 14  #: [N m] applied on the tractor
    BRAKE_USE_FRONT = 15  #: applied braking share of each axle group's friction (1: locked)
    BRAKE_USE_DRIVE = 16
    BRAKE_USE_TRAILER = 17
    LOCKED = 18  #: bit 1: steer axle, 2: drive tandem, 4: trailer tandem locked


N_R = len(R)
#: Step info keys and their result slots (``termination`` is decoded by :class:`Termination`,
#: ``braking`` is a flag); every slot but the total reward.
STEP_INFO: dict[str, int] = {m.name.lower(): int(m) for m in R if m < R.REWARD}
#: The step info keys the v1 features add (``cost`` is the Safety-Gymnasium-style safety cost).
V1_STEP_INFO: dict[str, int] = {m.name.lower(): int(m) for m in R if m > R.REWARD}
HISTORY = 200  #: steps of articulation history kept for the classification


# ------------------------------------------------------------------------------ generated docs
def _fmt_bound(x: float) -> str:
    return "π" if x == math.pi else f"{x:g}"


def _bounds_text(e: ObsSpec) -> str:
    if e.low == -e.high:
        return f"±{_fmt_bound(e.high)}"
    return f"[{_fmt_bound(e.low)}, {_fmt_bound(e.high)}]"


def observation_table(cfg: TrailerEnvConfig | None = None) -> str:
    """Markdown table of the observation entries of ``cfg`` (default config: v0's)."""
    cfg = cfg or TrailerEnvConfig()
    n_prev, off = len(cfg.preview_times), obs_offsets(cfg)
    rows = [f"| index (K = {n_prev}) | name | quantity | unit | bounds |", "|---|---|---|---|---|"]
    for e, k in zip(OBSERVATION, off, strict=True):
        if k < 0:
            continue
        idx, name = (
            (f"{k}..{k + n_prev - 1}", f"`{e.name}_0..{e.name}_{n_prev - 1}`")
            if e.preview
            else (
                f"{k}",
                f"`{e.name}`",
            )
        )
        rows.append(f"| {idx} | {name} | {e.description} | {e.unit} | {_bounds_text(e)} |")
    return "\n".join(rows)


def observation_table_v1() -> str:
    """:func:`observation_table` of the v1 ids' settings."""
    from trailer_env.envs.config import V1_SETTINGS

    return observation_table(TrailerEnvConfig(model="nonlinear", **V1_SETTINGS))


def action_table(cfg: TrailerEnvConfig | None = None) -> str:
    """Markdown table of the action channels of ``cfg`` (default: the v1 ids')."""
    if cfg is None:
        from trailer_env.envs.config import V1_SETTINGS

        cfg = TrailerEnvConfig(model="nonlinear", **V1_SETTINGS)
    idx = action_index(cfg)
    rows = ["| index | channel | meaning | neutral |", "|---|---|---|---|"]
    for a in ACTIONS:
        if a.name in idx:
            rows.append(f"| {idx[a.name]} | `{a.name}` | {a.description} | {a.neutral:g} |")
    return "\n".join(rows)


def config_table() -> str:
    """Markdown table of every :class:`TrailerEnvConfig` field (metadata ``unit``, ``range``,
    ``choices``, ``doc``)."""
    rows = ["| field | default | unit | range | meaning |", "|---|---|---|---|---|"]
    for f in dataclasses.fields(TrailerEnvConfig):
        md = f.metadata
        if "range" in md:
            rng = f"[{md['range'][0]:g}, {md['range'][1]:g}]"
        elif "choices" in md:
            rng = ", ".join(f"`{c}`" for c in md["choices"])
        else:
            rng = md.get("range_text", "-")
        doc = md.get("doc", "").replace("|", "\\|")
        rows.append(f"| `{f.name}` | `{f.default!r}` | {md.get('unit', '-')} | {rng} | {doc} |")
    return "\n".join(rows)


GENERATED = {
    "observation": observation_table,
    "observation_v1": observation_table_v1,
    "actions_v1": action_table,
    "config": config_table,
}
DOC = Path(__file__).resolve().parents[2] / "docs" / "env.md"
_BLOCK = re.compile(r"(<!-- generated: (\w+) -->\n).*?(<!-- end generated -->)", re.S)


def render_markdown(text: str) -> str:
    """``text`` with every generated block replaced by its current content."""

    def sub(m: re.Match[str]) -> str:
        return m.group(1) + GENERATED[m.group(2)]() + "\n" + m.group(3)

    return _BLOCK.sub(sub, text)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help=f"rewrite the generated tables of {DOC.name}")
    ap.add_argument("--doc", type=Path, default=DOC)
    args = ap.parse_args(argv)
    if args.markdown:
        args.doc.write_text(render_markdown(args.doc.read_text()))
    else:
        for name, fn in GENERATED.items():
            print(f"{name}:\n{fn()}\n")


if __name__ == "__main__":
    main()
