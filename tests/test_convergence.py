"""Convergence of every method on a smooth case with an exact solution (1-D standing mode,
0.6 of a period; studies/convergence-1d.toml), four resolutions each.

Measured orders between the finer pairs: FDTD 1.97, 1.99; the staggered FDTD 2.00, 2.00;
py-pde 2.00, 2.00; k-Wave at machine precision (< 3e-15) throughout; SPH at h/s = 2 (integer:
the lattice moments are exact) 1.99, 1.97; SPH at a fixed h/s = 1.2 does not converge (6.4 %
error at every resolution: the lattice's long-wave speed error,
sphbench.methods.sph.theory.dispersion); SPH with h/s growing as the spacing
shrinks converges (5.4 % -> 0.24 %).
"""
from pathlib import Path

import numpy as np
import pytest

from sphbench.analyses.convergence import orders
from study_tables import study_table

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def od(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("convergence")
    table = study_table(ROOT / "studies" / "convergence-1d.toml", tmp / "c")
    return orders(table)


def _fam(od, name):
    return od[od.family == name].sort_values("resolution_m", ascending=False)


@pytest.mark.parametrize("name", ["fdtd", "fdtd-staggered", "pypde", "sph-hs2"])
def test_second_order_methods(od, name):
    g = _fam(od, name)
    assert len(g) == 4
    assert all(1.8 <= o <= 2.2 for o in g.order.iloc[2:])


def test_kwave_is_exact_for_a_single_mode(od):
    assert _fam(od, "kwave").rel_l2.max() < 1e-12


def test_sph_at_fixed_non_integer_h_over_s_does_not_converge(od):
    e = _fam(od, "sph-hs1.2").rel_l2.to_numpy()
    assert e[-1] > 0.9 * e[0] and e[-1] > 0.05


def test_sph_with_growing_h_over_s_converges(od):
    e = _fam(od, "sph-hs-growing").rel_l2.to_numpy()
    assert e[-1] < 0.1 * e[0]
    assert np.all(np.diff(_fam(od, "sph-hs-growing").h_over_s.to_numpy()) > 0)


# --- Reduced 2-D and 3-D versions: a few series of studies/convergence-2d.toml and -3d.toml.
# Measured (reports/convergence): 2-D FDTD 1.97, 1.99 (25 -> 50 -> 100); 3-D FDTD 1.87, 1.92
# (10 -> 14 -> 20); k-Wave < 2e-15 throughout; SPH at h/s = 2 is second order only in 1-D: in
# 2-D its order falls 1.76, 1.41, 0.78 (25 ... 200) as the error levels at 0.3 % (the radial
# kernel's lattice error: the 1-D sum rules do not carry over), in 3-D it rises 0.96, 1.61,
# 1.83 (10 ... 28) towards 2 (1.92, 1.96 at 40, 56 in the full study).
REDUCED = {2: ("fdtd@25", "fdtd@50", "fdtd@100", "kwave@25", "kwave@50",
               "sph-hs2@25", "sph-hs2@50", "sph-hs2@100", "sph-hs2@200"),
           3: ("fdtd@10", "fdtd@14", "fdtd@20", "kwave@10", "kwave@14",
               "sph-hs2@10", "sph-hs2@14", "sph-hs2@20", "sph-hs2@28")}


@pytest.fixture(scope="module")
def od_nd(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("convergence-nd")
    out = {}
    for dim, labels in REDUCED.items():
        table = study_table(ROOT / "studies" / f"convergence-{dim}d.toml", tmp / "c",
                            only=list(labels))
        assert (table.dim == dim).all()
        out[dim] = orders(table)
    return out


@pytest.mark.parametrize("dim, band", [(2, (1.9, 2.1)), (3, (1.8, 2.05))])
def test_fdtd_second_order_in_2d_and_3d(od_nd, dim, band):
    g = _fam(od_nd[dim], "fdtd")
    assert len(g) == 3
    assert all(band[0] <= o <= band[1] for o in g.order.iloc[1:])


@pytest.mark.parametrize("dim", [2, 3])
def test_kwave_exact_for_a_single_mode_in_2d_and_3d(od_nd, dim):
    assert _fam(od_nd[dim], "kwave").rel_l2.max() < 1e-12


def test_sph_h_over_s_2_levels_off_in_2d(od_nd):
    g = _fam(od_nd[2], "sph-hs2")
    o = g.order.to_numpy()[1:]
    assert 1.6 <= o[0] <= 1.9 and o[-1] < 1.0 and np.all(np.diff(o) < 0)
    assert 2.9e-3 <= g.rel_l2.iloc[-1] <= 3.6e-3        # measured 3.22e-3 at 200^2


def test_sph_h_over_s_2_approaches_second_order_in_3d(od_nd):
    o = _fam(od_nd[3], "sph-hs2").order.to_numpy()[1:]
    assert np.all(np.diff(o) > 0) and 1.7 <= o[-1] <= 2.0


def test_combined_study_runs_the_per_dimension_cases(tmp_path):
    from sphbench.errors import ConfigError
    from sphbench.study.load import load_study
    combined = load_study(ROOT / "studies" / "convergence.toml")
    assert {c.scene.dim for c in combined.cases} == {1, 2, 3}
    keys = {c.key for c in combined.cases}
    for dim in (1, 2, 3):   # the same cache entries: a per-series scene changes nothing else
        own = load_study(ROOT / "studies" / f"convergence-{dim}d.toml")
        assert {c.key for c in own.cases} <= keys
    bad = tmp_path / "s.toml"
    bad.write_text('[study]\nscene = "a.toml"\n[[series]]\nlabel = "x"\nmethod = "fdtd"\n'
                   'scene = "missing.toml"\n')
    (tmp_path / "a.toml").write_text((ROOT / "studies/scenes/standing-mode-1d.toml").read_text())
    with pytest.raises(ConfigError, match="missing.toml"):
        load_study(bad)
