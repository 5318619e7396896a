"""Every method with a time step runs bounded at 0.9 x its stated stability limit, and its
check() refuses a step 10 % above that limit with a ConfigError naming '<method>.dt' and the
limit. Each limit is taken from the method's own exported function / constant and cross-checked
against the number README.md states.

Scene: a rigid box of side 20 mm (air-like, c = 376.6 m/s) with a Gaussian pressure pulse of
50 Pa at 0.4 L, width 0.15 L (6 cells / particle spacings of 0.5 mm), run for 2e-4 s (about
3.8 wall-to-wall crossings), in 1-D and 2-D. Bounds asserted (linear, lossless acoustics in a
rigid box conserves the acoustic energy; the pulse only splits, reflects and recombines):

- grid methods (fdtd, kwave, pypde, fdtd-staggered): the energy never exceeds the initial
  energy times (1 + 1e-9) -- MacCormack and RK4 only dissipate below their limits, k-Wave's
  k-space scheme and the staggered leapfrog's discrete energy are conserved to rounding -- and
  ends above ENERGY_FLOOR x the initial one (measured at 0.9 x the limit: fdtd 0.986 (1-D) /
  0.957 (2-D), pypde 0.988 / 0.996, kwave 1 - 1e-15, fdtd-staggered 1 + 2e-16 / 3e-15);
  a run going unstable grows by orders of magnitude instead.
- sph (background subtraction, see _sph_base): E + p0 sum(m / rho), with E = sum m (u + v^2/2),
  the conserved quantity with background subtraction, stays within SPH_ENERGY_TOL relative
  (the default integrator's (verlet) error at this dt: measured 1.6e-11 (1-D), 7.5e-12 (2-D);
  the leapfrog's 1.1e-10, 5.4e-11). It is dominated
  by the internal energy of the background, so in addition the kinetic energy, 0 at the
  start, must stay below KE_FACTOR x the initial acoustic energy sum V p^2 / (2 rho0 c^2)
  (linear theory: kinetic <= total acoustic energy; measured max 0.56 (1-D), 0.65 (2-D); the
  leapfrog 0.56, 0.69)
  and end above 1e-3 of it.
- the gauge pressure in every snapshot stays below P_FACTOR x the initial peak (linear theory
  in 1-D: the split halves recombine to at most the initial peak; measured 1.0 x in 1-D and
  2-D for every method).

Runtime of the whole file: about 3 s with warm numba caches (py-pde on its numpy backend, so
no stepper compilation).
"""
import math
import re
from pathlib import Path

import numpy as np
import pytest

from sphbench.errors import ConfigError
from sphbench.methods import fdtd, fdtd_staggered, kwave, pypde
from sphbench.methods.sph import solver as sph
from sph_helpers import box_scene
from sphbench.settings import resolve

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
L = 0.02
T_END = 2e-4
DX = 5e-4
ENERGY_FLOOR = 0.9
KE_FACTOR = 1.0
P_FACTOR = 1.2
SPH_ENERGY_TOL = 1e-9


def pulse_box(dim, snaps=(0.0, T_END / 2, T_END)):
    return box_scene(dim, "rigid", length=L, t_end=T_END, snapshots=snaps)


# method -> (base settings, limit(scene, settings) from the method's own exports)
def _sph_base(dim):
    # background subtraction in both dimensions, so that only the time step is under test:
    # 2-D full pressure on a square lattice is unstable at h/s = 1.3 (test_sph_stability.py)
    return {"spacing": DX, "h": 1.3 * DX, "guard_interval": 10, "background_pressure": True}


def _limit(method, scene, st):
    c = scene.medium.c
    if method == "sph":
        return sph.stability_limit(scene, st)
    if method == "fdtd":
        return fdtd.cfl_limit(scene.dim, st["dx"], c)
    if method == "kwave":
        return kwave.cfl_limit(scene.dim) * st["dx"] / c
    if method == "fdtd-staggered":
        return fdtd_staggered.cfl_limit(scene.dim, st["dx"], c)
    return pypde.stability_limit(scene.dim, st["dx"], c)


def _settings(method, dim, **kw):
    base = {"sph": _sph_base(dim), "fdtd": {"dx": DX, "guard_interval": 10},
            "kwave": {"dx": DX}, "pypde": {"dx": DX, "backend": "numpy", "guard_interval": 10},
            "fdtd-staggered": {"dx": DX, "guard_interval": 10}}
    return resolve(method, [("test", {**base[method], **kw})])


MODULES = {"sph": sph, "fdtd": fdtd, "kwave": kwave, "pypde": pypde,
           "fdtd-staggered": fdtd_staggered}
CASES = [(m, d) for m in MODULES for d in (1, 2)]


# ------------------------------------------------------------------ the limits as documented

