"""A large-amplitude piston steepening into a shock: the exact Rankine-Hugoniot solution
(sphbench.exact.piston_shock) and SPH with Monaghan artificial viscosity against it.

Scenes: studies/scenes/piston-shock-20.toml and piston-shock-60.toml (0.1 m pipe, v0 = 20 and
60 m/s, run until the shock has crossed 66 % of it). They are small (100 particles, ~170 steps,
about 0.01 s each once compiled), so the tests run them at full size.

SPH settings (chosen from a sweep of h/s = 1.0 ... 2.0, spacing 1e-3, 5e-4 and 2.5e-4, with
and without background pressure): spacing 1e-3, h = 2 s, alpha = 1, beta = 2, mirror walls,
background_pressure = true, dt = the solver's default (half its stability limit
0.4 h / (c + v0)). With full pressure the shock speed and the plateau are off by up to
10.7 % and 14 % at non-integer h/s (the lattice term of sphbench.methods.sph.theory.dispersion, acting on the
compressed gas); with background subtraction by at most 2.6 % and 1.2 % at any h/s tried,
and refining the spacing at fixed h/s changes the errors by < 0.5 points.

Metrics: shock position x_s = half-jump crossing of the particle pressures
(sphbench.metrics.front_position, level (p2 - p0) / 2); "position" error x_s(t_end) / t_end
against S (includes the formation of the shock at the impulsive start), "speed" error
(x_s(t_end) - x_s(1e-4 s)) / (t_end - 1e-4 s) against S; plateau = mean gauge pressure of the
particles between the piston + 3 h and the shock - 10 h (the 10-90 % shock width is 7-12 h
with alpha = 1) against p2 - p0.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from sphbench.errors import ConfigError
from sphbench import exact
from sphbench.methods.sph import solver
from sphbench.scene import load_scene, scene_from_dict
from sphbench.settings import resolve
from sphbench.exact.piston_shock import (piston_shock, piston_shock_pressure, shock_errors,
                                         shock_position, shock_state)

ROOT = Path(__file__).resolve().parents[1]
SCENES = {v: ROOT / "studies" / "scenes" / f"piston-shock-{v}.toml" for v in (20, 60)}
GAMMA, RHO0, U0 = 1.4, 1.0, 253300.0
P0 = (GAMMA - 1) * RHO0 * U0
C0 = math.sqrt(GAMMA * P0 / RHO0)


def tube(v0, side="x_lower", length=0.1, t_end=1e-4, history="step"):
    walls = {"x_lower": "rigid", "x_upper": "rigid", side: "piston"}
    src = {"type": "piston", "wall": side, "history": history, "v0": v0}
    if history == "sine":
        src["frequency"] = 1e4
    return scene_from_dict({
        "scene": {"name": "tube", "dim": 1},
        "domain": {"lower": [0.0], "upper": [length]},
        "medium": {"gamma": GAMMA, "rho0": RHO0, "u0": U0},
        "initial": {"profile": "rest"}, "walls": walls, "sources": [src],
        "time": {"end": t_end}, "physics": {"nonlinear": True}})     # a shock tube


# ------------------------------------------------------------------------ exact solution

@pytest.mark.parametrize("u_p", [1e-3, 2.0, 20.0, 60.0, 300.0, 2000.0])
def test_rankine_hugoniot_fluxes_balance(u_p):
    st = shock_state(GAMMA, RHO0, P0, u_p)
    w0, w2 = st.S, st.S - st.u2                     # speeds into / out of the shock, its frame
    mass0, mass2 = RHO0 * w0, st.rho2 * w2
    mom0, mom2 = P0 + RHO0 * w0**2, st.p2 + st.rho2 * w2**2
    h0 = GAMMA / (GAMMA - 1) * P0 / RHO0
    h2 = GAMMA / (GAMMA - 1) * st.p2 / st.rho2
    en0, en2 = mass0 * (h0 + 0.5 * w0**2), mass2 * (h2 + 0.5 * w2**2)
    assert mass2 == pytest.approx(mass0, rel=1e-12)
    assert mom2 == pytest.approx(mom0, rel=1e-12)
    assert en2 == pytest.approx(en0, rel=1e-12)
    # the piston relation u_p = 2 c0 / (gamma + 1) (M_s - 1 / M_s) it was solved from
    ms = st.S / C0
    assert 2 * C0 / (GAMMA + 1) * (ms - 1 / ms) == pytest.approx(u_p, rel=1e-10)
    assert st.S > C0 and st.p2 > P0 and st.rho2 > RHO0          # compressive, supersonic
    assert st.rho2 < RHO0 * (GAMMA + 1) / (GAMMA - 1)            # below the strong-shock limit


def test_weak_shock_limit_is_linear_acoustics():
    for u_p in (1e-4, 1e-3, 1e-2):
        st = shock_state(GAMMA, RHO0, P0, u_p)
        mp = u_p / C0
        assert st.S / C0 - 1 == pytest.approx((GAMMA + 1) / 4 * mp, rel=1e-3)   # S -> c0
        assert st.dp == pytest.approx(RHO0 * C0 * u_p, rel=2 * mp)              # -> Z u_p
    # the paper's 2 mm/s piston: the same jump as the linear exact step, to 1e-5
    sc = tube(2e-3)
    S, p2, rho2, u2 = piston_shock(sc)
    linear = exact.piston_pressure(np.array([0.01]), 1e-4, sc)[0]
    assert p2 - P0 == pytest.approx(linear, rel=1e-5)
    assert S == pytest.approx(C0, rel=1e-5) and u2 == 2e-3


def test_strong_shock_limit():
    st = shock_state(GAMMA, RHO0, P0, 1e6 * C0)
    assert st.S / st.u2 == pytest.approx((GAMMA + 1) / 2, rel=1e-6)
    assert st.rho2 == pytest.approx(RHO0 * (GAMMA + 1) / (GAMMA - 1), rel=1e-6)


def test_scene_values_and_pressure_field():
    sc = load_scene(SCENES[60])
    S, p2, rho2, u2 = piston_shock(sc)
    # 60 m/s: M_p = 0.1593, S = 414.34 m/s, p2 - p0 = 24861 Pa (linear 22598), rho2 = 1.1693
    assert S == pytest.approx(414.34, abs=0.01)
    assert p2 - sc.medium.p0 == pytest.approx(24860.6, abs=0.1)
    assert rho2 == pytest.approx(1.16933, abs=1e-5) and u2 == 60.0
    t = sc.t_end
    x = np.array([0.001, 0.0097, 0.03, 0.066, 0.0664, 0.09])
    p = piston_shock_pressure(x, t, sc)
    assert np.isnan(p[0])                                       # behind the piston face
    np.testing.assert_allclose(p[1:], [p2 - P0] * 3 + [0.0, 0.0])
    assert shock_position(sc, t) == pytest.approx(S * t)
    assert 0.6 < shock_position(sc, t) / sc.length[0] < 0.7     # 60-70 % of the pipe
    assert 0.6 < shock_position(load_scene(SCENES[20]), load_scene(SCENES[20]).t_end) / 0.1 < 0.7
    with pytest.raises(ValueError, match="far wall"):
        piston_shock_pressure(x, 0.1 / S * 1.01, sc)


def test_piston_on_upper_wall_mirrors():
    lo, hi = tube(20.0), tube(20.0, side="x_upper")
    x = np.linspace(0.0005, 0.0995, 100)
    np.testing.assert_array_equal(piston_shock_pressure(x, 1e-4, lo),
                                  piston_shock_pressure(0.1 - x, 1e-4, hi))


def test_refuses_other_pistons():
    with pytest.raises(ConfigError, match="history"):
        piston_shock(tube(20.0, history="sine"))
    with pytest.raises(ConfigError, match="v0 > 0"):
        piston_shock(tube(-20.0))
    with pytest.raises(ValueError, match="u_p > 0"):
        shock_state(GAMMA, RHO0, P0, 0.0)


# ------------------------------------------------------------------------ SPH against it

SPH = {"spacing": 1e-3, "h": 2e-3, "alpha": 1.0, "beta": 2.0, "boundary": "mirror",
       "background_pressure": True}
# Relative errors measured with SPH above (x86-64, numba serial path; deterministic):
#   v0     position  speed    plateau  work
#   20     -0.67 %   +0.14 %  -0.31 %  +0.12 %
#   60     -0.24 %   +0.41 %  -0.27 %  +0.40 %
# For comparison, h = s: 20 m/s -0.12 / +0.25 / -0.23 / +0.17 %, 60 m/s +0.89 / +1.21 /
# -0.60 / +0.87 %; the worst h/s tried (1.5-1.6) reaches -2.6 % in position and -2.0 % in work.
BOUNDS = {"position": 0.010, "speed": 0.0075, "plateau": 0.0075, "work": 0.0075}
T_MID = 1.0e-4


@pytest.fixture(scope="module", params=sorted(SCENES), ids=lambda v: f"v0={v}")
def shock_run(request):
    sc = load_scene(SCENES[request.param])
    settings = resolve("sph", [("test", SPH)])
    solver.check(sc, settings)              # the default dt lies inside the stability limit
    return sc, settings, solver.run(sc, settings)


def _errors(sc, settings, res):
    diag = res.diagnostics
    assert diag.t.iloc[-1] == pytest.approx(sc.t_end)
    return shock_errors(sc, settings["h"], res, T_MID)


def test_sph_reproduces_the_shock(shock_run):
    sc, settings, res = shock_run
    err = _errors(sc, settings, res)
    assert err["plateau_particles"] >= 30
    for key, bound in BOUNDS.items():
        assert abs(err[key]) <= bound, (key, err)
    assert res.cost["wall_time_s"] < 10.0


def test_sph_energy_follows_the_piston_work(shock_run):
    """Total energy is not conserved: the piston does work p2 u_p t on the gas. The rise is
    large against the run's round-off and matches the exact work (bound in BOUNDS['work'])."""
    sc, settings, res = shock_run
    diag = res.diagnostics
    e = diag.total_energy.to_numpy()
    rise = e[-1] - e[0]
    S, p2, _, _ = piston_shock(sc)
    assert rise > 0.9 * p2 * sc.pistons[0].v0 * sc.t_end
    assert rise > 1e-3 * e[0]                 # 1.47 % (20 m/s) and 4.80 % (60 m/s) of E(0)
    assert np.all(np.diff(e) > 0)             # the piston pushes all the time
    # momentum: the shocked mass rho0 S t moves at u_p, the impulse (p2 - p0) t of the piston;
    # measured +0.87 % (20 m/s) and +1.01 % (60 m/s)
    mom = diag.momentum_x.iloc[-1] - diag.momentum_x.iloc[0]
    assert mom == pytest.approx(RHO0 * S * sc.t_end * sc.pistons[0].v0, rel=0.015)


