"""The two SPH time integrators at the edge of the stated time-step limit (issue 5).

verlet (the default) advances density and energy with the half-step velocity at the half-step
positions and then takes the momentum rates at the new state (velocity Verlet with density as
the position): neutral for omega dt < 2.
leapfrog predicts the end-of-step velocity and density from the old rates: for the acoustic
exchange between them that amplifies every mode by about (omega dt)^4 / 4 per step at any dt.

Amplification factors: the solver's own step functions on the linearised rates about rest
(`theory.spectrum.amplification`), a 6 x 6 rigid box at h/s = 4/3: at 0.9 of the stated limit
omega_max dt = 0.382, verlet |g| = 1 + 8e-15, leapfrog 1.0072; verlet stays neutral up to 4.5x
the limit (omega_max dt = 1.91) and breaks at 5x (2.12: |g| = 2.0).

Scene of the runs: the 2-D pulse at 47 x 47 (fixed layers, background subtraction) for 4 ms,
838 steps at 0.9 x the limit. Measured: leapfrog kinetic energy x49 and E + p0 V off by
134 KE0; verlet kinetic energy never above its start, E + p0 V within 8.4 % of KE0 (0.5 x
limit: 1.4 %, leapfrog 11 %).
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sphbench import metrics
from sphbench import exact
from sphbench.methods.sph import solver
from sphbench.methods.sph.settings import SETTINGS
from sphbench.methods.sph.theory import spectrum
from sphbench.scene import load_scene
from sphbench.settings import resolve

SCENES = Path(__file__).resolve().parents[1] / "studies" / "scenes"


DEFAULT = next(o.default for o in SETTINGS if o.name == "integrator")


def test_the_default_integrator_is_verlet():
    assert DEFAULT == "verlet" and set(solver.STEPS) == {"verlet", "leapfrog"}


def _pulse_run(integrator, frac):
    sc = load_scene(SCENES / "pulse-2d.toml")
    sc = dataclasses.replace(sc, t_end=4e-3, snapshots=(4e-3,), probes=(), lines=())
    kw = {} if integrator is None else {"integrator": integrator}
    st = resolve("sph", [("t", {"spacing": 0.00375, "h": 0.005, "mass": 1.408e-05,
                                "boundary": "fixed_layers", "background_pressure": True,
                                "guard_interval": 50, **kw})])
    st = {**st, "dt": frac * solver.stability_limit(sc, st)}
    d = solver.run(sc, st).diagnostics
    ke0 = d.kinetic_energy.iloc[0]
    E = d.total_energy + sc.medium.p0 * d.volume
    return d.kinetic_energy.max() / ke0, float(np.max(np.abs(E - E.iloc[0])) / ke0)


def test_the_default_is_bounded_at_nine_tenths_of_the_limit():
    growth, drift = _pulse_run(None, 0.9)
    assert growth <= 1.0 + 1e-9
    assert drift < 0.1


def test_leapfrog_amplifies_at_nine_tenths_of_the_limit():
    """A stated finding, not a wish: the leapfrog's weak instability shows within a few
    hundred steps this close to the limit (use verlet, or a smaller dt, for long runs)."""
    growth, drift = _pulse_run("leapfrog", 0.9)
    assert growth > 10.0
    assert drift > 1.0


@pytest.mark.parametrize("integrator", ["leapfrog", "verlet"])
def test_both_integrators_are_accurate_on_a_standing_mode(integrator):
    """The first mode of a rigid pipe at h/s = 2 (where SPH converges): the same error from
    both integrators at the default dt, second order in the spacing (measured 6.46e-3 and
    1.62e-3 at 50 and 100 particles with leapfrog)."""
    sc = load_scene(SCENES / "standing-mode-1d.toml")
    errs = []
    for n in (50, 100):
        s = sc.length[0] / n
        st = resolve("sph", [("t", {"spacing": s, "h": 2 * s, "background_pressure": True,
                                    "integrator": integrator})])
        snap = solver.run(sc, st).snapshots[-1]
        f = snap.extra["kind"] == 0
        errs.append(metrics.rel_l2(snap.p[f], exact.pressure(sc, snap.x[f], snap.t)))
    assert errs[1] < 2.0e-3
    assert 1.8 < np.log2(errs[0] / errs[1]) < 2.2


def _rest_box(n=6):
    from sph_helpers import box_scene
    sc = box_scene(2, "rigid", profile={"profile": "rest"}, length=0.02)
    s = 0.02 / n
    st = resolve("sph", [("t", {"spacing": s, "h": 4.0 / 3.0 * s, "background_pressure": True})])
    return sc, st, solver.stability_limit(sc, st)


def test_amplification_factor_of_each_integrator_against_the_stated_limit():
    """Von Neumann: the spectral radius of one step of the solver's own step functions on the
    rates linearised about rest, every mode of a 6 x 6 rigid box (h/s = 4/3). The default is
    neutral to rounding at 0.9 of the stated limit and on to omega_max dt < 2 (4.5x the stated
    limit), and breaks beyond; the leapfrog grows at 0.9 x, by the closed form of its 2 x 2
    map per eigenvalue (`spectrum._step_radius`)."""
    sc, st, lim = _rest_box()
    fr = (0.9, 4.5, 5.0)
    rows = spectrum.amplification(sc, st, [f * lim for f in fr], [DEFAULT, "leapfrog"])
    g = {(r["integrator"], f): r["g_max"] for r, f in zip(rows, fr * 2)}
    wdt = rows[0]["omega_max_dt"]
    assert 0.3 < wdt < 0.5                                       # 0.382: far inside 2
    assert g[DEFAULT, 0.9] <= 1.0 + 1e-12                         # 1 + 8e-15
    assert g[DEFAULT, 4.5] <= 1.0 + 1e-12                         # omega_max dt = 1.91
    assert g[DEFAULT, 5.0] > 1.5                                  # 2.12: 1.999
    assert 1.005 < g["leapfrog", 0.9] < 1.01                      # 1.00723
    closed = spectrum.step_radius(sc, dict(st, dt_used=float("nan")), 0.9 * lim)
    assert g["leapfrog", 0.9] == pytest.approx(closed, rel=1e-9)


def test_verlet_is_second_order_in_dt():
    """Self-convergence in dt on a fixed lattice (the standing mode at 50 particles, h/s = 2):
    the difference between runs at dt and dt / 2 falls 4x per halving (measured ratios 4.01,
    3.97 from 0.8 x the limit; max |p difference| 1.1e-3 Pa at 0.8 x, the leapfrog 1.0e-2)."""
    sc = load_scene(SCENES / "standing-mode-1d.toml")
    s = sc.length[0] / 50
    base = resolve("sph", [("t", {"spacing": s, "h": 2 * s, "background_pressure": True})])
    lim = solver.stability_limit(sc, base)
    p = []
    for k in range(4):
        snap = solver.run(sc, {**base, "dt": 0.8 * lim / 2 ** k}).snapshots[-1]
        p.append(snap.p)
    d = [np.abs(p[k] - p[k + 1]).max() for k in range(3)]
    assert all(3.7 < d[k] / d[k + 1] < 4.3 for k in range(2)), d


def test_split_passes_give_the_full_rates():
    """The verlet step's two split passes (part 1 continuity and energy, part 2 momentum) give
    the rates of the one full pass at the same state (2-D cubic spline with background
    subtraction, the variant the pulse runs above compile)."""
    from sphbench.methods.sph.kernels import Smoothing
    from sphbench.methods.sph.pairs.pair_list import PairList
    from sphbench.methods.sph.pairs.pair_loop import PairLoop
    from sphbench.methods.sph.kernels import KERNELS
    rng = np.random.default_rng(3)
    n = 200
    x = rng.random((n, 2)) * 0.05
    v = rng.normal(size=(n, 2))
    rho = 1.0 + 0.01 * rng.random(n)
    p = 101320.0 * (1.0 + 0.01 * rng.random(n))
    m = np.full(n, 2.5e-5)
    loop = PairLoop(2, KERNELS["cubic_spline"], False, True, False)
    pl = PairList(loop, Smoothing.of("cubic_spline", 2, 0.005), 0.05, parallel=False).build(x, n)
    kw = dict(p0=101320.0, gamma=1.4, alpha=0.0, beta=0.0, eta2=0.01)
    full = pl.rates(x, v, rho, p, m, part=0, **kw)
    one = pl.rates(x, v, rho, p, m, part=1, **kw)
    two = pl.rates(x, v, rho, p, m, part=2, **kw)
    np.testing.assert_allclose(one[0], full[0], rtol=1e-14, atol=0)      # drho
    np.testing.assert_allclose(one[2], full[2], rtol=1e-14, atol=0)      # du
    np.testing.assert_allclose(two[1], full[1], rtol=1e-14, atol=1e-14 * np.abs(full[1]).max())
    assert np.all(one[1] == 0) and np.all(two[0] == 0) and full[3] == one[3] == two[3] > 0
