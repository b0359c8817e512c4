"""Accuracy of the fixed-step RK4 integrator of the nonlinear plant against a tight reference.

For the control step ``dt = 0.05 s`` and ``n_sub`` RK4 sub-steps per control step, the states
produced by :func:`trailer_env.physics.nonlinear.rk4_step` are compared at every control step with
``scipy.integrate.solve_ivp`` (DOP853, ``rtol = atol = 1e-10``) integrating the same right-hand
side over each control interval with the same held (zero-order-hold) input.

Scenarios (thesis-mack, Fiala tyres):

* ``lane-change``  10 s, one full sine period of steer, ``T = 2.5 s`` from ``t = 1 s``
  (the ISO 14791 single lane change), mu = 0.8, speed held;
* ``constant-turn`` 10 s, step steer from ``t = 1 s``, mu = 0.8, speed held;

  at 5, 15 and 30 m/s, with the steer amplitude giving a kinematic lateral acceleration of
  1.5 m/s^2, ``A = (a + b) 1.5 / U^2``, capped at 0.35 rad (5 m/s: 0.35 rad, 15 m/s:
  0.0506 rad, 30 m/s: 0.0127 rad).  30 m/s is above the preset's linear critical speed
  (19.25 m/s, divergent mode): that combination spins out in the constant turn, so its
  errors show how the integration error is amplified by an unstable motion;
* ``jackknife``: mu = 0.3, 25 m/s, steer command 0.02 rad from ``t = 0``; at ``t = 4 s`` the
  drive axle locks (``brake_drive = 1``) and the propulsion is released (``hold = 0``);
  compared over ``[0, 6] s`` (the articulation error passes 30 deg at about 5.6 s).

A last table gives the stiffness behind the choice: the eigenvalues of the Jacobian of the
right-hand side at straight running (speed free, Fiala) and the smallest ``n_sub`` for which
every ``h lambda`` of a damped mode (``h = dt / n_sub``) lies in the RK4 stability region
``|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1``.  Above ~5 m/s the stiffest mode is the steering lag
(``-1/tau = -20 1/s``); towards stand-still the tyre slip stiffness ``C / max(|u|, V_EPS)``
takes over (``V_EPS = 0.1 m/s``).

Columns: ``psi`` max articulation error [rad], ``Y`` max lateral-offset error of the tractor
cg [m], ``r1`` max tractor yaw-rate error [rad/s], ``all`` max absolute error over all nine
states (mixed units).  The recommendation is the smallest ``n_sub`` whose ``psi`` error is
below 1e-4 rad and whose ``Y`` error is below 1 mm in both 5 m/s manoeuvres.

Usage::

    python benchmarks/integration_accuracy.py [--out results.json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trailer_env.physics import jackknife as jk
from trailer_env.physics import nonlinear as nl
from trailer_env.physics.nonlinear import NLState
from trailer_env.physics.presets import THESIS_MACK

DT = 0.05  #: [s] control step
N_SUBS = (1, 2, 4, 5, 10, 20)
SPEEDS = (5.0, 15.0, 30.0)
DURATION = 10.0  #: [s]
T0 = 1.0  #: [s] steer onset
LANE_PERIOD = 2.5  #: [s] ISO 14791 single sine
AY_TARGET = 1.5  #: [m/s^2] kinematic lateral acceleration that sets the steer amplitude
STEER_CAP = 0.35  #: [rad]
RTOL = ATOL = 1e-10
PSI_TOL = 1e-4  #: [rad] recommendation criterion
Y_TOL = 1e-3  #: [m] recommendation criterion

JK_SPEED, JK_MU, JK_STEER, JK_LOCK_T, JK_END = 25.0, 0.3, 0.02, 4.0, 6.0


def steer_amplitude(speed: float) -> float:
    """Road-wheel angle of a kinematic lateral acceleration ``AY_TARGET``, capped."""
    L = THESIS_MACK.a + THESIS_MACK.b
    return min(L * AY_TARGET / speed**2, STEER_CAP)


def command(manoeuvre: str, amplitude: float, t: float) -> float:
    """Steer command at the start ``t`` of a control interval (held over the interval)."""
    if manoeuvre == "constant-turn":
        return amplitude if t >= T0 - 1e-9 else 0.0
    if manoeuvre == "lane-change":
        tau = t - T0
        return amplitude * math.sin(2 * math.pi * tau / LANE_PERIOD) if 0.0 <= tau < LANE_PERIOD else 0.0
    raise ValueError(manoeuvre)


def input_schedule(scenario: str, speed: float, duration: float) -> np.ndarray:
    """Inputs of every control interval, shape ``(n_steps, N_INPUT)``."""
    n = int(round(duration / DT))
    if scenario == "jackknife":
        rows = []
        for k in range(n):
            locked = k * DT >= JK_LOCK_T - 1e-9
            rows.append(
                nl.make_input(JK_STEER, (0.0, 1.0 if locked else 0.0, 0.0), hold=0.0 if locked else 1.0)
            )
        return np.array(rows)
    A = steer_amplitude(speed)
    return np.array([nl.make_input(command(scenario, A, k * DT)) for k in range(n)])


def reference(x0: np.ndarray, inputs: np.ndarray, P: np.ndarray, tyre) -> np.ndarray:
    """States at every control step from solve_ivp, one call per held-input interval."""
    out = [x0]
    x = x0
    for u in inputs:
        sol = solve_ivp(
            lambda _t, y, _u=u: nl.derivatives(y, _u, P, tyre),
            (0.0, DT),
            x,
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
        )
        if not sol.success:
            raise RuntimeError(sol.message)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def rk4(x0: np.ndarray, inputs: np.ndarray, P: np.ndarray, tyre, n_sub: int) -> np.ndarray:
    """States at every control step from rk4_step (works for a batch along axis 0 too)."""
    out = [x0]
    x = x0
    for u in inputs:
        x = nl.rk4_step(x, u, P, tyre, DT, n_sub)
        out.append(x)
    return np.array(out)


def errors(h: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    d = np.abs(h - ref)
    return {
        "psi": float(d[:, NLState.PSI].max()),
        "Y": float(d[:, NLState.Y].max()),
        "r1": float(d[:, NLState.R1].max()),
        "all": float(d.max()),
    }


def run() -> dict:
    p = THESIS_MACK
    cfg = nl.PlantConfig(tyre="fiala")  # mu = 0.8
    tyre = cfg.tyre_id
    P = nl.plant_vector(p, cfg)
    rows = []
    for manoeuvre in ("lane-change", "constant-turn"):
        for speed in SPEEDS:
            inputs = input_schedule(manoeuvre, speed, DURATION)
            x0 = nl.straight_state(speed)
            ref = reference(x0, inputs, P, tyre)
            for n_sub in N_SUBS:
                rows.append(
                    {
                        "scenario": manoeuvre,
                        "speed": speed,
                        "n_sub": n_sub,
                        "amplitude": steer_amplitude(speed),
                        **errors(rk4(x0, inputs, P, tyre, n_sub), ref),
                    }
                )
    # jackknife (braking) scenario
    cfg_jk = cfg.replace(mu=JK_MU)
    P_jk = nl.plant_vector(p, cfg_jk)
    inputs = input_schedule("jackknife", JK_SPEED, JK_END)
    x0 = nl.straight_state(JK_SPEED)
    ref = reference(x0, inputs, P_jk, tyre)
    k_lock = int(round(JK_LOCK_T / DT))
    t_ref = time_to_jackknife(ref, P_jk, k_lock)
    for n_sub in N_SUBS:
        h = rk4(x0, inputs, P_jk, tyre, n_sub)
        rows.append(
            {
                "scenario": "jackknife",
                "speed": JK_SPEED,
                "n_sub": n_sub,
                "amplitude": JK_STEER,
                **errors(h, ref),
                "time_to_jackknife": time_to_jackknife(h, P_jk, k_lock),
            }
        )
    rec = recommend(rows)
    return {
        "dt": DT,
        "rtol": RTOL,
        "atol": ATOL,
        "rows": rows,
        "recommended_n_sub": rec,
        "stiffness": stiffness_table(),
        "reference_time_to_jackknife": t_ref,
        "criterion": {"psi_rad": PSI_TOL, "Y_m": Y_TOL, "speed": min(SPEEDS)},
    }


STIFF_SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 15.0, 30.0)


def rk4_amplification(z: np.ndarray) -> np.ndarray:
    """|R(z)| of classical RK4 (stable where <= 1)."""
    return np.abs(1 + z + z * z / 2 + z**3 / 6 + z**4 / 24)


def stiffness_table() -> list[dict]:
    """Spectral radius of the straight-running Jacobian and the n_sub RK4 stability needs."""
    cfg = nl.PlantConfig(tyre="fiala")
    P = nl.plant_vector(THESIS_MACK, cfg)
    rows = []
    for speed in STIFF_SPEEDS:
        x = nl.straight_state(speed)
        u = nl.make_input(hold=0.0)
        J = np.empty((nl.N_STATE, nl.N_STATE))
        for k in range(nl.N_STATE):
            step = 1e-7 * max(1.0, abs(float(x[k])))
            xp, xm = x.copy(), x.copy()
            xp[k] += step
            xm[k] -= step
            J[:, k] = (nl.derivatives(xp, u, P, cfg.tyre_id) - nl.derivatives(xm, u, P, cfg.tyre_id)) / (
                2 * step
            )
        lam = np.linalg.eigvals(J)
        damped = lam[lam.real < -1e-9]  # growing (unstable) physical modes may grow numerically
        n_min = next(n for n in range(1, 10_000) if np.all(rk4_amplification(damped * DT / n) <= 1.0))
        rows.append(
            {
                "speed": speed,
                "spectral_radius": float(np.abs(lam).max()),
                "min_real": float(lam.real.min()),
                "n_sub_stable": n_min,
            }
        )
    return rows


def time_to_jackknife(h: np.ndarray, P: np.ndarray, k_lock: int) -> float | None:
    """Time from the lock until ``|psi - psi_ss| > 30 deg`` (curvature r1/u at the lock) [s]."""
    kappa = h[k_lock, NLState.R1] / h[k_lock, NLState.U]
    psi_ss = jk.steady_articulation(P, kappa)
    hit = np.nonzero(jk.articulation_exceeded(h[k_lock:, NLState.PSI], psi_ss))[0]
    return float(hit[0] * DT) if hit.size else None


def recommend(rows: list[dict]) -> int | None:
    low = min(SPEEDS)
    for n_sub in N_SUBS:
        sel = [
            r
            for r in rows
            if r["n_sub"] == n_sub and r["speed"] == low and r["scenario"] in ("lane-change", "constant-turn")
        ]
        if all(r["psi"] < PSI_TOL and r["Y"] < Y_TOL for r in sel):
            return n_sub
    return None


def print_table(res: dict) -> None:
    print(f"RK4 vs solve_ivp(DOP853, rtol=atol={RTOL:g}), dt = {DT} s, thesis-mack, Fiala")
    print(
        f"{'scenario':<14}{'U m/s':>6}{'n_sub':>6}{'psi rad':>11}{'Y m':>11}{'r1 rad/s':>11}"
        f"{'all':>11}{'t_jk s':>8}"
    )
    for r in res["rows"]:
        tj = r.get("time_to_jackknife")
        tjs = "" if "time_to_jackknife" not in r else ("none" if tj is None else f"{tj:.2f}")
        print(
            f"{r['scenario']:<14}{r['speed']:>6.0f}{r['n_sub']:>6d}{r['psi']:>11.2e}"
            f"{r['Y']:>11.2e}{r['r1']:>11.2e}{r['all']:>11.2e}{tjs:>8}"
        )
    print(f"reference time to jackknife: {res['reference_time_to_jackknife']} s after the lock")
    print()
    print(f"straight-running Jacobian (Fiala, speed free); RK4 stable n_sub for dt = {DT} s")
    print(f"{'U m/s':>7}{'max|lam| 1/s':>14}{'n_sub stable':>14}")
    for r in res["stiffness"]:
        print(f"{r['speed']:>7.2f}{r['spectral_radius']:>14.1f}{r['n_sub_stable']:>14d}")
    print()
    print(
        f"recommended n_sub (psi < {PSI_TOL:g} rad and Y < {Y_TOL * 1e3:g} mm at "
        f"{min(SPEEDS):g} m/s): {res['recommended_n_sub']}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="write the results as JSON to this file")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = run()
    res["wall_time_s"] = time.perf_counter() - t0
    print_table(res)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(res, indent=2))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
