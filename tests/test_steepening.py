"""Nonlinear steepening of a sine piston wave before the shock forms: the exact simple wave
(sphbench.exact.simple_wave) and SPH against it.

Scene: studies/scenes/piston-sine-1d.toml (1.25 m pipe, f = 2 kHz, v0 = -10 m/s, M = 0.027;
shock formation at x_s = 0.93842 m, t_s = 2.7459 ms; classical estimate 0.94066 m).

SPH settings (from a sweep of kernel cubic / quintic, h/s = 1, 1.2, 1.5, 2, full pressure and
background subtraction, alpha = 0 ... 1; numbers in the README section of the lead): quintic
spline, h = s, full pressure, alpha = 0, mirror walls, the solver's default dt.
 * cubic spline: the lattice makes the local sound speed depend on the compression at the
   wrong rate (sphbench.methods.sph.theory.dispersion long-wave speed of a compressed lattice: d c_num / d eps is
   0.64 of the exact (gamma - 1) / 2 c0 at h/s = 2); the measured formation distance is off by
   -12 % (h/s = 2) and the pressure error reaches 11 % by r = 0.6, not improving with s.
   The quintic spline's rate is exact to 0.2 % at integer h/s.
 * background_pressure = true: the negative gauge pressure of the rarefaction next to the
   withdrawing piston makes the particles there clump (tensile instability); L2 > 100 %.
 * quintic h/s = 1.2 / 1.5 / 2 at s = 1 mm: L2 (r <= 0.65) 5.3 / 11 / 1.5 %; h = s: 0.65 %.
Measured with these settings (x86-64, serial path, deterministic), full scene, fit window
r <= 0.65 (6 snapshots):
   s [mm]   L2 p (r<=0.65)   L2 p (r=0.90)   x_form_est / x_s - 1   wall [s]
   2        1.51 %           5.37 %          +6.10 %                0.8
   1        0.65 %           2.33 %          +2.94 %                1.2
   0.5      0.33 %           0.92 %          +0.89 %                2.9
   0.25     0.16 %           0.32 %          +0.28 %                128
Artificial viscosity (s = 1 mm): alpha = 0.03 / 0.1 / 0.5 / 1 gives +3.1 / +6.6 / +38 / +106 %
in the formation distance and L2 0.68 / 1.3 / 5.3 / 9.4 %: it acts on every compression and
delays the steepening (alpha = 0.1 at s = 0.5 mm: +3.1 %).
"""
import copy
import math
from pathlib import Path

import numpy as np
import pytest

from sphbench import metrics as M
from sphbench.exact import simple_wave as S
from sphbench.errors import ConfigError
from sphbench import exact
from sphbench.methods.sph import solver
from sphbench.result import Result, Snapshot
from sphbench.scene import load_scene, scene_from_dict
from sphbench.settings import resolve

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "studies" / "scenes" / "piston-sine-1d.toml"
GAMMA = 1.4


def scene(v0=None, side="x_lower", **time):
    raw = copy.deepcopy(load_scene(SCENE).raw)
    if v0 is not None:
        raw["sources"][0]["v0"] = v0
    if side != "x_lower":
        raw["walls"] = {"x_lower": "rigid", "x_upper": "piston"}
        raw["sources"][0]["wall"] = side
    raw["time"].update(time)
    if time:
        raw["record"]["snapshots"] = [t for t in raw["record"]["snapshots"] if t <= time["end"]]
    return scene_from_dict(raw, str(SCENE))


# ------------------------------------------------------------------------ exact solution

def test_scene_values():
    sc = load_scene(SCENE)
    sw = S.simple_wave(sc)
    f = S.formation(sc)
    assert f["x_classical"] == pytest.approx(sw.c0**2 / (1.2 * 2 * math.pi * 2000 * 10))
    assert f["x_classical"] == pytest.approx(0.940659, abs=1e-6)
    assert f["x_exact"] == pytest.approx(0.938418, abs=1e-6)
    assert f["t_exact"] == pytest.approx(2.74586e-3, abs=1e-8)
    tau = sw.formation()[0]
    assert tau * 2000 == pytest.approx(0.49409, abs=1e-5)          # just before T/2
    assert sw.X(tau) == pytest.approx(-1.5910e-3, abs=1e-7)       # piston withdrawn
    # the front reaches the far end after the run: no reflection
    assert sw.c0 * sc.t_end < 0.95 * sc.length[0]
    r = [sw.clock(t) for t in sc.snapshots]
    assert sum(0 < x <= S.FIT_WINDOW for x in r) == 6              # the fit's snapshots
    assert r[-3] < 1 < r[-2]                                       # the last two are past it


