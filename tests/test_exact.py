"""Exact linear-acoustics solutions: the piston step (paper Eq. 17) and its reflections, the
standing mode of a box, and the refusal of scenes without an exact solution."""
import ast
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sphbench import exact
from sphbench.errors import ConfigError
from sphbench.methods import exact as exact_method
from sphbench.result import load_result
from sphbench.scene import load_scene, scene_from_dict

# The hand-made scenes below use a slow gas (c about 1 m/s) so the numbers stay simple; they are
# linear-acoustics checks of the formulas, not physical scenes, and the nonlinearity estimate
# rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")

ROOT = Path(__file__).resolve().parents[1]
PISTON_TOML = ROOT / "studies" / "scenes" / "piston-1d.toml"
V0 = 2.0e-3


def tube(side="x_lower", length=0.02, t_end=2e-4, dim=1, history="step"):
    walls = {f"{a}_{e}": "rigid" for a in "xyz"[:dim] for e in ("lower", "upper")}
    walls[side] = "piston"
    src = {"type": "piston", "wall": side, "history": history, "v0": V0}
    if history == "sine":
        src["frequency"] = 2.0e4
    return scene_from_dict({
        "scene": {"name": "tube", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [length] + [0.004] * (dim - 1)},
        "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 253300.0},
        "initial": {"profile": "rest"}, "walls": walls, "sources": [src],
        "time": {"end": t_end}})


def box(dim, mode, walls="rigid", profile="standing_mode"):
    """Unit box, c = 1 (u0 = 1 / (gamma (gamma - 1)))."""
    ini = {"profile": profile}
    if profile == "standing_mode":
        ini.update(mode=list(mode), amplitude=1.5)
    elif profile == "gaussian_pressure":
        ini.update(center=[0.5] * dim, width=0.1, amplitude=1.0)
    return scene_from_dict({
        "scene": {"name": "box", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [1.0 + 0.25 * a for a in range(dim)]},
        "medium": {"gamma": 1.4, "rho0": 1.2, "u0": 1.0 / 0.56},
        "initial": ini,
        "walls": {f"{a}_{e}": walls for a in "xyz"[:dim] for e in ("lower", "upper")},
        "time": {"end": 1.0}})


def test_piston_step_height_is_gamma_p0_v0_over_c_behind_the_front_and_zero_ahead():
    scene = load_scene(PISTON_TOML)
    med = scene.medium
    height = med.gamma * med.p0 * V0 / med.c            # = rho0 c v0, Eq. 17
    t = 1.0e-4
    front = med.c * t
    x = np.linspace(0.0, 0.1, 2001)
    p = exact.pressure(scene, x, t)
    v = exact.velocity(scene, x, t)[:, 0]
    behind, ahead = x < front - 1e-9, x > front + 1e-9
    np.testing.assert_allclose(p[behind], height, rtol=1e-12)
    np.testing.assert_allclose(v[behind], V0, rtol=1e-12)
    assert np.all(p[ahead] == 0.0) and np.all(v[ahead] == 0.0)


@pytest.mark.parametrize("side", ["x_lower", "x_upper"])
def test_reflection_at_the_rigid_end_doubles_the_step_and_the_piston_adds_a_third(side):
    length = 0.02
    scene = tube(side, length)
    c, z = scene.medium.c, scene.medium.impedance
    x = np.linspace(0.0, length, 4001)
    xi = x if side == "x_lower" else length - x          # distance from the piston face
    sign = 1.0 if side == "x_lower" else -1.0
    # after one reflection (c t = 1.5 L): 2 Z v0 and v = 0 behind the reflected front
    t = 1.5 * length / c
    p, v = exact.pressure(scene, x, t), exact.velocity(scene, x, t)[:, 0]
    back = 2 * length - c * t
    np.testing.assert_allclose(p[xi > back + 1e-9], 2 * z * V0, rtol=1e-12)
    np.testing.assert_allclose(v[xi > back + 1e-9], 0.0, atol=1e-15)
    np.testing.assert_allclose(p[xi < back - 1e-9], z * V0, rtol=1e-12)
    np.testing.assert_allclose(v[xi < back - 1e-9], sign * V0, rtol=1e-12)
    # after the second reflection, at the piston (c t = 2.5 L): 3 Z v0 near the piston
    t = 2.5 * length / c
    p, v = exact.pressure(scene, x, t), exact.velocity(scene, x, t)[:, 0]
    second = c * t - 2 * length
    np.testing.assert_allclose(p[xi < second - 1e-9], 3 * z * V0, rtol=1e-12)
    np.testing.assert_allclose(v[xi < second - 1e-9], sign * V0, rtol=1e-12)
    np.testing.assert_allclose(p[xi > second + 1e-9], 2 * z * V0, rtol=1e-12)


