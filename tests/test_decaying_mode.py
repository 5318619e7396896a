"""The decaying standing mode (sphbench/exact/decaying_mode.py): it satisfies the damped
linear equations, its rate is k^2 delta / 2 to first order, viscous-only it is the closed-form
damped oscillator, and the exact method serves it; absorption with scenes it does not cover is
refused."""
import tomllib

import numpy as np
import pytest

from sphbench import exact
from sphbench.errors import ConfigError
from sphbench.exact import decaying_mode as dm
from sphbench.methods import exact as exact_method
from sphbench.scene import load_scene, scene_from_dict

VISCOUS = "studies/scenes/standing-mode-1d-viscous.toml"


def mode_scene(dim=2, mode=(1, 2), absorption=None):
    """A 0.1 m x 0.08 m rigid box (air-like gas) with a declared thermoviscous medium."""
    absorption = absorption or {"model": "thermoviscous", "shear_viscosity": 0.2,
                                "bulk_viscosity": 0.1}
    walls = {f"{a}_{e}": "rigid" for a in "xyz"[:dim] for e in ("lower", "upper")}
    return scene_from_dict({
        "scene": {"name": "mode", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [0.1, 0.08, 0.06][:dim]},
        "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 253300.0},
        "physics": {"absorption": absorption},
        "initial": {"profile": "standing_mode", "mode": list(mode[:dim]), "amplitude": 10.0},
        "walls": walls, "time": {"end": 1e-3}}, "mode.toml")


def test_viscous_mode_satisfies_the_damped_equations():
    """p_t = -rho0 c^2 div v and rho0 v_t = -grad p + (4/3 mu + mu_B) grad div v at 2-D sample
    points, by central differences (step 1e-5 of the wavelength / period: residuals 1e-9
    relative, the differences' own error)."""
    sc = mode_scene()
    rho0, c = sc.medium.rho0, sc.medium.c
    nu = 4 / 3 * 0.2 + 0.1
    pts = np.random.default_rng(1).uniform([0.0, 0.0], [0.1, 0.08], (7, 2))
    t, dt, dx = 3.1e-4, 1e-9, 1e-6
    p = lambda x, tt: exact.pressure(sc, x, tt)           # noqa: E731
    v = lambda x, tt: exact.velocity(sc, x, tt)           # noqa: E731
    e = np.eye(2) * dx

    def div(x, tt):
        return sum((v(x + e[d], tt)[:, d] - v(x - e[d], tt)[:, d]) / (2 * dx) for d in range(2))
    p_t = (p(pts, t + dt) - p(pts, t - dt)) / (2 * dt)
    v_t = (v(pts, t + dt) - v(pts, t - dt)) / (2 * dt)
    grad_p = np.stack([(p(pts + e[d], t) - p(pts - e[d], t)) / (2 * dx) for d in range(2)], 1)
    grad_div = np.stack([(div(pts + e[d], t) - div(pts - e[d], t)) / (2 * dx)
                         for d in range(2)], 1)
    scale_p = np.abs(p_t).max()
    assert np.abs(p_t + rho0 * c ** 2 * div(pts, t)).max() < 1e-7 * scale_p
    scale_v = np.abs(rho0 * v_t).max()
    res = rho0 * v_t + grad_p - nu * grad_div
    assert np.abs(res).max() < 1e-6 * scale_v
    # the viscous term is not negligible in that balance: without it the residual is large
    assert np.abs(rho0 * v_t + grad_p).max() > 1e-2 * scale_v


def test_viscous_mode_is_the_closed_form_damped_oscillator():
    sc = load_scene(VISCOUS)
    assert exact.kind(sc) == "decaying_mode"
    t = np.linspace(0.0, sc.t_end, 41)
    hist = exact.pressure_history(sc, [0.0], t)
    np.testing.assert_allclose(hist / 10.0, dm.damped_oscillator(sc, t), rtol=0, atol=1e-13)
    b, w = dm.decay_rate(sc)
    omega = dm.mode_parameters(sc, sc.medium.c)[2]
    assert b == pytest.approx(dm.first_order_rate(sc), rel=1e-13)      # exact without kappa
    assert b == pytest.approx(197.39, rel=1e-4)
    assert w == pytest.approx(np.sqrt(omega ** 2 - b ** 2), rel=1e-13)
    # the velocity integrates continuity: v = A k / (rho0 omega_d) sin(kx) e^(-bt) sin(w t)
    k = np.pi / 0.1
    x = np.array([[0.013]])
    expect = 10.0 * k / (1.0 * w) * np.sin(k * 0.013) * np.exp(-b * 5e-4) * np.sin(w * 5e-4)
    assert exact.velocity(sc, x, 5e-4)[0, 0] == pytest.approx(expect, rel=1e-12)


