"""The wave-speed estimators of the 2-D pulse (analyses/_wave_speed.py) recover a known speed
from the exact solution run at that speed, whatever its amplitude, and the claim rule gives a
verdict only when two measures agree."""
import math
from pathlib import Path

import numpy as np
import pytest

from sphbench import exact
from sphbench.analyses import _wave_speed as W
from sphbench.analyses._claims import FAILS, HOLDS, INCONCLUSIVE, verdict
from sphbench.analyses.pulse_2d import common_grid
from sphbench.scene import load_scene

SCENE = Path(__file__).resolve().parents[1] / "studies" / "scenes" / "pulse-2d-speed.toml"
C_TRUE = 380.0        # the "method": the exact solution at this speed


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


def test_unreflected_points_are_those_no_image_source_reaches(scene):
    c = scene.medium.c
    centre, width = W.pulse_geometry(scene)
    d = centre[0] - scene.lower[0]                    # centre to each wall (a square)
    # the centre is reached first by the four single reflections, from 2 d away
    t_centre = (2 * d - W.REFLECTION_MARGIN * width) / c
    assert W.unreflected(scene, centre[None, :], 0.999 * t_centre, c)[0]
    assert not W.unreflected(scene, centre[None, :], 1.001 * t_centre, c)[0]
    assert len(W.image_centres(scene)) == 8           # 4 walls, 4 corners


@pytest.mark.parametrize("amplitude", [1.0, 0.8])
def test_field_fit_recovers_a_known_speed_whatever_the_amplitude(scene, amplitude):
    c = scene.medium.c
    _, pts = common_grid(scene)
    pts = pts[::4]                                    # a quarter of the points: same answer
    times = list(scene.snapshots)
    masks = [W.unreflected(scene, pts, t, c) for t in times]
    fields = [amplitude * exact.pressure(scene, pts[m], t, c=C_TRUE) for t, m in zip(times, masks)]
    cp, amps = W.fit_field_speed(fields, lambda k, cc: exact.pressure(scene, pts[masks[k]],
                                                                      times[k], c=cc), c)
    assert cp == pytest.approx(C_TRUE, rel=1e-4)      # the issue asks 0.1 %; it gets 1e-8
    assert np.allclose(amps, amplitude, rtol=1e-4)


@pytest.mark.parametrize("direction", list(W.DIRECTIONS))
def test_front_estimator_recovers_a_known_speed_along_each_direction(scene, direction):
    c = scene.medium.c
    n = W.DIRECTIONS[direction]
    times = W.front_times(scene, scene.snapshots, c)
    assert len(times) >= 3
    rays = {t: W.ray_points(scene, n, t, c) for t in times}
    # a constant offset of the measured peak (a biased peak finder) does not move the speed
    r_num = [W.peak_radius(rays[t][1], exact.pressure(scene, rays[t][0], t, c=C_TRUE)) + 1e-3
             for t in times]

    def exact_radius(t, cc):
        return W.peak_radius(rays[t][1], exact.pressure(scene, rays[t][0], t, c=cc))
    assert W.front_speed(times, r_num, exact_radius, c) == pytest.approx(C_TRUE, rel=1e-4)
    # the peak moves at about c: the radii grow by c dt between snapshots, to a few percent
    dr = np.diff([exact_radius(t, c) for t in times]) / np.diff(times)
    assert np.allclose(dr, c, rtol=0.05)


def test_peak_radius_refines_between_samples():
    r = np.linspace(0.0, 1.0, 101)
    p = np.exp(-((r - 0.4137) / 0.05) ** 2)
    assert W.peak_radius(r, p) == pytest.approx(0.4137, abs=2e-4)
    assert math.isnan(W.peak_radius(r, np.exp(-r)))       # at the end: not separated


def test_verdict_needs_two_agreeing_measures():
    claimed, tol, agree = 0.0292, 0.005, 0.003
    assert verdict({"a": 0.030, "b": 0.031}, claimed, tol, agree)[0] == HOLDS
    assert verdict({"a": 0.006, "b": 0.007}, claimed, tol, agree)[0] == FAILS
    v, text = verdict({"a": 0.006, "b": 0.030}, claimed, tol, agree)
    assert v == INCONCLUSIVE and "a +0.60%" in text and "b +3.00%" in text
    assert verdict({"a": 0.0255, "b": 0.0235}, claimed, tol, agree)[0] == INCONCLUSIVE
    assert verdict({"a": 0.030, "b": math.nan}, claimed, tol, agree)[0] == INCONCLUSIVE
