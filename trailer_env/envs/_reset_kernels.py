"""The v1 resets of many sub-envs in two compiled calls, with the bits of the Python reset.

:func:`trailer_env.envs.reset.reset_v1` (the Python reset: the draw of
:func:`trailer_env.envs.episode.draw_episode`, the loaded vehicle, the plant vector and the
initial state) costs about 0.15 ms of Python per episode, most of a vector-env step with random
actions at N = 4096.  For resets without options, :meth:`BatchCore.reset_many
<trailer_env.envs.core.BatchCore.reset_many>` runs the same computation for every sub-env that
finished, in this order:

1. :func:`draws` (compiled, serial): each sub-env's 24 uniforms and road seed, then the first
   observation's sensor noise, from its own ``numpy.random.Generator`` (numba's
   ``Generator.random``, ``integers`` and ``standard_normal``: numpy's bits and states); the
   load class, the payload, the trailer's mass properties, the static axle loads and the tyre
   law's axle stiffness (:mod:`trailer_env.physics.truck`), friction and speed;
2. :func:`finish` (compiled; on numba's threads at the step kernel's batch sizes, rows being
   independent): the rear loads' critical-speed search (the compiled search of
   :func:`~trailer_env.physics.linear.critical_speed`; a search that needs its Python path is
   left to the caller, then finished), the sway-speed rule, the road stage of the Python draw
   (the same compiled function), the initial state, gust, braking and sensor bias, the plant
   vector, the arrays of the step kernel and the first observation
   (:func:`~trailer_env.envs.kernels.observe_row`).

Both read the constant vector and write the record rows laid out in
:mod:`trailer_env.envs._reset` (:class:`~trailer_env.envs._reset.K`,
:class:`~trailer_env.envs._reset.Rec`), from which the episode records and vehicles are built.
Every expression is the Python one, in its order.  Two places need care:

* Python's ``x**2`` is C's ``pow(x, 2.0)``, which differs from numba's ``x * x`` in the last
  bit for about one value in 1200: the squares here are ``x ** two`` with ``two`` read from the
  constant vector, which numba compiles to the same libm ``pow`` call;
* the tyre law's ``sin`` and ``arctan`` are numpy's loops in Python and libm's here: the same
  bits where numpy's loops call libm, not where numpy has SIMD routines of its own.

:func:`agrees` checks these primitives (generator draws and states, ``pow``, the tyre law) once
per process against numpy and Python, and the reset falls back to the Python path where they
differ.  ``tests/envs/test_compiled_reset.py`` compares whole episodes, records and vehicles
against the Python reset.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from trailer_env.envs import episode as v1draw
from trailer_env.envs._noise import typed_list
from trailer_env.envs._reset import N_K, REAR, K, Rec
from trailer_env.envs.kernels import Arrays, observe_row, work_buffer
from trailer_env.envs.layout import Nl
from trailer_env.physics import _eigscan
from trailer_env.physics import truck as trk
from trailer_env.physics._jitable import HAVE_NUMBA
from trailer_env.physics._linjit import lazy_njit
from trailer_env.physics.brakes import LOCK_PRESSURE
from trailer_env.physics.linear import _STABILITY_TOL, OSCILLATORY_IMAG
from trailer_env.physics.nonlinear import PIdx
from trailer_env.physics.params import G
from trailer_env.physics.steady import steady_turn_compiled  # noqa: F401 - compiled callee

_CHECKED: list[bool] = []  #: the once-per-process check's verdict


def _choice_c(u, probs):  # pragma: no cover - compiled by numba
    """:func:`~trailer_env.envs.episode._choice`."""
    acc = 0.0
    for k in range(probs.size):
        acc += probs[k]
        if u < acc:
            return k
    return probs.size - 1


def _stiffness_c(c, n, fz):  # pragma: no cover - compiled by numba
    """``n * TRUCK_TYRE.stiffness(fz / n)`` (:func:`trailer_env.physics.truck.axle_stiffness`)."""
    x = fz / n
    x = x if x > 0.0 or x != x else 0.0
    return n * (c[K.P_KY1] * c[K.FZ0] * np.sin(2.0 * np.arctan(x / (c[K.P_KY2] * c[K.FZ0]))))


def _draws_py(gens, idx, c, load_probs, mu_probs, mu_classes, rec, seeds, noise):  # pragma: no cover
    """Every generator draw of the resets of the sub-envs ``idx`` (the draw's 24 uniforms and
    road seed, then the first observation's sensor noise into ``noise``) and steps 1-3 of the
    draw, into their rows of ``rec`` and ``seeds``.  Returns how many loads fail a check."""
    two = c[K.TWO]
    n_invalid = 0
    for j in range(idx.size):
        i = idx[j]
        g = gens[i]
        row = rec[i]
        u = np.empty(v1draw._N_BEFORE_ROAD)
        for q in range(u.size):
            u[q] = g.random()
        seeds[i] = g.integers(0, 9223372036854775807)  # rng.integers(2**63 - 1)
        for q in range(v1draw._N_AFTER_ROAD):
            row[Rec.W + q] = g.random()
        # 1. load (episode._payload, truck.loaded_vehicle)
        cls = _choice_c(u[0], load_probs)
        if cls == 0:
            mass = 0.0
            cg = 0.5 * (c[K.DECK_FRONT] + c[K.DECK_REAR])
            length = c[K.DECK_LEN]
        else:
            if cls == 1:
                mass = u[1] * c[K.LIGHT_MAX]
                lo, hi = c[K.NCG_LO], c[K.NCG_HI]
            elif cls == 2:
                mass = u[1] * c[K.MAX_PAYLOAD]
                lo, hi = c[K.NCG_LO], c[K.NCG_HI]
            else:
                mass = c[K.REAR_LO] + (c[K.REAR_HI] - c[K.REAR_LO]) * u[1]
                lo, hi = c[K.RCG_LO], c[K.RCG_HI]
            cg = lo + (hi - lo) * u[2]
            r1, r2 = cg - c[K.DECK_FRONT], c[K.DECK_REAR] - cg
            room = 2.0 * (r2 if r2 < r1 else r1)
            length = c[K.MIN_LEN] + (room - c[K.MIN_LEN]) * u[3]
        # Payload.check and the gross-weight check: the Python path raises the error
        bad = not (np.isfinite(mass) and 0.0 <= mass <= c[K.MAX_PAYLOAD])
        bad = bad or not (np.isfinite(length) and 0.0 < length <= c[K.DECK_LEN])
        plo, phi = c[K.DECK_FRONT] + 0.5 * length, c[K.DECK_REAR] - 0.5 * length
        bad = bad or not (np.isfinite(cg) and plo - 1e-9 <= cg <= phi + 1e-9)
        mt = c[K.TARE_MASS]
        m2 = mt + mass
        e = (mt * c[K.TARE_CG] + mass * cg) / m2
        i_payload = mass * (length**two + c[K.WIDTH] ** two) / 12.0
        I2 = c[K.TARE_I] + mt * (c[K.TARE_CG] - e) ** two + i_payload + mass * (cg - e) ** two
        bad = bad or c[K.TR_MASS] + m2 > c[K.MAX_GCW]
        wb, twb, lead = c[K.TR_WB], c[K.TRAILER_WB], c[K.LEAD]
        kingpin = m2 * G * (twb - e) / twb
        front = c[K.TR_MASS] * G * c[K.TR_B] / wb + kingpin * lead / wb
        drive = c[K.TR_MASS] * G * c[K.TR_A] / wb + kingpin * (wb - lead) / wb
        rear = m2 * G * e / twb
        row[Rec.CLS], row[Rec.MASS], row[Rec.CG], row[Rec.LEN] = cls, mass, cg, length
        row[Rec.M2], row[Rec.E], row[Rec.I2], row[Rec.H] = m2, e, I2, twb - e
        row[Rec.CF] = _stiffness_c(c, c[K.N_STEER], front)
        row[Rec.CR] = _stiffness_c(c, c[K.N_DRIVE], drive)
        row[Rec.CT] = _stiffness_c(c, c[K.N_TRAILER], rear)
        row[Rec.INVALID] = 1.0 if bad else 0.0
        n_invalid += 1 if bad else 0
        # 2. friction, 3. speed
        mu_k = _choice_c(u[4], mu_probs)
        row[Rec.MU_K] = mu_k
        row[Rec.MU] = mu_classes[mu_k] * (1.0 + c[K.MU_JITTER] * (2.0 * u[5] - 1.0))
        row[Rec.SPEED] = c[K.SPEED_LO] + (c[K.SPEED_HI] - c[K.SPEED_LO]) * u[6]
        row[Rec.FACTOR] = c[K.SF_LO] + (c[K.SF_HI] - c[K.SF_LO]) * u[7]
        row[Rec.CRIT], row[Rec.MODE], row[Rec.CRIT_GIVEN] = np.nan, 0.0, 0.0
        if c[K.NOISY] != 0.0:  # _draw_noise: after the draw's uniforms, from the same generator
            noise[i, 0] = g.standard_normal() * c[K.NOISE_A]
            noise[i, 1] = g.standard_normal() * c[K.NOISE_R]
    return n_invalid


def _make_finish(loop):  # pragma: no cover - compiled by numba
    """:func:`_finish_py` over ``loop`` (``range``, or ``numba.prange``: the threaded variant, a
    distinct function so that numba's cache keeps the two apart), calling the compiled row
    function :data:`_FINISH_ROW` (compiled once for both, so that the threaded loop stays
    small).  The row is a module global, not a closure variable: numba keys a cached closure by
    the pickle of its cells, and a dispatcher's pickle holds a per-process id, so a dispatcher
    in a cell would make every process compile the loop again."""

    def _finish_py(
        idx, c, rec, seeds, speeds, bad_load, obs_slots,
        lin, nl, act, prev_a, prev_art, t, ay, ax, gust, brake, drv, brk, bias, psi_q, P, Kg, Ad,
        Bd, Arow, Brow, speed0, hist, hist_len, noise, cc, prev_t, at, lo, hi, obs, res,
    ):  # fmt: skip
        """Steps 3 (the rear loads' critical speed and the sway-speed rule) to 8 of the draw, the
        plant and the first observation of the sub-envs ``idx`` (``reset_v1``, ``init_plant``,
        ``observe``); rows are independent.

        The critical speed is :func:`~trailer_env.physics.linear.critical_speed`'s compiled
        search on the grid ``speeds``; a row whose search needs the Python path (its
        ``FALLBACK``) gets ``Rec.CRIT_GIVEN = -1`` and is left for the caller, who gives the
        speed (``CRIT_GIVEN = 1``) and calls again.  Returns the number of rows left so, plus
        1000 times the number whose static axle loads are not positive (the Python path raises
        the error; ``bad_load`` set)."""
        k = Arrays(
            lin, nl, act, prev_a, prev_art, t, ay, ax, gust, brake, drv, brk, bias, psi_q, P, Kg, Ad,
            Bd, Arow, Brow, speed0, hist, hist_len, noise, cc, prev_t, at, lo, hi, obs, res,
        )  # fmt: skip
        n_bad = 0
        for j in loop(idx.size):
            i = idx[j]
            n_bad += _FINISH_ROW(k, c, rec[i], i, seeds[i], speeds, bad_load, obs_slots)
        return n_bad

    return _finish_py


def _finish_row(k, c, row, i, seed, speeds, bad_load, obs_slots):  # pragma: no cover - numba
    """Row ``i`` of :func:`_finish_py`: 0, 1 (left to Python) or 1000 (a bad axle load)."""
    nl, prev_a, prev_art, t, ay, ax = k.nl, k.prev_a, k.prev_art, k.t, k.ay, k.ax
    gust, brake, drv, brk, bias, psi_q, P, Kg = k.gust, k.brake, k.drv, k.brk, k.bias, k.psi_q, k.P, k.K
    speed0, hist_len, res = k.speed0, k.hist_len, k.res
    two = c[K.TWO]
    n_grid = int(c[K.N_GRID])
    bad = 0
    work = work_buffer(k.obs.shape[1])
    coef = np.empty(12)
    cls = int(row[Rec.CLS])
    m1, I1, a, b, d = c[K.TR_MASS], c[K.TR_I], c[K.TR_A], c[K.TR_B], c[K.D]
    m2, e, I2, h = row[Rec.M2], row[Rec.E], row[Rec.I2], row[Rec.H]
    cf, cr, ct = row[Rec.CF], row[Rec.CR], row[Rec.CT]
    coef[0], coef[1], coef[2], coef[3], coef[4], coef[5] = a, b, d, e + h, cf, cr
    coef[6], coef[7], coef[8], coef[9], coef[10], coef[11] = ct, m1, m2, e, I1, I2
    mu = row[Rec.MU]
    speed = row[Rec.SPEED]
    if cls == REAR and row[Rec.CRIT_GIVEN] == 0.0:  # linear.critical_speed, compiled
        status, u_c, _, im = _eigscan._critical_py(
            coef, speeds, _STABILITY_TOL, _eigscan.MARGIN, _eigscan.BRENT_XTOL, _eigscan._RTOL,
            _eigscan.BRENT_MAXITER,
        )  # fmt: skip
        if status == _eigscan.FALLBACK:
            row[Rec.CRIT_GIVEN] = -1.0
            return 1
        if status == _eigscan.FOUND:
            row[Rec.CRIT], row[Rec.MODE] = u_c, 1.0 if abs(im) > OSCILLATORY_IMAG else 2.0
    crit = row[Rec.CRIT]
    if cls == REAR and crit == crit and row[Rec.MODE] == 1.0:
        x = crit * row[Rec.FACTOR]
        speed = c[K.SPEED_HI] if c[K.SPEED_HI] < x else x
    row[Rec.SPEED] = speed
    # 4. road (episode._road_stage_py, the Python draw's compiled stage)
    x = c[K.LAF] * mu * G / speed**two
    kmax = x if x < c[K.KAPPA_MAX] else c[K.KAPPA_MAX]
    l_rear = d + e + h
    road, sharpest, offtrack, flattened, entry, psi_ref = v1draw._road_stage_py(
        seed, c[K.ROAD_LEN], c[K.DS], kmax, coef, l_rear, l_rear**two, speed, mu, c[K.LIMIT]
    )
    for q in range(n_grid):
        Kg[i, q] = road[q]
    row[Rec.SHARPEST], row[Rec.OFFTRACK], row[Rec.FLATTENED] = sharpest, offtrack, flattened
    # 5.-8. initial state, gust, braking, sensor bias
    w = row[Rec.W :]
    ey0 = c[K.EY_LO] + (c[K.EY_HI] - c[K.EY_LO]) * w[0]
    epsi0 = c[K.EPSI_LO] + (c[K.EPSI_HI] - c[K.EPSI_LO]) * w[1]
    psi0 = c[K.PSI_LO] + (c[K.PSI_HI] - c[K.PSI_LO]) * w[2]
    gust_on = w[3] < c[K.GUST_P]
    g_start = c[K.EW_LO] + (c[K.EW_HI] - c[K.EW_LO]) * w[4]
    g_dur = c[K.GD_LO] + (c[K.GD_HI] - c[K.GD_LO]) * w[5]
    g_force = (2.0 * w[6] - 1.0) * c[K.GUST_F]
    brake_on = w[7] < c[K.BRAKE_P]
    in_bend = w[8] < c[K.BEND_P]
    start = c[K.EW_LO] + (c[K.EW_HI] - c[K.EW_LO]) * w[9]
    duration = c[K.BD_LO] + (c[K.BD_HI] - c[K.BD_LO]) * w[10]
    base = c[K.BDEM_LO] + (c[K.BDEM_HI] - c[K.BDEM_LO]) * w[11]
    lock = w[12] < c[K.LOCK_P]
    lock_k = 2 if w[13] < c[K.TRAILER_SHARE] else 1
    if in_bend and entry >= 0.0:
        x = c[K.EW_LO] if c[K.EW_LO] > entry else entry
        start = c[K.EW_HI] if c[K.EW_HI] < x else x
    else:
        in_bend = False
    pf, pd, pt = base, base, base
    if lock:
        if lock_k == 1:
            pd = LOCK_PRESSURE
        else:
            pt = LOCK_PRESSURE
    row[Rec.EY0], row[Rec.EPSI0], row[Rec.PSI0] = ey0, epsi0, psi0
    row[Rec.GUST_ON], row[Rec.GUST_START], row[Rec.GUST_DUR] = gust_on, g_start, g_dur
    row[Rec.GUST_FORCE], row[Rec.BRAKE_ON], row[Rec.BRAKE_START] = g_force, brake_on, start
    row[Rec.BRAKE_DUR], row[Rec.P_FRONT], row[Rec.P_DRIVE], row[Rec.P_TRAILER] = duration, pf, pd, pt
    row[Rec.LOCK] = lock_k if lock else 0
    row[Rec.IN_BEND] = in_bend
    row[Rec.BIAS] = c[K.BIAS0] + c[K.BIAS_MAX] * (2.0 * w[14] - 1.0)
    # the arrays (reset.reset_v1, reset.init_plant)
    if gust_on:
        gust[i, 0], gust[i, 1], gust[i, 2] = g_start, g_dur, g_force
    else:
        gust[i, 0], gust[i, 1], gust[i, 2] = 0.0, 1.0, 0.0
    brake[i, :] = 0.0
    if brake_on:
        drv[i, 0], drv[i, 1], drv[i, 2], drv[i, 3], drv[i, 4] = start, duration, pf, pd, pt
    else:
        drv[i, :] = 0.0
    bias[i] = row[Rec.BIAS]
    psi_q[i] = (psi_ref / c[K.REF_KAPPA] + c[K.L_EFF]) / (c[K.REF_SPEED] * c[K.REF_SPEED])
    # plant_vector: VehicleParams.axle_loads, then the packed vector
    L = a + b
    fk = m2 * G * h / (e + h)
    fzf = (m1 * G * b + fk * (b - d)) / L
    fzr = (m1 * G * a + fk * (a + d)) / L
    fzt = m2 * G * e / (e + h)
    if not (fzf > 0 and fzr > 0 and (fzt > 0 or m2 == 0)):
        bad_load[i] = True
        bad = 1000
    p = P[i]
    p[:] = 0.0
    p[PIdx.M1], p[PIdx.I1], p[PIdx.A], p[PIdx.B], p[PIdx.D] = m1, I1, a, b, d
    p[PIdx.M2], p[PIdx.I2], p[PIdx.E], p[PIdx.H] = m2, I2, e, h
    p[PIdx.CF], p[PIdx.CR], p[PIdx.CT] = cf, cr, ct
    p[PIdx.FZF] = 0.0 if 0.0 > fzf else fzf
    p[PIdx.FZR] = 0.0 if 0.0 > fzr else fzr
    p[PIdx.FZT] = 0.0 if 0.0 > fzt else fzt
    p[PIdx.MU], p[PIdx.XW] = mu, c[K.XW]
    p[PIdx.STEER_MAX], p[PIdx.STEER_RATE], p[PIdx.STEER_TAU] = (
        c[K.STEER_MAX],
        c[K.STEER_RATE],
        c[K.STEER_TAU],
    )
    z = nl[i]
    z[:] = 0.0
    z[Nl.Y], z[Nl.THETA1], z[Nl.PSI], z[Nl.U] = ey0, epsi0, psi0, speed
    z[Nl.EY], z[Nl.EPSI] = ey0, epsi0
    speed0[i] = speed
    t[i] = 0
    prev_a[i, :] = 0.0
    ay[i] = 0.0
    ax[i] = 0.0
    brk[i, :] = 0.0
    for q in range(obs_slots.size):
        res[i, obs_slots[q]] = 0.0
    hist_len[i] = 0
    # the first observation (its sensor noise was drawn with the episode's draws)
    prev_art[i] = observe_row(k, i, work)
    return bad


draws = lazy_njit(_draws_py)
_COMPILED: dict[Any, Any] = {}  #: the serial (False) and threaded (True) loops of the finish
_FINISH_ROW: Any = None  #: :func:`_finish_row` compiled (numba's dispatcher), set on first use


def finish(threaded: bool, *args: Any) -> int:
    """The finish of :func:`_make_finish` compiled, on numba's threads (``threaded``) or
    serial: the same bits."""
    global _FINISH_ROW
    fn = _COMPILED.get(threaded)
    if fn is None:
        import numba

        if _FINISH_ROW is None:
            _FINISH_ROW = numba.njit(cache=True)(_finish_row)
        body = _make_finish(numba.prange if threaded else range)
        fn = _COMPILED[threaded] = numba.njit(cache=True, parallel=threaded)(body)
    return int(fn(*args))


if HAVE_NUMBA:  # callees of the compiled stages
    from numba.extending import register_jitable

    _choice_c = register_jitable(_choice_c)
    _stiffness_c = register_jitable(_stiffness_c)


def agrees() -> bool:
    """Whether, here, numba's generator draws, its run-time ``pow`` and the compiled tyre law
    give the bits of numpy and Python (checked once per process; ``False`` without numba)."""
    if not HAVE_NUMBA:
        return False
    if not _CHECKED:
        _CHECKED.append(_check())
        if not _CHECKED[0]:
            warnings.warn(
                "the compiled reset is off on this machine: numba's generator draws, pow or tyre "
                "law differ from numpy's and Python's in the last bit here; every reset takes the "
                "Python path (the same episodes, slower); please report the CPU, numpy and numba "
                "versions",
                RuntimeWarning,
                stacklevel=3,
            )
    return _CHECKED[0]


def _check() -> bool:
    ours = [np.random.default_rng(s) for s in (0, 2**63 + 5)]
    ref = [np.random.default_rng(s) for s in (0, 2**63 + 5)]
    got = _probe(typed_list(ours), 2000)
    want = np.zeros_like(got)
    for j, g in enumerate(ref):
        for q in range(2000):
            want[j, q, 0] = g.random()
            want[j, q, 1] = float(g.integers(2**63 - 1))
            want[j, q, 2] = g.standard_normal()
    same_state = all(a.bit_generator.state == b.bit_generator.state for a, b in zip(ours, ref, strict=True))
    x = np.random.default_rng(1).uniform(-60.0, 60.0, 4000)
    fz = np.random.default_rng(2).uniform(-1e3, 2e5, 4000)
    tyre = trk.TRUCK_TYRE
    c = np.zeros(N_K)
    c[K.TWO], c[K.P_KY1], c[K.FZ0], c[K.P_KY2] = 2.0, tyre.p_ky1, tyre.fz0, tyre.p_ky2
    sq, stiff = _prims(x, fz, c)
    want_sq = np.array([v**2 for v in x.tolist()])
    want_stiff = np.array([8 * tyre.stiffness(f / 8) for f in fz.tolist()])
    return bool(
        np.array_equal(got, want) and same_state and np.array_equal(sq, want_sq)
        and np.array_equal(stiff, want_stiff)
    )  # fmt: skip


def _probe_py(gens, n):  # pragma: no cover - compiled by numba
    out = np.zeros((len(gens), n, 3))
    for j in range(len(gens)):
        g = gens[j]
        for q in range(n):
            out[j, q, 0] = g.random()
            out[j, q, 1] = float(g.integers(0, 9223372036854775807))
            out[j, q, 2] = g.standard_normal()
    return out


def _prims_py(x, fz, c):  # pragma: no cover - compiled by numba
    two = c[K.TWO]
    sq = np.empty(x.size)
    stiff = np.empty(fz.size)
    for q in range(x.size):
        sq[q] = x[q] ** two
    for q in range(fz.size):
        stiff[q] = _stiffness_c(c, 8.0, fz[q])
    return sq, stiff


_probe = lazy_njit(_probe_py)
_prims = lazy_njit(_prims_py)
