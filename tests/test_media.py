"""Several media: a plane pulse crossing from air into a denser gas at the same pressure.

Scenes studies/scenes/two-media-z2.toml and two-media-z10.toml (impedance ratios Z2/Z1 = 2 and
10: density ratios 4 and 100, same gamma and p0). Exact solution and measurement:
sphbench.exact.two_media (R = (Z2 - Z1)/(Z2 + Z1), T = 2 Z2/(Z2 + Z1); R_measured / T_measured are
least-squares amplitudes of the exact pulse shapes, allowed a shift of <= 1 width).

Measured (this machine, the full scenes; 1-D runs are cheap enough not to reduce them):
  FDTD, dx = 1e-4 (50 nodes per incident width): Z2  R_err 3.7e-5, T_err 6.6e-5, E_err 9.6e-5;
                                                Z10 R_err 2.2e-5, T_err 4.7e-3, E_err 8.3e-4.
  FDTD Z10 T_err at dx = 2e-4, 1e-4, 5e-5: 4.7e-2, 4.7e-3, 4.1e-4 (order > 3); rms shape error
  Z2: 6.1e-3, 1.5e-3, 3.9e-4 (order 2.0).
  SPH, spacing 1e-4, h = 1.3 s, background_pressure, default dt: Z2 R_err 0.0226, T_err
  0.0089, E_err 0.0123; both pulses 2.2 % fast (R_shift -0.21, T_shift +0.23 widths: the
  lattice long-wave speed sphbench.methods.sph.theory.dispersion predicts at h/s = 1.3). Z10: unstable, stopped
  by the guard at step 200 (t = 1.4e-5 s), before the pulse reaches the interface: the rest
  state beside a density jump of 100 is itself unstable (sphbench.methods.sph.theory.spectrum).
The bounds below sit a factor 1.5-3 above these measurements.
"""
from pathlib import Path

import numpy as np
import pytest

from sphbench.exact import two_media as I
from sphbench.errors import ConfigError, UnstableRunError
from sphbench.methods import exact, fdtd
from sphbench.methods.sph import solver as sph
from sphbench.methods.sph.particles import build_particles
from sphbench.methods.sph.theory.spectrum import rest_spectrum
from sphbench.methods.sph.terms import select_terms
from sphbench.scene import load_scene, scene_from_dict
from sphbench.settings import resolve

ROOT = Path(__file__).resolve().parents[1]
SCENES = {z: ROOT / "studies" / "scenes" / f"two-media-z{z}.toml" for z in (2, 10)}
GAMMA, RHO1, U1 = 1.4, 1.0, 253300.0
P0 = (GAMMA - 1) * RHO1 * U1


def pipe(ratio=4.0, media=None, profile=None, walls="rigid", dim=1, length=0.09, iface=0.06,
         t_end=1e-4):
    """A pipe with [[media]] rho0 = ratio * rho1 over [iface, length] (same p0)."""
    cross = {"lower": [0.0] * (dim - 1), "upper": [0.0004] * (dim - 1)}
    if media is None:
        media = [{"lower": [iface] + cross["lower"], "upper": [length] + cross["upper"],
                  "rho0": RHO1 * ratio, "u0": U1 / ratio}]
    w = {"x_lower": walls, "x_upper": walls}
    if dim == 2:
        w.update({"y_lower": "periodic", "y_upper": "periodic"})
    return scene_from_dict({
        "scene": {"name": "pipe", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [length] + cross["upper"]},
        "medium": {"gamma": GAMMA, "rho0": RHO1, "u0": U1},
        "media": media,
        "initial": profile or {"profile": "plane_pulse", "center": 0.03, "width": 0.005,
                               "amplitude": 50.0},
        "walls": w, "time": {"end": t_end}, "record": {"snapshots": [t_end]}}, "pipe.toml")


# ------------------------------------------------------------------------ scene schema

@pytest.mark.parametrize("change,key,words", [
    ({"u0": U1 / 4 * (1 + 2e-9)}, "media[0].u0", "pressure equilibrium"),
    ({"rho0": 4.1}, "media[0].u0", "pressure equilibrium"),
    ({"gamma": 1.67}, "media[0].gamma", "shares [medium] gamma"),
    ({"upper": [0.1]}, "media[0].upper", "inside the domain"),
    ({"lower": [0.07], "upper": [0.065]}, "media[0].lower", "lower < upper"),
    ({"colour": "red"}, "media[0].colour", "unknown key"),
    ({"rho0": -1.0}, "media[0].rho0", "> 0"),
])
def test_media_validation_names_file_and_key(change, key, words):
    item = {"lower": [0.06], "upper": [0.09], "rho0": 4.0, "u0": U1 / 4, **change}
    with pytest.raises(ConfigError) as err:
        pipe(media=[item])
    assert err.value.key == key and err.value.source == "pipe.toml"
    assert words in str(err.value)


