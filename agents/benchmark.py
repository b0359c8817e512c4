"""The fixed benchmark suite: held-out test seeds, named scripted scenarios, and the runner.

Test seeds
    ``TEST_SEED_BASE[env_id] + k`` for ``k < episodes`` (:func:`test_seeds`): 20_000_000,
    20_000_001, ... for both env ids (at most 1_000_000 of them).  They are disjoint from

    * the training seeds of ``train.py`` (sub-env ``i`` of a run with ``--seed s`` is seeded
      ``s * 1000 + i``; below 10_000_000 for any ``s < 10_000``);
    * the PD and LQR tuning seeds (1_000_000 + k, inside the training range);
    * the evaluation seeds of ``train.py``'s ``eval.json`` (10_000_000 + k,
      :func:`agents.evaluation.eval_seeds`, k < 10_000_000).

    Each test episode is ``env.reset(seed=s)`` of a single env: every random quantity
    (speed, load, friction, road, initial state, gust, braking) is drawn from the env's own
    distribution, the same for every controller.

Scenarios (:data:`SCENARIOS`)
    Named scripted manoeuvres, each a ``reset`` options dict (every randomised quantity that
    matters fixed) and a fixed seed, one episode each; parameters and sources in
    :class:`Scenario` ``.description`` / ``.source`` and ``docs/benchmark.md``.

Runner
    :func:`run_benchmark` runs every controller on the same seeds and scenarios with single
    envs, records every step, measures each episode with :func:`agents.metrics.episode_metrics`
    and writes ``episodes.csv``, ``aggregate.json``, ``aggregate.md``, ``suite.json`` and plots
    (when ``lqr`` is among the controllers, every other one also gets ``vs_lqr``: the paired
    comparison of returns on the same seeds, :func:`agents.metrics.paired_comparison`)
    (every file through a temporary file and ``os.replace``).  Deterministic: the same
    arguments give the same numbers.
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import trailer_env
from agents.controllers import make_controller
from agents.evaluation import run_episode
from agents.metrics import NUMERIC_METRICS, aggregate, episode_metrics, paired_comparison
from trailer_env._io import atomic_write as _atomic_write
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.physics.linear import critical_speed
from trailer_env.physics.payload import Payload, max_payload, trailer_with_payload
from trailer_env.physics.presets import get_preset

__all__ = [
    "TEST_SEED_BASE",
    "test_seeds",
    "Scenario",
    "SCENARIOS",
    "scenario_names",
    "load_controller",
    "run_episode",
    "run_benchmark",
    "SHIPPED_MODEL_DIR",
]

LINEAR, NONLINEAR = trailer_env.ENV_IDS
TEST_SEED_BASE = {LINEAR: 20_000_000, NONLINEAR: 20_000_000}
MAX_TEST_EPISODES = 1_000_000
SHIPPED_MODEL_DIR = Path(__file__).resolve().parent / "models"
CONTROLLER_NAMES = ("zero", "pd", "lqr", "ppo", "ppo_linear")
#: every other controller is also compared with this one episode by episode (``vs_lqr``)
PAIRED_REFERENCE = "lqr"


def test_seeds(env_id: str, n: int) -> list[int]:
    """The documented held-out test seeds of ``env_id``: ``TEST_SEED_BASE[env_id] + k``."""
    if env_id not in TEST_SEED_BASE:
        raise ValueError(f"unknown env id {env_id!r}; choose one of {list(TEST_SEED_BASE)}")
    if not (0 <= int(n) <= MAX_TEST_EPISODES):
        raise ValueError(f"episodes={n!r} must be in [0, {MAX_TEST_EPISODES}]")
    return [TEST_SEED_BASE[env_id] + k for k in range(int(n))]


# ---------------------------------------------------------------------------------------------
# Scenarios
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scenario:
    """A named scripted episode: ``reset(seed=seed, options=options(config))``."""

    name: str
    description: str
    source: str
    build: Callable[[TrailerEnvConfig], dict[str, Any]] = field(repr=False)
    seed: int = 30_000_000
    nonlinear_only: bool = False

    def options(self, config: TrailerEnvConfig) -> dict[str, Any]:
        return self.build(config)


QUIET = {"gust": None, "brake": None, "ey0": 0.0, "epsi0": 0.0, "psi0": 0.0, "mu": 0.9}


def _full_load(cfg: TrailerEnvConfig) -> dict[str, float]:
    full = get_preset(cfg.preset)
    return {"payload_mass": max_payload(full), "payload_front": 0.0, "payload_length": full.trailer_length}


def _grid(cfg: TrailerEnvConfig, length: float = 1200.0) -> np.ndarray:
    return np.arange(int(math.ceil(length / cfg.road_ds)) + 1) * cfg.road_ds


# ISO 14791-style single lane change
LC_SPEED = 88.0 / 3.6  #: [m/s] 88 km/h (ISO 14791 / SAE J2179 test speed)
LC_SHIFT = 1.46  #: [m] SAE J2179 lateral displacement (a 3.5 m shift ends every controller's run)
LC_LENGTH = LC_SPEED / 0.4  #: [m] one period of a 0.4 Hz sine at 88 km/h (61.1 m)
LC_START = 100.0  #: [m]


def lane_change_road(cfg: TrailerEnvConfig) -> np.ndarray:
    """Curvature samples of the lane change: ``kappa = 2 pi D / Lc^2 sin(2 pi (s - s0) / Lc)``.

    The centreline's lateral position is ``D ((s - s0)/Lc - sin(2 pi (s - s0)/Lc) / (2 pi))``
    (small angles): a shift of ``D`` over ``Lc`` with zero heading at both ends and a
    single-period sinusoidal lateral acceleration, peak ``2 pi D U^2 / Lc^2``.
    """
    s = _grid(cfg) - LC_START
    on = (s >= 0) & (s <= LC_LENGTH)
    return np.where(on, 2 * math.pi * LC_SHIFT / LC_LENGTH**2 * np.sin(2 * math.pi * s / LC_LENGTH), 0.0)


def bend_road(
    cfg: TrailerEnvConfig, kappa: float, start: float = 30.0, transition: float = 30.0
) -> np.ndarray:
    """A straight of ``start`` m, a clothoid (curvature linear in s) over ``transition`` m, a bend."""
    s = _grid(cfg)
    return kappa * np.clip((s - start) / transition, 0.0, 1.0)


TURN_RADIUS = 250.0  #: [m]
TURN_SPEED = 20.0  #: [m/s] just above the nominal combination's divergent critical speed (19.25 m/s)
LOWMU_RADIUS, LOWMU_SPEED, LOWMU_MU = 500.0, 20.0, 0.25
LOWMU_BRAKE = (6.0, 2.0, "drive", 1.0)  #: start [s], duration [s], axle, demand (1 = lock)
SWAY_PAYLOAD_FRONT_FRACTION = 0.4  #: load over the rear 60% of the deck
SWAY_OVER_CRITICAL = 1.15  #: speed / critical (sway) speed of that configuration
GUST = (5.0, 2.0, 10000.0)  #: start [s], duration [s], peak force [N] (1 - cos pulse)
GUST_SPEED = 25.0


def rear_loaded(cfg: TrailerEnvConfig) -> tuple[Payload, float, float]:
    """``(payload, critical speed, scenario speed)`` of the rear-loaded trailer."""
    full = get_preset(cfg.preset)
    L = full.trailer_length
    load = Payload(
        max_payload(full), SWAY_PAYLOAD_FRONT_FRACTION * L, (1.0 - SWAY_PAYLOAD_FRONT_FRACTION) * L
    )
    cs = critical_speed(trailer_with_payload(full, load))
    if cs.speed is None:
        raise ValueError("rear-loaded configuration has no critical speed below 80 m/s")
    return load, float(cs.speed), round(min(SWAY_OVER_CRITICAL * cs.speed, 45.0), 1)


def _iso_lane_change(cfg: TrailerEnvConfig) -> dict[str, Any]:
    return {**QUIET, **_full_load(cfg), "speed": LC_SPEED, "road": lane_change_road(cfg)}


def _constant_radius(cfg: TrailerEnvConfig) -> dict[str, Any]:
    return {**QUIET, **_full_load(cfg), "speed": TURN_SPEED, "road": bend_road(cfg, 1.0 / TURN_RADIUS)}


def _braking_low_mu(cfg: TrailerEnvConfig) -> dict[str, Any]:
    return {
        **QUIET,
        **_full_load(cfg),
        "speed": LOWMU_SPEED,
        "mu": LOWMU_MU,
        "road": bend_road(cfg, 1.0 / LOWMU_RADIUS),
        "brake": LOWMU_BRAKE,
    }


def _rear_loaded_sway(cfg: TrailerEnvConfig) -> dict[str, Any]:
    load, _, speed = rear_loaded(cfg)
    return {
        **QUIET,
        "payload_mass": load.mass,
        "payload_front": load.front,
        "payload_length": load.length,
        "speed": speed,
        "psi0": 0.02,
        "curvature": 0.0,
    }


def _side_wind(cfg: TrailerEnvConfig) -> dict[str, Any]:
    full = get_preset(cfg.preset)
    return {
        **QUIET,
        "payload_mass": 0.0,
        "payload_front": 0.0,
        "payload_length": full.trailer_length,
        "speed": GUST_SPEED,
        "curvature": 0.0,
        "gust": GUST,
    }


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "iso-lane-change",
            f"single lane change at {LC_SPEED * 3.6:.0f} km/h: the lane centre shifts "
            f"{LC_SHIFT} m over {LC_LENGTH:.1f} m (one period of a 0.4 Hz sinusoidal lateral "
            f"acceleration, peak {2 * math.pi * LC_SHIFT * LC_SPEED**2 / LC_LENGTH**2:.2f} m/s^2) "
            f"starting {LC_START:.0f} m in; full uniform load, mu 0.9, no gust",
            "ISO 14791:2000 (heavy vehicle combinations, lateral stability test methods: single "
            "lane change, 0.4 Hz, 88 km/h) with the SAE J2179 (rearward amplification) lateral "
            "displacement of 1.46 m in 61 m; a full 3.5 m lane width ends every controller's "
            "episode with a trailer-axle lane departure in this model",
            _iso_lane_change,
            seed=30_000_001,
        ),
        Scenario(
            "constant-radius-turn",
            f"{TURN_RADIUS:.0f} m radius at {TURN_SPEED:g} m/s ({TURN_SPEED**2 / TURN_RADIUS:.2f} "
            "m/s^2) after a 30 m straight and a 30 m clothoid entry; full uniform load, mu 0.9",
            "ISO 14792:2011 steady-state circular test, constant-radius method; 250 m at 72 km/h, "
            "above the nominal combination's divergent critical speed (19.25 m/s); tighter "
            "radii (100-200 m) put the crabbing trailer axle of this model out of the lane",
            _constant_radius,
            seed=30_000_002,
        ),
        Scenario(
            "braking-in-curve-low-mu",
            f"{LOWMU_RADIUS:.0f} m bend at {LOWMU_SPEED:g} m/s on mu {LOWMU_MU} "
            f"({LOWMU_SPEED**2 / LOWMU_RADIUS:.2f} m/s^2 = "
            f"{LOWMU_SPEED**2 / LOWMU_RADIUS / (LOWMU_MU * 9.81):.0%} of mu g); drive axle locked "
            f"(demand 1) from {LOWMU_BRAKE[0]:g} s for {LOWMU_BRAKE[1]:g} s; full uniform load",
            "the classic tractor jackknife by drive-axle lock-up on a slippery curve (the case "
            "FMVSS 121 antilock requirements address; Fancher & Winkler, UMTRI); nonlinear "
            "model only",
            _braking_low_mu,
            seed=30_000_003,
            nonlinear_only=True,
        ),
        Scenario(
            "rear-loaded-sway",
            "maximum payload over the rear 60% of the deck (trailer cg 0.23 m ahead of its "
            "axle), straight road, 1.15 x that configuration's critical (sway) speed from "
            "trailer_env.physics.linear.critical_speed (22.05 m/s -> 25.4 m/s), initial articulation "
            "0.02 rad, mu 0.9",
            "trailer sway above the critical speed of a tail-heavy trailer (thesis Ch. 3 root "
            "locus; the oscillatory instability of car-trailer and semitrailer combinations, "
            "e.g. Sharp & Fernandez 2002)",
            _rear_loaded_sway,
            seed=30_000_004,
        ),
        Scenario(
            "side-wind-gust",
            f"empty trailer at {GUST_SPEED:g} m/s on a straight; a 1 - cos side-force pulse of "
            f"{GUST[2] / 1000:g} kN peak on the trailer (at mid-deck) from {GUST[0]:g} s for "
            f"{GUST[1]:g} s; mu 0.9",
            "discrete 1 - cos gust as in crosswind-sensitivity tests (ISO 12021:2010 wind "
            "generator input; EN 14067-6 'Chinese hat' gusts); 10 kN ~ q S C_y of a ~14 m/s "
            "crosswind on a 16 m x 4 m trailer side (the env's random gusts reach 20 kN)",
            _side_wind,
            seed=30_000_005,
        ),
    )
}


def scenario_names(env_id: str) -> list[str]:
    """The scenarios that apply to ``env_id`` (braking needs the nonlinear model)."""
    return [n for n, s in SCENARIOS.items() if not (s.nonlinear_only and env_id == LINEAR)]


# ---------------------------------------------------------------------------------------------
# Controllers
# ---------------------------------------------------------------------------------------------
def _env_config(env_id: str) -> TrailerEnvConfig:
    env = gym.make(env_id)
    try:
        return env.unwrapped.config
    finally:
        env.close()


def _load_ppo(model_path: Path, vecnorm_path: Path | None, env_id: str) -> Any:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.evaluation import NormalizedPolicy

    try:
        model = PPO.load(str(model_path), device="cpu")
    except Exception as exc:  # zipfile, pickle, torch errors: all mean "not a usable model"
        raise ValueError(f"cannot load PPO model {model_path}: {type(exc).__name__}: {exc}") from None
    env = gym.make(env_id)
    shape = env.observation_space.shape
    if model.observation_space.shape != shape or model.action_space.shape != env.action_space.shape:
        env.close()
        raise ValueError(
            f"PPO model {model_path} is incompatible with {env_id}: observation "
            f"{model.observation_space.shape} / action {model.action_space.shape}, "
            f"env has {shape} / {env.action_space.shape}"
        )
    vn = None
    if vecnorm_path is not None and vecnorm_path.exists():
        try:
            vn = VecNormalize.load(str(vecnorm_path), DummyVecEnv([lambda: env]))
        except Exception as exc:
            raise ValueError(
                f"cannot load VecNormalize statistics {vecnorm_path}: {type(exc).__name__}: {exc}"
            ) from None
        vn.training, vn.norm_reward = False, False
    else:
        env.close()
    policy = NormalizedPolicy(model, vn)
    meta = _residual_meta(model_path)
    if meta is not None:
        from agents.residual import ResidualPolicy, make_base

        base_name, scale = meta
        if base_name != "none":
            policy = ResidualPolicy(policy, make_base(base_name, _env_config(env_id)), scale)
    return policy


def _residual_meta(model_path: Path) -> tuple[str, float] | None:
    """``(base, scale)`` of a residual policy from the run's ``args.json`` or ``<stem>.json``."""
    import json

    for cand in (model_path.with_suffix(".json"), model_path.with_name("args.json")):
        if cand.exists():
            try:
                args = json.loads(cand.read_text()).get("args", {})
            except (OSError, ValueError) as exc:
                raise ValueError(f"cannot read training arguments {cand}: {exc}") from None
            return str(args.get("residual", "none")), float(args.get("residual_scale", 0.5))
    return None


