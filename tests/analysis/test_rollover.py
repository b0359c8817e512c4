"""Rollover thresholds and the regulatory manoeuvres of the built truck."""

from __future__ import annotations

import dataclasses

import pytest

from trailer_env.analysis import rollover as ro
from trailer_env.physics.built import US_5AXLE_53FT_VAN_BUILT as BUILT
from trailer_env.physics.built import load_from_density
from trailer_env.physics.truck import empty, uniform
from trailer_env.physics.yawroll_params import yawroll_vehicle


def veh(payload, rho, built=BUILT):
    return yawroll_vehicle(built, load_from_density(built, payload, rho))


LADEN_FULL_CUBE = veh(uniform(BUILT.truck), 150.0)  # 21 t of light freight up to the roof
LADEN_DENSE = veh(uniform(BUILT.truck), 500.0)
EMPTY = veh(empty(BUILT.truck), 200.0)


def test_rigid_vehicle_limit():
    """Suspensions, tyres and the fifth wheel made rigid: the threshold tends to the rigid
    vehicle's ``sum Fz T/2 / (W h)`` (``T / 2h`` for one track)."""
    stiff_groups = tuple(
        dataclasses.replace(g, suspension_roll_stiffness=1e8, tyre_vertical_stiffness=1e8)
        for g in BUILT.groups
    )
    stiff = BUILT.replace(groups=stiff_groups, coupling_roll_stiffness=1e9)
    v = veh(uniform(BUILT.truck), 250.0, stiff)
    assert ro.static_rollover_threshold(v).srt == pytest.approx(ro.rigid_threshold(v), rel=5e-3)
    # compliance lowers it: SRT about 75-85 % of the rigid value
    soft = veh(uniform(BUILT.truck), 250.0)
    assert 0.7 < ro.static_rollover_threshold(soft).srt / ro.rigid_threshold(soft) < 0.9


@pytest.mark.parametrize("v", [LADEN_FULL_CUBE, LADEN_DENSE, EMPTY], ids=["full-cube", "dense", "empty"])
def test_static_threshold_agrees_with_the_plant_ramp(v):
    """The quasi-static roll equations and a slow steady-turn ramp of the nonlinear plant give
    the same threshold (the ramp's dynamics lift it by a little)."""
    static = ro.static_rollover_threshold(v).srt
    ramp, _ = ro.ramp_rollover_threshold(v, steer_rate=0.001)
    assert static <= ramp <= static * 1.04


def test_laden_threshold_in_the_published_range():
    """A laden 53 ft van: 0.30-0.40 g (Winkler & Ervin 1999; the PBS and NZ limit is 0.35 g);
    dense freight and the empty van higher; the cg height sets the order."""
    full_cube = ro.static_rollover_threshold(LADEN_FULL_CUBE).srt
    assert 0.30 <= full_cube <= 0.40
    assert full_cube < ro.static_rollover_threshold(LADEN_DENSE).srt < ro.static_rollover_threshold(EMPTY).srt


def test_j_turn_rolls_a_high_laden_van_over_only_when_fast():
    """FMVSS 136 J-turn without stability control: the laden full-cube van rolls over when
    entered at 35 mph, not at 20 mph (the regulation's lowest speed), and keeps the tractor in
    the lane then."""
    slow = ro.j_turn(LADEN_FULL_CUBE, 20 * ro.MPH)
    fast = ro.j_turn(LADEN_FULL_CUBE, 35 * ro.MPH)
    assert not slow.rolled_over and slow.in_lane
    assert fast.rolled_over
    assert not ro.j_turn(EMPTY, 30 * ro.MPH).rolled_over