def test_characteristic_inversion_residual():
    sc = load_scene(SCENE)
    sw = S.simple_wave(sc)
    x = np.linspace(0.0, 1.25, 5001)
    for t in (3e-4, 1e-3, 2.5e-3, 2.74e-3):                 # up to r = 0.997
        tau = sw.invert(x, t)
        inside = np.isfinite(tau)
        assert inside.sum() > 400
        assert np.max(np.abs(sw.char_xi(tau[inside], t) - x[inside])) <= 1e-12
        assert np.all(np.diff(tau[inside]) <= 0)                  # later leaves -> nearer
        assert np.all(np.isneginf(tau[x > sw.c0 * t]))            # at rest ahead of the front
        assert np.all(sw.u_xi(x[x > sw.c0 * t], t) == 0.0)


def test_solves_the_euler_equations_and_the_piston_condition():
    """Mass and momentum residuals of centred differences fall as d^2 (exact solution)."""
    sw = S.simple_wave(load_scene(SCENE))
    x, t = np.linspace(0.01, 0.6, 60), 1.7e-3
    res = []
    for d in (2e-4, 1e-4):
        dt = d / sw.c0

        def f(x, t):
            u = sw.u_xi(x, t)
            return u, sw.density(u), sw.gauge_pressure(u) + sw.p0
        (up, rp, pp), (um, rm, pm) = f(x + d, t), f(x - d, t)
        (ut, rt, _), (ub, rb, _) = f(x, t + dt), f(x, t - dt)
        mass = (rt - rb) / (2 * dt) + (rp * up - rm * um) / (2 * d)
        mom = (rt * ut - rb * ub) / (2 * dt) + (rp * up**2 + pp - rm * um**2 - pm) / (2 * d)
        scale = sw.rho0 * abs(sw.v0) * sw.omega          # size of (rho u)_t; rho_t is / c0
        res.append((np.abs(mass).max() / scale * sw.c0, np.abs(mom).max() / scale))
    # measured (relative): mass 1.29e-5 -> 3.24e-6, momentum 1.29e-5 -> 3.21e-6 (ratio 4.0)
    assert res[1][0] < 5e-6 and res[1][1] < 5e-6
    assert res[0][0] / res[1][0] == pytest.approx(4.0, rel=0.05)
    assert res[0][1] / res[1][1] == pytest.approx(4.0, rel=0.05)
    for t in (2e-4, 7e-4, 1.3e-3, 2.6e-3):     # the gas at the piston face moves with it
        assert sw.u_xi(np.array([sw.X(t) + 1e-12]), t)[0] == pytest.approx(sw.U(t), abs=1e-9)
    # isentropic: p / p0 = (rho / rho0)^gamma
    u = np.linspace(-10, 10, 11)
    np.testing.assert_allclose(1 + sw.gauge_pressure(u) / sw.p0,
                               (sw.density(u) / sw.rho0) ** GAMMA, rtol=1e-13)
    np.testing.assert_allclose(sw.riemann_velocity(sw.gauge_pressure(u)), u, atol=1e-12)


@pytest.mark.parametrize("v0", [1e-3, -1e-3])
def test_small_amplitude_is_linear_acoustics(v0):
    """v0 -> 0: the d'Alembert piston solution (sphbench.exact.piston), the difference O(M)."""
    x = np.linspace(0.0, 1.25, 2501)
    diff = {}
    for a in (v0, 10 * v0):
        sc = scene(a)
        for t in (1e-3, 3e-3):
            pe, pl = S.pressure(x, t, sc), exact.piston_pressure(x, t, sc)
            ve, vl = S.velocity(x, t, sc), exact.piston_velocity(x, t, sc)[:, 0]
            ok = np.isfinite(pe)
            diff[a, t] = M.rel_l2(pe[ok], pl[ok]), M.rel_l2(ve[ok], vl[ok])
    # measured at |v0| = 1 mm/s: 1.24e-5 (t = 1 ms), 3.50e-5 (3 ms); grows with the distance
    # travelled (the phase drift beta u t / c0)
    assert max(max(d) for (a, _), d in diff.items() if a == v0) < 5e-5
    for t in (1e-3, 3e-3):
        for k in range(2):
            assert diff[10 * v0, t][k] / diff[v0, t][k] == pytest.approx(10.0, rel=1e-3)