@pytest.mark.parametrize("scale", [1.0, 0.1])
def test_rate_is_first_order_in_omega_delta_over_c2(scale):
    """With heat conduction the acoustic rate is k^2 delta / 2 with delta lumping viscosity and
    conduction, to relative O(eps^2), eps = omega delta / c^2 (measured: 0.15 eps^2), the
    frequency shifted by O(eps^2); the third eigenvalue is the entropy mode's, -kappa k^2 /
    (rho0 c_p) (isobaric diffusion) to first order."""
    ab = {"model": "thermoviscous", "shear_viscosity": 0.1 * scale,
          "bulk_viscosity": 0.05 * scale, "thermal_conductivity": 300.0 * scale,
          "heat_capacity_cp": 1005.0}
    sc = mode_scene(1, (1,), ab)
    omega = dm.mode_parameters(sc, sc.medium.c)[2]
    eps = omega * sc.physics.absorption.diffusivity(sc.medium) / sc.medium.c ** 2
    b, w = dm.decay_rate(sc)
    assert abs(b / dm.first_order_rate(sc) - 1) < 0.2 * eps ** 2
    assert abs(w / omega - 1) < 0.25 * eps ** 2
    assert b == pytest.approx(sc.physics.absorption.alpha(omega, sc.medium) * sc.medium.c,
                              rel=0.2 * eps ** 2)
    lam = np.linalg.eigvals(dm.mode_matrix(sc)[0])
    entropy = lam[np.argmin(np.abs(lam.imag))].real
    k2 = (np.pi / 0.1) ** 2
    assert entropy == pytest.approx(-300.0 * scale / 1005.0 * k2, rel=3 * eps)


def test_energy_decays_at_twice_the_rate():
    sc = mode_scene()
    b, _ = dm.decay_rate(sc)
    e0 = exact.energy(sc, 0.0)
    assert e0 == pytest.approx(exact.standing_mode_energy(sc), rel=1e-14)
    t1, t2 = 2e-3, 2e-3 + np.pi / dm.decay_rate(sc)[1]     # half a period apart
    # over a whole number of half periods the energy's oscillating part cancels to O(eps)
    ratio = exact.energy(sc, t2) / exact.energy(sc, t1)
    assert ratio == pytest.approx(np.exp(-2 * b * (t2 - t1)), rel=0.05)
    assert exact.energy(sc, 3e-3) < 0.5 * e0


def test_exact_method_samples_the_decaying_mode(tmp_path):
    sc = load_scene(VISCOUS)
    res = exact_method.run(sc, {"spacing": 1e-3}, tmp_path)
    snap = res.snapshots[-1]
    np.testing.assert_allclose(snap.p, exact.pressure(sc, snap.x, snap.t), rtol=0, atol=1e-12)
    lossless = load_scene("studies/scenes/standing-mode-1d.toml")
    # at x = 0.025 at the end: A cos(pi/4) times the damped oscillator's P(t) / A
    p_end = res.probes.iloc[:, 1].iloc[-1]
    assert p_end == pytest.approx(10.0 * np.cos(np.pi / 4) * dm.damped_oscillator(sc, sc.t_end),
                                  rel=1e-12)
    assert exact.kind(lossless) == "standing_mode"
    assert res.meta["decay_rate"] == pytest.approx(197.392, rel=1e-5)


@pytest.mark.parametrize("change, key", [
    ({"physics": {"absorption": {"model": "power_law", "alpha0": 0.5, "y": 1.5}}},
     "physics.absorption.model"),
    ({"initial": {"profile": "gaussian_pressure", "center": [0.05], "width": 0.01,
                  "amplitude": 1.0}}, "physics.absorption"),
])
def test_absorption_without_an_exact_solution_is_refused(change, key):
    with open(VISCOUS, "rb") as fh:
        data = tomllib.load(fh)
    data.update(change)
    sc = scene_from_dict(data, "v.toml")
    with pytest.raises(ConfigError) as err:
        exact.kind(sc)
    assert err.value.key == key


def test_damped_oscillation_fit_recovers_rate_frequency_and_offset():
    """metrics.damped_oscillation_fit on an exact signal exp(-b t)(a cos + s sin) + d, from
    first guesses 5 % and 1 % off: b and w to 1e-9."""
    from sphbench.metrics import damped_oscillation_fit
    t = np.linspace(0.0, 1.4e-3, 3000)
    b, w = 197.4, 11830.4
    y = np.exp(-b * t) * (3.0 * np.cos(w * t) - 1.2 * np.sin(w * t)) + 0.02
    got = damped_oscillation_fit(t, y, 1.05 * b, 0.99 * w)
    np.testing.assert_allclose(got, [b, w, 3.0, -1.2, 0.02], rtol=1e-9, atol=1e-10)