def test_sph_shock_in_a_tube_at_reduced_size():
    """The 20 m/s shock in a 3-D tube of 20 mm x 20 mm with mirror side walls, at 2 mm spacing
    (5000 particles, h = 2 s): the shock stays plane and matches Rankine-Hugoniot. Measured:
    position -2.0 % (the front is a few h wide at this resolution; -1.05 % at 1 mm), speed
    -0.17 %, plateau -0.74 %, piston work +0.06 % (x the tube's cross-section)."""
    sc = load_scene(ROOT / "studies" / "scenes" / "tube-shock-20.toml")
    st = resolve("sph", [("test", {**SPH, "spacing": 2e-3, "h": 4e-3})])
    res = solver.run(sc, st)
    err = shock_errors(sc, st["h"], res, T_MID)
    assert abs(err["position"]) < 0.03
    assert abs(err["speed"]) < 0.005
    assert abs(err["plateau"]) < 0.015
    assert abs(err["work"]) < 0.005
    # plane: behind the shock the velocity across the tube stays small against u_p
    snap = res.snapshot_at(sc.t_end)
    fluid = snap.extra["kind"] == 0
    assert np.sqrt(np.mean(np.sum(snap.v[fluid][:, 1:] ** 2, axis=1))) < 0.05 * 20.0


