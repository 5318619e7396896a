"""Negative gauge pressure at small h/s: the tensile-instability regime (issue 5), with and
without background-pressure subtraction. Stated findings, measured and pinned with margin.

Subtraction puts the gauge pressure p - p0 into the momentum equation; where it is negative
every pair attracts (the force becomes -2 |P| grad C, up the kernel-sum gradient), and the
particles clump. Without subtraction the momentum pressure is p > 0 and there is no tension.

* Uniform tension (studies/scenes/tensile-2d.toml: periodic box at rest at p' = -5 kPa,
  20 x 20, Wendland C2, h/s = 1.0, 0.4 ms; exact: rest). Full pressure: rest to round-off
  (largest speed 1.5e-11 m/s, smallest pair 1.00 s, pressure error 8e-13). Subtraction: the
  round-off grows (kernel-sum RMS 6e-16 at t = 0, 0.011 at 0.4 ms) into clumps, smallest pair
  0.36 s, speeds 40 m/s, pressure error 1.34 |p'|. The cubic spline at h/s = 1.0 clumps the
  same way with subtraction (0.32 s) and is not clean without (0.81 s: the square lattice
  under positive pressure, tests/test_sph_stability.py), hence Wendland here.
* Suction (studies/scenes/suction-2d.toml: piston withdrawn at 10 m/s, plateau -3.77 kPa,
  cubic spline, 0.12 ms; error = RMS of p - p_exact over the particles / rho0 c |v0|):
                     h/s = 1.0              h/s = 1.3
    full pressure    0.062, pair 1.00 s     0.132, pair 1.00 s
    subtraction      0.928, pair 0.77 s     0.872, pair 0.49 s
    (push, v0 = +10, subtraction: 0.155, pair 0.96 s; 0.161, 0.96 s)
  The plateau behind the front is destroyed by clumping with subtraction (at h/s = 2.0 too:
  error 0.49, pair 0.30 s), while the same wave in compression stays bounded.
"""
import dataclasses
from pathlib import Path

import pytest

from sphbench.analyses import _hardcases as hardcases
from sphbench.methods.sph import solver
from sphbench.scene import load_scene
from sph_helpers import sph_settings

SCENES = Path(__file__).resolve().parents[1] / "studies" / "scenes"


def _run(scene, **kw):
    r = solver.run(scene, sph_settings(spacing=1e-3, dt=None, **kw))
    return hardcases.tensile_metrics(scene, r)


def test_uniform_tension_clumps_with_subtraction_and_rests_without():
    scene = load_scene(SCENES / "tensile-2d.toml")
    full = _run(scene, h=1e-3, kernel="wendland_c2", background_pressure=False)
    sub = _run(scene, h=1e-3, kernel="wendland_c2", background_pressure=True)
    assert full["max_speed"] < 1e-8
    assert full["min_pair_min"] > 1 - 1e-9
    assert full["error_final"] < 1e-9
    # subtraction: from a perfect lattice (round-off only) to clumps
    assert sub["kernel_sum_rms_first"] < 1e-14
    assert sub["kernel_sum_rms_final"] > 1e-3
    assert sub["min_pair_final"] < 0.6
    assert sub["max_speed"] > 10.0
    assert sub["error_final"] > 0.5


@pytest.mark.parametrize("hs,full_err,sub_pair", [(1.0, 0.1, 0.85), (1.3, 0.2, 0.65)])
def test_suction_plateau_is_lost_to_clumping_with_subtraction(hs, full_err, sub_pair):
    scene = load_scene(SCENES / "suction-2d.toml")
    lin, iso = hardcases.suction_plateau(scene)
    assert lin == pytest.approx(-3766.27, abs=0.01) and iso == pytest.approx(-3706.80, abs=0.01)
    full = _run(scene, h=hs * 1e-3, background_pressure=False)
    sub = _run(scene, h=hs * 1e-3, background_pressure=True)
    assert full["error_final"] < full_err
    assert full["min_pair_min"] > 0.99
    assert sub["error_final"] > 0.6
    assert sub["min_pair_final"] < sub_pair
    # the same wave in compression, with subtraction: bounded
    push = dataclasses.replace(scene, pistons=(dataclasses.replace(scene.pistons[0], v0=10.0),))
    pm = _run(push, h=hs * 1e-3, background_pressure=True)
    assert pm["error_final"] < 0.25
    assert pm["min_pair_min"] > 0.9


