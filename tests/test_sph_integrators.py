"""The two SPH time integrators at the edge of the stated time-step limit (issue 5).

leapfrog (default) predicts the end-of-step velocity and density from the old rates: for the
acoustic exchange between them that is Heun's method, which amplifies every mode by about
(omega dt)^4 / 8 per step at any dt. verlet advances density and energy with the half-step
velocity and then takes the momentum rates at the new state (velocity Verlet with density as
the position): neutral for omega dt < 2, at twice the cost per step.

Scene: the 2-D pulse at 47 x 47 (fixed layers, background subtraction) for 4 ms, 838 steps at
0.9 x the limit. Measured: leapfrog kinetic energy x49 and E + p0 V off by 134 KE0; verlet
kinetic energy never above its start, E + p0 V within 8.4 % of KE0 (0.5 x limit: 1.4 %,
leapfrog 11 %).
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sphbench import metrics
from sphbench import exact
from sphbench.methods.sph import solver
from sphbench.scene import load_scene
from sphbench.settings import resolve

SCENES = Path(__file__).resolve().parents[1] / "studies" / "scenes"


def _pulse_run(integrator, frac):
    sc = load_scene(SCENES / "pulse-2d.toml")
    sc = dataclasses.replace(sc, t_end=4e-3, snapshots=(4e-3,), probes=(), lines=())
    st = resolve("sph", [("t", {"spacing": 0.00375, "h": 0.005, "mass": 1.408e-05,
                                "boundary": "fixed_layers", "background_pressure": True,
                                "integrator": integrator, "guard_interval": 50})])
    st = {**st, "dt": frac * solver.stability_limit(sc, st)}
    d = solver.run(sc, st).diagnostics
    ke0 = d.kinetic_energy.iloc[0]
    E = d.total_energy + sc.medium.p0 * d.volume
    return d.kinetic_energy.max() / ke0, float(np.max(np.abs(E - E.iloc[0])) / ke0)


def test_verlet_is_bounded_at_nine_tenths_of_the_limit():
    growth, drift = _pulse_run("verlet", 0.9)
    assert growth <= 1.0 + 1e-9
    assert drift < 0.1


def test_leapfrog_amplifies_at_nine_tenths_of_the_limit():
    """A stated finding, not a wish: the default integrator's weak instability shows within
    a few hundred steps this close to the limit (use verlet, or a smaller dt, for long runs)."""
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
