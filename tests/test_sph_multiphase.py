"""The multiphase (number-density) SPH formulation, sph.formulation = "multiphase".

Hu & Adams 2006: d rho_i/dt = m_i sum_j v_ij . grad W_ij, d v_i/dt = -1/m_i sum_j (p_i V_i^2 +
p_j V_j^2) grad W_ij (V = m / rho), d u_i/dt = p_i / rho_i^2 d rho_i/dt (docs/sph-equations.md).
No neighbour mass weights a pair, so across a density jump between [[media]] the rest state
keeps the bulk spectrum (docs/sph-rest-spectrum.md) and the scheme carries the interface
conditions. Measured (this machine, the full two-media scenes, spacing 1e-4, h = 1.3 s,
background_pressure, default dt): Z2 R_err 0.00115, T_err 0.00019 (standard 0.0226, 0.0089);
Z10 R_err 0.0072, T_err 0.0318 (standard: unstable); Z10 at spacing 2e-4, 1e-4, 5e-5: R_err
0.0327, 0.0072, 0.0018, T_err 0.144, 0.032, 0.0063 (order 2.2: the transmitted pulse, 1/10 of
the incident width, has 5 spacings per width at 1e-4).
"""
from pathlib import Path

import numpy as np
import pytest

from sphbench.errors import ConfigError
from sphbench.exact import two_media as I
from sphbench.methods.sph import kernels as K
from sphbench.methods.sph import solver as sph
from sphbench.methods.sph.pairs import pair_loop as C
from sphbench.methods.sph.pairs import reference as R
from sphbench.methods.sph.pairs.pair_list import pair_rates
from sphbench.methods.sph.particles import build_particles
from sphbench.methods.sph.terms import Terms, select_terms
from sphbench.methods.sph.theory.spectrum import rest_spectrum
from sphbench.scene import load_scene

from test_media import P0, SCENES, pipe, sph_settings
from test_sph_kernels import _random_set

ROOT = Path(__file__).resolve().parents[1]
MP = {"formulation": "multiphase"}


def _two_media_set(dim, n, seed, ratio=100.0):
    """A jittered lattice with random fields, its upper half `ratio` times denser and heavier
    (a density jump as between [[media]])."""
    x, v, rho, p, m = _random_set(dim, n, seed)
    heavy = x[:, 0] > np.median(x[:, 0])
    return x, v, np.where(heavy, ratio, 1.0) * rho, p, np.where(heavy, ratio, 1.0) * m


@pytest.mark.parametrize("dim,bg", [(1, False), (2, True)])
def test_multiphase_rhs_matches_numpy_and_conserves(dim, bg):
    """Compiled multiphase pair sums (artificial viscosity on) against the dense numpy form
    across a density jump of 100, with ghosts; and momentum and energy conserved by the pair
    sums to round-off when every particle is active."""
    n = {1: 60, 2: 144}[dim]
    x, v, rho, p, m = _two_media_set(dim, n, seed=dim + 37)
    h, gamma, p0 = 1.4e-3, 1.4, 101320.0
    c = np.sqrt(gamma * p / rho)
    n_active = n - n // 5
    active = np.arange(n) < n_active
    loop = C.make_pair_loop(Terms(dim, "cubic_spline", artificial_viscosity=True,
                                  background_pressure=bg, multiphase=True))
    sm = K.Smoothing.of("cubic_spline", dim, h)
    kw = dict(smoothing=sm, p0=p0, gamma=gamma, alpha=1.0, beta=2.0, eta2=0.01)
    got = pair_rates(loop.serial, x, v, rho, p, m, n_active, **kw)[:3]
    ref = R.rhs_numpy(x, v, rho, p, c, m, active, kernel="cubic_spline", h=h, p0=p0,
                      alpha=1.0, beta=2.0, eta2=0.01, background_pressure=bg, multiphase=True)
    std = R.rhs_numpy(x, v, rho, p, c, m, active, kernel="cubic_spline", h=h, p0=p0,
                      alpha=1.0, beta=2.0, eta2=0.01, background_pressure=bg)
    for g, r, s in zip(got, ref, std):
        scale = np.max(np.abs(r))
        assert np.max(np.abs(g - r)) <= 1e-12 * scale          # measured 6e-16
        assert np.max(np.abs(s - r)) > 0.1 * scale             # not the standard sums
    assert loop.mp and not C.make_pair_loop(Terms(dim, "cubic_spline")).mp
    # all active: sum m_i a_i = 0; sum m_i (v_i . a_i + du_i) = 0 with the full pressure
    drho, acc, du = pair_rates(loop.serial, x, v, rho, p, m, n, **kw)[:3]
    f_scale = np.max(np.abs(m[:, None] * acc))
    assert np.max(np.abs(np.sum(m[:, None] * acc, axis=0))) <= 1e-12 * n * f_scale
    if not bg:
        power = m * (np.sum(v * acc, axis=1) + du)
        assert abs(power.sum()) <= 1e-12 * n * np.max(np.abs(power))
    # each particle isentropic but for the viscous heating: du = p / rho^2 drho at alpha = 0
    drho0, _, du0 = pair_rates(loop.serial, x, v, rho, p, m, n, **{**kw, "alpha": 0.0,
                                                                   "beta": 0.0})[:3]
    np.testing.assert_allclose(du0, p / rho**2 * drho0, rtol=1e-12,
                               atol=1e-14 * np.abs(du0).max())


