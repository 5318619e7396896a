"""Regression, §3.3: the reduced tube study (10 mm spacing: every wall treatment, FDTD, exact)
keeps its noise metrics within references/boundary-noise-reduced.toml, and the treatments
keep their ranking."""
import pytest
from regression_bounds import check_bounds, run_table


@pytest.fixture(scope="module")
def noise_table(tmp_path_factory):
    return run_table(tmp_path_factory, "boundary-noise-reduced")


def test_boundary_noise_within_stored_bounds(noise_table):
    check_bounds(noise_table, "boundary-noise-reduced")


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
