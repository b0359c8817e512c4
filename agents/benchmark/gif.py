"""Animated GIFs of episodes from the env's own ``rgb_array`` renderer (``evaluate --gif``).

:class:`FrameRecorder` wraps an env made with ``render_mode="rgb_array"`` and keeps the frame of
the reset and of every ``every``-th step (and of the last step); :func:`write_gif` writes them
with Pillow (a matplotlib dependency), quantised to a few colours, atomically.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from trailer_env._io import atomic_path
from trailer_env.envs.config import OPTION_KEYS

#: colours of the GIF palette (the renderer draws flat colours plus anti-aliasing)
GIF_COLOURS = 32


class FrameRecorder(gym.Wrapper):
    """Keep rendered frames: after ``reset``, every ``every``-th step and the episode's last step.

    An episode of ``T`` steps gives ``1 + ceil(T / every)`` frames (:func:`frame_count`).
    """

    def __init__(self, env: gym.Env, every: int = 2):
        super().__init__(env)
        if int(every) < 1:
            raise ValueError(f"every={every!r} must be a positive integer")
        self.every = int(every)
        self.frames: list[np.ndarray] = []
        self._steps = 0

    def _grab(self) -> None:
        frame = self.env.render()
        if frame is None:
            raise ValueError("the env returned no frame: make it with render_mode='rgb_array'")
        self.frames.append(np.asarray(frame))

    def reset(self, **kwargs: Any) -> Any:
        out = self.env.reset(**kwargs)
        self.frames, self._steps = [], 0
        self._grab()
        return out

    def step(self, action: Any) -> Any:
        out = self.env.step(action)
        self._steps += 1
        if self._steps % self.every == 0 or out[2] or out[3]:
            self._grab()
        return out


def frame_count(steps: int, every: int) -> int:
    """Frames of a :class:`FrameRecorder` for an episode of ``steps`` steps."""
    return 1 + math.ceil(steps / every)


def write_gif(
    path: str | Path, frames: list[np.ndarray], frame_seconds: float, colours: int = GIF_COLOURS
) -> Path:
    """Write ``frames`` (H, W, 3 uint8 each) as a looping GIF shown ``frame_seconds`` each (atomic).

    The frames share one palette of ``colours`` colours (:func:`_palette`), without dithering,
    so the flat regions compress well.
    """
    from PIL import Image

    if not frames:
        raise ValueError("no frames to write")
    images = [Image.fromarray(np.ascontiguousarray(f[..., :3], dtype=np.uint8)) for f in frames]
    palette = _palette(images, colours)
    quantised = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    duration = max(int(round(frame_seconds * 1000)), 20)  # [ms]; GIF stores centiseconds
    path = Path(path)
    with atomic_path(path, suffix=".gif") as tmp:
        quantised[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=quantised[1:],
            duration=duration,
            loop=0,
            optimize=True,
            disposal=1,
        )
    return path


def _palette(images: list[Any], colours: int) -> Any:
    """A shared palette from up to 8 frames spread over the episode and swatches of the
    renderer's colours (a locked axle is a few pixels: without its swatch the colour is lost)."""
    from matplotlib.colors import to_rgb
    from PIL import Image

    from trailer_env.envs.render import COLOURS

    w, h = images[0].size
    picks = sorted({round(j * (len(images) - 1) / 7) for j in range(8)})
    swatch = max(h // 8, 8)
    probe = Image.new("RGB", (w, len(picks) * h + swatch), "white")
    for row, k in enumerate(picks):
        probe.paste(images[k], (0, row * h))
    step = w // len(COLOURS)
    for j, name in enumerate(COLOURS):
        rgb = tuple(int(round(255 * c)) for c in to_rgb(name))
        probe.paste(rgb, (j * step, len(picks) * h, (j + 1) * step, len(picks) * h + swatch))
    return probe.quantize(colors=colours, method=Image.Quantize.MEDIANCUT)


def _tuples(value: Any) -> Any:
    """JSON lists as tuples, nested (the env's ``brake`` and ``gust`` options are tuples)."""
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def parse_options(text: str) -> dict[str, Any]:
    """``--options JSON``: a JSON object of reset options (``OPTION_KEYS``); lists become tuples,
    but ``road`` (curvature samples) becomes an array.  Raises ``ValueError`` with one line."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"--options {text!r} is not valid JSON: {exc.msg} (at character {exc.pos})"
        ) from None
    if not isinstance(value, dict):
        raise ValueError(
            f"--options {text!r} must be a JSON object of reset options, got {type(value).__name__}"
        )
    unknown = sorted(set(value) - set(OPTION_KEYS))
    if unknown:
        raise ValueError(f"--options: unknown reset option(s) {unknown}; valid: {', '.join(OPTION_KEYS)}")
    out = {k: _tuples(v) for k, v in value.items()}
    if "road" in out:
        try:
            out["road"] = np.asarray(value["road"], dtype=float)
        except (TypeError, ValueError):
            raise ValueError("--options: road must be a list of curvature samples [1/m]") from None
    return out