def test_upper_piston_mirrors_the_lower_one_and_plane_wave_ignores_side_walls():
    lower, upper = tube("x_lower", t_end=1e-4), tube("x_upper", t_end=1e-4)
    x = np.linspace(0.0, 0.02, 501)
    t = 0.7e-4
    np.testing.assert_allclose(exact.pressure(upper, x, t), exact.pressure(lower, 0.02 - x, t),
                               rtol=1e-13, atol=0)
    np.testing.assert_allclose(exact.velocity(upper, x, t), -exact.velocity(lower, 0.02 - x, t),
                               rtol=1e-13, atol=0)
    tube3 = tube("x_lower", t_end=1e-4, dim=3)
    pts = np.stack([x, np.full_like(x, 0.001), np.full_like(x, 0.003)], axis=1)
    np.testing.assert_allclose(exact.pressure(tube3, pts, t), exact.pressure(lower, x, t),
                               rtol=1e-13)
    v3 = exact.velocity(tube3, pts, t)
    assert np.all(v3[:, 1:] == 0.0)


def test_wave_speed_override_moves_the_front_and_scales_the_impedance():
    scene = load_scene(PISTON_TOML)
    c = 388.0
    x = np.linspace(0.0, 0.1, 1001)
    t = 1e-4
    p = exact.pressure(scene, x, t, c=c)
    np.testing.assert_allclose(p[x < c * t - 1e-9], scene.medium.rho0 * c * V0, rtol=1e-12)
    assert np.all(p[x > c * t + 1e-9] == 0.0)


def test_sine_piston_is_a_travelling_sine():
    scene = tube(history="sine", length=0.1, t_end=1e-4)
    c, z = scene.medium.c, scene.medium.impedance
    x = np.linspace(0.0, 0.1, 301)
    t = 2.0e-4                                           # before the first reflection returns
    expected = np.where(x <= c * t, z * V0 * np.sin(2 * np.pi * 2e4 * (t - x / c)), 0.0)
    np.testing.assert_allclose(exact.pressure(scene, x, t), expected, atol=1e-14)


@pytest.mark.parametrize("dim,mode", [(1, (3,)), (2, (2, 1)), (3, (1, 2, 1))])
def test_standing_mode_satisfies_the_wave_equation_and_euler(dim, mode):
    scene = box(dim, mode)
    c, rho0 = scene.medium.c, scene.medium.rho0
    rng = np.random.default_rng(4)
    x = rng.uniform(0.05, 0.95, (50, dim))
    t, h = 0.37, 2e-4
    p = lambda xx, tt: exact.pressure(scene, xx, tt)
    p_tt = (p(x, t + h) - 2 * p(x, t) + p(x, t - h)) / h ** 2
    lap = sum((p(x + h * e, t) - 2 * p(x, t) + p(x - h * e, t)) / h ** 2 for e in np.eye(dim))
    scale = c ** 2 * np.abs(lap).max()
    assert np.abs(p_tt - c ** 2 * lap).max() < 1e-5 * scale       # O(h^2) residual only
    v_t = (exact.velocity(scene, x, t + h) - exact.velocity(scene, x, t - h)) / (2 * h)
    grad = np.stack([(p(x + h * e, t) - p(x - h * e, t)) / (2 * h) for e in np.eye(dim)], 1)
    assert np.abs(rho0 * v_t + grad).max() < 1e-5 * np.abs(grad).max()
    # the initial state is the scene's, and rigid walls see no normal velocity
    v_init, p_init = scene.initial.fields(x, scene)
    np.testing.assert_allclose(p(x, 0.0), p_init, rtol=1e-13, atol=1e-15)
    assert np.all(exact.velocity(scene, x, 0.0) == 0.0)
    for a in range(dim):
        wall = x.copy()
        wall[:, a] = scene.upper[a]
        assert np.abs(exact.velocity(scene, wall, t)[:, a]).max() < 1e-14


def test_periodic_standing_mode_needs_even_mode_numbers():
    scene = box(2, (2, 4), walls="periodic")
    x = np.random.default_rng(1).uniform(0.0, 1.0, (20, 2))
    # periodic: the same value one period further along every axis
    shift = x + np.array(scene.length)
    np.testing.assert_allclose(exact.pressure(scene, shift, 0.3), exact.pressure(scene, x, 0.3),
                               atol=1e-12)
    with pytest.raises(ConfigError) as err:
        exact_method.check(box(2, (2, 1), walls="periodic"), {})
    assert err.value.key == "initial.profile" and "even mode" in str(err.value)


