"""Regression: the reduced smoothing-length study keeps its errors within stored bounds.

The bounds live in references/smoothing-length-reduced.toml: for every case the measured
values at the time they were stored, and the allowed deviation (absolute, in the metric's own
units: a relative error of 0.003 is 0.3 percentage points). A change in the physics, the kernels,
the walls or the integrator moves these numbers and fails the test. To store new values on
purpose (after a change that is meant to alter results):

    SPHBENCH_UPDATE_REFERENCES=1 python -m pytest tests/test_regression.py

Independent of the stored numbers, the full-pressure Eq. 18 errors must follow the linear
dispersion relation of the lattice (sphbench.dispersion) where it is large.
"""
import math
import os
import tomllib
from pathlib import Path

import pytest

from sphbench.study import run_study

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "smoothing-length-reduced.toml"
BOUNDS = ROOT / "references" / "smoothing-length-reduced.toml"
METRICS = {"wave_speed_rel_error": 0.003, "p_high_rel_error": 0.003,
           "front_speed_rel_error": 0.003, "l2_rel_error": 0.005, "linf_rel_error": 0.02}


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("regression")
    t = run_study(STUDY, reports_dir=tmp / "reports", cache_dir=tmp / "cache", progress=False)
    assert (t.status == "ok").all(), t[t.status != "ok"][["series", "message"]]
    return t


def _case_id(row):
    h = row.get("h")
    return row["series"] if h is None or (isinstance(h, float) and math.isnan(h)) \
        else f"{row['series']} h={h:.4g}"


def _write_bounds(table):
    lines = ["# Regression bounds for studies/smoothing-length-reduced.toml, written by",
             "# SPHBENCH_UPDATE_REFERENCES=1 python -m pytest tests/test_regression.py",
             "# value = measured when stored; tol = allowed absolute deviation.", ""]
    for _, row in table.iterrows():
        lines.append("[[case]]")
        lines.append(f'id = "{_case_id(row)}"')
        for m, tol in METRICS.items():
            lines.append(f"{m} = {{ value = {row[m]:.6e}, tol = {tol} }}")
        lines.append("")
    BOUNDS.write_text("\n".join(lines))


def test_errors_within_stored_bounds(table):
    if os.environ.get("SPHBENCH_UPDATE_REFERENCES"):
        _write_bounds(table)
    stored = {c["id"]: c for c in tomllib.loads(BOUNDS.read_text())["case"]}
    seen = set()
    for _, row in table.iterrows():
        cid = _case_id(row)
        seen.add(cid)
        assert cid in stored, f"case {cid} has no stored bounds"
        for m in METRICS:
            ref = stored[cid][m]
            assert abs(row[m] - ref["value"]) <= ref["tol"], (
                f"{cid}: {m} = {row[m]:.5g}, stored {ref['value']:.5g} +- {ref['tol']}")
    assert seen == set(stored)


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