def test_formation_matches_the_classical_estimate():
    # v0 > 0: the leading characteristic forms the shock, exactly at the classical distance
    for v0 in (10.0, 1.0, 60.0):
        sw = S.simple_wave(scene(v0))
        tau, ts, xs = sw.formation()
        tc, xc = sw.classical()
        assert tau == 0.0
        assert ts == pytest.approx(tc, rel=1e-13) and xs == pytest.approx(xc, rel=1e-13)
    # v0 < 0: inside the wave; x_s / x_c - 1 = -(gamma + 1 + gamma^2 / 2) M^2 + O(M^3) -> 0
    # as the amplitude (and the piston's displacement 2 |v0| / w) -> 0
    coef = -(GAMMA + 1 + GAMMA**2 / 2)
    prev = None
    for v0 in (-30.0, -10.0, -1.0, -0.1):
        sw = S.simple_wave(scene(v0))
        mach = abs(v0) / sw.c0
        _, _, xs = sw.formation()
        rel = xs / sw.classical()[1] - 1
        err = abs(rel / mach**2 - coef)
        assert err < 0.3 * mach                       # the O(M^3) remainder
        if prev is not None:
            assert err < prev
        prev = err
    # measured -3.3727 (30 m/s), -3.3792 (10), -3.37999 (1) against -3.38


