"""Monaghan repulsive walls and Adami's generalised wall boundary (sph.boundary = "repulsive",
"adami"; sphbench/methods/sph/boundary/repulsive.py, adami.py): the kernels against numpy references, the
Adami extrapolation against exact fields, and both treatments on the 1-D piston.

Measured (1-D piston, studies/scenes/piston-1d.toml, spacing 1 mm, h = 1.3 mm, dt = 0.5 us;
plateau error = mean (p - p_exact) / (rho0 c v0) away from the fronts, at 0.05 / 0.1 / 0.2 ms):
  adami, full pressure          +0.069 +0.063 +0.055   (mirror: +0.065 +0.062 +0.054)
  adami, background subtracted  +0.035 +0.022 +0.013   (mirror: +0.035 +0.022 +0.013)
  repulsive, background         +0.081 +0.048 +0.021   (plateau RMS 0.08-0.09, mirror 0.08-0.11)
  repulsive, full pressure      stopped by the guard at step 100 (kinetic energy 139 J against
                                the piston's 2e-7 J): the truncated support leaves p0 unbalanced
                                at the wall and the wall force answers with a p0-scale transient
Fluid momentum against rho0 c v0 t: adami -2.4 % (full) / +2.3 % (background), mirror -2.5 %
/ +2.3 %; fluid energy gain against the piston's work (p0 + rho0 c v0) v0 t: adami +2.1 ...
+2.3 %, mirror +2.24 % (the lattice's pressure sum at the wall, the same in both).
Closed 2-D box with a 50 Pa pulse, 1000 steps, background subtracted: the acoustic energy
balance (E - E0 + p0 (V - V0)) / E_acoustic(0) (energy less the reversible p0 dV work of the
fluid's volume error) drifts by 0.045 (mirror), 0.093 (adami), 0.45 (repulsive).
"""
import math
from pathlib import Path

import numpy as np
import pytest

from sphbench import metrics as M
from sphbench.analyses.boundary_noise import fronts
from sphbench.errors import ConfigError, UnstableRunError
from sphbench import exact
from sphbench.methods.sph import solver
from sphbench.methods.sph.boundary import adami as A, repulsive as R, treatment
from sphbench.methods.sph.boundary.planes import solid_planes
from sphbench.methods.sph.kernels import KERNELS, sigma, support
from sphbench.methods.sph.integrate import drift, kick, predict
from sphbench.methods.sph.particles import FIXED, FLUID, build_particles
from sphbench.methods.sph.terms import select_terms
from sphbench.scene import load_scene
from sph_helpers import box_scene, sph_settings

ROOT = Path(__file__).resolve().parents[1]
PISTON = ROOT / "studies" / "scenes" / "piston-1d.toml"


# ------------------------------------------------------------------ kernels vs references

@pytest.mark.parametrize("dim", [1, 2, 3])
def test_repulsive_kernel_matches_numpy(dim):
    rng = np.random.default_rng(dim)
    scene = box_scene(dim, "rigid", profile={"profile": "rest"}, length=0.01)
    ax, xw, sg = solid_planes(scene, 0.0)
    assert len(ax) == 2 * dim
    x = rng.uniform(-2e-4, 0.0102, (400, dim))       # some past the walls (clamped force)
    active = rng.random(400) > 0.2
    r0, D = 1e-3, 1.4e5
    acc = rng.normal(size=(400, dim))
    ref = acc + R.repulsive_acc_numpy(x, active, ax, xw, sg, r0, D)
    R.repulsive_acc(x, active, ax, xw, sg, r0, D, acc)
    assert np.allclose(acc, ref, rtol=1e-12, atol=0.0)
    assert np.abs(R.repulsive_acc_numpy(x, active, ax, xw, sg, r0, D)).max() > 1e6


