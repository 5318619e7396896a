"""SPH physical viscosity and heat conduction (a thermoviscous [physics] absorption): the
compiled terms against numpy, what they conserve, the decay of a standing mode against the
exact decaying mode, and that lossless scenes compile without them."""
import tomllib

import numpy as np
import pytest

from sphbench import exact
from sphbench.errors import ConfigError
from sphbench.exact import decaying_mode as dm
from sphbench.methods import sph
from sphbench.methods.sph import kernels as K
from sphbench.methods.sph import thermoviscous
from sphbench.methods.sph.pairs.pair_list import pair_rates
from sphbench.methods.sph.pairs.pair_loop import make_pair_loop
from sphbench.methods.sph.pairs.reference import rhs_numpy
from sphbench.methods.sph.terms import Terms, select_terms
from sphbench.metrics import damped_oscillation_fit
from sphbench.scene import load_scene, scene_from_dict
from sphbench.settings import resolve

from test_sph_kernels import _random_set

VISCOUS = "studies/scenes/standing-mode-1d-viscous.toml"
MU, MU_B, KAPPA = 0.3, 0.2, 40.0


# dimension, artificial viscosity, gradient correction, heat conduction: every record layout
# (density column shared with the artificial viscosity's, or its own; before the correction
# matrix; temperature last)
CASES = [(1, False, False, True), (2, True, False, True), (2, False, True, False),
         (3, False, False, True)]


@pytest.mark.parametrize("dim,av,cg,hc", CASES)
def test_compiled_terms_match_numpy(dim, av, cg, hc):
    n = {1: 60, 2: 144, 3: 343}[dim]
    x, v, rho, p, m = _random_set(dim, n, seed=dim + 41)
    h, gamma, p0, kernel = 1.4e-3, 1.4, 101320.0, "cubic_spline"
    c = np.sqrt(gamma * p / rho)
    temp = 300.0 * (1 + 0.01 * np.random.default_rng(dim).standard_normal(n))
    n_active = n - n // 5
    active = np.arange(n) < n_active
    alpha, beta = (1.0, 2.0) if av else (0.0, 0.0)
    a, b = 5 / 3 * MU - MU_B, (dim + 2) * (MU / 3 + MU_B)
    loop = make_pair_loop(Terms(dim, kernel, artificial_viscosity=av, gradient_correction=cg,
                                physical_viscosity=True, heat_conduction=hc))
    got = pair_rates(loop.serial, x, v, rho, p, m, n_active,
                     smoothing=K.Smoothing.of(kernel, dim, h), p0=p0, gamma=gamma,
                     alpha=alpha, beta=beta, eta2=0.01,
                     physical=(a, b, 2 * KAPPA, 0.02), temperature=temp if hc else None)[:3]
    kw = dict(kernel=kernel, h=h, p0=p0, alpha=alpha, beta=beta, background_pressure=False,
              gradient_correction=cg)
    ref = rhs_numpy(x, v, rho, p, c, m, active, eta2=0.01, **kw)
    # the reference takes one eta^2 for all terms: give it the physical terms' separately
    extra = rhs_numpy(x, v, rho, p, c, m, active, eta2=0.02, viscosity=(a, b),
                      conduction=(KAPPA, temp) if hc else None, **kw)
    plain = rhs_numpy(x, v, rho, p, c, m, active, eta2=0.02, **kw)
    for g, r, e, q in zip(got, ref, extra, plain):
        want = r + (e - q)
        assert np.max(np.abs(g - want)) <= 1e-12 * np.max(np.abs(want))
    for k in (1, 2):       # the terms change acceleration and energy
        assert np.max(np.abs(got[k] - ref[k])) > 1e-3 * np.max(np.abs(ref[k]))


