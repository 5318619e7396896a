"""Disordered particles: a seeded displacement of the fluid from the lattice, and what it costs.

Measured on the 2-D pulse at 47 x 47 (background subtraction), relative L2 error at 0.053 ms
against the exact solution: ordered 0.194, 10 % disorder 0.219, 30 % disorder 0.384.
"""
from pathlib import Path

import numpy as np
import pytest

from sphbench import metrics
from sphbench.analyses.pulse_2d import common_grid
from sphbench.errors import ConfigError
from sphbench import exact
from sphbench.methods.sph import solver
from sphbench.methods.sph.particles import FIXED, build_particles
from sphbench.methods.sph.terms import select_terms
from sphbench.sampling import sample_pressure
from sphbench.scene import load_scene
from sph_helpers import sph_settings

ROOT = Path(__file__).resolve().parents[1]
T1 = 5.3e-5


def _pulse():
    scene = load_scene(ROOT / "studies" / "scenes" / "pulse-2d.toml")
    return scene.__class__(**{**scene.__dict__, "t_end": T1, "snapshots": (T1,), "probes": (),
                              "lines": ()})


def _settings(d, seed=0):
    return sph_settings(spacing=3.75e-3, h=5e-3, dt=1e-6, boundary="fixed_layers",
                        mass=1.408e-5, background_pressure=True, disorder=d, disorder_seed=seed)


def test_displacement_is_seeded_bounded_and_leaves_walls_alone():
    scene = _pulse()
    base = build_particles(scene, _settings(0.0), select_terms(scene, _settings(0.0)))
    a = build_particles(scene, _settings(0.3, 1), select_terms(scene, _settings(0.3, 1)))
    b = build_particles(scene, _settings(0.3, 1), select_terms(scene, _settings(0.3, 1)))
    c = build_particles(scene, _settings(0.3, 2), select_terms(scene, _settings(0.3, 2)))
    assert np.array_equal(a.x, b.x) and not np.array_equal(a.x, c.x)
    fixed = base.kind == FIXED
    assert np.array_equal(a.x[fixed], base.x[fixed])
    assert np.max(np.abs(a.x - base.x)) <= 0.3 * 3.75e-3 * (1 + 1e-12)
    fluid = a.x[~fixed]
    assert np.all((fluid > np.asarray(scene.lower)) & (fluid < np.asarray(scene.upper)))


def test_disorder_above_half_a_spacing_is_refused():
    with pytest.raises(ConfigError) as err:
        solver.check(_pulse(), _settings(0.5))
    assert err.value.key == "sph.disorder"


def test_error_grows_with_disorder_and_the_run_stays_bounded():
    scene = _pulse()
    _, pts = common_grid(scene)
    p_ex = exact.pressure(scene, pts, T1)
    errs = []
    for d in (0.0, 0.1, 0.3):
        r = solver.run(scene, _settings(d))
        errs.append(metrics.rel_l2(sample_pressure(r, r.snapshot_at(T1), pts, scene), p_ex))
        assert r.diagnostics.max_speed.max() <= 0.2 * np.sqrt(2) * (1 + 1e-6)
    assert errs[0] < errs[1] < errs[2]
    assert errs[1] < 1.3 * errs[0] and errs[2] < 2.5 * errs[0]