def test_formation_against_brute_force_crossing():
    """The first crossing of neighbouring characteristics on a fine tau grid (independent of
    the closed form t_s(tau) and of the minimisation) converges to `formation` (measured
    relative differences: 5.8e-7 for v0 > 0, where the crossing is at the grid's end tau = 0
    and first order in the grid step, 1e-10 for v0 < 0)."""
    for v0 in (-10.0, 10.0):
        sw = S.simple_wave(scene(v0))
        T = 2 * math.pi / sw.omega
        tau = np.linspace(0.0, 1.5 * T, 300001)
        X, a = sw.X(tau), sw.c0 + sw.beta * sw.U(tau)
        da = a[1:] - a[:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = (X[1:] - X[:-1] - a[1:] * tau[1:] + a[:-1] * tau[:-1]) / (-da)
        tc = np.where(da > 0, tc, np.inf)        # later and faster characteristics only
        k = int(np.argmin(tc))
        xc = X[k] + a[k] * (tc[k] - tau[k])
        _, ts, xs = sw.formation()
        assert tc[k] == pytest.approx(ts, rel=2e-6)
        assert xc == pytest.approx(xs, rel=2e-6)


def test_max_slope_is_linear_in_time_to_formation():
    sw = S.simple_wave(load_scene(SCENE))
    tau, ts, xs = sw.formation()
    for t in (5e-4, 1.5e-3, 2.5e-3, 2.74e-3):
        s, xi = sw.max_slope(t, field="u")
        assert 1 / s == pytest.approx(sw.beta * (ts - t), rel=1e-9)   # 1/S = beta (t_s - t)
        assert xi == pytest.approx(float(sw.char_xi(tau, t)), abs=1e-9)
        sp, _ = sw.max_slope(t, field="p")
        assert sp == pytest.approx(s * sw.impedance(sw.U(tau)), rel=1e-3)


def test_piston_on_upper_wall_mirrors():
    lo, hi = load_scene(SCENE), scene(side="x_upper")
    x = np.linspace(0.0, 1.25, 1001)
    t = 1.5e-3
    np.testing.assert_allclose(S.pressure(x, t, lo), S.pressure(1.25 - x, t, hi), rtol=1e-13,
                               atol=1e-9)
    np.testing.assert_allclose(S.velocity(x, t, lo), -S.velocity(1.25 - x, t, hi), atol=1e-12)
    assert S.formation(hi) == S.formation(lo)


def test_refuses_what_it_cannot_solve():
    sc = load_scene(SCENE)
    with pytest.raises(ValueError, match="past the shock formation"):
        S.pressure([0.5], 2.75e-3, sc)
    far = scene(-1.0)                       # forms at 9.4 m: the front reaches the wall first
    with pytest.raises(ValueError, match="far wall"):
        S.pressure([0.5], 3.4e-3, far)
    raw = copy.deepcopy(sc.raw)
    raw["sources"][0].update(history="step")
    raw["sources"][0].pop("frequency")
    with pytest.raises(ConfigError, match="history"):
        S.simple_wave(scene_from_dict(raw))
    with pytest.raises(ConfigError, match="nonzero"):
        S.simple_wave(scene(0.0))


# ------------------------------------------------------------------------ the metrics

def _result(sc, fields, n=5001):
    x = np.linspace(0.0, sc.length[0], n)
    snaps = []
    for t in sc.snapshots:
        if t < S.formation(sc)["t_exact"]:
            p, v = fields(x, t)
            snaps.append(Snapshot(t, x[:, None], p, v[:, None]))
    return Result("test", sc.name, {}, snaps)


def test_metrics_of_the_exact_solution():
    sc = load_scene(SCENE)

    def simple(x, t):
        p, v = S.pressure(x, t, sc), S.velocity(x, t, sc)
        return np.nan_to_num(p), np.nan_to_num(v)    # behind the piston face: no gas
    m = S.steepening_metrics(sc, _result(sc, simple))
    assert m["fit_snapshots"] == 6
    assert m["rel_l2_p_fit"] < 1e-12 and m["rel_l2_p_last"] < 1e-12
    # neighbour differences of a 0.25 mm grid: measured slope ratio 0.9993 at r = 0.60
    assert abs(m["slope_ratio_fit"] - 1) < 2e-3
    assert m["x_form_rel_err"] == pytest.approx(0.0, abs=1e-3)       # measured -1.2e-4
    assert m["x_form_rel_err_classical"] == pytest.approx(
        m["x_form_est"] / S.formation(sc)["x_classical"] - 1, rel=1e-12)


def test_linear_acoustics_does_not_steepen():
    """The d'Alembert solution keeps its slope: no (or an absurdly far) formation."""
    sc = load_scene(SCENE)

    def linear(x, t):
        return exact.piston_pressure(x, t, sc), exact.piston_velocity(x, t, sc)[:, 0]
    m = S.steepening_metrics(sc, _result(sc, linear))
    assert m["x_form_est"] > 100 * m["x_form_exact"]
    tab = S.steepening_table(sc, _result(sc, linear))
    np.testing.assert_allclose(tab.slope, abs(sc.pistons[0].v0) * 2 * math.pi * 2000
                               / sc.medium.c, rtol=2e-3)


# ------------------------------------------------------------------------ SPH against it

SPH = {"spacing": 1e-3, "h": 1e-3, "kernel": "quintic_spline", "alpha": 0.0,
       "background_pressure": False, "boundary": "mirror"}


@pytest.fixture(scope="module")
def sph_run():
    sc = scene(end=2.5e-3)                   # the pre-formation snapshots only
    settings = resolve("sph", [("test", SPH)])
    return sc, solver.run(sc, settings)


def test_sph_follows_the_simple_wave(sph_run):
    sc, res = sph_run
    tab = S.steepening_table(sc, res)
    assert len(tab) == 9
    fit = tab[tab.in_fit]
    # measured: L2 0.55-0.65 % up to r = 0.60, 2.33 % at r = 0.90; slope ratio 0.978-1.029
    assert fit.rel_l2_p.max() < 0.01
    assert tab.rel_l2_p.iloc[-1] < 0.035
    assert np.all(np.abs(fit.slope_ratio - 1) < 0.05)
    # the steepest point is where the exact one is, to a few spacings (measured <= 1.8 mm)
    assert np.all(np.abs(fit.xi_slope - fit.xi_slope_exact) < 3e-3)
    assert res.cost["wall_time_s"] < 20.0


def test_sph_formation_distance(sph_run):
    sc, res = sph_run
    m = S.steepening_metrics(sc, res)
    # measured +2.94 % at s = 1 mm (+0.89 % at 0.5 mm, +0.28 % at 0.25 mm: converging from
    # above); the exact distance is 0.24 % below the classical one
    assert 0.0 < m["x_form_rel_err"] < 0.05
    assert m["t_form_est"] == pytest.approx(m["t_form_exact"], rel=0.05)


def test_artificial_viscosity_delays_the_formation(sph_run):
    """Monaghan viscosity acts on every compression: the wave steepens later (alpha = 0.5:
    measured +37.8 % in distance, L2 5.3 %) than without (+2.9 %)."""
    sc, res0 = sph_run
    res = solver.run(sc, resolve("sph", [("test", {**SPH, "alpha": 0.5})]))
    m, m0 = S.steepening_metrics(sc, res), S.steepening_metrics(sc, res0)
    assert 0.25 < m["x_form_rel_err"] < 0.5
    assert m["rel_l2_p_fit"] > 4 * m0["rel_l2_p_fit"]