@pytest.mark.parametrize("dim", [1, 2])
def test_pair_terms_keep_momentum_and_energy(dim):
    """With every particle active (no ghosts), the viscous force and heating and the heat
    flux together change neither the momentum nor the total energy sum_i m_i (|v_i|^2 / 2 +
    u_i): to rounding. The viscosity dissipates (kinetic energy rate < 0) and conduction moves
    heat down the temperature differences."""
    n = {1: 60, 2: 144}[dim]
    x, v, rho, p, m = _random_set(dim, n, seed=dim + 5)
    temp = 300.0 + 3.0 * np.random.default_rng(2).standard_normal(n)
    kernel, h = "cubic_spline", 1.4e-3
    loop = make_pair_loop(Terms(dim, kernel, physical_viscosity=True, heat_conduction=True))
    kw = dict(smoothing=K.Smoothing.of(kernel, dim, h), p0=1e5, gamma=1.4, alpha=0.0,
              beta=0.0, eta2=0.01, temperature=temp)
    a, b = 5 / 3 * MU, (dim + 2) * MU / 3
    on = pair_rates(loop.serial, x, v, rho, p, m, n, physical=(a, b, 2 * KAPPA, 0.01), **kw)
    off = pair_rates(loop.serial, x, v, rho, p, m, n, physical=(0.0, 0.0, 0.0, 0.01), **kw)
    acc, du = on[1] - off[1], on[2] - off[2]
    momentum = np.sum(m[:, None] * acc, axis=0)
    kinetic = np.sum(m * np.sum(v * acc, axis=1))
    heat = np.sum(m * du)
    scale = np.sum(m * np.abs(du))
    assert np.max(np.abs(momentum)) < 1e-13 * np.sum(m[:, None] * np.abs(acc))
    assert kinetic < 0
    assert abs(kinetic + heat) < 1e-13 * scale
    # conduction alone: no net heat, and the hottest particle cools
    cond = pair_rates(loop.serial, x, np.zeros_like(v), rho, p, m, n,
                      physical=(0.0, 0.0, 2 * KAPPA, 0.01), **kw)
    base = pair_rates(loop.serial, x, np.zeros_like(v), rho, p, m, n,
                      physical=(0.0, 0.0, 0.0, 0.01), **kw)
    dq = cond[2] - base[2]
    assert abs(np.sum(m * dq)) < 1e-13 * np.sum(m * np.abs(dq))
    assert dq[np.argmax(temp)] < 0 < dq[np.argmin(temp)]


def _run(spacing, **extra):
    sc = load_scene(VISCOUS)
    st = resolve("sph", [("test", {"spacing": spacing, "h": 2 * spacing, **extra})])
    res = sph.run(sc, st)
    b0, w0 = dm.decay_rate(sc)
    b, w, *_ = damped_oscillation_fit(res.probes["t"], res.probes.iloc[:, 1], b0, w0)
    return sc, res, b / b0 - 1, w / w0 - 1


def test_standing_mode_decays_at_the_exact_rate():
    """standing-mode-1d-viscous (mu = 0.3 Pa s, alpha_t = 197.4 1/s), h = 2 s, cubic spline,
    2.6 periods, the rate fitted to the probe history at x = L/4: with Morris's eta^2 = 0.01
    the rate is 1.8 % low at every spacing (-1.871, -1.802, -1.787 % at 2, 1, 0.5 mm: the
    regularisation of the nearest pairs, r^2 / (r^2 + 0.01 h^2) = 0.96 at r = s); with
    eta^2 = 1e-6 the error falls at second order (-0.091, -0.022, -0.0067 %). The frequency is
    within 2.4e-4. The total energy, heating included, changes by 2.3e-4, 5.8e-5, 1.5e-5 of the
    acoustic energy the mode loses (a time-step error; studies/absorption.toml)."""
    sc, res, err, werr = _run(1e-3)
    assert -0.0185 < err < -0.0175 and abs(werr) < 1e-4
    assert res.meta["terms"][:4] == ["continuity", "momentum", "energy", "physical_viscosity"]
    errs = {s: _run(s, physical_eta2=1e-6)[2] for s in (2e-3, 1e-3)}
    assert abs(errs[2e-3]) < 1.2e-3 and abs(errs[1e-3]) < 3e-4
    assert abs(errs[2e-3] / errs[1e-3]) > 3.5          # second order: 4.25 measured
    # the heating keeps the total energy: its change is below 1e-4 of the acoustic energy the
    # mode lost (42 % of it)
    d = res.diagnostics
    drift = abs(d["total_energy"].iloc[-1] - d["total_energy"].iloc[0])
    lost = exact.energy(sc, 0.0) - exact.energy(sc, sc.t_end)
    assert lost > 0.3 * exact.energy(sc, 0.0)
    assert drift < 1e-4 * lost


