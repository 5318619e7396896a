"""Fields a linear dispersion relation predicts (analyses/_dispersed_field.py): Fourier
propagation with FDTD's amplification matrices equals running the scheme; FDTD's measured
speed on the 2-D pulse equals what the same estimators give on its dispersion-propagated field;
the continuum propagation is the exact solution, on which the estimators give c; the SPH
lattice relation is evaluated at arbitrary wave vectors where the pulse carries its energy."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sphbench import exact
from sphbench.analyses import _dispersed_field as D
from sphbench.analyses import _wave_speed as W
from sphbench.analyses.pulse_2d import common_grid
from sphbench.analyses.pulse_2d_speed import speed_estimates
from sphbench.methods import fdtd
from sphbench.methods.sph.theory import dispersion
from sphbench.sampling import sample_pressure
from sphbench.scene import load_scene

SCENE = Path(__file__).resolve().parents[1] / "studies" / "scenes" / "pulse-2d-speed.toml"
PAPER_SPH = dict(kernel="cubic_spline", spacing=1.875e-3, h=2.5e-3)
SPEED_TOLERANCE = 5e-4          # 0.05 percentage points of c


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


@pytest.fixture(scope="module")
def sparse_scene(scene):
    """The scene at 0.04 ms and the four front times 0.08 - 0.14 ms (the estimators' cost
    halved; the late snapshots add only field-fit points far from the centre)."""
    snaps = (scene.snapshots[1],) + tuple(scene.snapshots[3:7])
    assert len(W.front_times(scene, snaps, scene.medium.c)) == 4
    return dataclasses.replace(scene, snapshots=snaps)


@pytest.mark.parametrize("steps", [21, 30])
def test_fourier_propagation_equals_the_fdtd_scheme(steps):
    n, c, rho0 = 32, 1.0, 1.3
    dx, dt = 1.0 / n, 0.4 / n
    ax = np.arange(n) * dx
    X, Y = np.meshgrid(ax, ax, indexing="ij")
    g = np.exp(-((X - 0.45) ** 2 + (Y - 0.55) ** 2) / 0.08 ** 2)
    v = np.stack([0.2 * g, -0.1 * g], axis=-1)
    p = 0.3 * np.exp(-((X - 0.6) ** 2 + (Y - 0.4) ** 2) / 0.1 ** 2)
    walls = dict.fromkeys(("x_lower", "x_upper", "y_lower", "y_upper"), "periodic")
    sol = fdtd.solve((0.0, 0.0), (1.0, 1.0), dx, dt * (1 + 1e-9), c, rho0, walls,
                     v_init=v.reshape(-1, 2), p_init=p.ravel(), times=[steps * dt])
    assert sol.steps == steps
    _, p_run, v_run = sol.outputs[-1]
    # in two legs, the second from an odd step (a backward predictor first)
    p1, v1 = D.fdtd_periodic(p, v, rho0, c, c * dt / dx, 7)
    p2, v2 = D.fdtd_periodic(p1, v1, rho0, c, c * dt / dx, steps - 7, first=7)
    for p_fft, v_fft in (D.fdtd_periodic(p, v, rho0, c, c * dt / dx, steps), (p2, v2)):
        assert np.abs(p_fft.ravel() - p_run).max() < 1e-12 * np.abs(p_run).max()
        assert np.abs(v_fft.reshape(-1, 2) - v_run).max() < 1e-12 * np.abs(v_run).max()


def test_fdtd_speed_matches_its_own_dispersion_on_this_grid(sparse_scene):
    scene = sparse_scene
    settings = {"dx": 1.875e-3, "guard_interval": 100}
    run = fdtd.run(scene, settings)
    predicted = D.fdtd_field(scene, settings)
    c = scene.medium.c
    nodes = run.snapshots[0].x
    for a, b in zip(run.snapshots, predicted.snapshots):
        err = np.abs(a.p - b.p) / np.abs(a.p).max()
        if a.t <= 1.0e-4:             # nothing has reached the walls yet
            assert err.max() < 1e-5, a.t
        # where no image has arrived: the walls' far tails (the mask's margin, exp(-6.25) of
        # the pulse, and the scheme's dispersive trail behind it)
        assert err[W.unreflected(scene, nodes, a.t, c)].max() < 1e-2, a.t
    measured = speed_estimates(scene, run, directional_only=True)
    from_relation = speed_estimates(scene, predicted, directional_only=True)
    assert set(measured) == {f"{e}_speed_rel_{d}" for e in ("field", "front")
                             for d in W.DIRECTIONS}
    for key, value in measured.items():
        assert abs(value - from_relation[key]) < SPEED_TOLERANCE, key
    # and the dispersion it measures is the scheme's, not nothing: about -1 % here
    assert all(-0.02 < v < -0.005 for v in measured.values())


def test_continuum_propagation_is_the_exact_solution(sparse_scene):
    scene = sparse_scene
    c = scene.medium.c
    field = D.continuum_field(scene, 1.875e-3)
    _, pts = common_grid(scene)
    for snap in field.snapshots:
        ex = exact.pressure(scene, pts, snap.t)
        got = sample_pressure(field, snap, pts, scene)
        err = np.abs(got - ex) / np.abs(ex).max()
        if snap.t <= 1.0e-4:          # the walls' images still below 1e-6 everywhere
            assert err.max() < 1e-6, snap.t
        # where no image has arrived: the reflected tail beyond the mask's margin only
        assert err[W.unreflected(scene, pts, snap.t, c)].max() < 5e-3, snap.t
    for key, value in speed_estimates(scene, field, directional_only=True).items():
        assert abs(value) < 1e-4, key


def test_sph_lattice_relation_on_grid_wave_vectors(scene):
    s = PAPER_SPH["spacing"]
    k = D._wave_vectors((64, 64), s)
    for form, bg in (("full", False), ("background-subtracted", True)):
        settings = dict(PAPER_SPH, background_pressure=bg)
        w2 = D.sph_lattice_omega2(k, settings, scene)
        # any direction: the lattice relation along each mode's own direction
        for idx in [(3, 0), (5, 5), (7, 2), (60, 9)]:
            kk = k[idx]
            speed = dispersion.phase_speed_nd("cubic_spline", 4 / 3, np.linalg.norm(kk) * s, 2,
                                              kk, form, scene.medium)
            assert math.isclose(math.sqrt(w2[idx]), speed * np.linalg.norm(kk), rel_tol=1e-10)
    # the pulse carries nothing where the full relation is unstable or the zone ends
    width = W.pulse_geometry(scene)[1]
    kmag = np.linalg.norm(k, axis=-1)
    spectrum = (kmag * np.exp(-kmag ** 2 * width ** 2 / 4)) ** 2
    outer = kmag * s > math.pi / 2
    full = D.sph_lattice_omega2(k, dict(PAPER_SPH, background_pressure=False), scene)
    assert spectrum[outer].sum() < 1e-20 * spectrum.sum()
    assert np.all(full[~outer & (kmag > 0)] > 0)
