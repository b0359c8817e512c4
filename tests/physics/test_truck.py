"""The road-legal truck (physics/truck.py) and steady turning (physics/steady.py)."""

import math

import numpy as np
import pytest

from trailer_env.physics import linear, steady
from trailer_env.physics import nonlinear as nl
from trailer_env.physics import truck as T
from trailer_env.physics.params import G
from trailer_env.physics.tyres import fiala_lateral

TRUCK = T.US_5AXLE_53FT_VAN


# ------------------------------------------------------------------------------ the vehicle
def test_truck_tyre_law_matches_the_sourced_coefficients():
    """Ky/Fz about 7.7 per rad at 5 kN falling to 7.1 at 45 kN (MF 5.2, 315/80R22.5)."""
    assert TRUCK.tyre.stiffness(5e3) / 5e3 == pytest.approx(7.7, abs=0.05)
    assert TRUCK.tyre.stiffness(45e3) / 45e3 == pytest.approx(7.1, abs=0.05)
    assert TRUCK.tyre.stiffness(0.0) == 0.0


def test_full_legal_load_meets_the_axle_limits():
    """21 t on the front 12 m of the deck: GCW within 36,287 kg; steer axle near 5,443 kg (FHWA)."""
    p = T.loaded_vehicle(TRUCK, T.Payload(21000.0, 5.7, 12.0))
    front, drive, trailer = (f / G for f in p.axle_loads)
    assert p.m1 + p.m2 <= 36287.0
    assert front == pytest.approx(5443.0, rel=0.03)
    assert drive <= 15422.0 * 1.01 and trailer <= 15422.0 * 1.01
    # the thesis model's static loads and the truck module's agree
    assert p.axle_loads == pytest.approx(T.static_axle_loads(TRUCK, p.m2, p.e), rel=1e-12)


def test_trailer_mass_properties_match_closed_forms():
    """Uniform and concentrated 20 t: 3.7-3.9x apart in inertia at the same mass (OpenPBS
    573,480 kg m^2 for 20 t uniform; 147,500 concentrated)."""
    t = TRUCK.trailer
    mid = 0.5 * (t.deck_front + t.deck_rear)
    m2, e, i_uniform = T.trailer_mass_properties(TRUCK, T.Payload(20000.0, mid, t.deck_length))
    _, _, i_point = T.trailer_mass_properties(TRUCK, T.Payload(20000.0, mid, 1e-6))
    assert m2 == 26500.0 and e == pytest.approx((6500 * 8.8 + 20000 * mid) / 26500)
    assert i_uniform == pytest.approx(573480.0, rel=0.05)
    assert i_point == pytest.approx(147500.0, rel=0.08)
    assert 3.5 < i_uniform / i_point < 4.0
    # parallel-axis theorem by brute force: point masses along the slab
    xs = np.linspace(mid - t.deck_length / 2, mid + t.deck_length / 2, 200001)
    slab = 20000.0 * (np.mean((xs - e) ** 2) + t.width**2 / 12)
    assert i_uniform == pytest.approx(t.tare_inertia + 6500 * (8.8 - e) ** 2 + slab, rel=1e-4)


def test_stiffness_per_unit_load_is_the_truck_range_at_every_load():
    for load in (T.empty(TRUCK), T.uniform(TRUCK), T.Payload(12000.0, 13.5, 2.0)):
        p = T.loaded_vehicle(TRUCK, load)
        for c, fz in zip((p.C_f, p.C_r, p.C_t), p.axle_loads, strict=True):
            assert 7.0 < c / fz < 7.8


def test_loads_off_the_deck_or_over_the_limits_are_rejected():
    with pytest.raises(ValueError, match="must lie in"):
        T.loaded_vehicle(TRUCK, T.Payload(1000.0, 15.0, 4.0))
    with pytest.raises(ValueError, match="payload mass"):
        T.loaded_vehicle(TRUCK, T.Payload(25000.0, 7.0, 4.0))
    with pytest.raises(ValueError, match="payload mass"):
        T.loaded_vehicle(TRUCK, T.Payload(math.nan, 7.0, 4.0))


def test_sway_needs_a_rear_load_and_normal_loads_are_stable_on_the_highway():
    """With truck tyres a normally loaded van is stable at every highway speed; a heavy load
    behind the trailer axle has an oscillatory (sway) critical speed inside the speed range."""
    for load in (T.empty(TRUCK), T.uniform(TRUCK), T.Payload(21000.0, 6.5, 8.0)):
        assert linear.critical_speed(T.loaded_vehicle(TRUCK, load), u_max=45.0).speed is None
    cs = linear.critical_speed(T.loaded_vehicle(TRUCK, T.Payload(12000.0, 14.0, 2.0)))
    assert cs.mode == "oscillatory" and 15.0 < cs.speed < 30.0


# ------------------------------------------------------------------------------ steady turning
@pytest.mark.parametrize("load", [T.empty(TRUCK), T.uniform(TRUCK)])
def test_low_speed_steady_turn_is_the_kinematic_one(load):
    """U -> 0: psi = -(e + h + d - b) kappa and the trailer axle runs
    kappa (b d - d^2/2 + (e+h)^2/2) inside (closed form from the turning radii)."""
    p = T.loaded_vehicle(TRUCK, load)
    kappa = 1 / 50.0
    s = steady.steady_turn(p, 0.5, kappa)
    L2 = p.e + p.h
    assert s.articulation == pytest.approx(-(L2 + p.d - p.b) * kappa, rel=1e-3)
    assert s.trailer_offset == pytest.approx(kappa * (p.b * p.d - p.d**2 / 2 + L2**2 / 2), rel=1e-3)
    assert s.steer == pytest.approx((p.a + p.b) * kappa, rel=1e-3)