def test_each_multiphase_term_matches_its_reference():
    n, h = 12, 1.4e-3
    x, v, rho, p, m = _two_media_set(1, n, seed=41)
    dx, r, g = R.pair_geometry(x, "cubic_spline", h)
    vdotg = np.sum((v[:, None, :] - v[None, :, :]) * g[:, :, None] * dx, axis=-1)
    P = p / rho**2
    visc = np.random.default_rng(5).standard_normal((n, n))
    visc = 0.5 * (visc + visc.T) * np.abs(P).max()
    pij_ref = R.multiphase_pressure(P, m)
    drho = np.zeros(n)
    du = np.zeros(n)
    for i in range(n):
        for j in range(i + 1, n):
            a, b = C.multiphase_continuity(vdotg[i, j], m[i], m[j])
            drho[i] += a
            drho[j] += b
            assert C.multiphase_pressure(P[i], P[j], m[i], m[j]) == pytest.approx(
                pij_ref[i, j], rel=1e-14)
            a, b = C.multiphase_energy(P[i], P[j], visc[i, j], vdotg[i, j], m[i], m[j])
            du[i] += a
            du[j] += b
    np.testing.assert_allclose(drho, R.multiphase_continuity(m, vdotg), rtol=1e-12,
                               atol=1e-14 * np.abs(drho).max())
    np.testing.assert_allclose(du, R.multiphase_energy(m, P, visc, vdotg), rtol=1e-12,
                               atol=1e-14 * np.abs(du).max())


def test_multiphase_rest_state_is_an_equilibrium_with_full_pressure():
    """Lattice volumes are equal on both sides of the jump, so p0 (V_i^2 + V_j^2) grad W sums to
    zero there (the standard form's m_j (p0/rho_i^2 + p0/rho_j^2) does not): full pressure is
    allowed with [[media]] in this formulation only."""
    sc = pipe(100.0, profile={"profile": "rest"}, length=0.004, iface=0.002)
    st = sph_settings(**MP, background_pressure=False)
    sph.check(sc, st)
    parts = build_particles(sc, st, select_terms(sc, st))
    x, rho, m = parts.x, parts.rho, parts.m
    p = (1.4 - 1) * rho * parts.u
    args = dict(kernel="cubic_spline", h=1.3e-4, p0=P0, alpha=0.0, beta=0.0, eta2=0.01,
                background_pressure=False)
    inner = (x[:, 0] > 4e-4) & (x[:, 0] < 3.6e-3)          # away from the walls (no ghosts)
    scale = P0 / (rho.min() * 1.3e-4)                      # p0 / (rho h)
    for mp, lo, hi in ((True, 0.0, 1e-12), (False, 10.0, np.inf)):
        acc = R.rhs_numpy(x, 0 * x, rho, p, 0 * p, m, inner, multiphase=mp, **args)[1]
        assert lo <= np.abs(acc).max() / scale <= hi       # multiphase 0; standard 49
    with pytest.raises(ConfigError) as err:
        sph.check(sc, sph_settings(background_pressure=False))
    assert err.value.key == "sph.background_pressure"