def test_scene_without_exact_solution_is_refused_before_any_work(tmp_path):
    # a Gaussian pulse in a closed box has one now (the mode series, tests/test_modal.py);
    # a piston driving that pulse does not
    gauss = scene_from_dict({
        "scene": {"name": "s", "dim": 2}, "domain": {"lower": [0, 0], "upper": [1, 1]},
        "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 2.0},
        "initial": {"profile": "gaussian_pressure", "center": [0.5, 0.5], "width": 0.1,
                    "amplitude": 1.0},
        "walls": {"x_lower": "piston"}, "time": {"end": 0.4},
        "sources": [{"type": "piston", "wall": "x_lower", "history": "step", "v0": 1.0}]})
    with pytest.raises(ConfigError) as err:
        exact_method.check(gauss, {"spacing": None})
    assert err.value.key == "initial.profile" and err.value.value == "gaussian_pressure"
    assert "no exact solution implemented" in str(err.value)
    with pytest.raises(ConfigError):
        exact_method.run(gauss, {"spacing": None}, out_dir=tmp_path / "run")
    assert not (tmp_path / "run").exists()
    # a piston on the y axis and two pistons: key "sources"
    for walls, sources in ((["y_lower"], ["y_lower"]), (["x_lower", "x_upper"],
                                                        ["x_lower", "x_upper"])):
        w = {f"{a}_{e}": "rigid" for a in "xy" for e in ("lower", "upper")}
        w.update({s: "piston" for s in walls})
        scene = scene_from_dict({
            "scene": {"name": "s", "dim": 2}, "domain": {"lower": [0, 0], "upper": [1, 1]},
            "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 2.0}, "initial": {"profile": "rest"},
            "walls": w, "time": {"end": 0.4},
            "sources": [{"type": "piston", "wall": s, "history": "step", "v0": 1.0}
                        for s in sources]})
        with pytest.raises(ConfigError) as err:
            exact.pressure(scene, np.zeros((1, 2)), 0.4)
        assert err.value.key == "sources"


def test_run_writes_sampled_solution(tmp_path):
    scene = load_scene(PISTON_TOML)
    z = scene.medium.impedance
    result = exact_method.run(scene, {"spacing": None}, out_dir=tmp_path)
    back = load_result(tmp_path)
    assert back.meta["status"] == "ok" and back.cost["dof"] == 400
    for snap in back.snapshots:
        x = snap.x[:, 0]
        np.testing.assert_allclose(np.diff(x), 0.1 / 400, rtol=1e-9)       # cell-centred
        assert x[0] == pytest.approx(0.1 / 800)
        front = scene.medium.c * snap.t
        np.testing.assert_allclose(snap.p[x < front - 1e-6], z * V0, rtol=1e-12)
        assert np.all(snap.p[x > front + 1e-6] == 0.0)
        lx, lp = snap.extra["line0_x"][:, 0], snap.extra["line0_p"]
        np.testing.assert_allclose(lp, exact.pressure(scene, lx, snap.t), rtol=0, atol=0)
        assert len(lx) == 401
    probes = result.probes
    assert len(probes) >= 1000 and probes["t"].iloc[-1] == pytest.approx(scene.t_end)
    # the probe at x = 0.05 m sees the step arrive at x / c, to one sample
    arrival = probes["t"][probes["p_probe1"] > 0].iloc[0]
    assert abs(arrival - 0.05 / scene.medium.c) <= probes["t"].diff().max()
    # probe columns do not clash with p0, the ambient pressure; a run directory written with
    # the old names (p0, p1, ...) reads back under the new ones
    assert list(probes.columns) == ["t"] + [f"p_probe{k}" for k in range(len(scene.probes))]
    assert back.probes.equals(probes)
    old = probes.rename(columns={f"p_probe{k}": f"p{k}" for k in range(len(scene.probes))})
    old.to_csv(tmp_path / "probes.csv", index=False)
    pd.testing.assert_frame_equal(load_result(tmp_path).probes, back.probes)


def _imported_modules(path, package):
    """Absolute names of every module a file imports (function-level imports included)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[:len(package.split(".")) - node.level + 1] if node.level \
                else []
            mod = ".".join(base + ([node.module] if node.module else []))
            out += [mod] + [f"{mod}.{a.name}" for a in node.names]
    return out


def test_exact_theory_imports_no_method_and_no_analysis():
    files = sorted((ROOT / "sphbench" / "exact").glob("*.py"))
    assert files
    for f in files:
        for mod in _imported_modules(f, "sphbench.exact"):
            assert not mod.startswith(("sphbench.methods", "sphbench.analyses")), (f.name, mod)
