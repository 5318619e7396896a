"""Convergence of every method on a smooth case with an exact solution (1-D standing mode,
0.6 of a period; studies/convergence-1d.toml), four resolutions each.

Measured orders between the finer pairs: FDTD 1.97, 1.99; py-pde 2.00, 2.00; k-Wave at
machine precision (< 3e-15) throughout; SPH at h/s = 2 (integer: the lattice moments are exact)
1.99, 1.97; SPH at a fixed h/s = 1.2 does not converge (6.4 % error at every resolution: the
lattice's long-wave speed error, sphbench.dispersion); SPH with h/s growing as the spacing
shrinks converges (5.4 % -> 0.24 %).
"""
from pathlib import Path

import numpy as np
import pytest

from sphbench.analyses.convergence import orders
from sphbench.study import run_study

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def od(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("convergence")
    table = run_study(ROOT / "studies" / "convergence-1d.toml", reports_dir=tmp / "r",
                      cache_dir=tmp / "c", progress=False)
    assert (table.status == "ok").all()
    return orders(table)


def _fam(od, name):
    return od[od.family == name].sort_values("resolution_m", ascending=False)


@pytest.mark.parametrize("name", ["fdtd", "pypde", "sph-hs2"])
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