#: shipped baselines: ``ppo`` is the main one (trained on the nonlinear variant)
SHIPPED_MODELS = {"ppo": "ppo_nonlinear", "ppo_nonlinear": "ppo_nonlinear", "ppo_linear": "ppo_linear"}


def load_controller(name_or_path: str, env_id: str) -> Any:
    """A ``predict`` object: ``zero``, ``pd``, ``lqr``, ``ppo`` (shipped model) or a PPO path.

    ``ppo`` (or ``ppo_nonlinear``) loads the main baseline ``agents/models/ppo_nonlinear.zip``,
    ``ppo_linear`` the one trained on the linear variant, each with its sibling
    ``<name>.vecnormalize.pkl`` and ``<name>.json`` (training arguments).  A path is a run directory of ``train.py`` (``model.zip`` and
    ``vecnormalize.pkl``) or a model ``.zip`` (with an optional sibling
    ``<stem>.vecnormalize.pkl`` or ``vecnormalize.pkl``).  Unusable files raise ``ValueError``
    naming the file.
    """
    key = str(name_or_path).strip()
    cfg = _env_config(env_id)
    if key.lower() in ("zero", "pd"):
        return make_controller(key.lower(), cfg)
    if key.lower() == "lqr":
        from agents.lqr import LQRController

        return LQRController(cfg)
    if key.lower() in SHIPPED_MODELS:
        stem = SHIPPED_MODELS[key.lower()]
        zp = SHIPPED_MODEL_DIR / f"{stem}.zip"
        if zp.exists():
            return _load_ppo(zp, SHIPPED_MODEL_DIR / f"{stem}.vecnormalize.pkl", env_id)
        raise ValueError(
            f"no shipped PPO model: {zp} does not exist; train one with train.py "
            "and pass its run directory or model .zip"
        )
    path = Path(key)
    if path.is_dir():
        zp = path / "model.zip"
        if not zp.exists():
            raise ValueError(f"run directory {path} has no model.zip")
        return _load_ppo(zp, path / "vecnormalize.pkl", env_id)
    if path.is_file():
        vn = path.with_name(path.stem + ".vecnormalize.pkl")
        if not vn.exists():
            vn = path.with_name("vecnormalize.pkl")
        return _load_ppo(path, vn if vn.exists() else None, env_id)
    raise ValueError(
        f"unknown controller {key!r}: neither one of {', '.join(CONTROLLER_NAMES)} nor "
        "an existing run directory or model file"
    )


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------
def measure(env: gym.Env, record: dict[str, Any]) -> dict[str, Any]:
    """:func:`agents.metrics.episode_metrics` of a recorded episode of ``env``."""
    u = env.unwrapped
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


