"""Controllers: LQR closed forms, schedule checks, the Riccati cost test, straight-lane keeping."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from agents.controllers.lqr import LQRController, controllability_rank, dlqr, nominal_vehicle, steady_state
from agents.loading import load_controller
from trailer_env.physics.linear import LaneState
from trailer_env.physics.payload import full_uniform_payload
from trailer_env.physics.presets import get_preset

LINEAR, NONLINEAR = trailer_env.V0_IDS


@pytest.fixture(scope="module")
def lqr() -> LQRController:
    return LQRController()


def test_scalar_integrator_closed_form():
    # x+ = x + b u, cost q x^2 + r u^2:  P = (q + sqrt(q^2 + 4 q r / b^2)) / 2, K = b P / (r + b^2 P)
    for q, r, b in ((1.0, 1.0, 1.0), (2.0, 0.5, 0.1), (0.3, 7.0, 2.0)):
        K, P, eig = dlqr(np.array([[1.0]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))
        P_cf = 0.5 * (q + np.sqrt(q * q + 4.0 * q * r / b**2))
        assert P[0, 0] == pytest.approx(P_cf, rel=1e-12)
        assert K[0, 0] == pytest.approx(b * P_cf / (r + b * b * P_cf), rel=1e-12)
        assert eig[0].real == pytest.approx(1.0 - b * K[0, 0], rel=1e-12)


def test_scalar_unstable_closed_form():
    # x+ = a x + u with q = 0: the minimum-energy stabiliser moves the pole to 1/a, P = r (a^2 - 1)
    a, r = 1.5, 2.0
    K, P, eig = dlqr(np.array([[a]]), np.array([[1.0]]), np.array([[0.0]]), np.array([[r]]))
    assert P[0, 0] == pytest.approx(r * (a * a - 1.0), rel=1e-10)
    assert abs(eig[0]) == pytest.approx(1.0 / a, rel=1e-10)


def test_controllability_rank_toy():
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    assert controllability_rank(A, np.array([[0.0], [0.1]])) == 2
    assert controllability_rank(np.eye(2), np.array([[1.0], [0.0]])) == 1


def test_nominal_design_vehicle_is_the_full_uniform_load():
    full = get_preset("thesis-mack")
    v = nominal_vehicle()
    assert v.m2 == pytest.approx(full.m2)
    assert v.e == pytest.approx(full_uniform_payload(full).length / 2)


def test_every_grid_speed_controllable_and_stable(lqr):
    assert lqr.speeds[0] <= 8.0 and lqr.speeds[-1] >= 30.0  # the env's speed range
    assert np.allclose(np.diff(lqr.speeds), 1.0)
    for d in lqr.grid:
        _, _, Ad, Bd = lqr.plant(d.speed)
        assert controllability_rank(Ad, Bd[:, [0]]) == 7
        assert np.abs(d.eigs).max() < 1.0, d.speed
    K, P, eigs = lqr.design(20.0)
    assert K.shape == (1, 7) and P.shape == (7, 7) and np.all(np.abs(eigs) < 1)
    assert np.allclose(P, P.T) and np.linalg.eigvalsh(P).min() > 0


def test_steady_state_holds_the_bend(lqr):
    A, B, _, _ = lqr.plant(15.0)
    Nx, Nu = steady_state(A, B)
    kappa = 1 / 300.0
    xdot = A @ (Nx * kappa) + B[:, 0] * Nu * kappa + B[:, 1] * kappa
    assert np.allclose(xdot, 0.0, atol=1e-12)
    assert Nx[LaneState.EY] == 0.0 and Nx[LaneState.R1] == pytest.approx(15.0)


def test_predict_protocol(lqr):
    env = gym.make(LINEAR)
    obs, _ = env.reset(seed=1_000_001)
    a, state = lqr.predict(obs)
    assert a.shape == (1,) and a.dtype == np.float32 and state is None
    ab, _ = lqr.predict(np.stack([obs, obs * 0, obs]))
    assert ab.shape == (3, 1) and np.all(np.abs(ab) <= 1) and ab[0, 0] == a[0]


def test_v1_reconstruction_exact_on_linear_nominal(lqr):
    env = gym.make(LINEAR)
    full = get_preset("thesis-mack")
    pl = full_uniform_payload(full)
    obs, _ = env.reset(
        seed=1,
        options={
            "speed": 17.0,
            "payload_mass": pl.mass,
            "payload_front": 0.0,
            "payload_length": pl.length,
            "gust": None,
            "curvature": 0.002,
            "ey0": 0.2,
            "psi0": 0.01,
        },
    )
    for _ in range(60):
        a, _ = lqr.predict(obs)
        obs, _, te, _, info = env.step(a)
        v_hat = lqr.estimate_state(obs[None])[0, LaneState.V1]
        assert v_hat == pytest.approx(info["state"]["v"], abs=2e-5)  # float32 observation


@pytest.mark.parametrize("speed", [12.0, 20.0, 27.0])
def test_riccati_cost_equals_measured_cost(lqr, speed):
    """Quadratic cost summed along the linear env's own transitions = x0' P x0."""
    full = get_preset("thesis-mack")
    pl = full_uniform_payload(full)
    env = gym.make(LINEAR, max_episode_steps=2000)
    x0 = {"ey0": 0.05, "epsi0": 0.004, "psi0": -0.003}
    _, info = env.reset(
        seed=0,
        options={
            "speed": speed,
            "payload_mass": pl.mass,
            "payload_front": 0.0,
            "payload_length": pl.length,
            "curvature": 0.0,
            "gust": None,
            **x0,
        },
    )
    K, P, _ = lqr.design(speed)
    x = lqr.state_vector(info["state"])
    J_riccati = float(x @ P @ x)
    J = 0.0
    cmax = env.unwrapped.config.steer_cmd_max
    for _ in range(2000):
        x = lqr.state_vector(info["state"])
        u = float(-(K @ x)[0])
        assert abs(u) < cmax  # never clipped
        J += float(x @ lqr.Q @ x) + float(lqr.R[0, 0]) * u * u
        _, _, te, tr, info = env.step(np.array([u / cmax]))
        assert not te
    assert J == pytest.approx(J_riccati, rel=1e-6)


@pytest.mark.parametrize("env_id", trailer_env.ENV_IDS)
@pytest.mark.parametrize("name", ["zero", "pd", "lqr"])
def test_keeps_straight_lane_at_low_speed(env_id, name):
    ctrl = load_controller(name, env_id)
    env = gym.make(env_id)
    # v2 draws its events by scenario: "cruise" has no hazard, no brake application
    event = {"scenario": "cruise"} if trailer_env.tasks.drives_yawroll(env_id) else {"brake": None}
    obs, _ = env.reset(
        seed=1_000_002,
        options={
            "speed": 10.0,
            "curvature": 0.0,
            "gust": None,
            **({"mu": 0.9} if "Nonlinear" in env_id else {}),  # linear tyres: no friction option
            "ey0": 0.2,
            "epsi0": 0.0,
            "psi0": 0.01,
            **event,
        },
    )
    for k in range(300):
        a, _ = ctrl.predict(obs)
        obs, _, te, tr, info = env.step(a)
        assert not te, (name, k, info["termination"])
    assert tr
    if name != "zero":
        assert abs(obs[0]) < 0.05


def test_lqr_schedule_equals_np_interp_bitwise():
    from agents.controllers.lqr import LQRController

    ctl = LQRController()
    rng = np.random.default_rng(0)
    u = np.concatenate([rng.uniform(0.0, 50.0, 500), ctl.speeds, [ctl.speeds[0] - 1, ctl.speeds[-1] + 1]])
    for fast, ref in zip(ctl._schedule(u), ctl._schedule_reference(u), strict=True):
        assert np.array_equal(fast, ref)
