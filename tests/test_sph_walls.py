"""Wall treatments: what each one puts where, and what it does to the tube's plane wave.

Measured on the reduced tube (spacing 10 mm, h = 12 mm, 400 steps, background subtraction),
plateau gauge pressure / (rho0 c v0) on the axis:
  mirror                0.99-1.03 before reflection, 1.96 after (exact 1 and 2)
  mirror_fixed_corners  0.97-1.03 before, 1.99 after
  mirror_no_corners     -0.23 ... 0.04: the empty edges wreck the plateau (the paper's
                        "particle deficiency", §3.3)
"""
import numpy as np
import pytest

from sphbench.methods.sph import solver
from sphbench.methods.sph.particles import FIXED, build_particles
from sphbench.methods.sph.terms import select_terms
from sphbench.scene import load_scene
from sph_helpers import box_scene, sph_settings

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("boundary", ["mirror_no_corners", "mirror_fixed_corners"])
def test_one_dimension_has_no_corners(boundary):
    scene = load_scene(ROOT / "studies" / "scenes" / "piston-1d.toml")
    ref = solver.run(scene, sph_settings(h=1.3e-3, dt=5e-7))
    got = solver.run(scene, sph_settings(h=1.3e-3, dt=5e-7, boundary=boundary))
    assert np.array_equal(ref.snapshots[-1].p, got.snapshots[-1].p)


def _ghosts(boundary):
    scene = box_scene(2, "rigid", profile={"profile": "rest"})
    st = sph_settings(boundary=boundary, fixed_layers=3)
    terms = select_terms(scene, st)
    parts = build_particles(scene, st, terms)
    gx, _, src = terms.wall.ghosts(parts.x, parts.v, 2 * st["h"], 0.0, parts.kind == FIXED)
    return scene, parts, gx, src


def _corner(x, scene):
    out = (x < np.asarray(scene.lower)) | (x > np.asarray(scene.upper))
    return out.sum(axis=1) >= 2


def test_mirror_fills_corners_with_images_of_images():
    scene, parts, gx, _ = _ghosts("mirror")
    assert _corner(gx, scene).sum() == 4 * 3 * 3     # 3 x 3 images in each of 4 corners
    assert not (parts.kind == FIXED).any()


def test_mirror_no_corners_leaves_them_empty():
    scene, parts, gx, _ = _ghosts("mirror_no_corners")
    assert _corner(gx, scene).sum() == 0
    assert len(gx) == 4 * 3 * 20                      # faces only: 3 rows of 20 per wall


def test_mirror_fixed_corners_fills_them_with_fixed_particles():
    scene, parts, gx, src = _ghosts("mirror_fixed_corners")
    fixed = parts.kind == FIXED
    assert fixed.sum() == 4 * 3 * 3 and _corner(parts.x[fixed], scene).all()
    # the fixed particles are not mirrored: no image lands inside the gas
    inside = np.all((gx > np.asarray(scene.lower)) & (gx < np.asarray(scene.upper)), axis=1)
    assert not inside.any() and not fixed[src].any()


@pytest.mark.parametrize("boundary,holds", [("mirror", True), ("mirror_fixed_corners", True),
                                            ("mirror_no_corners", False)])
def test_reduced_tube_plateau_and_reflection(boundary, holds):
    scene = load_scene(ROOT / "studies" / "scenes" / "tube-3d.toml")
    r = solver.run(scene, sph_settings(spacing=1e-2, h=1.2e-2, dt=1e-5, boundary=boundary,
                                       background_pressure=True, fixed_layers=3))
    z = scene.medium.impedance * scene.pistons[0].v0

    def mean(t, a, b):
        s = r.snapshot_at(t)
        x, p = s.extra["line0_x"][:, 0], s.extra["line0_p"]
        return np.mean(p[(x > a) & (x < b)]) / z
    before = [mean(2e-3, 0.05, 0.15), mean(2e-3, 0.4, 0.5)]
    after = mean(4e-3, 0.8, 0.9)
    if holds:
        assert all(abs(b - 1) < 0.05 for b in before) and abs(after - 2) < 0.1
    else:
        assert max(abs(b - 1) for b in before) > 0.5
