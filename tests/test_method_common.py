"""The plumbing the methods share (sphbench/methods/common.py), against exact numbers: the step
plan lands on every recorded time with equal steps per interval (or one common step), the cell
check names its key and value, the guard stop keeps what was written."""
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from sphbench.errors import ConfigError, UnstableRunError
from sphbench.methods.common import (OffGridTimes, Stop, UnstableSolveError, line_samples,
                                     plan_steps, progress_bar, raise_unstable, sound_speed,
                                     whole_cells)
from sphbench.result import Result, RunWriter, Snapshot
from sphbench.scene import load_scene

SCENES = Path(__file__).resolve().parents[1] / "studies" / "scenes"


# ------------------------------------------------------------------ step plan, per interval

def test_each_interval_gets_the_fewest_equal_steps_that_land_on_its_end():
    plan = plan_steps([0.77, 0.0, 0.25, 0.5, 0.25], 0.1)      # unsorted, a duplicate
    assert [s.t for s in plan] == [0.0, 0.25, 0.5, 0.77]
    assert [s.steps for s in plan] == [0, 3, 3, 3]             # 2.5 -> 3, 2.5 -> 3, 2.7 -> 3
    assert [s.step for s in plan] == [0, 3, 6, 9]
    assert [s.rem for s in plan] == [0.0] * 4
    assert plan[0].dt == 0.0
    t0 = 0.0
    for s in plan[1:]:
        assert s.dt == (s.t - t0) / s.steps and s.dt <= 0.1
        assert (s.steps - 1) * 0.1 < s.t - t0                   # one step fewer falls short
        assert abs(t0 + s.steps * s.dt - s.t) <= 1e-15          # lands on the time
        t0 = s.t


def test_a_ratio_a_rounding_error_above_an_integer_adds_no_step():
    assert 2.1 / 0.7 == 3.0000000000000004                     # the floating-point ratio
    assert plan_steps([2.1], 0.7) == [Stop(2.1, 3, 2.1 / 3, 3, 0.0)]
    # the same with SPH's absolute tolerance (in steps) instead of the relative one
    assert plan_steps([2.1], 0.7, rel_tol=0.0, abs_tol=1e-9) == [Stop(2.1, 3, 2.1 / 3, 3, 0.0)]
    # but a real excess adds one
    assert plan_steps([2.1], 0.7 * (1 - 1e-6))[0].steps == 4


def test_the_two_per_interval_tolerances_are_the_formulas_they_replace():
    rng = np.random.default_rng(1)
    times = np.cumsum(rng.uniform(1e-5, 3e-4, 40))
    dt = 1.3e-6
    fdtd = plan_steps(times, dt)
    sph = plan_steps(times, dt, rel_tol=0.0, abs_tol=1e-9)
    t0 = 0.0
    for t, f, s in zip(times, fdtd, sph):
        assert f.steps == math.ceil((t - t0) / dt * (1 - 1e-12))
        assert s.steps == max(1, math.ceil((t - t0) / dt - 1e-9))
        assert f.dt == (t - t0) / f.steps and s.dt == (t - t0) / s.steps
        t0 = t


# ------------------------------------------------------------------ step plan, one step

def test_exact_common_step_puts_every_time_on_a_whole_step():
    plan = plan_steps([1e-4, 2e-4, 3e-4], 7e-6, common="exact")
    # at least ceil(3e-4 / 7e-6) = 43 steps, a multiple of 3 (thirds of the end): 45
    assert [s.step for s in plan] == [15, 30, 45] and [s.steps for s in plan] == [15, 15, 15]
    assert all(s.dt == 3e-4 / 45 for s in plan) and all(s.rem == 0.0 for s in plan)
    # the end of the run may be given apart from the times
    plan = plan_steps([0.0, 0.5, 1.0], 0.3, common="exact", end=1.0)
    assert [s.step for s in plan] == [0, 2, 4] and plan[0].dt == 0.25