def test_exported_limits_match_readme():
    """README: dt <= 0.4 h / (c + v_max) for SPH; c dt / dx <= 1, 0.5, 0.4156 (1-, 2-, 3-D)
    for FDTD; sqrt(2 / d) for py-pde's RK4; 2 / (pi sqrt(d)) for k-Wave."""
    text = " ".join(README.split())
    m = re.search(r"dt <= ([\d.]+) h / \(c \+ v_max\) for SPH", text)
    assert m and float(m.group(1)) == sph.CFL
    m = re.search(r"c dt / dx <= ([\d.]+), ([\d.]+), ([\d.]+) \(1-, 2-, 3-D", text)
    assert m and [float(g) for g in m.groups()] == [fdtd.CFL[d] for d in (1, 2, 3)]
    assert "c dt / dx <= sqrt(2 / d) for py-pde's RK4" in text
    assert "2 / (pi sqrt(d)) for k-Wave" in text
    assert "c dt / dx <= 1 / sqrt(d) for the staggered FDTD" in text
    for d in (1, 2, 3):
        assert pypde.cfl_number(d) == pytest.approx(math.sqrt(2.0 / d), rel=1e-15)
        assert kwave.cfl_limit(d) == pytest.approx(2.0 / (math.pi * math.sqrt(d)), rel=1e-15)
        assert fdtd_staggered.cfl_number(d) == pytest.approx(1.0 / math.sqrt(d), rel=1e-15)
    # the functions agree with the constants they are built on
    scene = pulse_box(1)
    st = _settings("sph", 1)
    assert sph.stability_limit(scene, st) == pytest.approx(
        sph.CFL * st["h"] / scene.medium.c, rel=1e-15)          # at rest: v_max = 0
    assert fdtd.cfl_limit(2, DX, scene.medium.c) == pytest.approx(
        fdtd.CFL[2] * DX / scene.medium.c, rel=1e-15)


# ------------------------------------------------------------------ (a) 0.9 x: bounded

def _snapshots_bounded(result):
    p0 = np.abs(result.snapshot_at(0.0).p).max()
    assert p0 > 0
    for snap in result.snapshots:
        assert np.all(np.isfinite(snap.p)) and np.all(np.isfinite(snap.v))
        assert np.abs(snap.p).max() <= P_FACTOR * p0, (snap.t, np.abs(snap.p).max(), p0)


@pytest.mark.parametrize("method,dim", CASES)
def test_run_at_0_9_of_the_limit_is_bounded(method, dim):
    scene = pulse_box(dim)
    st0 = _settings(method, dim)
    limit = _limit(method, scene, st0)
    st = _settings(method, dim, dt=0.9 * limit)
    result = MODULES[method].run(scene, st)
    assert result.snapshot_at(T_END).t == pytest.approx(T_END)
    assert result.cost["steps"] >= math.ceil(T_END / (0.9 * limit) - 1e-9)
    _snapshots_bounded(result)
    diag = result.diagnostics
    if method == "sph":
        e = diag["total_energy"].to_numpy()
        if st["background_pressure"]:
            e = e + scene.medium.p0 * diag["volume"].to_numpy()
        assert np.all(np.isfinite(e))
        assert np.abs(e - e[0]).max() <= SPH_ENERGY_TOL * abs(e[0])
        first = result.snapshot_at(0.0)
        vol = result.settings["spacing"] ** dim           # mass / rho0 of each particle
        fluid = first.extra["kind"] == sph.FLUID
        acoustic0 = np.sum(vol * first.p[fluid] ** 2) / (2 * scene.medium.rho0
                                                          * scene.medium.c ** 2)
        ke = diag["kinetic_energy"].to_numpy()
        assert ke[0] == 0.0 and ke.max() <= KE_FACTOR * acoustic0
        assert ke[-1] > 1e-3 * acoustic0                  # it did move
    else:
        col = "wave_energy" if method == "pypde" else "acoustic_energy"
        e = diag[col].to_numpy()
        assert np.all(np.isfinite(e))
        assert e[-1] <= e[0] * (1 + 1e-9) and e[-1] >= ENERGY_FLOOR * e[0], (e[0], e[-1])
        assert e.max() <= e[0] * (1 + 1e-9)


# ------------------------------------------------------------------ (b) 1.1 x: refused

@pytest.mark.parametrize("method,dim", CASES)
def test_check_refuses_10_percent_above_the_limit(method, dim):
    scene = pulse_box(dim)
    limit = _limit(method, scene, _settings(method, dim))
    MODULES[method].check(scene, _settings(method, dim, dt=limit))     # at the limit: fine
    with pytest.raises(ConfigError) as err:
        MODULES[method].check(scene, _settings(method, dim, dt=1.1 * limit))
    assert err.value.key == f"{method}.dt"
    assert err.value.value == pytest.approx(1.1 * limit, rel=1e-15)
    msg = str(err.value)
    if method == "kwave":        # states the limit as the Courant number 2 / (pi sqrt(d))
        assert f"{kwave.cfl_limit(dim):.4g}" in msg and "limit" in msg
    else:                        # states the limit in seconds
        assert f"{limit:.4g} s" in msg and "limit" in msg
    # run() refuses it too, before any work
    with pytest.raises(ConfigError):
        MODULES[method].run(scene, _settings(method, dim, dt=1.1 * limit))
