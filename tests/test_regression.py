"""Regression: the reduced studies keep their errors within stored bounds.

The bounds live in references/<study>.toml: for every case the measured
values at the time they were stored, and the allowed deviation (absolute, in the metric's own
units: a relative error of 0.003 is 0.3 percentage points). A change in the physics, the kernels,
the walls or the integrator moves these numbers and fails the test. To store new values on
purpose (after a change that is meant to alter results):

    SPHBENCH_UPDATE_REFERENCES=1 python -m pytest tests/test_regression.py

Studies: smoothing-length-reduced (§3.2, 1-D piston, 17 cases), pulse-2d-reduced (§3.1,
2-D pulse at 47 x 47: SPH with fixed layers, full and background-subtracted pressure, SPH with
mirror walls, FDTD, exact) and boundary-noise-reduced (§3.3, the tube at 10 mm: every wall
treatment, FDTD, exact).

Independent of the stored numbers, the full-pressure Eq. 18 errors must follow the linear
dispersion relation of the lattice (sphbench.dispersion) where it is large.
"""
import math
import os
import tomllib
from pathlib import Path

import pytest

from sphbench.study.run import run_study

ROOT = Path(__file__).resolve().parents[1]
PULSE_TIMES = ("0.053ms", "0.100ms", "0.200ms", "0.400ms")
NOISE_TIMES = ("1.00ms", "2.00ms", "3.00ms", "4.00ms")
STUDIES = {
    "smoothing-length-reduced": {"wave_speed_rel_error": 0.003, "p_high_rel_error": 0.003,
                                 "front_speed_rel_error": 0.003, "l2_rel_error": 0.005,
                                 "linf_rel_error": 0.02},
    "pulse-2d-reduced": {"wave_speed_rel_error": 0.002,
                         **{f"rel_l2@{t}": 0.01 for t in PULSE_TIMES},
                         **{f"rel_linf@{t}": 0.02 for t in PULSE_TIMES}},
    # errors relative to the plateau rho0 c v0: 0.01 is one percent of it
    "boundary-noise-reduced": {"plateau_error_before": 0.005, "plateau_error_after": 0.01,
                               **{f"plateau_rms@{t}": 0.01 for t in NOISE_TIMES},
                               "cross_p_rms@4.00ms": 0.01, "plateau_rms_growth_per_ms": 0.005},
}


def _run(tmp_path_factory, name):
    tmp = tmp_path_factory.mktemp(name)
    t = run_study(ROOT / "studies" / f"{name}.toml", reports_dir=tmp / "reports",
                  cache_dir=tmp / "cache", progress=False)
    assert (t.status == "ok").all(), t[t.status != "ok"][["series", "message"]]
    return t


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return _run(tmp_path_factory, "smoothing-length-reduced")


@pytest.fixture(scope="module")
def pulse_table(tmp_path_factory):
    return _run(tmp_path_factory, "pulse-2d-reduced")


def _case_id(row):
    h = row.get("h")
    return row["series"] if h is None or (isinstance(h, float) and math.isnan(h)) \
        else f"{row['series']} h={h:.4g}"


def _write_bounds(table, name):
    lines = [f"# Regression bounds for studies/{name}.toml, written by",
             "# SPHBENCH_UPDATE_REFERENCES=1 python -m pytest tests/test_regression.py",
             "# value = measured when stored; tol = allowed absolute deviation.", ""]
    for _, row in table.iterrows():
        lines.append("[[case]]")
        lines.append(f'id = "{_case_id(row)}"')
        for m, tol in STUDIES[name].items():
            lines.append(f"\"{m}\" = {{ value = {row[m]:.6e}, tol = {tol} }}")
        lines.append("")
    (ROOT / "references" / f"{name}.toml").write_text("\n".join(lines))


