"""A wall treatment from one file plus its one registration line (tests/fake_wall.py) runs a
scene through every hook: the same numbers as the mirror treatment it derives from."""
import numpy as np
import pytest

import fake_wall
from sphbench.errors import ConfigError
from sphbench.methods.sph import solver
from sphbench.sampling import sample_pressure
from sph_helpers import box_scene, sph_settings


def test_a_registered_wall_treatment_runs_a_scene(monkeypatch):
    fake_wall.install(monkeypatch)
    scene = box_scene(2, "rigid", length=0.01, steps=30)
    ref = solver.run(scene, sph_settings(boundary="mirror"))
    got = solver.run(scene, sph_settings(boundary="fake_mirror"))
    for a, b in zip(ref.snapshots, got.snapshots):
        assert np.array_equal(a.x, b.x) and np.array_equal(a.p, b.p)
        assert np.array_equal(a.v, b.v)
    assert got.meta["terms"] == ref.meta["terms"]
    # two split evaluations per (default verlet) step plus the first; attached once
    assert fake_wall.CALLS == {"attach": 1, "before_rates": 61, "after_rates": 61}
    mass = got.diagnostics["mass"].to_numpy()
    assert np.all(mass == mass[0])
    # post-processing makes the same ghosts through the same hooks
    pts = np.array([[0.0005, 0.005], [0.005, 0.0095], [0.004, 0.006]])
    assert np.array_equal(sample_pressure(got, got.snapshots[-1], pts, scene),
                          sample_pressure(ref, ref.snapshots[-1], pts, scene))


def test_an_unregistered_treatment_is_refused_naming_the_registered_ones(monkeypatch):
    with pytest.raises(ConfigError, match="allowed: adami") as err:
        sph_settings(boundary="fake_mirror")
    assert "fake_mirror" not in str(err.value).split("allowed:")[1]
    fake_wall.install(monkeypatch)
    assert sph_settings(boundary="fake_mirror")["boundary"] == "fake_mirror"