def test_pressure_equilibrium_tolerance_and_overlap():
    ok = pipe(media=[{"lower": [0.06], "upper": [0.09], "rho0": 4.0, "u0": U1 / 4 * (1 + 5e-10)}])
    assert abs(ok.media[0].medium.p0 / P0 - 1) < 1e-9
    with pytest.raises(ConfigError) as err:
        pipe(media=[{"lower": [0.06], "upper": [0.09], "rho0": 4.0, "u0": U1 / 4},
                    {"lower": [0.08], "upper": [0.085], "rho0": 2.0, "u0": U1 / 2}])
    assert err.value.key == "media[1].lower" and "overlaps media[0]" in str(err.value)
    with pytest.raises(ConfigError) as err:
        pipe(profile={"profile": "plane_pulse", "center": 0.03, "width": 0.005,
                      "amplitude": 1.0, "direction": 2})
    assert err.value.key == "initial.direction"


def test_existing_scenes_unchanged_and_medium_properties():
    for path in sorted((ROOT / "studies" / "scenes").glob("*.toml")):
        sc = load_scene(path)
        assert ("several_media" in sc.effects) == bool(sc.media)
        assert bool(sc.media) == path.name.startswith("two-media")   # no other scene has any
        assert sc.c_max == max(m.c for m in sc.all_media)
    sc = load_scene(SCENES[10])
    assert not load_scene(ROOT / "studies" / "scenes" / "pulse-2d.toml").media
    # half-open box [0.06, 0.09), reaching beyond the x_upper face it lies on
    x = np.array([[0.0], [0.0599999], [0.06], [0.09], [0.0905]])
    prop = sc.medium_properties(x)
    np.testing.assert_array_equal(prop["rho0"], [1.0, 1.0, 100.0, 100.0, 100.0])
    np.testing.assert_allclose(prop["c"][[0, 2]], [376.627136568782, 37.6627136568782],
                               rtol=1e-13)
    np.testing.assert_allclose(prop["Z"], prop["rho0"] * prop["c"], rtol=1e-15)
    np.testing.assert_allclose(prop["K"], GAMMA * P0, rtol=1e-12)    # same gamma, p0
    assert sc.c_max == pytest.approx(376.627136568782, rel=1e-13)


# ------------------------------------------------------------------------ exact solution

@pytest.mark.parametrize("z", [2, 10])
def test_exact_solution_interface_conditions_and_energy(z):
    sc = load_scene(SCENES[z])
    geo = I.geometry(sc)
    R, T = I.coefficients(1.0, float(z))
    assert (geo.R, geo.T) == pytest.approx((R, T), rel=1e-12)
    assert T == pytest.approx(1 + R) and R**2 + T**2 / z == pytest.approx(1.0, rel=1e-12)
    # the initial profile is the exact field at t = 0
    x = np.linspace(0.0, 0.09, 9001)
    v0, p0 = sc.initial.fields(x[:, None], sc)
    np.testing.assert_allclose(p0, I.pressure(sc, x, 0.0), atol=1e-12)
    np.testing.assert_allclose(v0[:, 0], I.velocity(sc, x, 0.0)[:, 0], atol=1e-15)
    # p and v continuous across the interface while the pulse crosses
    for t in np.linspace(0.5, 1.0, 6) * sc.t_end:
        p = I.pressure(sc, [0.06 - 1e-12, 0.06], t)
        v = I.velocity(sc, [0.06 - 1e-12, 0.06], t)[:, 0]
        assert abs(p[1] - p[0]) < 1e-9 * 50 and abs(v[1] - v[0]) < 1e-9 * 50 / 376
    # energy conserved through the crossing (quadrature on each side of the jump in rho0)
    for t in (0.0, 7.97e-5, sc.t_end):
        e = 0.0
        for xs in (np.linspace(0, 0.06 - 1e-13, 60001), np.linspace(0.06, 0.09, 30001)):
            prop = sc.medium_properties(xs[:, None])
            p, v = I.pressure(sc, xs, t), I.velocity(sc, xs, t)[:, 0]
            e += np.trapezoid(p**2 / (2 * prop["K"]) + 0.5 * prop["rho0"] * v**2, xs)
        assert e == pytest.approx(I.energy(sc), rel=1e-9)
    assert geo.t_cross < sc.t_end < geo.t_valid
    with pytest.raises(ValueError, match="validity"):
        I.pressure(sc, x, 1.01 * geo.t_valid)
    # the exact method samples it
    res = exact.run(sc, resolve("exact", [("t", {})]))
    m = I.rt_metrics(sc, res)
    assert m["R_err"] < 1e-12 and m["T_err"] < 1e-12 and m["E_err"] < 1e-9


