"""The `scaling` study (sphbench.bench.scaling): its fits are exact on synthetic data, its
cache makes a re-run free, its file is validated, and one real tiny size counts the lattice's
neighbour pairs exactly.
"""
from pathlib import Path

import numpy as np
import pytest

from sphbench.bench import fits, points, scaling
from sphbench.errors import ConfigError
from sphbench.study.run import run_study

ROOT = Path(__file__).resolve().parents[1]


def test_exponent_fit_is_exact_on_a_power_law():
    n = np.array([17_576, 132_651, 438_976, 1_010_301, 2_000_376, 3_442_951], float)
    t = 3.7e-4 * n ** 1.03
    t[0] *= 5.0                                   # below fit_from: must be ignored
    assert fits.fit_exponent(n, t, 132_651) == pytest.approx(1.03, abs=1e-12)
    assert np.isnan(fits.fit_exponent(n[:2], t[:2], 132_651))   # one point: no fit


def test_memory_per_particle_and_its_fit():
    assert fits.bytes_per_particle(100 * 2**20, 100 * 2**20 + 500 * 10**6, 10**6) == 500.0
    n = np.array([132_651, 438_976, 1_010_301], float)
    peak = 3.0e8 + 520.0 * n
    slope, icpt = fits.fit_memory(n, peak)
    assert slope == pytest.approx(520.0, rel=1e-12) and icpt == pytest.approx(3.0e8, rel=1e-9)


def _fake(side, steps):
    """A synthetic size: SPH time ~ N^1.02, FDTD ~ N, 600 B per particle above 200 MB."""
    n = side**3
    base, peak = 200 * 2**20, 200 * 2**20 + 600 * n
    return {"side": side, "particles": n, "steps": steps, "sph_step_ms": 1e-3 * n ** 1.02,
            "sph_pairs_per_step": 56.0 * n, "sph_pairs_per_s": 56.0 * n / (1e-6 * n ** 1.02),
            "neighbours_per_particle": 56.0, "base_rss_mb": base / 2**20,
            "peak_rss_mb": peak / 2**20, "bytes_per_particle": 600.0, "sph_total_s": 0.0,
            "compile_or_load_s": 0.0, "fdtd_nodes": n, "fdtd_step_ms": 2e-5 * n}


def test_study_runs_caches_and_reports(tmp_path):
    calls = []

    def measure(side, steps):
        calls.append(side)
        return _fake(side, steps)
    path = ROOT / "studies" / "scaling.toml"
    kw = dict(reports_dir=tmp_path / "r", cache_dir=tmp_path / "c", progress=False)
    table = scaling.run_study(path, measure=measure, **kw)
    assert calls == [26, 51, 76, 101, 126, 151] and table.attrs["ran"] == 6
    s = table.attrs["summary"]
    assert s["sph_exponent"] == pytest.approx(1.02, abs=1e-12)
    assert s["fdtd_exponent"] == pytest.approx(1.0, abs=1e-12)
    assert s["marginal_bytes_per_particle"] == pytest.approx(600.0, rel=1e-9)
    assert s["projected_peak_gib"] == pytest.approx((200 * 2**20 + 600 * 151**3) / 2**30,
                                                    rel=1e-9)
    report = (tmp_path / "r" / "scaling" / "report.md").read_text()
    assert "1.02" in report and (tmp_path / "r" / "scaling" / "scaling.png").is_file()
    # a re-run reads every size back; through the study command's entry point too
    again = run_study(path, only=["26^3", "51^3"], **kw)
    assert calls == [26, 51, 76, 101, 126, 151] and again.attrs["cached"] == 2
    assert list(again.particles) == [26**3, 51**3]


def test_bad_study_file_is_one_clear_error(tmp_path):
    bad = tmp_path / "scaling.toml"
    bad.write_text('[study]\nname = "s"\n[benchmark]\nkind = "scaling"\nsides = [26, 2]\n')
    with pytest.raises(ConfigError, match="sides"):
        scaling.load(bad)
    with pytest.raises(ConfigError, match="allowed: 26"):
        scaling.run_study(ROOT / "studies" / "scaling.toml", only=["27^3"],
                          reports_dir=tmp_path / "r", cache_dir=tmp_path / "c", progress=False)


def test_one_real_size_counts_the_lattice_pairs():
    # h = 1.2 s, support 2h = 2.4 s: the lattice vectors with 0 < |v|^2 < 5.76 are those with
    # |v|^2 = 1, 2, 3, 4, 5: 6 + 12 + 8 + 6 + 24 = 56 directed neighbours per particle.
    # measured the way the study measures: in a fresh process (its peak memory its own)
    row = points.subprocess_point(8, steps=1)
    assert row["particles"] == 512
    assert row["neighbours_per_particle"] == 56.0
    assert row["sph_step_ms"] > 0 and row["fdtd_nodes"] == 512


def test_every_size_failing_still_writes_a_report(tmp_path):
    """A measurement that fails at every size (e.g. the fresh process cannot import the
    package) gives a report naming each failure, not a crash in the figure."""
    def measure(side, steps):
        raise RuntimeError(f"scaling point {side}^3 failed: ImportError")
    table = scaling.run_study(ROOT / "studies" / "scaling.toml", measure=measure,
                              reports_dir=tmp_path / "r", cache_dir=tmp_path / "c",
                              progress=False)
    assert (table.status == "failed").all() and table.attrs["failed"] == len(table) == 6
    report = (tmp_path / "r" / "scaling" / "report.md").read_text()
    assert "26^3 failed: ImportError" in report and "151^3 failed" in report
    assert not list((tmp_path / "c").glob(".tmp-*"))