def test_repulsive_force_is_minus_the_potential_gradient():
    scene = box_scene(1, "rigid", profile={"profile": "rest"}, length=0.01)
    ax, xw, sg = solid_planes(scene, 0.0)
    r0, D = 1e-3, 1.4e5
    x = np.array([[2e-4], [5e-4], [9e-4], [0.0095], [0.0099]])
    on = np.ones(len(x), dtype=bool)
    e = 1e-9
    grad = (R.repulsive_potential(x + e, on, ax, xw, sg, r0, D)
            - R.repulsive_potential(x - e, on, ax, xw, sg, r0, D)) / (2 * e)
    f = R.repulsive_acc_numpy(x, on, ax, xw, sg, r0, D)[:, 0]
    assert np.allclose(-grad, f, rtol=1e-5)
    # zero force and potential at and beyond r0 (the lattice's row at r0 starts force-free)
    far = np.array([[r0], [2 * r0]])
    assert not R.repulsive_acc_numpy(far, on[:2], ax, xw, sg, r0, D).any()
    assert not R.repulsive_potential(far, on[:2], ax, xw, sg, r0, D).any()


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_wall_sums_match_brute_force(kernel, dim):
    rng = np.random.default_rng(10 * dim + KERNELS[kernel])
    n = {1: 60, 2: 300, 3: 600}[dim]
    x = rng.uniform(0.0, 1.0, (n, dim))
    v = rng.normal(size=(n, dim))
    rho = 1.0 + 0.1 * rng.random(n)
    p = 1e5 * (1.0 + 0.01 * rng.random(n))
    wall = np.ascontiguousarray(x[:, 0] < 0.3)
    h, kap = 0.12, support(kernel)
    sig = sigma(kernel, dim)
    got = A.wall_sums(x, v, rho, p, wall, h, kap, sig, KERNELS[kernel])
    ref = A.wall_sums_numpy(x, v, rho, p, wall, h, kap, sig, kernel)
    for g, r in zip(got, ref):
        scale = np.abs(r).max()
        assert scale > 0 and np.abs(g - r).max() <= 1e-12 * scale
    assert not got[0][~wall].any()                   # rows of fluid particles stay zero


# ------------------------------------------------------------------ Adami extrapolation

def _adami_box(dim, **kw):
    scene = box_scene(dim, "rigid", profile={"profile": "rest"}, length=0.01)
    st = sph_settings(boundary="adami", **kw)
    terms = select_terms(scene, st)
    parts = build_particles(scene, st, terms)
    fixed = parts.kind == FIXED
    aw = A.AdamiWalls(scene, parts, fixed, st["h"], support(st["kernel"]),
                      sigma(st["kernel"], dim), KERNELS[st["kernel"]])
    return scene, st, terms, parts, fixed, aw


def test_adami_flags_and_layers():
    scene, st, terms, parts, fixed, _ = _adami_box(2)
    names = terms.names()
    assert "adami_walls" in names and "fixed_layers" in names and "mirror_walls" not in names
    assert "adami_walls" in terms.names() and "fixed_layers" in terms.names()
    assert fixed.sum() == 16 * 16 - 10 * 10           # three layers, corners filled
    rep = select_terms(scene, sph_settings(boundary="repulsive"))
    assert "repulsive_walls" in rep.names() and "fixed_layers" not in rep.names()


