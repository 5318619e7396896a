"""Regression bounds: reading references/<study>.toml and holding a reduced study's table to it
(tests/test_regression*.py).

The bounds live in references/<study>.toml: its [tolerance] table gives the metrics checked
and the allowed deviation of each (absolute, in the metric's own units: a relative error of
0.003 is 0.3 percentage points), its [[case]] tables the values measured when they were
stored. A change in the physics, the kernels, the walls or the integrator moves these numbers
and fails the test. To store new values on purpose (after a change that is meant to alter
results; the tolerances stay as written):

    SPHBENCH_UPDATE_REFERENCES=1 python -m pytest tests/test_regression*.py

Studies: smoothing-length-reduced (§3.2, 1-D piston, 17 cases), pulse-2d-reduced (§3.1,
2-D pulse at 47 x 47: SPH with fixed layers, full and background-subtracted pressure, SPH with
mirror walls, FDTD, exact) and boundary-noise-reduced (§3.3, the tube at 10 mm: every wall
treatment, FDTD, exact).
"""
import math
import os
from pathlib import Path

from sphbench.toml_tables import Table, read_toml
from study_tables import study_table

ROOT = Path(__file__).resolve().parents[1]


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


def run_table(tmp_path_factory, name):
    """The results table of reduced study `name` run from an empty cache."""
    tmp = tmp_path_factory.mktemp(name)
    return study_table(ROOT / "studies" / f"{name}.toml", tmp / "cache")


def case_id(row):
    h = row.get("h")
    return row["series"] if h is None or (isinstance(h, float) and math.isnan(h)) \
        else f"{row['series']} h={h:.4g}"


def write_bounds(table, name):
    """Store the table's values as the new [[case]] tables; header and [tolerance] stay."""
    path = reference_path(name)
    tolerance, _ = load_reference(path)
    text = path.read_text()
    lines = [text[: text.index("\n[[case]]")].rstrip("\n"), ""]   # up to the first case table
    for _, row in table.iterrows():
        lines.append("[[case]]")
        lines.append(f'id = "{case_id(row)}"')
        for m in tolerance:
            lines.append(f"\"{m}\" = {row[m]:.6e}")
        lines.append("")
    path.write_text("\n".join(lines))


def check_bounds(table, name):
    if os.environ.get("SPHBENCH_UPDATE_REFERENCES"):
        write_bounds(table, name)
    tolerance, stored = load_reference(reference_path(name))
    seen = set()
    for _, row in table.iterrows():
        cid = case_id(row)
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
