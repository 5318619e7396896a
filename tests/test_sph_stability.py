"""Stability facts of the SPH formulation, pinned so a change in them is seen.

A square 2-D lattice under the full pressure p0 ~ 1e5 Pa is unstable at h/s = 1.5 (cubic
spline): the p0 term acting on particle displacements has a negative stiffness for a transverse
lattice mode, which grows exponentially from round-off. Background-pressure subtraction removes
that term, and the same run stays bounded. The runtime guard stops the unstable run with a
diagnosis and keeps what it already wrote.
"""
import json

import numpy as np
import pytest

from sphbench.errors import UnstableRunError
from sphbench.methods.sph import solver
from sph_helpers import box_scene, sph_settings

AMP = 0.03
PROFILE = {"profile": "gaussian_velocity", "amplitude": [AMP, -2 * AMP / 3],
           "center": [0.008, 0.008], "width": 0.003}


def test_full_pressure_square_lattice_is_unstable_and_guard_stops_it(tmp_path):
    scene = box_scene(2, "periodic", profile=PROFILE, steps=1000)
    scene = scene.__class__(**{**scene.__dict__, "snapshots": (2e-5, 5e-4)})
    with pytest.raises(UnstableRunError) as err:
        solver.run(scene, sph_settings(h=1.5e-3, guard_interval=10), out_dir=tmp_path)
    msg = str(err.value)
    assert "unstable at step" in msg and "background_pressure" in msg
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "unstable"
    # the snapshot finished before the failure is kept and readable
    assert len(meta["snapshots"]) == 1 and meta["snapshots"][0]["t"] == pytest.approx(2e-5)
    with np.load(tmp_path / meta["snapshots"][0]["file"]) as z:
        assert np.all(np.isfinite(z["p"]))


def test_background_subtraction_keeps_it_bounded():
    r = solver.run(box_scene(2, "periodic", profile=PROFILE, steps=2000),
                   sph_settings(h=1.5e-3, guard_interval=10, background_pressure=True))
    d = r.diagnostics
    # linear acoustics: speeds stay of the order of the initial amplitude, and the total
    # energy (with the p0 V work) stays within the leapfrog error
    assert d.max_speed.max() < 1.5 * AMP
    E = d.total_energy + 101320.0 * d.volume
    assert np.max(np.abs(E - E.iloc[0])) < 0.1 * d.kinetic_energy.max()
