"""FDTD (MacCormack) with a thermoviscous [physics] absorption: the diffusion kernel against
numpy, the decaying standing mode in 1-D and 2-D at second order, the time-step limit and the
refusals."""
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sphbench import exact
from sphbench.errors import ConfigError
from sphbench.exact import decaying_mode as dm
from sphbench.methods import fdtd
from sphbench.metrics import damped_oscillation_fit, rel_l2
from sphbench.scene import load_scene, scene_from_dict
from sphbench.settings import resolve

VISCOUS = "studies/scenes/standing-mode-1d-viscous.toml"


def settings(**kw):
    return resolve("fdtd", [("<test>", kw)])


@pytest.mark.parametrize("dim, kinds", [(1, (0, 0)), (2, (0, 1)), (3, (1, 0, 0))])
def test_diffusion_kernel_matches_numpy(dim, kinds):
    """Heun's step of v_t = delta grad div v, rigid / piston (wall velocities) and periodic
    (kind 1) axes, random state: the numba kernel equals the numpy form to 1e-13."""
    from sphbench.methods.common import PERIODIC
    kinds = tuple(PERIODIC if k else 0 for k in kinds)
    n = [6, 5, 4][:dim]
    # storage [field, z, y, x] with a ghost layer on each side of the axes in use
    shape = (1 + dim,) + tuple([1] * (3 - dim) + [m + 2 for m in reversed(n)])
    q = np.random.default_rng(dim).standard_normal(shape)
    wall_v = np.random.default_rng(7).standard_normal(6) * 0.1
    got = fdtd.kernel_diffuse(q, 0.07, n, kinds, dim, wall_v)
    ref = fdtd.reference_diffuse(q, 0.07, n, kinds, dim, wall_v)
    sl = tuple([slice(None)] + [slice(0, 1)] * (3 - dim) + [slice(1, m + 1) for m in reversed(n)])
    assert np.max(np.abs(got[sl] - ref[sl])) <= 1e-13 * np.max(np.abs(ref[sl]))
    assert np.max(np.abs(got[sl] - q[sl])) > 1e-3       # it did diffuse
    assert np.array_equal(got[0][sl[1:]], q[0][sl[1:]])  # pressure untouched


def _rate(sc, dx):
    res = fdtd.run(sc, settings(dx=dx))
    b0, w0 = dm.decay_rate(sc)
    b, w, *_ = damped_oscillation_fit(res.probes["t"], res.probes.iloc[:, 1], b0, w0)
    snap = res.snapshots[-1]
    return b / b0 - 1, w / w0 - 1, rel_l2(snap.p, exact.pressure(sc, snap.x, snap.t)), res


def test_viscous_standing_mode_1d_decays_at_the_exact_rate():
    """standing-mode-1d-viscous (alpha_t = 197.4 1/s, 2.6 periods; dt = half the diffusion
    limit dx^2 / (2 delta)): rate fitted to the probe history +3.5e-4 at dx = 2 mm, -3.1e-5 at
    1 mm (MacCormack's own damping, +, against grad div's -(k dx)^2 / 12); the L2 error of the
    last snapshot against the decaying mode 5.71e-3 / 1.78e-3 (order 1.68; 1.93 to 4.67e-4 at
    0.5 mm), mostly the phase (frequency -5.1e-4 / -1.6e-4)."""
    sc = load_scene(VISCOUS)
    e2, w2, l2_2, res = _rate(sc, 2e-3)
    e1, w1, l2_1, _ = _rate(sc, 1e-3)
    assert abs(e2) < 5e-4 and abs(e1) < 5e-5
    assert abs(w2) < 6e-4 and abs(w1) < 2e-4
    assert l2_2 < 6e-3 and l2_1 < 2e-3 and l2_2 / l2_1 > 3.0
    assert res.meta["diffusivity"] == pytest.approx(0.4, rel=1e-14)
    assert res.meta["dt"] == pytest.approx(0.5 * 0.5 * 2e-3 ** 2 / 0.4, rel=1e-12)
    # the lossless scheme on the same grid keeps the lossless mode (to 1.3e-3 after 0.6 of a
    # period at its own dt): the decay, 24 % in amplitude by the end, is the term's
    lossless = load_scene("studies/scenes/standing-mode-1d.toml")
    ref = fdtd.run(lossless, settings(dx=2e-3)).snapshots[-1]
    assert rel_l2(ref.p, exact.pressure(lossless, ref.x, ref.t)) < 2e-3
    assert abs(dm.damped_oscillator(sc, sc.t_end) / np.cos(2 * np.pi * 2.6)) < 0.78