def test_exact_common_step_refuses_times_that_are_no_simple_fraction():
    with pytest.raises(OffGridTimes):
        plan_steps([1.0 / math.pi, 1.0], 0.01, common="exact")
    with pytest.raises(OffGridTimes):                    # 7919 steps > 10 x 10 + 1000
        plan_steps([1.0 / 7919, 1.0], 0.1, common="exact")
    assert plan_steps([1.0 / 101, 1.0], 0.1, common="exact")[-1].step == 101


def test_most_common_step_takes_the_others_by_a_remainder():
    times = [0.0, 1.234567e-5, 3.3e-5, 1e-4]
    plan = plan_steps(times, 1e-6, common="most")
    # 100 steps put 0, 3.3e-5 and 1e-4 on the grid; none of 100..215 puts all four there
    h = 1e-4 / 100
    assert [s.step for s in plan] == [0, 12, 33, 100] and all(s.dt == h for s in plan)
    assert [s.rem for s in plan] == [0.0, 1.234567e-5 - 12 * h, 0.0, 0.0]
    assert plan[1].rem == pytest.approx(3.4567e-7, rel=1e-9)
    # a time on a finer grid within about twice the steps moves the whole run onto it
    plan = plan_steps([0.5 + 1 / 150, 1.0], 0.01, common="most")
    assert [s.step for s in plan] == [76, 150] and [s.rem for s in plan] == [0.0, 0.0]


def test_unknown_common_step_is_refused():
    with pytest.raises(ValueError, match="common step"):
        plan_steps([1.0], 0.1, common="fixed")


# ------------------------------------------------------------------ cells

def test_whole_cells_counts_and_refuses_naming_key_and_value():
    assert whole_cells((0.1, 0.05), 0.01, "fdtd.dx", "s.toml") == [10, 5]
    assert whole_cells((0.1,), 0.1 / 3, "kwave.dx", "s.toml") == [3]      # ratio 3 + 4e-16
    with pytest.raises(ConfigError) as err:
        whole_cells((0.1, 0.05), 0.03, "fdtd.dx", "s.toml")
    e = err.value
    assert (e.source, e.key, e.value) == ("s.toml", "fdtd.dx", 0.03)
    assert "along x (0.1 m)" in str(e) and "whole number of cells" in str(e)
    assert "= 3.33333333" in str(e)
    with pytest.raises(ConfigError) as err:                    # y: one cell, fewer than 2
        whole_cells((0.1, 0.05), 0.05, "pypde.dx", "s.toml")
    assert err.value.key == "pypde.dx" and err.value.value == 0.05
    assert "along y / 2 (0.025 m)" in str(err.value) and "2 or more cells" in str(err.value)
    # SPH's form: a looser tolerance, one particle is enough, its own unit in the message
    assert whole_cells((0.1,), 0.1 * (1 + 1e-7), "sph.spacing", "s", min_cells=1,
                       rel_tol=1e-6, unit="particles") == [1]
    with pytest.raises(ConfigError, match="whole number of particles"):
        whole_cells((0.1,), 0.07, "sph.spacing", "s", min_cells=1, rel_tol=1e-6,
                    unit="particles")
    with pytest.raises(ConfigError, match="whole number of particles"):  # 0.4 rounds to 0
        whole_cells((0.1,), 0.25, "sph.spacing", "s", min_cells=1, rel_tol=1e-6,
                    unit="particles")


# ------------------------------------------------------------------ wave speed

def test_sound_speed_override_medium_and_fastest_of_several():
    one = load_scene(SCENES / "standing-mode-1d.toml")
    assert sound_speed(one, {"c": 300.0}) == 300.0
    assert sound_speed(one, {"c": None}) == float(one.medium.c)
    assert sound_speed(one, {}) == float(one.medium.c)
    two = load_scene(SCENES / "two-media-z2.toml")
    speeds = [m.c for m in two.all_media]
    assert len(speeds) == 2 and speeds[0] != speeds[1]
    assert sound_speed(two, {}) == max(speeds)


# ------------------------------------------------------------------ observation