def test_multiphase_rest_state_spectrum_beside_a_density_jump():
    """The stiff interface mode of the standard form is gone: at density ratio 100 (40
    particles, h/s = 1.3) no eigenvalue grows, omega_max is the uniform gas's (0.804 against
    0.807 c1/s; standard: 41.2) and the solver's step amplifies as in the uniform gas (1.000523
    against 1.000529; standard 16.1). Ratio 4 (measured 0.804, 1.000523): docs only."""
    s, c1 = 1e-4, 376.627136568782
    st = sph_settings(**MP)
    out = {}
    for ratio in (1.0, 100.0):
        sc = pipe(ratio, media=[] if ratio == 1 else None, profile={"profile": "rest"},
                  length=0.004, iface=0.002)
        out[ratio] = rest_spectrum(sc, st)
    o = out[100.0]
    assert o["growth"] * s / c1 < 1e-12                                # 1e-16
    assert o["omega_max"] == pytest.approx(out[1.0]["omega_max"], rel=0.01)      # 0.804, 0.807
    assert o["step_radius"] < 1.0006                                   # 1.000523
    assert out[1.0]["omega_max"] * s / c1 == pytest.approx(0.807, abs=0.01)


def test_multiphase_particles_carry_their_medium_mass():
    sc = load_scene(SCENES[10])
    st = sph_settings(**MP)
    parts = build_particles(pipe(100.0, profile={"profile": "rest"}), st, select_terms(sc, st))
    dense = parts.x[:, 0] > 0.06
    np.testing.assert_allclose(parts.m, np.where(dense, 100.0, 1.0) * 1e-4, rtol=1e-15)
    np.testing.assert_allclose(parts.rho * 1e-4, parts.m, rtol=1e-15)    # V = s at rest


@pytest.mark.parametrize("z,bound", [(10, 0.05), (2, 0.01)])
def test_multiphase_reflection_and_transmission(z, bound):
    """R and T of the two-media scenes within 5 % (Z2/Z1 = 10) and 1 % (Z2/Z1 = 2) of the
    exact coefficients (measured Z10 0.0072, 0.032; Z2 0.0012, 0.0002), their zero-frequency
    (integral) forms within 0.1 % (measured 2e-4), E + p0 V conserved (3e-6 of the pulse
    energy)."""
    sc = load_scene(SCENES[z])
    res = sph.run(sc, sph_settings(**MP))
    assert "multiphase" in res.meta["terms"]
    m = I.rt_metrics(sc, res)
    assert m["R_err"] < bound and m["T_err"] < bound, (m["R_err"], m["T_err"])
    assert m["R_integral_err"] < 1e-3 and m["T_integral_err"] < 1e-3
    d = res.diagnostics
    assert d.mass.iloc[-1] == d.mass.iloc[0]
    e = d.total_energy + sc.medium.p0 * d.volume
    assert (e - e[0]).abs().max() < 1e-4 * I.energy(sc)


# ------------------------------------------------------------------ gas into a Tait-type liquid

LIQUID = ROOT / "studies" / "scenes" / "two-media-liquid.toml"


def _air_liquid(length=0.004, iface=0.002, **change):
    liq = load_scene(LIQUID).media[0].medium
    item = {"lower": [iface], "upper": [length], "rho0": liq.rho0, "gamma": liq.gamma,
            "p_inf": liq.p_inf, "u0": liq.u0, **change}
    item = {k: v for k, v in item.items() if v is not None}      # None: the key left out
    return pipe(media=[item], profile={"profile": "rest"}, length=length, iface=iface)