def test_exact_refuses_what_it_cannot_solve():
    with pytest.raises(ConfigError) as err:
        exact.check(pipe(profile={"profile": "gaussian_pressure", "center": [0.03],
                                  "width": 0.005, "amplitude": 1.0}), {})
    assert err.value.key == "initial.profile"
    with pytest.raises(ConfigError) as err:       # travelling away from the interface
        exact.check(pipe(profile={"profile": "plane_pulse", "center": 0.03, "width": 0.005,
                                  "amplitude": 1.0, "direction": -1}), {})
    assert err.value.key == "initial.direction"
    with pytest.raises(ConfigError) as err:       # pulse tail on the interface
        exact.check(pipe(profile={"profile": "plane_pulse", "center": 0.05, "width": 0.005,
                                  "amplitude": 1.0}), {})
    assert err.value.key == "initial.center"


# ------------------------------------------------------------------------ FDTD

MIXED = [(1, {"x_lower": "rigid", "x_upper": "piston"}),
         (2, {"x_lower": "rigid", "x_upper": "rigid", "y_lower": "periodic",
              "y_upper": "periodic"}),
         (3, {"x_lower": "periodic", "x_upper": "periodic", "y_lower": "piston",
              "y_upper": "rigid", "z_lower": "rigid", "z_upper": "rigid"})]


@pytest.mark.parametrize("dim,walls", MIXED)
@pytest.mark.parametrize("direction", [0, 1])
def test_fdtd_nodewise_kernel_matches_numpy_reference(dim, walls, direction):
    grid, kinds = fdtd.make_grid((0.0,) * dim, (1.0, 0.75, 0.5)[:dim], 0.125, walls)
    rng = np.random.default_rng(3 + dim + 10 * direction)
    q = rng.standard_normal(grid.storage_shape(1 + dim))
    lp = rng.uniform(0.05, 0.4, q.shape[1:])
    lv = rng.uniform(0.05, 0.4, q.shape[1:])
    v_now, v_next = rng.standard_normal(6), rng.standard_normal(6)
    args = (lp, lv, direction, grid.n, kinds, dim, v_now, v_next)
    a, b = fdtd.kernel_step(q, *args), fdtd.reference_step(q, *args)
    assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
    # constant arrays are the scalar scheme
    c = fdtd.kernel_step(q, np.full(q.shape[1:], 0.31), np.full(q.shape[1:], 0.27),
                         *args[2:])
    d = fdtd.kernel_step(q, 0.31, 0.27, *args[2:])
    assert np.abs(c - d).max() <= 1e-14 * np.abs(d).max()


def test_fdtd_interface_node_coefficients():
    sc = load_scene(SCENES[2])
    grid, _ = fdtd.make_grid(sc.lower, sc.upper, 1e-3, sc.walls)

    def media(pts):
        prop = sc.medium_properties(pts)
        return prop["rho0"], prop["K"]
    rho, k = fdtd.node_media(grid, media)
    x = grid.points()[:, 0]
    np.testing.assert_allclose(rho[np.isclose(x, 0.06)], 2.5)          # (1 + 4) / 2
    assert np.all(rho[x < 0.0595] == 1.0) and np.all(rho[x > 0.0605] == 4.0)
    np.testing.assert_allclose(k, GAMMA * P0, rtol=1e-12)


def test_fdtd_one_medium_through_the_nodewise_path():
    """[[media]] holding the [medium]'s own gas: node-wise kernels, same numbers to round-off."""
    same = [{"lower": [0.06], "upper": [0.09], "rho0": RHO1, "u0": U1}]
    a = fdtd.run(pipe(media=same), resolve("fdtd", [("t", {"dx": 2e-4})]))
    b = fdtd.run(pipe(media=[]), resolve("fdtd", [("t", {"dx": 2e-4})]))
    assert a.meta["dt"] == b.meta["dt"]
    err = np.abs(a.snapshots[-1].p - b.snapshots[-1].p).max()
    assert err <= 1e-12 * np.abs(b.snapshots[-1].p).max()