def test_line_samples_names_points_and_values_per_line():
    lines = [SimpleNamespace(points=lambda: np.array([[0.0], [0.5], [1.0]])),
             SimpleNamespace(points=lambda: np.array([[0.25]]))]
    extra = line_samples(lines, lambda pts: 2.0 * pts[:, 0] + 1.0)
    assert list(extra) == ["line0_x", "line0_p", "line1_x", "line1_p"]
    assert extra["line0_p"].tolist() == [1.0, 2.0, 3.0] and extra["line1_p"].tolist() == [1.5]
    assert extra["line1_x"].tolist() == [[0.25]]
    assert line_samples([], lambda pts: pts) == {}


def test_progress_bar_off_does_nothing_and_on_counts_steps():
    bar = progress_bar(False, 10, "x")
    bar.update(3)
    bar.close()
    assert not hasattr(bar, "n")
    pytest.importorskip("tqdm")
    bar = progress_bar(True, 10, "x", leave=False)
    bar.update(3)
    bar.update(4)
    assert (bar.total, bar.n) == (10, 7)
    bar.close()


# ------------------------------------------------------------------ guard stop

def _started_run(tmp_path):
    writer = RunWriter(tmp_path)
    result = Result(method="m", scene="s", settings={"dx": 0.1}, meta={"dt": 0.5})
    snap = Snapshot(0.25, np.array([[0.0], [1.0]]), np.array([1.0, 2.0]), np.zeros((2, 1)))
    result.snapshots.append(snap)
    writer.snapshot(snap)
    return result, writer


def test_guard_stop_writes_the_partial_result_then_raises(tmp_path):
    result, writer = _started_run(tmp_path)
    probes = pd.DataFrame({"t": [0.0, 0.5, 1.0], "p_probe0": [0.0, 1.5, -2.25]})
    diag = pd.DataFrame({"t": [0.0, 1.0], "energy": [1.0, 7e9]})
    with pytest.raises(UnstableRunError) as err:
        raise_unstable(result, writer, "run unstable at step 2", probes=probes,
                       diagnostics=diag, cost={"steps": 2})
    assert type(err.value) is UnstableRunError and str(err.value) == "run unstable at step 2"
    assert result.probes is probes and result.diagnostics is diag and result.cost == {"steps": 2}
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "unstable" and meta["message"] == "run unstable at step 2"
    assert meta["cost"] == {"steps": 2} and meta["dt"] == 0.5
    assert meta["snapshots"] == [{"t": 0.25, "file": "snapshot_000.npz"}]
    back = pd.read_csv(tmp_path / "probes.csv")
    assert back["p_probe0"].tolist() == [0.0, 1.5, -2.25]
    assert pd.read_csv(tmp_path / "diagnostics.csv")["energy"].tolist() == [1.0, 7e9]
    with np.load(tmp_path / "snapshot_000.npz") as z:
        assert float(z["t"]) == 0.25 and z["p"].tolist() == [1.0, 2.0]


def test_guard_stop_keeps_what_the_result_holds_and_reraises_the_solver_error(tmp_path):
    result, writer = _started_run(tmp_path)
    result.probes = pd.DataFrame({"t": [0.0, 0.5], "p_probe0": [3.0, 4.0]})
    result.cost = {"steps": 1}
    partial = object()
    err_in = UnstableSolveError("solver stopped", partial)
    with pytest.raises(UnstableSolveError) as err:
        raise_unstable(result, writer, "solver stopped", error=err_in)
    assert err.value is err_in and err.value.partial is partial
    assert isinstance(err.value, UnstableRunError)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "unstable" and meta["cost"] == {"steps": 1}
    assert pd.read_csv(tmp_path / "probes.csv")["p_probe0"].tolist() == [3.0, 4.0]
    assert not (tmp_path / "diagnostics.csv").exists()        # none was recorded


def test_guard_stop_without_a_directory_raises_all_the_same():
    result = Result(method="m", scene="s", settings={})
    with pytest.raises(UnstableRunError, match="boom"):
        raise_unstable(result, RunWriter(None), "boom", cost={"steps": 0})
    assert result.cost == {"steps": 0}
