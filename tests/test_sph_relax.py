"""Relaxing disordered particles before a run (sph.relax_steps, methods/sph/relax.py).

Measured on the 2-D pulse at 47 x 47 (background subtraction, as tests/test_sph_disorder.py;
the leapfrog, pinned, as the stability study's disorder rows), at 0.053 ms, default A = 0.25,
20 iterations:
                 kernel-sum RMS    relative L2 error   particle noise   off the ordered run
  ordered        0                 0.194               0.035            0
  10 %           0.026 -> 9.9e-4   0.219 -> 0.193      0.056 -> 0.035   0.096 -> 0.0021
  30 %           0.075 -> 3.8e-3   0.384 -> 0.199      0.118 -> 0.036   0.342 -> 0.010
(particle noise: RMS of p_i - p_exact(x_i) over the particles / max |p_exact|; off the
ordered run: ||p - p_ordered|| / ||p_ordered|| on the common grid). Relaxation restores the
ordered lattice's error and noise. Left running (80 iterations) the cubic-spline shift
pairs particles slowly (30 %: smallest pair 0.52 s after 20, 0.37 s after 80) while the
kernel sum barely improves (3.8e-3 -> 2.1e-3), so a few tens of iterations are the useful
range.
"""
from pathlib import Path

import numpy as np
import pytest

from sphbench.analyses import _hardcases as hardcases
from sphbench.analyses.pulse_2d import common_grid
from sphbench.errors import ConfigError
from sphbench.methods.sph import relax, solver
from sphbench.methods.sph.particles import FIXED, FLUID
from sphbench.methods.sph.relax import relaxed_particles
from sphbench.methods.sph.terms import select_terms
from sphbench.scene import load_scene
from sph_helpers import box_scene, sph_settings

# Hand-made scenes here are formula and scheme checks (some with a slow gas or a large
# amplitude to keep numbers simple); the nonlinearity estimate rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")

ROOT = Path(__file__).resolve().parents[1]
T1 = 5.3e-5


def _pulse():
    scene = load_scene(ROOT / "studies" / "scenes" / "pulse-2d.toml")
    return scene.__class__(**{**scene.__dict__, "t_end": T1, "snapshots": (T1,), "probes": (),
                              "lines": ()})


def _settings(d, steps=0, **kw):
    return sph_settings(spacing=3.75e-3, h=5e-3, dt=1e-6, boundary="fixed_layers",
                        mass=1.408e-5, background_pressure=True, disorder=d,
                        relax_steps=steps, integrator="leapfrog", **kw)


def _build(scene, st):
    return relaxed_particles(scene, st, select_terms(scene, st))


def test_shift_is_minus_the_kernel_sum_gradient_of_the_numpy_reference():
    scene = box_scene(2, "rigid", length=0.01)
    st = sph_settings(boundary="fixed_layers", disorder=0.3, disorder_seed=3)
    P = _build(scene, st)
    got = relax.shift_direction(P.x, P.kind, scene, st, select_terms(scene, st))
    ref = relax.shift_direction_numpy(P.x, P.kind, st["kernel"], st["h"], st["spacing"])
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert np.all(got[P.kind == FIXED] == 0.0)


def test_kernel_sum_metric_matches_the_dense_reference():
    scene = box_scene(2, "rigid", length=0.012)
    st = sph_settings(boundary="fixed_layers", disorder=0.2)
    P = _build(scene, st)
    m = relax.disorder_metrics(P.x, P.kind, scene, st["kernel"], st["h"], st["spacing"])
    C = relax.kernel_sum_numpy(P.x, np.full(P.n, 1e-6), st["kernel"], st["h"])
    sel = (P.kind == FLUID) & relax.interior(P.x, scene, 2 * st["h"])
    dev = C[sel] / C[sel].mean() - 1
    assert m["kernel_sum_rms"] == pytest.approx(np.sqrt(np.mean(dev**2)), rel=1e-12)
    assert m["kernel_sum_max"] == pytest.approx(np.max(np.abs(dev)), rel=1e-12)
    xf = P.x[P.kind == FLUID]
    d = np.sqrt(np.sum((xf[:, None] - xf[None]) ** 2, axis=-1)) + np.eye(len(xf))
    assert m["min_pair_over_s"] == pytest.approx(d.min() / st["spacing"], rel=1e-12)