@pytest.mark.parametrize("dim", [2, 3])
def test_adami_uniform_state_is_copied_to_the_walls(dim):
    scene, st, _, parts, fixed, aw = _adami_box(dim)
    p = np.full(parts.n, 1.3 * scene.medium.p0)
    U = np.zeros(dim)
    U[0] = 0.7
    v = np.where(fixed[:, None], 0.0, U)              # uniform flow along x
    rho, pw, m, vw = aw.fill(parts.x, v, parts.rho, p, parts.m, np.arange(parts.n), 0.0)
    # wall particles out of every fluid particle's reach (deep in the corners) act on nothing
    # and get (p0, rho0, wall velocity)
    seen = A.wall_sums(parts.x, v, parts.rho, p, fixed, st["h"], support(st["kernel"]),
                       sigma(st["kernel"], dim), KERNELS[st["kernel"]])[0] > 0
    lost = fixed & ~seen
    assert lost.any() and np.all(pw[lost] == scene.medium.p0) and not vw[lost].any()
    w = fixed & seen
    assert np.allclose(pw[w], p[w], rtol=1e-13, atol=0.0)
    rho_eos = scene.medium.rho0 * 1.3 ** (1 / scene.medium.gamma)
    assert np.allclose(rho[w], rho_eos, rtol=1e-13)
    assert np.allclose(m[w], rho_eos * st["spacing"] ** dim, rtol=1e-13)
    # free slip: mirrored where the particle lies beyond an x wall, copied beyond y/z walls
    beyond_x = (parts.x[:, 0] < 0) | (parts.x[:, 0] > 0.01)
    assert np.allclose(vw[w & beyond_x, 0], -0.7, rtol=1e-13)
    assert np.allclose(vw[w & ~beyond_x, 0], 0.7, rtol=1e-13)
    assert np.abs(vw[w, 1:]).max() < 1e-14
    # the fluid rows are untouched
    assert np.array_equal(pw[~fixed], p[~fixed]) and np.array_equal(vw[~fixed], v[~fixed])


def test_adami_linear_pressure_extrapolation():
    """p = p0 + G . x at uniform density: with the wall acceleration for which that gradient
    is the momentum balance (G = -rho a_w) Eq. 27 gives p(x_w) exactly; with a_w = 0 it gives
    the Shepard average, p at the kernel-weighted centroid of the fluid neighbours."""
    scene, st, _, parts, fixed, _ = _adami_box(2)
    med = scene.medium
    G = np.array([3.0e4, -1.0e4])                      # Pa/m
    p = med.p0 + parts.x @ G
    rho = np.full(parts.n, 1.2)
    h, kap, kid = st["h"], support(st["kernel"]), KERNELS[st["kernel"]]
    sums = A.wall_sums(parts.x, parts.v, rho, p, fixed, h, kap, sigma(st["kernel"], 2), kid)
    rows = np.flatnonzero(fixed & (sums[0] > 0))
    sums = tuple(s[rows] for s in sums)
    xw = parts.x[rows]
    z = np.zeros((rows.size, 2))
    no = np.zeros((rows.size, 2), dtype=bool)
    vol = np.full(rows.size, st["spacing"] ** 2)
    a_w = np.broadcast_to(-G / 1.2, (rows.size, 2))
    _, pw, _, _, _ = A.adami_state(sums, a_w, z, no, med.p0, med.rho0, med.gamma, vol)
    assert np.abs(pw - (med.p0 + xw @ G)).max() < 1e-10 * med.p0
    _, pw0, _, _, _ = A.adami_state(sums, z, z, no, med.p0, med.rho0, med.gamma, vol)
    centroid = xw - sums[2] / (1.2 * sums[0][:, None])    # sum rho r W = rho (x_w - xbar) sum W
    assert np.abs(pw0 - (med.p0 + centroid @ G)).max() < 1e-10 * med.p0
    assert np.abs(pw0 - (med.p0 + xw @ G)).max() > 10.0   # not extrapolated without a_w


def _rest_run(dim, bg, steps=200):
    """The solver's leapfrog on a box of gas at rest (the run guard refuses a scene without
    energy, so the loop is driven here)."""
    scene = box_scene(dim, "rigid", profile={"profile": "rest"}, length=0.01)
    st = dict(sph_settings(boundary="adami", background_pressure=bg))
    st["dt_used"] = dt = st["dt"]
    sysm = solver.ParticleSystem(scene, st)
    P = sysm.parts
    x, v, rho, u = P.x.copy(), P.v.copy(), P.rho.copy(), P.u.copy()
    drho, acc, du = sysm.evaluate(x, v, rho, u, 0.0)
    movable = ~sysm.fixed
    vp, rp, up = np.empty_like(v), np.empty_like(rho), np.empty_like(u)
    for k in range(steps):
        kick(v, rho, u, acc, drho, du, 0.5 * dt)
        drift(x, v, dt, movable)
        predict(v, rho, u, acc, drho, du, 0.5 * dt, vp, rp, up)
        drho, acc, du = sysm.evaluate(x, vp, rp, up, (k + 1) * dt)
        kick(v, rho, u, acc, drho, du, 0.5 * dt)
    return sysm, x, v, rho, u