def test_fiala_secant_factor_reproduces_the_tyre_force():
    fz, C, mu = 50e3, 380e3, 0.5
    for rho in (0.01, 0.3, 0.7, 0.95):
        f = steady.fiala_secant_factor(rho)
        tan_alpha = rho * mu * fz / (f * C)  # slip that the secant stiffness needs
        assert -fiala_lateral(tan_alpha, fz, C, mu) == pytest.approx(rho * mu * fz, rel=1e-12)
    assert steady.fiala_secant_factor(0.0) == 1.0
    with pytest.raises(ValueError):
        steady.fiala_secant_factor(1.0)


def test_no_steady_turn_beyond_friction():
    p = T.loaded_vehicle(TRUCK, T.empty(TRUCK))
    s = steady.steady_turn(p, 25.0, 1 / 200.0, mu=0.25)  # 3.1 m/s^2 > 0.25 g
    assert not s.feasible and math.isinf(s.trailer_offset)


def test_steady_turn_matches_the_nonlinear_model_settled_on_the_bend():
    """Independent oracle: the nonlinear plant (Fiala, exact kinematics), steered with the
    steady road-wheel angle, settles at the articulation steady_turn predicts."""
    p = T.loaded_vehicle(TRUCK, T.Payload(8000.0, 7.5, 6.0))
    U, kappa, mu = 22.0, 1 / 400.0, 0.5
    s = steady.steady_turn(p, U, kappa, mu=mu)
    cfg = nl.PlantConfig(tyre="fiala", mu=mu)
    P = nl.plant_vector(p, cfg)
    x = nl.straight_state(U)
    x[nl.NLState.DELTA] = s.steer
    u = nl.make_input(s.steer)
    for _ in range(300):  # 30 s: every mode has settled
        x = nl.rk4_step(x, u, P, cfg.tyre_id, 0.1, 5)
    assert x[nl.NLState.R1] / U == pytest.approx(kappa, rel=0.02)
    assert x[nl.NLState.PSI] == pytest.approx(s.articulation, rel=0.02)
    # trailer-axle offset of the settled state, the env's definition with epsi = -body slip
    l_rear, beta = p.d + p.e + p.h, math.atan2(x[nl.NLState.V], x[nl.NLState.U])
    offset = l_rear * beta - (p.e + p.h) * x[nl.NLState.PSI] - 0.5 * kappa * l_rear**2
    assert offset == pytest.approx(s.trailer_offset, rel=0.05)
    # ... which the linear-tyre steady state misses by more than that tolerance
    lin = steady.steady_turn(p, U, kappa)
    assert abs(lin.trailer_offset - offset) > 0.1 * abs(offset)


def test_stability_table_covers_the_payload_range():
    rows = T.stability_table(TRUCK)
    assert rows[0]["payload_mass"] == 0.0 and rows[0]["critical_speed"] is None
    unstable = [r for r in rows if r["critical_speed"] is not None]
    assert unstable and all(r["mode"] == "oscillatory" and r["payload_cg"] >= 12.0 for r in unstable)
    # the further back the load, the lower the sway speed
    heavy = [r["critical_speed"] for r in rows if r["payload_mass"] == 21000.0 and r["critical_speed"]]
    assert heavy == sorted(heavy, reverse=True)


@pytest.mark.parametrize("name", ["truck", "pbs"])
def test_docs_truck_tables_are_generated_from_the_code(name):
    """Each generated block of docs/truck.md: the load cases and stability table of
    ``physics/truck.py``, and the PBS-style table of ``analysis/pbs.py`` (about 4 s)."""
    from pathlib import Path

    from trailer_env.analysis import pbs

    generate = {
        "truck": lambda: T.markdown_tables(TRUCK),
        "pbs": lambda: pbs.markdown_table(pbs.pbs_table(TRUCK)),
    }
    text = (Path(__file__).resolve().parents[2] / "docs" / "truck.md").read_text()
    start = f"<!-- generated: {name} -->\n"
    begin = text.index(start) + len(start)
    block = text[begin : text.index("<!-- end generated -->", begin)]
    assert block == generate[name]()


def test_tyre_stiffness_of_a_float_is_the_array_path_bit_for_bit():
    """A float load takes numpy's scalar path (the same ufuncs); it must give the array's bits,
    for no load, negative loads (clamped to 0) and nan (propagated) too."""
    law = T.TRUCK_TYRE
    loads = np.concatenate([np.random.default_rng(2).uniform(-1e4, 1.2e5, 2000), [0.0, -0.0, 1e-300]])
    batch = law.stiffness(loads)
    for fz, ref in zip(loads.tolist(), batch.tolist(), strict=True):
        got = law.stiffness(fz)
        assert type(got) is float and got == ref and math.copysign(1, got) == math.copysign(1, ref)
    assert math.isnan(law.stiffness(float("nan")))
