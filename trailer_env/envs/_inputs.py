"""The checks of what a caller hands the envs, shared by the single and the vector env: the
settings (a config, keyword fields or both), the actions (shape, type, finiteness, the clip to
``[-1, 1]``) and the reset seeds.

A bad value raises :class:`~trailer_env.envs.config.InputTypeError` or ``ValueError`` naming it
and what is allowed.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from trailer_env.envs.config import InputTypeError, TrailerEnvConfig


def _make_config(config: TrailerEnvConfig | None, kwargs: dict[str, Any]) -> TrailerEnvConfig:
    if config is not None and kwargs:
        import dataclasses

        return dataclasses.replace(config, **kwargs)
    return config if config is not None else TrailerEnvConfig.from_kwargs(**kwargs)


_LO, _HI = -1.0 - 1e-6, 1.0 + 1e-6  #: the action range, with float32 rounding allowed


def _single_action(action: Any, n_act: int = 1) -> float | list[float] | np.ndarray:
    """The single env's action (a float for one channel), validated like :func:`_check_action`."""
    if type(action) is np.ndarray and action.shape == (n_act,) and action.dtype.kind == "f":  # fast path
        vals = action.tolist()
        if all(_LO <= v <= _HI for v in vals):  # False for NaN: the checked path says what is wrong
            return vals[0] if n_act == 1 else vals
    if n_act == 1:
        return float(_check_action(action, (1,))[0])
    return _check_action(action, (n_act,))


def _check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    raw = np.asarray(action) if not isinstance(action, np.ndarray) else action
    if raw.dtype.kind not in "fiu":  # complex, bool, strings, objects (None): not an action
        what = "complex numbers" if raw.dtype.kind == "c" else f"dtype {raw.dtype}"
        raise InputTypeError(
            f"action {action!r} is not an array of numbers ({what}); expected real numbers of shape "
            f"{shape} in [-1, 1]"
        )
    try:
        a = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputTypeError(
            f"action {action!r} is not an array of numbers of shape {shape} in [-1, 1]"
        ) from None
    if a.shape != shape:
        raise ValueError(f"action has shape {a.shape}; expected {shape} (normalised channels in [-1, 1])")
    lo, hi = float(a.min()), float(a.max())  # NaN propagates into both
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"action {a.tolist()} contains NaN or inf; allowed range is [-1, 1]")
    if lo < _LO or hi > _HI:
        # as Gymnasium's own continuous envs (Pendulum, MountainCarContinuous, LunarLander) do:
        # clipped to the space, so that policies that sample past the bounds (skrl's default
        # Gaussian one) run; said once per process and call site, not silently
        warnings.warn(
            "trailer_env: actions outside [-1, 1] are clipped to the action space "
            "(NaN and inf raise); this is said once",
            RuntimeWarning,
            stacklevel=3,
        )
        a = np.clip(a, -1.0, 1.0)
    return a


def _check_seed(seed: Any) -> None:
    """A reset seed: ``None`` or an integer >= 0 (Gymnasium's own check raises its ``Error``)."""
    if seed is None:
        return
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, (bool, np.bool_)):
        raise InputTypeError(f"seed={seed!r} must be None or an integer >= 0")
    if seed < 0:
        raise ValueError(f"seed={seed!r} must be None or an integer >= 0")