@pytest.mark.parametrize("bg", [False, True])
@pytest.mark.parametrize("dim", [1, 2])
def test_adami_gas_at_rest_stays_at_rest(dim, bg):
    # measured after 200 steps: max speed 2e-12 (1-D) / 6e-12 m/s (2-D) with full pressure,
    # 2e-13 / 4e-13 with background subtraction; |rho - rho0| < 5e-14 (a piston here: 2e-3)
    sysm, x, v, rho, u = _rest_run(dim, bg)
    assert np.abs(v).max() < 1e-10
    assert np.abs(rho - 1.0).max() < 1e-12
    # the wall particles' own state is refilled each evaluation, never integrated
    f = sysm.fixed
    assert np.array_equal(rho[f], sysm.parts.rho[f]) and np.array_equal(u[f], sysm.parts.u[f])
    assert np.array_equal(x[f], sysm.parts.x[f])


# ------------------------------------------------------------------ 1-D piston

def _piston(boundary, bg, **kw):
    scene = load_scene(PISTON)
    st = sph_settings(h=1.3e-3, dt=5e-7, boundary=boundary, background_pressure=bg, **kw)
    return scene, st, solver.run(scene, st)


def _plateau_errors(scene, st, r):
    z = scene.medium.impedance * scene.pistons[0].v0
    out = []
    for s in r.snapshots:
        f = s.extra["kind"] == FLUID
        x, p, v = s.x[f], s.p[f], s.v[f]
        m = M.plane_wave_noise(x, p, v, exact.pressure(scene, x, s.t), z, scene.pistons[0].v0,
                               margin=3 * st["h"], fronts=fronts(scene, s.t, scene.medium.c))
        out.append((m["plateau_error"], m["plateau_rms"]))
    return np.array(out)


# bounds: the measured errors (module note) plus about 0.01-0.02 margin
@pytest.mark.parametrize("boundary,bg,err_max,rms_max", [
    ("adami", False, 0.08, 0.12), ("adami", True, 0.045, 0.125),
    ("repulsive", True, 0.095, 0.1)])
def test_piston_plateau(boundary, bg, err_max, rms_max):
    scene, st, r = _piston(boundary, bg)
    e = _plateau_errors(scene, st, r)
    assert np.all(np.abs(e[:, 0]) < err_max) and np.all(e[:, 1] < rms_max)


def test_adami_matches_mirror_in_one_dimension():
    """In 1-D a wall particle's Shepard neighbourhood is nearly its mirror image: the plateau
    errors agree to 0.006 (measured at most 0.0035 with full pressure, at the first
    snapshot, and 0.0003 with background subtraction)."""
    for bg in (False, True):
        sc, st, ra = _piston("adami", bg)
        _, _, rm = _piston("mirror", bg)
        assert np.abs(_plateau_errors(sc, st, ra) - _plateau_errors(sc, st, rm))[:, 0].max() \
            < 0.006


@pytest.mark.parametrize("bg", [False, True])
def test_adami_piston_momentum_and_energy(bg):
    scene, st, r = _piston("adami", bg)
    med, v0 = scene.medium, scene.pistons[0].v0
    for s in r.snapshots:        # all before the reflection at 0.27 ms
        f = s.extra["kind"] == FLUID
        m = s.extra["m"][f]
        mom = np.sum(m * s.v[f, 0])
        gain = np.sum(m * (s.extra["u"][f] + 0.5 * s.v[f, 0] ** 2)) - np.sum(m) * med.u0
        assert mom / (med.rho0 * med.c * v0 * s.t) == pytest.approx(1.0, abs=0.04)
        assert gain / ((med.p0 + med.impedance * v0) * v0 * s.t) == pytest.approx(1.0, abs=0.035)