def _viscous_coefficient(dim, alpha=1.0, s=1e-3, hs=2.0, eta2=0.01):
    """K with a_x = K u'' for Monaghan's viscosity (beta = 0) at the centre of a lattice in a
    compressing plane flow u = -U x + g x^2 / 2 (every pair approaching), from the compiled
    pair loop; the pressure is uniform, so on the lattice only the viscosity accelerates."""
    from sphbench.methods.sph.kernels import Smoothing
    from sphbench.methods.sph.pairs.pair_list import pair_rates
    from sphbench.methods.sph.pairs.pair_loop import make_pair_loop
    from sphbench.methods.sph.terms import Terms
    n = 13                                   # 6 spacings each side: beyond the support 2 h = 4 s
    g1 = (np.arange(n) - n // 2) * s
    x = np.stack([a.ravel() for a in np.meshgrid(*[g1] * dim, indexing="ij")], axis=1)
    centre = int(np.argmin(np.sum(x * x, axis=1)))
    U, g = 1e3, 1e4
    v = np.zeros_like(x)
    v[:, 0] = -U * x[:, 0] + 0.5 * g * x[:, 0] ** 2
    ones = np.ones(len(x))
    loop = make_pair_loop(Terms(dim, "cubic_spline", artificial_viscosity=True))
    h = hs * s
    _, acc, _, _ = pair_rates(loop.serial, x, v, ones, ones * P0, ones * s**dim, len(x),
                              smoothing=Smoothing.of("cubic_spline", dim, h), p0=P0,
                              gamma=GAMMA, alpha=alpha, beta=0.0, eta2=eta2)
    c = math.sqrt(GAMMA * P0)
    return acc[centre, 0] / g / (alpha * c * h)


def test_monaghan_viscosity_of_a_plane_wave_depends_on_the_dimension():
    """Why the 3-D tube's shock lags more than the 1-D pipe's at the same alpha and h
    (docs/piston-shock.md): for a plane compression Monaghan's Pi_ij acts as a longitudinal
    viscosity K = alpha c h d <cos^4> / 2 (the continuum limit of the pair sum; <cos^4> = 1,
    3/8, 1/5 in 1-D, 2-D, 3-D): 0.5, 0.375, 0.3 alpha c h, so the 3-D shock at alpha = 1 has
    0.6 of the 1-D dissipation. Measured on the lattice at h/s = 2: 0.5000, 0.3021 with
    eta^2 = 1e-8; with the runs' eta^2 = 0.01 (which weakens the nearest pairs most, so 1-D
    most) 0.4911 and 0.2991, ratio 0.609."""
    k1, k3 = _viscous_coefficient(1, eta2=1e-8), _viscous_coefficient(3, eta2=1e-8)
    assert k1 == pytest.approx(0.5, rel=1e-6)
    assert k3 == pytest.approx(0.3, rel=0.01)
    r1, r3 = _viscous_coefficient(1), _viscous_coefficient(3)
    assert r3 / r1 == pytest.approx(0.609, abs=0.003)
