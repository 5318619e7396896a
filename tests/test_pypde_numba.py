"""py-pde's numba backend (the pypde method's default) against its numpy backend. py-pde
compiles its stepper on every process start (nothing of it is cached), so this is the one
numba run of the suite, in 1-D where that compilation is shortest."""
import numpy as np
import pytest

from sphbench.methods import pypde
from sphbench.result import load_result
from test_pypde import box, settings

# Hand-made scenes here are formula and scheme checks (some with a slow gas or a large
# amplitude to keep numbers simple); the nonlinearity estimate rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")


def test_numba_backend_equals_numpy_and_reports_compile_time_apart(tmp_path):
    scene = box(1, (1,), 0.3, snapshots=[0.1, 0.3])
    nb = pypde.run(scene, settings(dx=1.0 / 64), out_dir=tmp_path / "numba")
    npy = pypde.run(scene, settings(dx=1.0 / 64, backend="numpy"))
    for a, b in zip(nb.snapshots, npy.snapshots, strict=True):
        assert a.t == b.t
        assert np.abs(a.p - b.p).max() <= 1e-12 * np.abs(b.p).max()
    cost = nb.cost
    assert cost["compile_time_s"] > 0.0 and cost["wall_time_s"] > 0.0
    # dt <= 0.5 sqrt(2) dx / c = 0.01105 (half the 1-D RK4 limit); the largest such step
    # with both snapshot times on its grid is 0.01: 30 steps
    assert 0.01 < 0.5 * pypde.stability_limit(1, 1 / 64, 1.0) < 0.1 / 9
    assert cost["steps"] == 30 and cost["dof"] == 64
    assert nb.meta["dt"] == pytest.approx(0.01, rel=1e-14)
    assert nb.meta["cfl"] <= 0.5 * nb.meta["cfl_limit"] * (1 + 1e-12)
    # a second run of the same discretisation reuses the compiled stepper
    again = pypde.run(scene, settings(dx=1.0 / 64))
    assert again.meta["stepper_reused"] and not nb.meta["stepper_reused"]
    assert again.cost["compile_time_s"] < 0.1 * cost["compile_time_s"]
    np.testing.assert_array_equal(again.snapshots[-1].p, nb.snapshots[-1].p)
    # the run directory
    back = load_result(tmp_path / "numba")
    assert back.meta["status"] == "ok" and back.method == "pypde"
    assert [s.t for s in back.snapshots] == [0.1, 0.3]
    np.testing.assert_array_equal(back.snapshots[-1].p, nb.snapshots[-1].p)
    assert back.snapshots[0].x.shape == (64, 1)
