"""Every method writes the same core columns first in diagnostics.csv (t, step,
acoustic_energy, max_abs_p, max_speed), with values that mean the same thing: on the first
standing mode of a rigid 1-D pipe, p = A cos(pi x / L), v = 0 at t = 0, the acoustic energy is
A^2 L / (4 rho0 c^2) per unit area, max |p| = A and max |v| = 0; linear, lossless acoustics
keeps the energy."""
import tomllib

import numpy as np
import pytest

from sphbench import methods
from sphbench.methods.diagnostics import CORE
from sphbench.scene import scene_from_dict
from sphbench.settings import resolve

SCENE = "studies/scenes/standing-mode-1d.toml"
SETTINGS = {"sph": {"spacing": 1e-3, "h": 1.3e-3, "background_pressure": True}, "fdtd": {"dx": 1e-3}, "fdtd-staggered": {"dx": 1e-3},
            "kwave": {"dx": 1e-3}, "pypde": {"dx": 1e-3, "backend": "numpy"},
            "exact": {"spacing": 1e-3}}
# start (against the exact energy): quadrature of cos^2 at 100 points (trapezoid at the wall nodes, midpoint at cell
# centres and particles: both exact for it, to rounding); end (against the start): what each scheme keeps after 0.6 periods
# (SPH's acoustic energy is its linearisation, second order in the amplitude: p' = 10 Pa)
# SPH's pressure comes from its equation of state (second order in A); the staggered scheme's
# energy pairs the velocities half a step either side of t = 0
START_TOL = {"sph": 1e-4, "fdtd-staggered": 1e-4}
# SPH at h/s = 1.3 carries the mode 2.2 % fast: at 0.6 periods max |p| is 6.4 % low and max |v|
# 11 % high (measured; both fit a phase of 1.227 pi)
PHASE_TOL = {"sph": 0.15}
END_TOL = {"sph": 2e-3, "fdtd": 2e-3, "fdtd-staggered": 1e-9, "kwave": 1e-9, "pypde": 2e-3,
           "exact": 1e-12}


@pytest.mark.parametrize("method", list(SETTINGS))
def test_core_columns_first_and_the_same_energy(method):
    with open(SCENE, "rb") as fh:
        data = tomllib.load(fh)
    data["record"]["snapshots"] = [0.0, data["time"]["end"]]   # methods that write rows there
    scene = scene_from_dict(data, SCENE)
    mod = methods.get(method)
    st = resolve(method, [("test", SETTINGS[method])])
    d = mod.run(scene, st).diagnostics
    assert tuple(d.columns[:len(CORE)]) == CORE
    A, L, m = 10.0, scene.length[0], scene.medium
    e_exact = A ** 2 * L / (4 * m.rho0 * m.c ** 2)
    first, last = d.iloc[0], d.iloc[-1]
    assert first.t == 0.0 and first.step == 0
    assert first.acoustic_energy == pytest.approx(e_exact, rel=START_TOL.get(method, 1e-12))
    # the largest sample of cos(pi x / L): 1 at wall nodes, cos(pi / 200) at cell centres
    assert first.max_abs_p == pytest.approx(A, rel=2e-4) and first.max_speed == 0.0
    assert last.t == pytest.approx(scene.t_end, rel=1e-12)
    assert last.acoustic_energy == pytest.approx(first.acoustic_energy, rel=END_TOL[method])
    # 0.6 of a period: |cos(omega t)| = 0.81, the velocity amplitude A / (rho0 c) x 0.59
    tol = PHASE_TOL.get(method, 2e-2)
    assert last.max_abs_p == pytest.approx(A * abs(np.cos(1.2 * np.pi)), rel=tol)
    assert last.max_speed == pytest.approx(A / (m.rho0 * m.c) * abs(np.sin(1.2 * np.pi)),
                                           rel=tol)
    if method != "exact":
        assert last.step > 0 and d.step.is_monotonic_increasing