def test_tait_liquid_medium():
    """A [[media]] box with p_inf is the stiffened gas p = (gamma - 1) rho u - gamma p_inf
    (Tait's isentrope, B = p0 + p_inf): its own gamma, the same p0, c and Z from B; the SPH
    particles start at its rho0 and p0; what its EOS cannot be used with is refused."""
    sc = load_scene(LIQUID)
    liq = sc.media[0].medium
    assert liq.p0 == pytest.approx(P0, rel=1e-12) and liq.c == pytest.approx(1480.0, rel=1e-12)
    assert liq.gamma * (liq.p0 + liq.p_inf) == pytest.approx(liq.rho0 * liq.c**2, rel=1e-12)
    R, T = I.coefficients(sc.medium.impedance, liq.impedance)
    assert liq.impedance / sc.medium.impedance == pytest.approx(3929.6, abs=0.1)
    assert (R, T) == pytest.approx((0.999491, 1.999491), abs=1e-6)
    assert sc.c_max == 1480.0
    with pytest.raises(ConfigError) as err:
        _air_liquid(u0=1.001 * liq.u0)
    assert err.value.key == "media[0].u0" and f"use u0 = {liq.u0:.10g}" in str(err.value)
    with pytest.raises(ConfigError) as err:         # a liquid names its own gamma
        _air_liquid(gamma=None)
    assert err.value.key == "media[0].gamma"
    # SPH: each particle at its medium's rho0 and p0, m = rho0 s, pressure from its own EOS
    small = _air_liquid()
    st = sph_settings(**MP)
    sysm = sph.ParticleSystem(small, {**st, "dt_used": 1e-9})
    P = sysm.parts
    wet = P.x[:, 0] > 0.002
    np.testing.assert_allclose(P.rho, np.where(wet, 1000.0, 1.0), rtol=1e-15)
    np.testing.assert_allclose(P.m, P.rho * 1e-4, rtol=1e-15)
    np.testing.assert_allclose(sysm.pressure(P.rho, P.u), P0, rtol=1e-9)
    for key, value in (("alpha", 0.1), ("boundary", "adami")):
        with pytest.raises(ConfigError) as err:
            sph.check(small, sph_settings(**MP, **{key: value}))
        assert err.value.key == f"sph.{key}"


def test_air_liquid_rest_spectrum_interface_mode():
    """Air beside the liquid (40 particles, h/s = 1.3): no growing eigenvalue in either form,
    but an interface mode far above the liquid's own omega_max (0.807 c_l / s): an air particle
    whose kernel reaches into the liquid moves against the liquid's stiffness K_l with its own
    small mass. Multiphase: omega_max 12.5 c_l / s, 2 / omega_max = 0.62 of the default dt;
    standard 105.5 c_l / s (0.073). The solver's leapfrog step then grows by 2.44 per step at
    half the default dt (multiphase), 1.0035 at a tenth; Verlet is neutral below
    omega dt = 2, so a multiphase run at half the default dt holds (studies/stability.toml,
    media:sph-liquid-multiphase)."""
    s, cl = 1e-4, 1480.0
    sc = _air_liquid()
    out = {}
    for form in ("standard", "multiphase"):
        st = sph_settings(formulation=form)
        out[form] = o = rest_spectrum(sc, st, dt=0.25 * sph.stability_limit(sc, st))
        o["dt_ratio"] = o["dt_stable"] / (0.5 * sph.stability_limit(sc, st))
        assert o["growth"] * s / cl < 1e-12                                   # 2e-16, 5e-16
    mp, std = out["multiphase"], out["standard"]
    assert 10 < mp["omega_max"] * s / cl < 15                                # 12.5
    assert 0.5 < mp["dt_ratio"] < 1.0                                         # 0.615
    assert std["omega_max"] > 6 * mp["omega_max"] and std["dt_ratio"] < 0.1   # 105.5, 0.073
    assert 2.0 < mp["step_radius"] < 3.0                                      # 2.44
