"""Regression: the reduced studies keep their errors within stored bounds.

The bounds live in references/<study>.toml: its [tolerance] table gives the metrics checked
and the allowed deviation of each (absolute, in the metric's own units: a relative error of
0.003 is 0.3 percentage points), its [[case]] tables the values measured when they were
stored. A change in the physics, the kernels, the walls or the integrator moves these numbers
and fails the test. To store new values on purpose (after a change that is meant to alter
results; the tolerances stay as written):

    SPHBENCH_UPDATE_REFERENCES=1 python -m pytest tests/test_regression.py

Studies: smoothing-length-reduced (§3.2, 1-D piston, 17 cases), pulse-2d-reduced (§3.1,
2-D pulse at 47 x 47: SPH with fixed layers, full and background-subtracted pressure, SPH with
mirror walls, FDTD, exact) and boundary-noise-reduced (§3.3, the tube at 10 mm: every wall
treatment, FDTD, exact).

Independent of the stored numbers, the full-pressure Eq. 18 errors must follow the linear
dispersion relation of the lattice (sphbench.methods.sph.theory.dispersion) where it is large.
"""
import math
import os
from pathlib import Path

import pytest

from sphbench.toml_tables import Table, read_toml
from sphbench.errors import ConfigError
from sphbench.study.run import run_study

ROOT = Path(__file__).resolve().parents[1]
PULSE_TIMES = ("0.053ms", "0.100ms", "0.200ms", "0.400ms")
STUDIES = ("smoothing-length-reduced", "pulse-2d-reduced", "boundary-noise-reduced")


def reference_path(name):
    return ROOT / "references" / f"{name}.toml"


def load_reference(path):
    """(tolerance {metric: allowed absolute deviation}, cases {id: {metric: value}}) of a
    reference file; one that cannot be used is one ConfigError naming file, key and what is
    allowed."""
    src = str(path)
    root = Table(read_toml(path, "reference file"), src)
    tol_table = root.table("tolerance")
    tolerance = {m: tol_table.number(m, nonneg=True) for m in list(tol_table.data)}
    tol_table.finish()
    if not tolerance:
        root.fail("tolerance", {}, "a table of metric = allowed absolute deviation (>= 0)")
    raw = root.raw("case")
    if not isinstance(raw, list) or not raw:
        root.fail("case", raw, "a non-empty array of [[case]] tables")
    root.finish()
    cases = {}
    for i, item in enumerate(raw):
        t = Table(item, src, f"case[{i}].")
        cid = t.string("id")
        if cid in cases:
            t.fail("id", cid, "case ids must be unique")
        values = {}
        for metric in tolerance:
            v = t.raw(metric)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                t.fail(metric, v, "the stored value: a number (nan where the metric has none)")
            values[metric] = float(v)
        t.finish()
        cases[cid] = values
    return tolerance, cases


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
    """Store the table's values as the new [[case]] tables; header and [tolerance] stay."""
    path = reference_path(name)
    tolerance, _ = load_reference(path)
    text = path.read_text()
    lines = [text[: text.index("\n[[case]]")].rstrip("\n"), ""]   # up to the first case table
    for _, row in table.iterrows():
        lines.append("[[case]]")
        lines.append(f'id = "{_case_id(row)}"')
        for m in tolerance:
            lines.append(f"\"{m}\" = {row[m]:.6e}")
        lines.append("")
    path.write_text("\n".join(lines))


def _check_bounds(table, name):
    if os.environ.get("SPHBENCH_UPDATE_REFERENCES"):
        _write_bounds(table, name)
    tolerance, stored = load_reference(reference_path(name))
    seen = set()
    for _, row in table.iterrows():
        cid = _case_id(row)
        seen.add(cid)
        assert cid in stored, f"case {cid} has no stored bounds"
        for m, tol in tolerance.items():
            value = stored[cid][m]
            if math.isnan(value) or math.isnan(row[m]):
                # a metric that has no value (e.g. no meaningful wave-speed fit) must stay so
                assert math.isnan(value) and math.isnan(row[m]), f"{cid}: {m}"
                continue
            assert abs(row[m] - value) <= tol, (
                f"{cid}: {m} = {row[m]:.5g}, stored {value:.5g} +- {tol}")
    assert seen == set(stored)


# --- the reference files themselves (no study runs) ------------------------------------------

@pytest.mark.parametrize("name", STUDIES)
def test_reference_file_reads(name):
    tolerance, cases = load_reference(reference_path(name))
    assert tolerance and cases and all(t >= 0 for t in tolerance.values())


@pytest.mark.parametrize("body,key,allowed", [
    ('[[case]]\nid = "a"\nx = 1.0\n', "tolerance", "required table"),
    ('[tolerance]\nx = -0.1\n[[case]]\nid = "a"\nx = 1.0\n', "tolerance.x", ">= 0"),
    ('[tolerance]\nx = "big"\n[[case]]\nid = "a"\nx = 1.0\n', "tolerance.x", "finite number"),
    ('[tolerance]\nx = 0.1\n', "case", "required key"),
    ('[tolerance]\nx = 0.1\n[[case]]\nid = "a"\n', "case[0].x", "required key"),
    ('[tolerance]\nx = 0.1\n[[case]]\nid = "a"\nx = "1"\n', "case[0].x", "stored value"),
    ('[tolerance]\nx = 0.1\n[[case]]\nid = "a"\nx = 1.0\ny = 2.0\n', "case[0].y",
     "unknown key"),
    ('[tolerance]\nx = 0.1\n[[case]]\nid = "a"\nx = 1.0\n[[case]]\nid = "a"\nx = 2.0\n',
     "case[1].id", "unique"),
])
def test_bad_reference_file_is_one_clear_error(tmp_path, body, key, allowed):
    path = tmp_path / "ref.toml"
    path.write_text(body)
    with pytest.raises(ConfigError) as err:
        load_reference(path)
    assert err.value.key == key and allowed in err.value.allowed
    assert str(path) in str(err.value)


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
