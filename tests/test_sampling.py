"""Sampling snapshots at common points: what Shepard and grid interpolation reproduce exactly."""
import numpy as np
import pytest

from sphbench.result import Result, Snapshot
from sphbench.sampling import sample_pressure
from sph_helpers import box_scene, sph_settings


def _sph_snapshot(field, boundary="fixed_layers"):
    from sphbench.methods.sph.particles import build_particles
    from sphbench.methods.sph.terms import select_terms
    scene = box_scene(2, "rigid", profile={"profile": "rest"})
    st = sph_settings(boundary=boundary, fixed_layers=2)
    parts = build_particles(scene, st, select_terms(scene, st))
    p = field(parts.x)
    snap = Snapshot(0.0, parts.x, p, parts.v, {"rho": parts.rho, "m": parts.m})
    return scene, Result("sph", scene.name, st, [snap]), snap


@pytest.mark.parametrize("boundary", ["fixed_layers", "mirror"])
def test_shepard_reproduces_constants_everywhere(boundary):
    scene, res, snap = _sph_snapshot(lambda x: np.full(len(x), 3.25), boundary)
    pts = np.random.default_rng(1).uniform(0.0, 0.02, (200, 2))
    assert np.max(np.abs(sample_pressure(res, snap, pts, scene) - 3.25)) < 1e-13


def test_shepard_reproduces_linear_fields_at_interior_lattice_points():
    # symmetric neighbourhoods on the lattice: the first moment vanishes, so a linear field
    # is reproduced exactly at a particle away from the walls
    scene, res, snap = _sph_snapshot(lambda x: 2.0 + 5.0 * x[:, 0] - 3.0 * x[:, 1])
    pts = np.array([[0.0105, 0.0095], [0.0055, 0.0145]])
    want = 2.0 + 5.0 * pts[:, 0] - 3.0 * pts[:, 1]
    assert np.max(np.abs(sample_pressure(res, snap, pts, scene) - want)) < 1e-12


def test_grid_interpolation_is_exact_for_cubics():
    ax = np.linspace(0.0, 1.0, 11)
    g = np.meshgrid(ax, ax, indexing="ij")
    x = np.stack([a.ravel() for a in g], axis=1)
    f = lambda x: x[:, 0] ** 3 - 2 * x[:, 0] * x[:, 1] ** 2 + x[:, 1]  # noqa: E731
    snap = Snapshot(0.0, x, f(x), np.zeros_like(x))
    res = Result("fdtd", "grid", {}, [snap])
    pts = np.random.default_rng(2).uniform(0, 1, (100, 2))
    assert np.max(np.abs(sample_pressure(res, snap, pts, None) - f(pts))) < 1e-12


@pytest.mark.parametrize("boundary", ["fixed_layers", "mirror"])
def test_snapshot_sampling_equals_the_solvers_own_probes(boundary):
    """Post-processing samples a snapshot with the interpolator the solver uses for its
    probes: at the last step both see the same particles (ghosts included) and agree."""
    from dataclasses import replace
    from sphbench.methods import sph
    scene = box_scene(2, "rigid", steps=40)
    probes = [[0.008, 0.008], [0.0005, 0.012], [0.019, 0.0195]]
    scene = replace(scene, probes=probes)
    res = sph.run(scene, sph_settings(boundary=boundary, fixed_layers=3))
    last = res.snapshots[-1]
    assert last.t == pytest.approx(res.probes["t"].iloc[-1], rel=1e-12)
    got = sample_pressure(res, last, np.array(probes), scene)
    want = res.probes[["p_probe0", "p_probe1", "p_probe2"]].iloc[-1].to_numpy()
    assert np.all(np.isfinite(want)) and np.abs(want).max() > 1.0
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
