"""The ``trailer-env`` console script (agents.cli; physics subcommands in trailer_env.cli)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from agents import cli
from trailer_env import cli as physics_cli
from trailer_env import cli_simulate
from trailer_env.physics import linear
from trailer_env.physics.inertia import scale_tractor_inertia, scale_trailer_inertia
from trailer_env.physics.presets import get_preset


def _strict_json(text: str):
    def no_constant(name):  # NaN / Infinity are not JSON
        raise AssertionError(f"invalid JSON constant {name}")

    return json.loads(text, parse_constant=no_constant)


def test_analyze_json_schema_and_values(capsys):
    assert cli.main(["analyze", "--preset", "thesis-mack", "--speeds", "4,10,25", "--json"]) == 0
    out = _strict_json(capsys.readouterr().out)
    assert {"preset", "critical_speed", "critical_mode", "results"} <= set(out)
    assert out["preset"] == "thesis-mack"
    p = get_preset("thesis-mack")
    cs = linear.critical_speed(p)
    assert out["critical_speed"] == pytest.approx(cs.speed, rel=1e-12)
    assert out["critical_speed"] == pytest.approx(19.25, abs=0.01)
    assert out["critical_mode"] == "divergent"
    assert [r["speed"] for r in out["results"]] == [4.0, 10.0, 25.0]
    for r in out["results"]:
        assert set(r) >= {
            "speed",
            "eigenvalues",
            "stable",
            "articulation_per_steer",
            "yaw_rate_per_steer",
            "lateral_acceleration_per_steer",
        }
        lam = linear.eigenvalues(p, r["speed"])
        got = np.array([complex(re, im) for re, im in r["eigenvalues"]])
        assert all(len(pair) == 2 for pair in r["eigenvalues"])
        np.testing.assert_allclose(got, lam, rtol=1e-12)
        g = linear.steady_state_gains(p, r["speed"])
        assert r["articulation_per_steer"] == pytest.approx(g.articulation_per_steer, rel=1e-12)
        assert r["yaw_rate_per_steer"] == pytest.approx(g.yaw_rate_per_steer, rel=1e-12)
        assert r["lateral_acceleration_per_steer"] == pytest.approx(r["speed"] * g.yaw_rate_per_steer)
        assert r["stable"] is (r["speed"] < cs.speed)


def test_analyze_json_nan_becomes_null(capsys):
    # the car check has no trailer: the articulation gain is NaN and there is no critical speed
    assert cli.main(["analyze", "--preset", "thesis-car-check", "--speeds", "20", "--json"]) == 0
    text = capsys.readouterr().out
    assert "NaN" not in text
    out = _strict_json(text)
    assert out["critical_speed"] is None and out["critical_mode"] is None
    assert out["results"][0]["articulation_per_steer"] is None
    assert out["results"][0]["yaw_rate_per_steer"] == pytest.approx(
        linear.steady_state_gains(get_preset("thesis-car-check"), 20.0).yaw_rate_per_steer
    )


def test_analyze_table(capsys):
    assert cli.main(["analyze", "--preset", "thesis-mack", "--speeds", "10,25"]) == 0
    out = capsys.readouterr().out
    assert "critical speed 19.25 m/s (divergent)" in out
    rows = [ln.split() for ln in out.splitlines() if ln.strip()[:2] in ("10", "25")]
    assert [r[1] for r in rows] == ["yes", "NO"]


def test_simulate_writes_csv_and_png(tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(
        [
            "simulate",
            "--preset",
            "thesis-mack",
            "--manoeuvre",
            "lane-change",
            "--speed",
            "15",
            "--steer-deg",
            "0.5",
            "--duration",
            "4",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0] == "t,x_tractor,y_tractor,x_hitch,y_hitch,x_trailer,y_trailer,articulation"
    assert len(lines) == 1 + 401
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data[-1, 0] == pytest.approx(4.0) and data[-1, 1] == pytest.approx(60.0, abs=0.01)
    assert data[:, 2].max() > 0.05  # it did change lane to the left
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out


def test_inertia_json(capsys):
    assert cli.main(["inertia", "--json"]) == 0
    out = _strict_json(capsys.readouterr().out)
    for name, res, thesis in (
        ("tractor", scale_tractor_inertia(), 0.129),
        ("trailer", scale_trailer_inertia(), 0.98),
    ):
        row = out[name]
        assert row["thesis_value"] == thesis
        assert row["inertia"] == pytest.approx(res.inertia)
        assert row["inertia"] == pytest.approx(thesis, rel=0.02)
        assert row["period_mean"] == pytest.approx(res.period_mean)
        assert row["inertia_se"] > 0 and row["inertia_trial_std"] > row["inertia_se"]
    assert cli.main(["inertia"]) == 0
    assert "0.129" in capsys.readouterr().out


_NL = ["simulate", "--model", "nonlinear"]
_TURN = ["--manoeuvre", "constant-turn", "--speed", "10", "--steer-deg", "1", "--out", "x"]
_LIN = ["simulate", *_TURN]


@pytest.mark.parametrize(
    "argv, words",
    [
        (["analyze", "--preset", "nope"], ["nope", "thesis-mack", "thesis-scale-1-14"]),
        (["analyze", "--speeds", "4,-3"], ["-3", "(0, 100]"]),
        (["analyze", "--speeds", "4,x"], ["'x'", "not a number"]),
        (["analyze", "--speeds", "4,,10"], ["4,,10", "comma-separated"]),
        (
            ["simulate", "--manoeuvre", "lane-change", "--speed", "0", "--steer-deg", "1", "--out", "x"],
            ["speed '0'", "(0, 100]"],
        ),
        (
            ["simulate", "--manoeuvre", "slalom", "--speed", "5", "--steer-deg", "1", "--out", "x"],
            ["slalom", "constant-turn", "lane-change"],
        ),
        (
            ["simulate", "--manoeuvre", "lane-change", "--speed", "5", "--steer-deg", "90", "--out", "x"],
            ["90", "[-45, 45]"],
        ),
        (
            [*_NL, "--manoeuvre", "lane-change", "--speed", "100", "--steer-deg", "1", "--out", "x"],
            ["speed 100 m/s", "nonlinear model", "(0, 40] m/s"],
        ),
        (
            [*_NL, "--manoeuvre", "lane-change", "--speed", "40.5", "--steer-deg", "1", "--out", "x"],
            ["speed 40.5 m/s", "(0, 40] m/s"],
        ),
        (["simulate", "--speed", "5"], ["required", "--manoeuvre"]),
        (
            [*_LIN, "--duration", "5", "--t0", "10"],
            ["--t0 10 s is not before the end of the run", "[0, 5) s"],
        ),
        ([*_LIN, "--mu", "0.3", "--tyre", "magic"], ["--tyre, --mu apply only to the nonlinear model"]),
        ([*_LIN, "--brake-axle", "drive"], ["--brake-axle applies only to the nonlinear model"]),
        ([*_NL, *_TURN, "--brake-time", "1"], ["--brake-time needs --brake-axle"]),
        (
            [*_NL, *_TURN, "--duration", "5", "--brake-axle", "drive", "--brake-time", "5"],
            ["--brake-time 5 s", "[0, 5)"],
        ),
        ([*_NL, *_TURN, "--duration", "1", "--brake-axle", "drive"], ["--brake-time 2 s", "[0, 1) s"]),
        (
            [*_LIN, "--duration", "1.2", "--dt", "0.5"],
            ["--duration 1.2 s is not a whole number of --dt 0.5 s"],
        ),
        (["nope"], ["'nope'", "simulate"]),
    ],
)
def test_bad_input_exit_code_2(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x").exists()


def test_bad_profile_option_exit_code_2(capsys, tmp_path):
    rc = cli.main(
        [
            "simulate",
            "--manoeuvre",
            "constant-turn",
            "--speed",
            "5",
            "--steer-deg",
            "1",
            "--period",
            "3",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 2
    assert "period" in capsys.readouterr().err


@pytest.mark.parametrize("module", ["agents.cli", "trailer_env.cli"])
def test_console_script_bad_preset_no_traceback(module):
    proc = subprocess.run(
        [sys.executable, "-m", module, "analyze", "--preset", "nope"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "nope" in proc.stderr and "thesis-mack" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_register_subcommand(monkeypatch, capsys):
    monkeypatch.setattr(physics_cli, "SUBCOMMANDS", list(physics_cli.SUBCOMMANDS))

    def add_hello_parser(subparsers):
        p = subparsers.add_parser("hello")
        p.add_argument("--n", type=int, default=1)
        p.set_defaults(handler=lambda args: print("hi" * args.n) or 0)
        return p

    physics_cli.register_subcommand("hello", add_hello_parser)
    for main in (cli.main, physics_cli.main):
        assert main(["hello", "--n", "2"]) == 0
        assert capsys.readouterr().out.strip() == "hihi"
    with pytest.raises(ValueError, match="already registered"):
        physics_cli.register_subcommand("analyze", add_hello_parser)


def test_simulate_model_dispatch(monkeypatch, tmp_path):
    calls = []
    real = cli_simulate.SIMULATORS["linear"]
    monkeypatch.setitem(cli_simulate.SIMULATORS, "linear", lambda p, a: calls.append(a.model) or real(p, a))
    assert (
        cli.main(
            [
                "simulate",
                "--manoeuvre",
                "constant-turn",
                "--speed",
                "5",
                "--steer-deg",
                "1",
                "--duration",
                "1",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert calls == ["linear"]


def test_figures(tmp_path, capsys):
    assert cli.main(["figures", "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(
        [
            "root_locus_thesis-mack.png",
            "root_locus_thesis-scale-1-14.png",
            "fig_B-1_lane_change_4ms.png",
            "fig_B-2_lane_change_15ms.png",
            "fig_B-3_lane_change_25ms.png",
            "fig_B-4_constant_turn_15ms.png",
            "similitude.md",
            "nonlinear_B-4_comparison.png",
            "nonlinear_jackknife_braking.png",
        ]
    )
    for name in names:
        if name.endswith(".png"):
            size = (tmp_path / name).stat().st_size
            assert 10_000 < size < 400_000
    assert "| C_t/F_zt |" in (tmp_path / "similitude.md").read_text()
    assert capsys.readouterr().out.count("wrote ") == len(names)


def test_train_subcommand_hands_over_to_train_py(capsys):
    assert cli.main(["train", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--total-timesteps" in out and "--resume" in out


def test_train_subcommand_calls_training_train(monkeypatch):
    from agents.training import run
    from agents.training.args import Args

    seen = []
    monkeypatch.setattr(run, "train", lambda args: seen.append(args) or {})
    assert cli.main(["train", "--seed", "3", "--total-timesteps", "64"]) == 0
    (args,) = seen
    assert isinstance(args, Args) and (args.seed, args.total_timesteps) == (3, 64)
    assert args.num_envs == Args.num_envs  # the other fields keep train.py's defaults
    assert cli.main(["train", "--seed", "x"]) == 2 and len(seen) == 1


def _simulate(tmp_path, *argv):
    return cli.main(["simulate", *argv, "--out", str(tmp_path)])


def test_simulate_linear_above_critical_speed_stops_at_the_validity_bound(tmp_path, capsys):
    """Once a hang in solve_ivp (30 m/s) or a 19,000 deg articulation (25 m/s) with exit 0."""
    for speed in ("25", "30"):
        rc = _simulate(
            tmp_path, "--manoeuvre", "constant-turn", "--speed", speed, "--steer-deg", "1", "--duration", "30"
        )
        assert rc == 0
        out = capsys.readouterr().out
        assert "linear (small-angle) model is not valid beyond; integration stopped" in out
        assert "|articulation| crossed 15 deg" in out
        summary = _strict_json((tmp_path / "summary.json").read_text())
        assert summary["duration_s"] < 30.0 and summary["peak_articulation_deg"] <= 30.0
        assert "not valid beyond" in summary["stop_reason"]
        assert {"articulation_15deg_time_s", "articulation_30deg_time_s"} <= set(summary)
        data = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
        assert np.all(np.isfinite(data)) and np.abs(np.degrees(data[:, 7])).max() <= 30.0 + 1e-9


def test_simulate_nonlinear_readme_jackknife_reports_time_and_class(tmp_path, capsys):
    argv = (
        "--model nonlinear --tyre fiala --mu 0.3 --brake-axle drive --brake-time 3 --manoeuvre constant-turn"
    )
    rc = _simulate(tmp_path, *argv.split(), "--speed", "25", "--steer-deg", "1", "--duration", "8")
    assert rc == 0
    out = capsys.readouterr().out
    assert "stability event: tractor_jackknife, its criterion met at 4.290 s" in out
    assert "|articulation| crossed 15 deg at 3.749 s, 30 deg at 4.177 s" in out
    summary = _strict_json((tmp_path / "summary.json").read_text())
    assert summary["event"] == "tractor_jackknife" and summary["event_time_s"] == pytest.approx(4.29)
    assert summary["articulation_30deg_time_s"] == pytest.approx(4.177, abs=1e-3)


def test_simulate_nonlinear_steer_beyond_the_lock_is_adjusted_with_a_warning(tmp_path, capsys):
    rc = _simulate(
        tmp_path, "--model", "nonlinear", "--manoeuvre", "lane-change", "--speed", "10", "--steer-deg", "-45"
    )
    assert rc == 0
    captured = capsys.readouterr()
    assert captured.err.strip().splitlines() == [
        "trailer-env simulate: warning: steer angle -45 deg adjusted to -40 deg "
        "(the nonlinear model's steering lock, allowed [-40, 40] deg)"
    ]
    assert "steer -40 deg" in captured.out


def test_simulate_non_finite_state_exit_1_one_line(tmp_path, capsys, monkeypatch):
    from trailer_env.analysis import nonlinear_manoeuvres as nm

    monkeypatch.setattr(nm, "rk4_step", lambda x, *a: x * np.nan)
    rc = _simulate(
        tmp_path / "o",
        "--model",
        "nonlinear",
        "--manoeuvre",
        "lane-change",
        "--speed",
        "10",
        "--steer-deg",
        "1",
    )
    assert rc == 1
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "trailer-env simulate: error: the nonlinear model's state became non-finite at t = 0.010 s "
        "(speed 10 m/s, mu 0.8); simulation stopped"
    ]
    assert not (tmp_path / "o").exists()


def test_simulate_help_states_the_bounds_and_the_steer_adjustment(capsys):
    from trailer_env.analysis.nonlinear_manoeuvres import MAX_SPEED
    from trailer_env.physics.nonlinear import PlantConfig

    assert cli.main(["simulate", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"(0, {MAX_SPEED:g}] nonlinear" in text
    assert (
        f"beyond its {math.degrees(PlantConfig().steer_max):g} deg steering lock to the lock, with a warning"
        in text
    )


def test_analyze_truck_preset_reports_the_payload_range():
    import json as _json

    from trailer_env.physics import truck

    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.cli",
            "analyze",
            "--preset",
            "us-5axle-53ft-van",
            "--speeds",
            "20",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    report = _json.loads(proc.stdout)
    assert report["preset"] == "us-5axle-53ft-van" and report["critical_speed"] is None
    want = truck.stability_table(truck.US_5AXLE_53FT_VAN)
    assert [r["critical_speed"] for r in report["payload_stability"]] == [r["critical_speed"] for r in want]
    assert any(r["mode"] == "oscillatory" for r in report["payload_stability"])


def test_console_script_builds_without_the_rl_extra():
    """With stable-baselines3, torch and matplotlib hidden (the core install), ``trailer-env``
    builds its parser and runs the physics commands; ``train`` says which extra it needs."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "for m in ('stable_baselines3', 'torch', 'matplotlib'): sys.modules[m] = None\n"
        "from agents.cli import main\n"
        "codes = [main(['analyze', '--preset', 'thesis-mack', '--speeds', '10,25']), main(['inertia']),\n"
        "         main(['train', '--total-timesteps', '10'])]\n"
        "print(codes)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[0, 0, 2]"
    assert "torch is not installed; training needs the rl extra" in proc.stderr