def _box_2d(walls="rigid"):
    with open("studies/scenes/standing-mode-2d.toml", "rb") as fh:
        data = tomllib.load(fh)
    data["physics"] = {"absorption": {"model": "thermoviscous", "shear_viscosity": 0.3,
                                      "bulk_viscosity": 0.2}}
    data["record"]["probes"] = [[0.02, 0.03]]
    return scene_from_dict(data, "box2d.toml")


def test_viscous_mode_2d_converges_at_second_order():
    """Mode (1, 1) of the rigid 0.1 m square with mu = 0.3, mu_B = 0.2 Pa s (delta = 0.6
    m^2/s, alpha_t = 592 1/s: grad div v with its cross terms), 0.6 of a period; L2 error of
    the pressure at dx = 5, 2.5, 1.25 mm: 9.17e-3, 2.50e-3, 6.74e-4 (orders 1.87, 1.89; the
    lossless scheme on the lossless mode 9.32e-3, 2.40e-3, 6.09e-4)."""
    sc = _box_2d()
    errs = [rel_l2(s.p, exact.pressure(sc, s.x, s.t)) for s in
            (fdtd.run(sc, settings(dx=dx)).snapshots[-1] for dx in (5e-3, 2.5e-3))]
    assert errs[0] < 1e-2 and errs[1] < 2.7e-3
    assert np.log2(errs[0] / errs[1]) > 1.8
    # against the lossless mode the error would be the decay itself: 10 % here
    lossless = exact.standing_mode_pressure(np.zeros((1, 2)), sc.t_end, sc)[0]
    decayed = exact.pressure(sc, np.zeros((1, 2)), sc.t_end)[0]
    assert abs(decayed / lossless - 1) > 0.05


def test_absorption_time_step_limit_and_refusals():
    sc = load_scene(VISCOUS)
    limit = fdtd.diffusion_limit(1, 1e-3, 0.4)
    assert limit == pytest.approx(0.5 * 1e-6 / 0.4, rel=1e-14)
    with pytest.raises(ConfigError) as err:
        fdtd.check(sc, settings(dx=1e-3, dt=1.01 * limit))
    assert err.value.key == "fdtd.dt" and "absorption limit" in str(err.value)
    with open(VISCOUS, "rb") as fh:
        data = tomllib.load(fh)
    data["physics"] = {"absorption": {"model": "power_law", "alpha0": 0.5, "y": 1.5}}
    with pytest.raises(ConfigError) as err:
        fdtd.check(scene_from_dict(data, "p.toml"), settings(dx=1e-3))
    assert err.value.key == "physics.absorption.model"


def test_absorption_study_reports_rates(tmp_path):
    """The absorption study's analysis on three of its cases: the exact control fits its own
    rate exactly, FDTD's row carries the measured rate error, the report is written."""
    from sphbench.study.run import run_study
    table = run_study("studies/absorption.toml", tmp_path / "r", tmp_path / "c", progress=False,
                      only=["1d/exact", "1d/fdtd@50", "1d/sph-eta1e-6@50"])
    rows = table.set_index("series")
    assert (table.status == "ok").all()
    assert abs(rows.loc["1d/exact", "rate_error"]) < 1e-9
    assert rows.loc["1d/fdtd@50", "rate_error"] == pytest.approx(3.5e-4, rel=0.02)
    assert rows.loc["1d/sph-eta1e-6@50", "rate_error"] == pytest.approx(-9.12e-4, rel=0.02)
    assert 0 < rows.loc["1d/sph-eta1e-6@50", "energy_change_over_lost"] < 3e-4
    report = Path(table.attrs["report_dir"]) / "report.md"
    assert "the decay of a standing mode" in report.read_text()
