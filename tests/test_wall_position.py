"""The wall-offset fit (analyses/_wall_position.py) recovers a known wall offset and speed
from the exact solution in a widened box, reports a finite conditioning, and, with the speed
held at the truth, finds the offset alone."""
import math
from pathlib import Path

import numpy as np
import pytest

from sphbench import exact
from sphbench.analyses import _wall_position as P
from sphbench.analyses.pulse_2d import common_grid
from sphbench.analyses.pulse_2d_wall import common_spacing, split_snapshots
from sphbench.scene import load_scene

SCENE = Path(__file__).resolve().parents[1] / "studies" / "scenes" / "pulse-2d-wall.toml"
C_TRUE = 380.0          # the "method": the exact solution at this speed ...
OFFSET = 0.4            # ... in a box whose walls lie 0.4 spacings outside the assumed ones
AMPLITUDE = 0.9


@pytest.fixture(scope="module")
def setup():
    scene = load_scene(SCENE)
    s = common_spacing(scene)
    _, pts = common_grid(scene)
    pts = pts[::4]                                  # a quarter of the points: same answer
    _, after = split_snapshots(scene)
    times = [scene.snapshots[k] for k in after]
    truth = P.widened(scene, OFFSET * s)
    fields = [AMPLITUDE * exact.pressure(truth, pts, t, c=C_TRUE) for t in times]

    def model(k, cp, delta):
        return exact.pressure(P.widened(scene, delta), pts, times[k], c=cp)
    return scene, s, fields, model


def test_the_late_snapshots_follow_the_reflection():
    scene = load_scene(SCENE)
    before, after = split_snapshots(scene)
    assert len(before) == 10 and len(after) >= 4
    assert scene.snapshots[after[0]] * scene.medium.c > 0.088     # past the nearest wall


def test_widened_box_moves_every_wall_and_keeps_the_pulse():
    scene = load_scene(SCENE)
    w = P.widened(scene, 1e-3)
    assert np.allclose(np.subtract(scene.lower, w.lower), 1e-3)
    assert np.allclose(np.subtract(w.upper, scene.upper), 1e-3)
    assert w.initial == scene.initial
    # before any reflection the wall plays no part: the same field at the centre region
    x = np.array([[0.09375, 0.09375], [0.11, 0.1]])
    assert np.allclose(exact.pressure(w, x, 1e-4), exact.pressure(scene, x, 1e-4), atol=1e-12)


def test_joint_fit_recovers_a_known_wall_offset_and_speed(setup):
    scene, s, fields, model = setup
    fit = P.fit_offset_and_speed(fields, model, scene.medium.c, s, (scene.medium.c, 0.0))
    assert fit.speed == pytest.approx(C_TRUE, rel=1e-6)
    assert fit.delta_spacings == pytest.approx(OFFSET, abs=1e-4)
    assert np.allclose(fit.amplitudes, AMPLITUDE, rtol=1e-6)
    assert fit.rel_residual < 1e-8
    # the conditioning: finite, and the two strongly but not fully correlated; the trade-off
    # close to the image-source estimate 2 s / (c t) at the late snapshots (2.3-3 % per s)
    assert math.isfinite(fit.condition) and 1.0 < fit.condition < 1e3
    assert 0.5 < fit.correlation < 0.99
    assert 0.015 < fit.trade_off < 0.035


def test_offset_alone_with_the_speed_held(setup):
    scene, s, fields, model = setup
    fit = P.fit_offset(fields, model, scene.medium.c, s, C_TRUE)
    assert fit.delta_spacings == pytest.approx(OFFSET, abs=1e-3)
    # held at a wrong speed the offset absorbs it: the fit is not blind to the speed
    wrong = P.fit_offset(fields, model, scene.medium.c, s, 1.01 * C_TRUE)
    assert wrong.delta_spacings > OFFSET + 0.2