def test_fdtd_refuses_speed_override_and_uses_the_fastest_medium():
    sc = load_scene(SCENES[10])
    with pytest.raises(ConfigError) as err:
        fdtd.check(sc, resolve("fdtd", [("t", {"dx": 1e-4, "c": 343.0})]))
    assert err.value.key == "fdtd.c"
    limit = fdtd.cfl_limit(1, 1e-4, sc.c_max)
    fdtd.check(sc, resolve("fdtd", [("t", {"dx": 1e-4, "dt": limit})]))
    with pytest.raises(ConfigError) as err:
        fdtd.check(sc, resolve("fdtd", [("t", {"dx": 1e-4, "dt": 1.01 * limit})]))
    assert err.value.key == "fdtd.dt"


FDTD_BOUNDS = {2: {"R_err": 1e-4, "T_err": 2e-4, "E_err": 3e-4},       # measured 3.7e-5, 6.6e-5,
               10: {"R_err": 1e-4, "T_err": 1e-2, "E_err": 2e-3}}      # 9.6e-5; 2.2e-5, 4.7e-3,
                                                                       # 8.3e-4


@pytest.mark.parametrize("z", [2, 10])
def test_fdtd_reflection_and_transmission(z):
    sc = load_scene(SCENES[z])
    res = fdtd.run(sc, resolve("fdtd", [("t", {"dx": 1e-4})]))
    m = I.rt_metrics(sc, res)
    for key, bound in FDTD_BOUNDS[z].items():
        assert m[key] < bound, (key, m[key])
    # zero-frequency coefficients: exact for a consistent interface, whatever the resolution,
    # up to the dispersive wake that leaves the +-6 width window (Z10: 5 nodes per transmitted
    # width, measured 6e-6 and 2.9e-5; Z2 5e-12)
    lim = 1e-9 if z == 2 else 1e-4
    assert m["R_integral_err"] < lim and m["T_integral_err"] < lim
    # the energy lost by the pulses is the scheme's dissipation (the guard's energy column)
    d = res.diagnostics
    assert 1 - d.acoustic_energy.iloc[-1] / d.acoustic_energy.iloc[0] == pytest.approx(m["E_err"], rel=0.05)
    assert abs(d.acoustic_energy.iloc[0] / I.energy(sc) - 1) < 1e-6


def test_fdtd_error_converges():
    errs = {z: [] for z in (2, 10)}
    for z in (2, 10):
        sc = load_scene(SCENES[z])
        for dx in (2e-4, 1e-4, 5e-5):
            errs[z].append(I.rt_metrics(sc, fdtd.run(sc, resolve("fdtd", [("t", {"dx": dx})]))))
    order = lambda a, b: np.log2(a / b)   # noqa: E731
    rms = [m["rms_error"] for m in errs[2]]
    assert order(rms[0], rms[1]) > 1.8 and order(rms[1], rms[2]) > 1.8          # 2.0, 2.0
    t10 = [m["T_err"] for m in errs[10]]
    assert order(t10[0], t10[1]) > 2.5 and order(t10[1], t10[2]) > 2.5         # 3.3, 3.5
    assert abs(errs[10][-1]["T_shift"]) < abs(errs[10][0]["T_shift"]) / 8       # lag -> 0


def test_fdtd_plane_wave_in_2d_is_the_1d_result():
    dt = 0.25 * 1e-4 / 376.627136568782
    one = fdtd.run(pipe(), resolve("fdtd", [("t", {"dx": 1e-4, "dt": dt})]))
    two = fdtd.run(pipe(dim=2), resolve("fdtd", [("t", {"dx": 1e-4, "dt": dt})]))
    p1, p2 = one.snapshots[-1].p, two.snapshots[-1].p.reshape(-1, 4)
    assert np.abs(p2 - p1[:, None]).max() <= 1e-12 * np.abs(p1).max()


# ------------------------------------------------------------------------ SPH

def sph_settings(**kw):
    return resolve("sph", [("t", {"spacing": 1e-4, "h": 1.3e-4, "background_pressure": True,
                                  **kw})])