def test_repulsive_with_full_pressure_is_stopped_by_the_guard():
    """The paper's verdict, in 1-D: without background subtraction the wall layer feels p0
    from one side only, and the repulsive force's answer is a transient of order p0 (the
    leapfrog, pinned: its kinetic energy passes the guard's bound first; verlet's run is
    stopped at step 100 by a non-positive density instead)."""
    with pytest.raises(UnstableRunError, match="kinetic energy"):
        _piston("repulsive", False, integrator="leapfrog")


def test_acoustic_energy_balance_in_a_closed_box():
    """2-D box, 50 Pa pulse, 1000 steps, background subtracted. Bounds: measured 0.093
    (adami) and 0.45 (repulsive), with 50 % and 20 % margin; mirror 0.045 for comparison; all
    with the leapfrog, pinned (verlet: repulsive 0.145)."""
    for boundary, lo, hi in (("adami", 0.0, 0.14), ("repulsive", 0.3, 0.55)):
        sc = box_scene(2, "rigid", length=0.02, steps=1000, dt=5e-7, snapshots=[0.0, 5e-4])
        r = solver.run(sc, sph_settings(boundary=boundary, background_pressure=True,
                                        integrator="leapfrog"))
        med = sc.medium
        vals = []
        for s in r.snapshots:
            f = s.extra["kind"] == FLUID
            m, rho = s.extra["m"][f], s.extra["rho"][f]
            vals.append((np.sum(m * (s.extra["u"][f] + 0.5 * np.sum(s.v[f] ** 2, axis=1))),
                         np.sum(m / rho), np.sum(m / rho * s.p[f] ** 2)))
        (e0, v0, a0), (e1, v1, _) = vals
        drift_ = (e1 - e0 + med.p0 * (v1 - v0)) / (a0 / (2 * med.rho0 * med.c ** 2))
        assert lo <= abs(drift_) < hi, boundary


# ------------------------------------------------------------------ settings

def test_repulsive_time_step_limit():
    scene = load_scene(PISTON)
    # r0 = s: the first row at s/2 feels a spring of 3e16 1/s^2 -> dt <= 1.15e-8 s
    with pytest.raises(ConfigError, match="sph.dt") as err:
        solver.check(scene, sph_settings(boundary="repulsive", repulsive_r0=1.0))
    assert "repulsive" in str(err.value)
    # r0 = s/2, D = c^2: dt <= 2 r0 / sqrt(8) c, below the SPH limit once h > 1.77 s; the
    # default dt is half of it
    st = sph_settings(h=2e-3, dt=None, boundary="repulsive", background_pressure=True)
    lim = treatment(scene, st).dt_limit()
    assert lim == pytest.approx(2 * 5e-4 / (math.sqrt(8.0) * scene.medium.c), rel=1e-12)
    assert lim < solver.stability_limit(scene, st)
    with pytest.raises(ConfigError, match="sph.dt"):
        solver.check(scene, sph_settings(h=2e-3, dt=1.01 * lim, boundary="repulsive"))
    r = solver.run(scene, st)
    assert r.settings["dt_used"] == pytest.approx(0.5 * lim, rel=1e-12)
    assert treatment(scene, sph_settings()).dt_limit() == math.inf


def test_adami_needs_layers_filling_the_support():
    scene = load_scene(PISTON)
    with pytest.raises(ConfigError, match="sph.fixed_layers"):
        solver.check(scene, sph_settings(boundary="adami", fixed_layers=2))


def test_unknown_boundary_lists_the_new_ones():
    with pytest.raises(ConfigError, match="adami"):
        sph_settings(boundary="adam")
