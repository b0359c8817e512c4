"""``trailer-env evaluate --gif`` (agents.benchmark.gif) and ``--options``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from agents import cli
from agents.benchmark.gif import FrameRecorder, frame_count, parse_options, write_gif

V1 = "trailer_env/TractorTrailerNonlinear-v1"
#: the brake-in-turn case of the README gallery: the drive tandem locks in a bend
BRAKE_IN_TURN = {
    "speed": 22,
    "mu": 0.5,
    "curvature": 0.00333,
    "payload_mass": 0,
    "brake": [5, 4, "drive", 1.0],
    "gust": None,
    "ey0": 0,
    "epsi0": 0,
    "psi0": 0,
}


def test_evaluate_gif_has_one_frame_per_k_steps(tmp_path, capsys):
    gif = tmp_path / "gif" / "episode.gif"
    argv = ["evaluate", "--env", V1, "--controller", "lqr", "--out", str(tmp_path / "out")]
    argv += ["--options", json.dumps(BRAKE_IN_TURN), "--gif", str(gif), "--gif-every", "5"]
    assert cli.main(argv) == 0
    assert f"wrote {gif}" in capsys.readouterr().out
    meta = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert meta["options"] == BRAKE_IN_TURN
    steps = meta["metrics"]["length"]
    assert meta["metrics"]["termination"] == "jackknife"  # the locked drive tandem, steering only
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == 1 + math.ceil(steps / 5) == frame_count(steps, 5)
        assert im.info["duration"] == 500  # 5 steps of 0.1 s
        assert im.size == (480, 480)
    assert [p.name for p in gif.parent.iterdir()] == ["episode.gif"]  # no temporary file left


@pytest.mark.parametrize(
    "text, message",
    [
        ("{speed: 22}", "not valid JSON"),
        ("[1, 2]", "must be a JSON object"),
        ('{"speed": 22, "sped": 3}', "unknown reset option(s) ['sped']"),
        ('{"road": ["a", "b"]}', "road must be a list"),
        ('{"speed": 500}', "option speed=500"),  # checked by the env's reset
        ('{"brake": [5, 4, "rear", 1.0]}', "axle 'rear'; choose one of"),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, text, message):
    gif = tmp_path / "episode.gif"
    argv = ["evaluate", "--env", V1, "--controller", "zero", "--out", str(tmp_path / "out")]
    assert cli.main([*argv, "--options", text, "--gif", str(gif)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert err.startswith("trailer-env evaluate: error:")
    assert not gif.exists()


def test_gif_every_must_be_positive(tmp_path, capsys):
    argv = ["evaluate", "--env", V1, "--controller", "zero", "--out", str(tmp_path)]
    assert cli.main([*argv, "--gif", str(tmp_path / "a.gif"), "--gif-every", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--gif-every 0" in err


def test_parse_options_lists_become_tuples_road_an_array():
    opts = parse_options(json.dumps({**BRAKE_IN_TURN, "gust": [1, 2, 3e3], "road": [0.0, 0.001]}))
    assert opts["brake"] == (5, 4, "drive", 1.0)
    assert opts["gust"] == (1, 2, 3e3)
    assert isinstance(opts["road"], np.ndarray) and opts["road"].dtype == float
    assert parse_options(json.dumps({"brake": [1, 2, [0.1, 0.2, 0.3]]}))["brake"] == (1, 2, (0.1, 0.2, 0.3))


def test_write_gif_is_atomic_and_keeps_highlight_colours(tmp_path):
    frames = [np.full((40, 60, 3), 250, np.uint8) for _ in range(3)]
    frames[1][10:12, 10:12] = (255, 0, 255)  # a few magenta pixels (a locked axle) in one frame
    path = write_gif(tmp_path / "x.gif", frames, 0.2)
    assert [p.name for p in tmp_path.iterdir()] == ["x.gif"]
    with Image.open(path) as im:
        assert im.n_frames == 3 and im.info["duration"] == 200
        im.seek(1)
        assert im.convert("RGB").getpixel((10, 10)) == (255, 0, 255)
    with pytest.raises(ValueError, match="no frames"):
        write_gif(tmp_path / "y.gif", [], 0.2)
    assert [p.name for p in tmp_path.iterdir()] == ["x.gif"]


@pytest.mark.filterwarnings("ignore:.*render_mode")
def test_frame_recorder_needs_rgb_array_and_positive_every():
    import gymnasium as gym

    with pytest.raises(ValueError, match="every"):
        FrameRecorder(gym.make(V1, render_mode="rgb_array"), 0)
    rec = FrameRecorder(gym.make(V1), 2)
    with pytest.raises(ValueError, match="rgb_array"):
        rec.reset(seed=0)