def test_brake_in_curve_abs_passes_and_missing_abs_fails():
    """FMVSS 121 S5.3.6 on the wet 500 ft curve at 75 % of the drive-through speed: with ABS
    the laden truck stops in the 12 ft lane; without ABS the locked drive tandem jackknifes it
    out of the lane."""
    v = veh(uniform(BUILT.truck), 250.0)
    speed = min(30 * ro.MPH, 0.75 * ro.drive_through_speed(v))
    ok = ro.brake_in_curve(v, speed, "ok")
    none = ro.brake_in_curve(v, speed, "none")
    assert ok.in_lane and ok.peak_articulation < 0.1
    assert not none.in_lane and none.peak_articulation > 0.2


@pytest.mark.parametrize("v", [LADEN_FULL_CUBE, LADEN_DENSE, EMPTY], ids=["full-cube", "dense", "empty"])
def test_closed_form_threshold_agrees_with_the_exact_equations(v):
    """The small-angle piecewise-linear threshold (the draw's) and the displacement-control
    solution of the exact roll equations agree to 2 %, and name the same first lift-off."""
    from trailer_env.physics.srt import rollover_threshold

    srt, first = rollover_threshold(v)
    exact = ro.static_rollover_threshold(v)
    assert srt == pytest.approx(exact.srt, rel=0.02)
    assert first == exact.first_lift


def test_the_srt_table_of_docs_truck_md_is_the_commands_output(capsys):
    """docs/truck.md's static rollover table is what ``trailer-env pbs --srt`` prints; the laden
    full-cube van lies in the published 0.30-0.40 g and above the PBS limit of 0.35 g."""
    from pathlib import Path

    from trailer_env import cli
    from trailer_env.analysis.rollover import SRT_LIMIT, srt_markdown, srt_table

    rows = srt_table()
    assert cli.main(["pbs", "--srt"]) == 0
    printed = capsys.readouterr().out
    assert printed == srt_markdown(rows)
    doc = (Path(__file__).resolve().parents[2] / "docs" / "truck.md").read_text()
    assert printed in doc
    full_cube = next(r for r in rows if r.label == "21 t full-cube")
    assert 0.30 <= full_cube.srt <= 0.40 and full_cube.srt >= SRT_LIMIT
    assert [r.srt for r in rows[1:5]] == sorted(r.srt for r in rows[1:5])  # denser freight sits lower
    assert all(abs(r.srt_closed_form - r.srt) <= 0.02 * r.srt and r.srt < r.rigid for r in rows)


@pytest.mark.parametrize(
    "argv, in_lane, rolled",
    [
        (["--manoeuvre", "j-turn", "--speed", "13.4"], False, True),
        (["--manoeuvre", "brake-in-curve", "--speed", "13.4", "--abs-state", "drive_fault"], False, False),
        (["--manoeuvre", "brake-in-curve", "--speed", "13.4"], True, False),
    ],
)
def test_simulate_runs_the_regulatory_manoeuvres(argv, in_lane, rolled, tmp_path, capsys):
    """``trailer-env simulate`` runs the J-turn and the brake-in-curve stop on the v2 truck and
    writes its files; the laden J-turn at 30 mph rolls over, a drive-tandem ABS fault leaves the
    lane and working ABS stays in it (docs/figures.md)."""
    import json

    from trailer_env import cli

    out = tmp_path / "run"
    assert cli.main(["simulate", *argv, "--duration", "8", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert (s["in_lane"], s["rolled_over"]) == (in_lane, rolled)
    assert (out / "manoeuvre.png").stat().st_size > 0
    header = (out / "manoeuvre.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "speed", "articulation"] and "ltr_trailer" in header
    capsys.readouterr()
    assert cli.main(["simulate", *argv, "--steer-deg", "2", "--out", str(out)]) == 2  # bad input
    assert "--steer-deg would be ignored" in capsys.readouterr().err


def test_the_cli_names_the_manoeuvres_and_loads_of_the_analysis():
    from trailer_env import cli_simulate
    from trailer_env.analysis import built_manoeuvres as bm

    assert cli_simulate.BUILT_MANOEUVRES == bm.MANOEUVRES and cli_simulate.BUILT_LOADS == tuple(bm.LOADS)
