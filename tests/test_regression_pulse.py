"""Regression, §3.1: the reduced 2-D pulse study (47 x 47: SPH with fixed layers, full and
background-subtracted pressure, SPH with mirror walls, FDTD, exact) keeps its errors within
references/pulse-2d-reduced.toml; exact stays exact and FDTD's phase lag stays as measured."""
import pytest
from regression_bounds import check_bounds, run_table

PULSE_TIMES = ("0.053ms", "0.100ms", "0.200ms", "0.400ms")


@pytest.fixture(scope="module")
def pulse_table(tmp_path_factory):
    return run_table(tmp_path_factory, "pulse-2d-reduced")


def test_pulse_errors_within_stored_bounds(pulse_table):
    check_bounds(pulse_table, "pulse-2d-reduced")


def test_pulse_exact_is_exact_and_fdtd_converges_towards_it(pulse_table):
    ex = pulse_table[pulse_table.series == "exact"].iloc[0]
    assert all(ex[f"rel_l2@{t}"] < 1e-12 for t in PULSE_TIMES)
    assert abs(ex.wave_speed_rel_error) < 1e-4
    # MacCormack at 47 cells: its lagging phase (wave speed -3 %) makes the error grow in time
    fd = pulse_table[pulse_table.series == "fdtd@47"].iloc[0]
    errs = [fd[f"rel_l2@{t}"] for t in PULSE_TIMES]
    assert errs == sorted(errs) and errs[0] < 0.1
    assert -0.04 < fd.wave_speed_rel_error < -0.02