@pytest.mark.parametrize("dim,walls,boundary", [
    (2, "rigid", "mirror"), (2, "periodic", "mirror"), (2, "rigid", "fixed_layers"),
    (2, "rigid", "repulsive"), (1, "rigid", "mirror"), (3, "rigid", "fixed_layers")])
def test_relaxation_evens_out_volumes_and_keeps_walls_and_domain(dim, walls, boundary):
    """30 % disorder, 20 iterations: kernel-sum RMS down 9x in 1-D, 20x in 2-D and 3-D."""
    scene = box_scene(dim, walls, length={1: 0.03, 2: 0.02, 3: 0.008}[dim])
    st0 = sph_settings(boundary=boundary, disorder=0.3)
    st = sph_settings(boundary=boundary, disorder=0.3, relax_steps=20)
    a, b = _build(scene, st0), _build(scene, st)
    ma = relax.disorder_metrics(a.x, a.kind, scene, st["kernel"], st["h"], st["spacing"])
    mb = relax.disorder_metrics(b.x, b.kind, scene, st["kernel"], st["h"], st["spacing"])
    assert mb["kernel_sum_rms"] < 0.2 * ma["kernel_sum_rms"]
    fixed = a.kind == FIXED
    assert np.array_equal(a.x[fixed], b.x[fixed])
    xf = b.x[~fixed]
    assert np.all((xf >= np.asarray(scene.lower)) & (xf <= np.asarray(scene.upper)))
    # the field is set at the relaxed positions: a pulse's pressure there, mass follows rho
    _, p = scene.initial.fields(b.x, scene)
    med = scene.medium
    assert np.allclose(b.rho, med.rho0 * (1 + p / med.p0) ** (1 / med.gamma), rtol=1e-14)
    assert np.allclose(b.m / b.rho, b.m[0] / b.rho[0], rtol=1e-12)


def test_relaxation_restores_the_ordered_error_and_noise():
    scene = _pulse()
    _, pts = common_grid(scene)
    ordered = solver.run(scene, _settings(0.0))
    base = hardcases.relax_metrics(scene, ordered, points=pts)
    out = {}
    for d in (0.1, 0.3):
        for n in (0, 20):
            r = solver.run(scene, _settings(d, n))
            out[d, n] = hardcases.relax_metrics(scene, r, points=pts, ordered=ordered)
    assert base["l2_error"] == pytest.approx(0.194, abs=0.002)
    for d, raw_rms in ((0.1, 0.026), (0.3, 0.075)):
        raw, rel = out[d, 0], out[d, 20]
        assert raw["kernel_sum_rms_before"] == pytest.approx(raw_rms, rel=0.05)
        assert raw["kernel_sum_rms_after"] == raw["kernel_sum_rms_before"]   # no steps
        # disorder metric down by > 15x (measured 26x, 20x); error and particle noise back
        # within 5 % / 10 % of the ordered lattice's (measured 0.193 / 0.035 at 10 %,
        # 0.199 / 0.036 at 30 %)
        assert rel["kernel_sum_rms_after"] < raw["kernel_sum_rms_before"] / 15
        assert rel["l2_error"] < 1.05 * base["l2_error"] < raw["l2_error"]
        assert rel["particle_noise"] < 1.10 * base["particle_noise"] < raw["particle_noise"]
        # against the ordered run itself: 0.096 -> 0.0021 (10 %), 0.342 -> 0.010 (30 %)
        assert rel["deviation_from_ordered"] < 0.1 * raw["deviation_from_ordered"]
        assert rel["max_shift_over_s"] < 0.5


def test_long_relaxation_pairs_cubic_spline_particles():
    """The stated finding above: the kernel sum keeps falling, the smallest pair too."""
    scene = _pulse()
    ms = {}
    for n in (5, 20, 80):
        P = _build(scene, _settings(0.3, n))
        ms[n] = relax.disorder_metrics(P.x, P.kind, scene, "cubic_spline", 5e-3, 3.75e-3)
    assert ms[5]["kernel_sum_rms"] > ms[20]["kernel_sum_rms"] > ms[80]["kernel_sum_rms"]
    assert ms[80]["min_pair_over_s"] < ms[20]["min_pair_over_s"] - 0.1   # 0.37 vs 0.52


def test_relaxation_settings_are_checked():
    with pytest.raises(ConfigError) as err:
        _settings(0.1, -1)
    assert err.value.key == "sph.relax_steps"
    with pytest.raises(ConfigError) as err:
        solver.check(_pulse(), _settings(0.1, 10, relax_coefficient=0.75))
    assert err.value.key == "sph.relax_coefficient"