def _tension_cases(**remedy):
    """The uniform tension, the suction front and the same front pushed (in compression only)
    with a remedy against tension, under the leapfrog of the stability rows they mirror:
    their metrics (uniform, suction, pushed)."""
    kw = dict(background_pressure=True, integrator="leapfrog", **remedy)
    uni = _run(load_scene(SCENES / "tensile-2d.toml"), h=1e-3, kernel="wendland_c2", **kw)
    scene = load_scene(SCENES / "suction-2d.toml")
    push = dataclasses.replace(scene, pistons=(dataclasses.replace(scene.pistons[0], v0=10.0),))
    return uni, _run(scene, h=1e-3, **kw), _run(push, h=1e-3, **kw)


def test_artificial_stress_keeps_the_tension_cases_apart():
    """Monaghan's artificial stress (eps = 0.3, n = 4) with subtraction: the uniform tension
    stays at rest (measured: smallest pair 1.00 s, pressure error 6e-9), the suction front's
    particles stay apart (smallest pair 0.99 s, against 0.77 s without; error 0.257 against
    0.928: the plateau's particle noise is left, docs/sph-equations.md), and the same wave in
    compression, never in tension, is unchanged to the last bit."""
    uni, suc, with_st = _tension_cases(artificial_stress=0.3, artificial_stress_n=4.0)
    assert uni["min_pair_min"] > 1 - 1e-6
    assert uni["error_final"] < 1e-6
    assert suc["min_pair_min"] >= 0.8
    assert suc["min_pair_min"] > 0.97
    assert suc["error_final"] < 0.3
    scene = load_scene(SCENES / "suction-2d.toml")
    push = dataclasses.replace(scene, pistons=(dataclasses.replace(scene.pistons[0], v0=10.0),))
    without = _run(push, h=1e-3, background_pressure=True, integrator="leapfrog")
    assert with_st["error_final"] == without["error_final"]
    assert with_st["min_pair_min"] == without["min_pair_min"]


def test_shifting_gradients_match_numpy():
    """The gradients of particle shifting (kernel sum C and a field f, through the run's
    pair list with its periodic images) against the dense numpy form over the tiled box."""
    import numpy as np
    from sphbench.methods.sph import shifting
    scene = load_scene(SCENES / "tensile-2d.toml")
    st = sph_settings(spacing=2e-3, h=2e-3, dt=None, background_pressure=True,
                      shift_coefficient=0.3)
    sysm = solver.ParticleSystem(scene, st)
    rng = np.random.default_rng(3)
    P = sysm.parts
    x = np.mod(P.x + rng.uniform(-0.2, 0.2, P.x.shape) * 2e-3, 0.02)
    f = 1.0 + 0.1 * rng.random(P.n)
    vol = 4e-6 * (1.0 + 0.05 * rng.random(P.n))
    sysm.evaluate(x, P.v, P.rho, P.u, 0.0)          # the pair list at x
    grad_c, grad_f = shifting.gradients(sysm, x, vol, (f,), 0.0)
    shifts = [np.array([a, b]) * 0.02 for a in (0, -1, 1) for b in (0, -1, 1)]
    tiled = np.concatenate([x + d for d in shifts])
    ref_c, ref_f = shifting.gradients_numpy(tiled, np.tile(vol, 9), np.tile(f, 9),
                                            "cubic_spline", 2e-3)
    for got, ref in ((grad_c, ref_c[:P.n]), (grad_f, ref_f[:P.n])):
        assert np.max(np.abs(got - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_shifting_keeps_the_tension_cases_apart():
    """Particle shifting during the run (A = 0.3 a step, V = m / rho) with subtraction: the
    uniform tension stays at rest (measured: smallest pair 1.00 s, error 1.5e-13), the suction
    front's particles stay apart (1.00 s) and its error is within the study's 0.2 (0.179,
    against 0.928 without shifting and 0.257 with the artificial stress); the pushed wave
    gets a little better (0.138 against 0.155)."""
    uni, suc, push = _tension_cases(shift_coefficient=0.3)
    assert uni["min_pair_min"] > 1 - 1e-6
    assert uni["error_final"] < 1e-6
    assert suc["min_pair_min"] >= 0.8
    assert suc["min_pair_min"] > 0.99
    assert suc["error_final"] < 0.2
    assert push["error_final"] < 0.15
