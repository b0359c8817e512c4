"""The controllers by name, said once: the table :data:`CONTROLLERS`.

Every place that knows controller names reads this table: :func:`make_controller` and
:func:`make_base` here, :func:`agents.loading.load_controller`, the ``trailer-env bench`` and
``evaluate`` commands (:mod:`agents.cli`), the exposure command and the evaluation at the end of
a training run (:func:`agents.training.run.train`).  Each entry is a :class:`ControllerSpec`:
the entry point of a factory ``(env config, env id, **kwargs) -> controller``, written
``"module:attribute"`` and imported when the controller is built (as Gymnasium's registry does
for envs), and what applies where.  Adding a controller is one module (e.g. a
:class:`~agents.controllers.base.Controller` subclass, whose
:meth:`~agents.controllers.base.Controller.for_env` is its factory) plus one line here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, cast

from agents.controllers.base import Policy
from trailer_env.envs.config import TrailerEnvConfig
from trailer_env.tasks import ids, task, task_version

__all__ = [
    "Factory",
    "ControllerSpec",
    "CONTROLLERS",
    "controller_spec",
    "not_applicable",
    "make_controller",
    "make_base",
    "residual_bases",
    "evaluated_in_training",
]

#: builds a controller for an env configuration (and the registered id, when known)
Factory = Callable[..., Policy]
MODELS = ("linear", "nonlinear")
NONLINEAR = ("nonlinear",)
PLANTS = ("planar", "yawroll")
PLANAR = ("planar",)
YAWROLL = ("yawroll",)


@dataclass(frozen=True)
class ControllerSpec:
    """One named controller: where its factory is and where it applies."""

    #: ``"module:attribute"`` of the factory, called ``factory(env_config, env_id, **kwargs)``
    entry_point: str
    summary: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    #: the env models it applies to (``TrailerEnvConfig.model``)
    models: tuple[str, ...] = MODELS
    #: the plants it applies to (``TrailerEnvConfig.plant``: v0/v1's planar one, v2's yaw-roll one)
    plants: tuple[str, ...] = PLANTS
    #: it can be the base of a residual policy (``train.py --residual NAME``)
    residual_base: bool = False
    #: the task versions whose training evaluation (``eval.json``) runs it beside PPO
    #: (``None``: every version)
    evaluated_on: tuple[int, ...] | None = ()
    #: it needs the brake channels (without them it would be another controller, e.g. the LQR)
    needs_brakes: bool = False

    def factory(self) -> Factory:
        """The factory, imported from :attr:`entry_point`."""
        module, _, attribute = self.entry_point.partition(":")
        found: Any = importlib.import_module(module)
        for part in attribute.split("."):
            found = getattr(found, part)
        return cast(Factory, found)

    def __call__(self, env_config: TrailerEnvConfig, env_id: str | None = None) -> Policy:
        return self.factory()(env_config, env_id, **self.kwargs)


#: every named controller, in the order of the tables and of ``eval.json``
CONTROLLERS: dict[str, ControllerSpec] = {
    "zero": ControllerSpec("agents.controllers.zero:ZeroController.for_env",
                           "no steering", evaluated_on=None),
    "pd": ControllerSpec("agents.controllers.pd:PDController.for_env",
                         "kinematic lane keeper", evaluated_on=None),
    "lqr": ControllerSpec("agents.controllers.lqr:LQRController.for_env",
                          "gain-scheduled LQR", residual_base=True, evaluated_on=None),
    "esc": ControllerSpec("agents.controllers.esc_v2:stability_system",
                          "LQR + stability braking (v2: yaw, roll, sway control on the ABS)",
                          residual_base=True, evaluated_on=(1, 2, 3), needs_brakes=True),
    "esc_lamp": ControllerSpec("agents.controllers.esc_v2:lamp_rule",
                               "reference: esc slowing for bends while an ABS lamp is lit (no shipped "
                               "ESC does)", plants=YAWROLL, residual_base=True, needs_brakes=True),
    "abs_only": ControllerSpec("agents.controllers.probes:ABSOnly.for_env",
                               "probe: the LQR's steering, the truck's own ABS, no other channel",
                               plants=YAWROLL, evaluated_on=(2, 3)),
    "nobrake": ControllerSpec("agents.controllers.probes:NoBrake.for_env",
                              "probe: the LQR's steering, the driver's braking refused", plants=YAWROLL,
                              evaluated_on=(2, 3)),
    "fullbrake": ControllerSpec("agents.controllers.probes:FullBrake.for_env",
                                "probe: the LQR's steering, flat-out braking at every cue", plants=YAWROLL,
                                evaluated_on=(2, 3)),
    "slowdown": ControllerSpec("agents.controllers.probes:SlowDown.for_env",
                               "base policy of the v2 oracle: esc at full automatic deceleration",
                               plants=YAWROLL),
    "oracle": ControllerSpec("agents.controllers.oracle:OracleController.for_env",
                             "sampling MPC on the env's model", models=NONLINEAR, plants=PLANAR),
    "oracle_clairvoyant": ControllerSpec("agents.controllers.oracle:OracleController.for_env",
                                         "the oracle, knowing the future disturbances",
                                         kwargs={"clairvoyant": True}, models=NONLINEAR, plants=PLANAR),
    "ppo": ControllerSpec("agents.controllers.ppo:shipped",
                          "the shipped PPO baseline of the id's version", kwargs={"name": "ppo"}),
    "ppo_nonlinear": ControllerSpec("agents.controllers.ppo:shipped",
                                    "the same as ppo", kwargs={"name": "ppo_nonlinear"}),
    "ppo_linear": ControllerSpec("agents.controllers.ppo:shipped",
                                 "the shipped PPO of the linear variant", kwargs={"name": "ppo_linear"}),
    "ppo_seed2": ControllerSpec("agents.controllers.ppo:shipped",
                                "the shipped PPO, training seed 2", kwargs={"name": "ppo_seed2"}),
    "ppo_seed3": ControllerSpec("agents.controllers.ppo:shipped",
                                "the shipped PPO, training seed 3", kwargs={"name": "ppo_seed3"}),
    "ppo_lagrangian": ControllerSpec("agents.controllers.ppo:shipped",
                                     "the shipped PPO-Lagrangian (v2+)", kwargs={"name": "ppo_lagrangian"}),
}  # fmt: skip


def controller_spec(name: str) -> ControllerSpec:
    """The entry of ``name`` (case-insensitive); ``KeyError`` naming the known ones."""
    try:
        return CONTROLLERS[name.lower()]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}") from None


def _where(cfg: TrailerEnvConfig, env_id: str | None) -> str:
    """The env in a message: its id (and its actuation when not the id's), or its settings."""
    if env_id is None:
        return f"an env with actuation={cfg.actuation!r}"
    registered = task(env_id).kwargs.get("actuation", TrailerEnvConfig().actuation)
    return env_id if cfg.actuation == registered else f"{env_id} with actuation={cfg.actuation!r}"


def not_applicable(name: str, env_config: TrailerEnvConfig, env_id: str | None = None) -> str | None:
    """Why the controller ``name`` does not apply to the env (``None``: it does)."""
    spec = controller_spec(name)
    cfg = env_config
    if cfg.model not in spec.models:
        allowed = [i for i in ids() if task(i).model in spec.models]
        where = env_id if env_id is not None else f"a {cfg.model} model"
        return (
            f"controller {name.lower()!r} is for the {' and '.join(spec.models)} ids "
            f"({', '.join(allowed)}), not {where}"
        )
    if cfg.plant not in spec.plants:
        allowed = [i for i in ids() if task(i).settings.get("plant", "planar") in spec.plants]
        where = env_id if env_id is not None else f"the {cfg.plant} plant"
        return f"controller {name.lower()!r} is for the ids {', '.join(allowed)}, not {where}"
    if spec.needs_brakes:
        from trailer_env.envs.contracts import action_index

        if set(action_index(cfg)) == {"steer"}:
            return (
                f"controller {name.lower()!r} needs brake channels (it is the LQR plus stability "
                f"braking); {_where(cfg, env_id)} has steering only (the v0 ids, or "
                "actuation='steer'), where it would be the LQR under another name: use 'lqr'"
            )
    return None


def make_controller(
    name: str, env_config: TrailerEnvConfig | None = None, env_id: str | None = None
) -> Policy:
    """The controller called ``name`` for an env configuration (default: the defaults'), at its
    default settings; ``env_id`` is needed by the shipped models only.  ``ValueError`` where
    it does not apply (:func:`not_applicable`: the oracles on a linear model, ``esc`` without
    brake channels)."""
    spec = controller_spec(name)
    cfg = env_config if env_config is not None else TrailerEnvConfig()
    reason = not_applicable(name, cfg, env_id)
    if reason is not None:
        raise ValueError(reason)
    return spec(cfg, env_id)


def residual_bases() -> tuple[str, ...]:
    """The names ``train.py --residual`` accepts: ``none`` and every residual base."""
    return ("none", *(n for n, s in CONTROLLERS.items() if s.residual_base))


def make_base(name: str, env_config: TrailerEnvConfig, env_id: str | None = None) -> Policy | None:
    """The base controller of a residual policy called ``name`` (``none`` gives ``None``);
    ``ValueError`` where it does not apply (:func:`not_applicable`)."""
    if name == "none":
        return None
    spec = CONTROLLERS.get(name)
    if spec is None or not spec.residual_base:
        raise ValueError(f"residual base {name!r}; choose one of {residual_bases()}")
    reason = not_applicable(name, env_config, env_id)
    if reason is not None:
        raise ValueError(f"residual base {reason}")
    return spec(env_config)


def evaluated_in_training(env_id: str, env_config: TrailerEnvConfig | None = None) -> list[str]:
    """The controllers a training run evaluates beside its policy on ``env_id`` (``eval.json``),
    of those that apply to ``env_config`` (the evaluation env's; default: every one of the
    version's)."""
    version = task_version(env_id)
    names = [n for n, s in CONTROLLERS.items() if s.evaluated_on is None or version in s.evaluated_on]
    if env_config is None:
        return names
    return [n for n in names if not_applicable(n, env_config, env_id) is None]