def _check_bounds(table, name):
    if os.environ.get("SPHBENCH_UPDATE_REFERENCES"):
        _write_bounds(table, name)
    bounds = ROOT / "references" / f"{name}.toml"
    stored = {c["id"]: c for c in tomllib.loads(bounds.read_text())["case"]}
    seen = set()
    for _, row in table.iterrows():
        cid = _case_id(row)
        seen.add(cid)
        assert cid in stored, f"case {cid} has no stored bounds"
        for m in STUDIES[name]:
            ref = stored[cid][m]
            if math.isnan(ref["value"]) or math.isnan(row[m]):
                # a metric that has no value (e.g. no meaningful wave-speed fit) must stay so
                assert math.isnan(ref["value"]) and math.isnan(row[m]), f"{cid}: {m}"
                continue
            assert abs(row[m] - ref["value"]) <= ref["tol"], (
                f"{cid}: {m} = {row[m]:.5g}, stored {ref['value']:.5g} +- {ref['tol']}")
    assert seen == set(stored)


@pytest.fixture(scope="module")
def noise_table(tmp_path_factory):
    return _run(tmp_path_factory, "boundary-noise-reduced")


def test_boundary_noise_within_stored_bounds(noise_table):
    _check_bounds(noise_table, "boundary-noise-reduced")


def test_boundary_noise_ranks_the_treatments(noise_table):
    """Independent of the stored numbers: mirror walls (with images in edges and corners) and
    Adami walls keep the plateau within 1 % before and after the reflection; leaving the
    corners empty loses the plateau; Monaghan's repulsive force puts it several percent low;
    the exact solution has no noise."""
    row = {r.series: r for _, r in noise_table.iterrows()}
    for good in ("sph-mirror", "sph-adami", "sph-mirror-fixed-corners"):
        assert abs(row[good].plateau_error_before) < 0.01
        assert abs(row[good].plateau_error_after) < 0.01
    assert row["sph-mirror-no-corners"].plateau_error_after < -0.5
    assert row["sph-repulsive"].plateau_error_before < -0.03
    ex = row["exact"]
    assert ex.plateau_error_after == 0 and ex["plateau_rms@4.00ms"] == 0


def test_smoothing_length_errors_within_stored_bounds(table):
    _check_bounds(table, "smoothing-length-reduced")


def test_pulse_errors_within_stored_bounds(pulse_table):
    _check_bounds(pulse_table, "pulse-2d-reduced")


def test_pulse_exact_is_exact_and_fdtd_converges_towards_it(pulse_table):
    ex = pulse_table[pulse_table.series == "exact"].iloc[0]
    assert all(ex[f"rel_l2@{t}"] < 1e-12 for t in PULSE_TIMES)
    assert abs(ex.wave_speed_rel_error) < 1e-4
    # MacCormack at 47 cells: its lagging phase (wave speed -3 %) makes the error grow in time
    fd = pulse_table[pulse_table.series == "fdtd@47"].iloc[0]
    errs = [fd[f"rel_l2@{t}"] for t in PULSE_TIMES]
    assert errs == sorted(errs) and errs[0] < 0.1
    assert -0.04 < fd.wave_speed_rel_error < -0.02


def test_full_pressure_follows_lattice_dispersion(table):
    rows = table[table.series == "sph-full-pressure"]
    for _, row in rows.iterrows():
        pred = row.predicted_wave_speed_rel_error
        # where the lattice predicts a large error, the run shows it (within 0.5 points)
        if abs(pred) > 0.02:
            assert abs(row.wave_speed_rel_error - pred) < 0.005
    h1 = rows[rows.h_over_s == 1.0].iloc[0]
    assert abs(h1.wave_speed_rel_error) < 0.002 and h1.l2_rel_error < 0.08


def test_exact_and_fdtd_plateau(table):
    ex = table[table.series == "exact"].iloc[0]
    assert abs(ex.p_high_rel_error) < 1e-12 and ex.l2_rel_error == 0
    fd = table[table.series == "fdtd"].iloc[0]
    assert abs(fd.p_high_rel_error) < 0.003