CSV_COLUMNS = (
    "controller",
    "kind",
    "scenario",
    "seed",
    "return",
    "length",
    "termination",
    "success",
    "safe",
    "jackknife",
    "jackknife_class",
    "lane_departure",
) + tuple(k for k in NUMERIC_METRICS if k != "length")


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
        if n not in SCENARIOS:
            raise ValueError(f"unknown scenario {n!r}; choose from {', '.join(SCENARIOS)}")
        if n not in scenario_names(env_id):
            raise ValueError(f"scenario {n!r} needs the nonlinear model ({NONLINEAR})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    env = gym.make(env_id)
    cfg = env.unwrapped.config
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
            entry = {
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
    atomic_write(out / "episodes.csv", _csv(rows))
    atomic_write(out / "aggregate.md", markdown(result, env_id))
    if plots:
        write_plots(result, rows, out)
    return result


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow(
            [
                (
                    ""
                    if r.get(c) is None or (isinstance(r.get(c), float) and not math.isfinite(r[c]))
                    else (f"{r[c]:.6g}" if isinstance(r[c], float) else r[c])
                )
                for c in CSV_COLUMNS
            ]
        )
    return buf.getvalue()


def _ci(entry: dict[str, Any], key: str, nd: int = 2, scale: float = 1.0) -> str:
    ci = entry.get(key + "_ci95")
    m = entry.get(key + "_mean" if key == "return" else key)
    if m is None:
        return "n/a"
    if key.endswith("_rate"):
        scale, nd = 100.0, 0
    s = f"{m * scale:.{nd}f}"
    if ci and ci[0] is not None:
        s += f" [{ci[0] * scale:.{nd}f}, {ci[1] * scale:.{nd}f}]"
    return s


def _pval(p: float | None) -> str:
    if p is None or not math.isfinite(p):
        return "n/a"
    return f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}"


def markdown(result: dict[str, Any], env_id: str) -> str:
    """The Markdown tables of ``aggregate.md`` (test suite, then scenarios)."""
    any_entry = next(iter(result.values()))
    lines = [
        f"## {env_id}: {any_entry['episodes']} held-out test episodes "
        f"(seeds {any_entry['test_seeds']['first']} + k)",
        "",
        "Mean [95% bootstrap CI]; rates in %.",
        "",
        "| controller | return | return IQM | success % | jackknife % | lane departure % | "
        "RMS offset [m] | peak articulation [deg] | peak artic. rate [deg/s] | "
        "offtracking [m] | steer rate [1/s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in result.items():
        lines.append(
            f"| {name} | {_ci(e, 'return', 1)} | {_ci(e, 'return_iqm', 1)} | "
            f"{_ci(e, 'success_rate')} | {_ci(e, 'jackknife_rate')} | {_ci(e, 'lane_departure_rate')} | "
            f"{_ci(e, 'rms_lateral_offset', 3)} | {_ci(e, 'peak_articulation_deg', 2)} | "
            f"{_ci(e, 'peak_articulation_rate_deg_s', 2)} | {_ci(e, 'offtracking', 3)} | "
            f"{_ci(e, 'steer_rate', 3)} |"
        )
    classes = {n: e.get("jackknife_classes", {}) for n, e in result.items()}
    if any(classes.values()):
        lines += [
            "",
            "Jackknife classes: "
            + "; ".join(
                f"{n}: " + (", ".join(f"{k} {v}" for k, v in c.items()) or "none") for n, c in classes.items()
            ),
        ]
    key = "vs_" + PAIRED_REFERENCE
    paired = {n: e[key] for n, e in result.items() if key in e}
    if paired:
        lines += [
            "",
            f"### Paired against `{PAIRED_REFERENCE}` (same test seeds)",
            "",
            f"Return difference per episode (controller - {PAIRED_REFERENCE}): mean [95% "
            "paired bootstrap CI], median, episodes better / equal / worse, and the two-sided "
            "sign-test p-value of better against worse.",
            "",
            "| controller | mean difference | median difference | better / equal / worse | "
            "win rate % | sign test p |",
            "|---|---|---|---|---|---|",
        ]
        for name, c in paired.items():
            ci = c["mean_diff_ci95"]
            lines.append(
                f"| {name} | {c['mean_diff']:+.1f} [{ci[0]:+.1f}, {ci[1]:+.1f}] | "
                f"{c['median_diff']:+.2f} | {c['wins']} / {c['ties']} / {c['losses']} | "
                f"{100 * c['win_rate']:.0f} | {_pval(c['sign_test_p'])} |"
            )
    scen = list(any_entry.get("scenarios", {}))
    if scen:
        lines += [
            "",
            "### Scenarios (one scripted episode each)",
            "",
            "| scenario | controller | termination | steps | return | peak offset [m] | "
            "peak articulation [deg] | rearward amplification | offtracking [m] | steer rate [1/s] |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for sn in scen:
            for name, e in result.items():
                m = e["scenarios"][sn]
                ra = m["rearward_amplification"]
                lines.append(
                    f"| {sn} | {name} | {m['termination']}"
                    + (f" ({m['jackknife_class']})" if m["jackknife"] else "")
                    + f" | {m['length']} | {m['return']:.1f} | {m['peak_lateral_offset']:.3f} | "
                    f"{m['peak_articulation_deg']:.2f} | {'n/a' if ra is None else f'{ra:.3f}'} | "
                    f"{m['offtracking']:.3f} | {m['steer_rate']:.3f} |"
                )
    return "\n".join(lines) + "\n"


def _save_fig(fig: Any, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    atomic_write(path, buf.getvalue())


def write_plots(result: dict[str, Any], rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """``bars.png`` (rates and means with 95% CIs) and ``returns_box.png`` (return per test episode)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(result)
    panels = [
        ("success_rate", "success rate"),
        ("jackknife_rate", "jackknife rate"),
        ("lane_departure_rate", "lane-departure rate"),
        ("rms_lateral_offset", "RMS offset [m]"),
        ("peak_articulation_deg", "peak articulation [deg]"),
        ("offtracking", "offtracking [m]"),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(11, 6))
    for ax, (key, label) in zip(axes.flat, panels):
        m = np.array([np.nan if result[n][key] is None else result[n][key] for n in names], float)
        ci = np.array(
            [
                [np.nan, np.nan]
                if not result[n][key + "_ci95"] or result[n][key + "_ci95"][0] is None
                else result[n][key + "_ci95"]
                for n in names
            ],
            float,
        )
        err = np.abs(np.stack([m - ci[:, 0], ci[:, 1] - m]))
        ax.bar(names, m, yerr=np.nan_to_num(err), capsize=4, color=[f"C{k}" for k in range(len(names))])
        ax.set_title(label, fontsize=10)
    env_id = next(iter(result.values()))["env_id"]
    fig.suptitle(f"{env_id}: mean and 95% bootstrap CI over the test seeds")
    fig.tight_layout()
    paths = [out / "bars.png"]
    _save_fig(fig, paths[0])
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    data = [[r["return"] for r in rows if r["controller"] == n and r["kind"] == "test"] for n in names]
    if all(len(d) for d in data):
        ax.boxplot(data, tick_labels=names, showmeans=True)
    ax.set_ylabel("episode return")
    ax.set_title(f"{env_id}: returns on the test seeds", fontsize=10)
    fig.tight_layout()
    paths.append(out / "returns_box.png")
    _save_fig(fig, paths[1])
    plt.close(fig)
    return paths
