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


def _long_pulse(t_end, **kw):
    from pathlib import Path

    from sphbench.scene import load_scene
    root = Path(__file__).resolve().parents[1]
    scene = load_scene(root / "studies" / "scenes" / "pulse-2d-long.toml")
    scene = scene.__class__(**{**scene.__dict__, "t_end": t_end, "snapshots": (t_end,),
                               "probes": (), "lines": ()})
    st = sph_settings(spacing=3.75e-3, h=5e-3, dt=1e-6, boundary="fixed_layers",
                      mass=1.408e-5, guard_interval=250, **kw)
    return scene, st


def test_long_pulse_with_background_subtraction_stays_bounded():
    """The 2-D pulse at 47 x 47 for 10 ms (10,000 steps, ~21 wall-to-wall transits): the
    guard never fires (no particle leaves, no energy growth), E + p0 V stays within 5 % of the
    initial kinetic energy (measured 1.1 % over 10 ms, 4.9 % over 40 ms) and the kinetic
    energy does not grow."""
    scene, st = _long_pulse(1e-2, background_pressure=True)
    r = solver.run(scene, st)
    d = r.diagnostics
    E = d.total_energy + 101320.0 * d.volume
    ke0 = d.kinetic_energy.iloc[0]
    assert r.cost["steps"] == 10000
    assert (E.max() - E.min()) < 0.05 * ke0
    assert d.kinetic_energy.max() <= 1.0 * ke0 * (1 + 1e-9)
    fluid = r.snapshots[-1].extra["kind"] == 0
    x = r.snapshots[-1].x[fluid]
    assert np.all((x > np.asarray(scene.lower)) & (x < np.asarray(scene.upper)))


def test_long_pulse_with_full_pressure_is_stopped_by_the_guard():
    """The paper's formulation on the same lattice (h/s = 4/3) blows up within 1000 steps."""
    scene, st = _long_pulse(2e-3, background_pressure=False)
    with pytest.raises(UnstableRunError, match="kinetic energy"):
        solver.run(scene, st)


def test_blow_up_between_guard_checks_is_diagnosed(monkeypatch):
    """A position that goes non-finite between two guard checks (here made so at step 50, the
    guard every 1000) is noticed by the next evaluation's neighbour-list test: the run stops
    with the guard's diagnosis and the step, not with an error from the cell sort (the
    leapfrog, pinned: one drift per step; verlet's two half drifts stop it at step 25)."""
    scene, st = _long_pulse(2e-4, background_pressure=True)
    st = {**st, "guard_interval": 1000, "integrator": "leapfrog"}
    calls = {"n": 0}
    drift = solver.drift

    def failing_drift(x, v, dt, movable):
        drift(x, v, dt, movable)
        calls["n"] += 1
        if calls["n"] == 50:
            x[7, 0] = np.nan
    monkeypatch.setattr(solver, "drift", failing_drift)
    with pytest.raises(UnstableRunError, match="non-finite position") as err:
        solver.run(scene, st)
    # the step the position broke (the warm-up's drift is the first call), not the next check
    import re
    assert int(re.search(r"unstable at step (\d+)", str(err.value)).group(1)) == calls["n"] - 1