def test_lossless_scenes_compile_without_the_terms():
    sc = load_scene("studies/scenes/standing-mode-1d.toml")
    st = resolve("sph", [("test", {"spacing": 1e-3, "h": 2e-3})])
    terms = select_terms(sc, st)
    assert not terms.physical_viscosity and not terms.heat_conduction
    assert "physical_viscosity" not in terms.names()
    loop = make_pair_loop(terms)
    assert not loop.pv and not loop.hc


def _with(absorption, dim=1):
    with open(VISCOUS, "rb") as fh:
        data = tomllib.load(fh)
    data["physics"] = {"absorption": absorption}
    if dim == 2:
        data["scene"]["dim"] = 2
        data["domain"] = {"lower": [0.0, 0.0], "upper": [0.1, 0.02]}
        data["initial"]["mode"] = [1, 0]
        data["walls"].update(y_lower="rigid", y_upper="rigid")
        data["record"]["probes"] = [[0.025, 0.01]]
    return scene_from_dict(data, "v.toml")


@pytest.mark.parametrize("absorption, dim, key", [
    ({"model": "power_law", "alpha0": 0.5, "y": 1.5}, 1, "physics.absorption.model"),
    ({"model": "thermoviscous", "shear_viscosity": 0.1, "bulk_viscosity": 0.2}, 2,
     "physics.absorption.bulk_viscosity"),
])
def test_what_the_terms_do_not_model_is_refused(absorption, dim, key):
    sc = _with(absorption, dim)
    st = resolve("sph", [("test", {"spacing": 1e-3, "h": 2e-3})])
    with pytest.raises(ConfigError) as err:
        sph.check(sc, st)
    assert err.value.key == key


def test_time_step_limit_includes_the_viscous_one():
    """dt <= 0.125 h^2 rho0 / (4/3 mu + mu_B) (Morris), and 0.125 h^2 rho0 c_v / kappa."""
    sc = _with({"model": "thermoviscous", "shear_viscosity": 0.3, "bulk_viscosity": 0.1,
                "thermal_conductivity": 50.0, "heat_capacity_cp": 1005.0})
    h = 2e-3
    visc = 0.125 * h * h * 1.0 / (0.4 + 0.1)
    heat = 0.125 * h * h * 1.0 * (1005.0 / 1.4) / 50.0
    assert thermoviscous.dt_limit(sc, h) == pytest.approx(min(visc, heat), rel=1e-14)
    st = resolve("sph", [("test", {"spacing": 1e-3, "h": h, "dt": 1.01 * min(visc, heat)})])
    with pytest.raises(ConfigError) as err:
        sph.check(sc, st)
    assert err.value.key == "sph.dt"


@pytest.mark.parametrize("dim, side", [(2, 40), (3, 24)])
def test_viscous_operator_on_a_lattice_is_newtonian(dim, side):
    """The continuum limit of the pair force (A v_ij + B (v_ij . e) e), A = 5/3 mu - mu_B,
    B = (dim + 2) (mu / 3 + mu_B), on a square / cubic lattice (h = 2 s, eta^2 = 1e-6, the
    interior particles, the rest as neighbours only): a longitudinal wave v_x = sin(k x) feels
    -(4/3 mu + mu_B) k^2 v / rho, a shear wave v_y = sin(k x) -mu k^2 v / rho (wavelength 64 s).
    Measured effective / continuum: longitudinal 1.0020 (2-D) 1.0019 (3-D), shear 0.9842 /
    0.9922 (the lattice's quartic moments differ from the isotropic ones at h / s = 2); at 32 s
    0.992 / 0.977 (2-D). Morris's form alone (A = 2 mu, B = 0) would give mu for both."""
    s, h = 1e-3, 2e-3
    g = np.meshgrid(*[np.arange(side)] * dim, indexing="ij")
    x = np.stack([a.ravel() for a in g], axis=1) * s
    inner = np.all((x > 4.5 * s) & (x < (side - 5.5) * s), axis=1)
    order = np.argsort(~inner, kind="stable")
    x, n_act = x[order], int(inner.sum())
    ones = np.ones(len(x))
    a, b = thermoviscous.viscosity_coefficients(
        _with({"model": "thermoviscous", "shear_viscosity": MU,
               "bulk_viscosity": MU_B}).physics.absorption, dim)
    loop = make_pair_loop(Terms(dim, "cubic_spline", physical_viscosity=True))
    kw = dict(smoothing=K.Smoothing.of("cubic_spline", dim, h), p0=1e5, gamma=1.4, alpha=0.0,
              beta=0.0, eta2=0.01)
    k = 2 * np.pi / (64 * s)
    for comp, nu, lo, hi in ((0, 4 / 3 * MU + MU_B, 0.995, 1.005), (1, MU, 0.98, 0.995)):
        v = np.zeros_like(x)
        v[:, comp] = np.sin(k * x[:, 0] + 0.3)
        args = (loop.serial, x, v, ones, 1e5 * ones, s ** dim * ones, n_act)
        acc = (pair_rates(*args, physical=(a, b, 0.0, 1e-6), **kw)[1]
               - pair_rates(*args, physical=(0.0, 0.0, 0.0, 1e-6), **kw)[1])
        want = -nu * k ** 2 * v[:n_act, comp]
        ratio = np.sum(acc[:, comp] * want) / np.sum(want ** 2)
        assert lo < ratio < hi
        assert np.max(np.abs(acc[:, 1 - comp])) < 1e-10 * np.max(np.abs(want))