def test_sph_particles_take_their_medium_and_full_pressure_is_refused():
    sc = load_scene(SCENES[2])
    st = sph_settings()
    parts = build_particles(pipe(profile={"profile": "rest"}), st, select_terms(sc, st))
    x = parts.x[:, 0]
    dense = x > 0.06
    np.testing.assert_allclose(parts.rho, np.where(dense, 4.0, 1.0), rtol=1e-15)
    np.testing.assert_allclose(parts.m, parts.rho * 1e-4, rtol=1e-15)       # m = rho s
    np.testing.assert_allclose((GAMMA - 1) * parts.rho * parts.u, P0, rtol=1e-14)
    assert sph.stability_limit(sc, st) == pytest.approx(
        sph.CFL * 1.3e-4 / (sc.c_max + 50.0 / sc.medium.impedance), rel=1e-12)
    with pytest.raises(ConfigError) as err:
        sph.check(sc, sph_settings(background_pressure=False))
    assert err.value.key == "sph.background_pressure"


SPH_BOUNDS = {"R_err": 0.04, "T_err": 0.02, "R_integral_err": 0.04, "T_integral_err": 0.01,
              "E_err": 0.03}   # measured 0.0226, 0.0089, 0.0225, 0.0005, 0.0123


def test_sph_reflection_and_transmission_z2():
    sc = load_scene(SCENES[2])
    res = sph.run(sc, sph_settings())
    m = I.rt_metrics(sc, res)
    for key, bound in SPH_BOUNDS.items():
        assert m[key] < bound, (key, m[key])
    # both pulses are early by the lattice wave-speed error at h/s = 1.3 (+2.24 %) over the
    # 10.77 widths travelled (measured -0.21 and +0.23 widths), not by an interface shift
    assert -0.3 < m["R_shift"] < -0.12 and 0.12 < m["T_shift"] < 0.3
    # conservation: mass exactly; E + p0 V with background subtraction (the p0 part of the
    # momentum equation is left out, its work -p0 dV stays in the energy equation)
    d = res.diagnostics
    assert d.mass.iloc[-1] == d.mass.iloc[0]
    drift = (d.total_energy + sc.medium.p0 * d.volume) - (d.total_energy[0]
                                                          + sc.medium.p0 * d.volume[0])
    assert drift.abs().max() < 1e-4 * I.energy(sc)                            # 2.8e-6


def test_sph_z10_is_unstable_at_the_interface():
    """Density ratio 100: the guard stops the run before the pulse arrives at the interface
    (measured: step 200, t = 1.38e-5 s; arrival of the 1e-9 tail at 1.92e-5 s)."""
    sc = load_scene(SCENES[10])
    geo = I.geometry(sc)
    with pytest.raises(UnstableRunError) as err:
        sph.run(sc, sph_settings())
    msg = str(err.value)
    t_stop = float(msg.split("(t = ")[1].split(" s)")[0])
    assert t_stop < (geo.d - I.TAIL * geo.width) / geo.m1.c
    assert "density jump of 100" in msg


def test_sph_rest_state_spectrum_beside_a_density_jump():
    """Linearised SPH rates about rest (40 particles; 60 and 120 give the same numbers):
    eigenvalues stable at density ratio 1 and 4, growing at 100, whose fastest mode (the light
    particles beside heavy ones) also breaks the verlet limit 2 / omega_max of the default dt;
    and the spectral radius of the leapfrog step, whose weak growth ~ (omega dt)^4 / 4 the stiff
    interface mode makes large (measured 1.00053 uniform, 1.0080 at ratio 4, 16.1 at 100)."""
    s, c1 = 1e-4, 376.627136568782
    st = sph_settings()
    out = {}
    for ratio in (1.0, 4.0, 100.0):
        sc = pipe(ratio, media=[] if ratio == 1 else None, profile={"profile": "rest"},
                  length=0.004, iface=0.002)
        out[ratio] = rest_spectrum(sc, st)
        for k, unit in (("growth", s / c1), ("omega_max", s / c1), ("dt_stable", c1 / s)):
            out[ratio][k] *= unit
    assert out[1.0]["growth"] < 1e-12 and out[4.0]["growth"] < 1e-12     # 1e-16
    assert out[100.0]["growth"] > 1e-2                                    # 3.7e-2 c1 / s
    assert out[1.0]["omega_max"] == pytest.approx(0.807, abs=0.01)
    assert out[4.0]["omega_max"] == pytest.approx(1.499, abs=0.01)
    default_dt = 0.5 * sph.CFL * 1.3                                      # in s / c1
    assert out[4.0]["dt_stable"] > 4 * default_dt
    assert out[100.0]["dt_stable"] < default_dt / 4                     # 0.049 vs 0.26
    r = {k: v["step_radius"] for k, v in out.items()}
    assert r[1.0] < 1.001 and 1.004 < r[4.0] < 1.012 and r[100.0] > 10
