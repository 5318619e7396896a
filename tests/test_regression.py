"""Regression, §3.2: the reduced smoothing-length study (1-D piston, 17 cases) keeps its errors
within the bounds stored in references/smoothing-length-reduced.toml (see regression_bounds),
and its full-pressure Eq. 18 errors follow the lattice's linear dispersion relation
(sphbench.methods.sph.theory.dispersion) where that is large. The reference files themselves
are checked here too."""
import pytest
from regression_bounds import check_bounds, load_reference, reference_path, run_table

from sphbench.errors import ConfigError

STUDIES = ("smoothing-length-reduced", "pulse-2d-reduced", "boundary-noise-reduced")


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return run_table(tmp_path_factory, "smoothing-length-reduced")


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


def test_smoothing_length_errors_within_stored_bounds(table):
    check_bounds(table, "smoothing-length-reduced")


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