def _fitted_rate(sc, **st):
    res = sph.run(sc, resolve("sph", [("test", st)]))
    b0, w0 = dm.decay_rate(sc)
    first_probe = res.probes.iloc[:, 1]          # columns: t, then one per probe
    return damped_oscillation_fit(res.probes["t"], first_probe, b0, w0)[0] / b0 - 1, res


def test_heat_conduction_decay_and_entropy_mode():
    """standing-mode-1d-viscous with mu = 0.15 Pa s and kappa = 500 W/(m K), c_p = 1005
    J/(kg K): delta = 0.2 + 0.199 m^2/s, half of it conduction; the exact rate (3 x 3 system,
    with its entropy mode) 196.80 1/s, 0.05 % below k^2 delta / 2. With eta^2 = 1e-6 the
    fitted rate is -0.334 % / -0.089 % off at 2 / 1 mm (order 1.9) and the last snapshot's L2
    error 5.8e-3 / 1.9e-3 (mostly the phase: frequency -3.9e-4 / -6.8e-5); the total energy
    changes by 1.1e-4 / 1.8e-5 of the acoustic energy lost."""
    with open(VISCOUS, "rb") as fh:
        data = tomllib.load(fh)
    data["physics"] = {"absorption": {"model": "thermoviscous", "shear_viscosity": 0.15,
                                      "thermal_conductivity": 500.0,
                                      "heat_capacity_cp": 1005.0}}
    sc = scene_from_dict(data, "heat.toml")
    errs = {}
    for s in (2e-3, 1e-3):
        errs[s], res = _fitted_rate(sc, spacing=s, h=2 * s, physical_eta2=1e-6)
    assert "heat_conduction" in res.meta["terms"]
    assert abs(errs[2e-3]) < 4e-3 and abs(errs[1e-3]) < 1.1e-3
    assert errs[2e-3] / errs[1e-3] > 3.0
    snap = res.snapshots[-1]
    assert np.linalg.norm(snap.p - exact.pressure(sc, snap.x, snap.t)) < 2.5e-3 * np.linalg.norm(
        exact.pressure(sc, snap.x, snap.t))
    d = res.diagnostics
    lost = exact.energy(sc, 0.0) - exact.energy(sc, sc.t_end)
    assert abs(d["total_energy"].iloc[-1] - d["total_energy"].iloc[0]) < 3e-5 * lost


def test_standing_mode_2d_decays_near_the_exact_rate():
    """studies/scenes/standing-mode-2d-viscous (mode (1, 1), alpha_t = 394.8 1/s, 2.6 periods),
    h = 2 s, cubic spline, background subtraction: fitted rate -1.82 / -0.70 / -0.46 % at 5 /
    2.5 / 1.25 mm with eta^2 = 1e-6 (-3.03 / -1.92 / -1.68 % with Morris's 0.01): the 2-D
    lattice's viscous operator at h/s = 2 (test_viscous_operator_on_a_lattice_is_newtonian);
    the same runs without viscosity decay at < 1e-4 of that rate."""
    sc = load_scene("studies/scenes/standing-mode-2d-viscous.toml")
    err, _ = _fitted_rate(sc, spacing=2.5e-3, h=5e-3, background_pressure=True,
                          physical_eta2=1e-6)
    assert -0.0085 < err < -0.0055
