"""FDTD (MacCormack) reference solver: convergence order, the piston step and its reflection,
energy, the stability limit and its guard, and the numba kernel against the numpy step."""
import json
from pathlib import Path

import numpy as np
import pytest

from sphbench.errors import ConfigError, UnstableRunError
from sphbench import exact
from sphbench.methods import fdtd
from sphbench.result import load_result
from sphbench.scene import load_scene, scene_from_dict
from sphbench.settings import resolve

# Hand-made scenes here are formula and scheme checks (some with a slow gas or a large
# amplitude to keep numbers simple); the nonlinearity estimate rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")

ROOT = Path(__file__).resolve().parents[1]
PISTON_TOML = ROOT / "studies" / "scenes" / "piston-1d.toml"
V0 = 2.0e-3


def settings(**kw):
    return resolve("fdtd", [("<test>", kw)])


def walls_all(dim, kind):
    return {f"{a}_{e}": kind for a in "xyz"[:dim] for e in ("lower", "upper")}


def box(dim, mode, t_end, walls="rigid", snapshots=None):
    """Unit box with c = 1 (u0 = 1 / (gamma (gamma - 1))), a standing mode at rest."""
    return scene_from_dict({
        "scene": {"name": "box", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [1.0] * dim},
        "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 1.0 / 0.56},
        "initial": {"profile": "standing_mode", "mode": list(mode), "amplitude": 1.0},
        "walls": walls_all(dim, walls), "time": {"end": t_end},
        "record": {"snapshots": snapshots or [t_end]}})


def tube(side, length, t_end, dim=1):
    walls = walls_all(dim, "rigid")
    walls[side] = "piston"
    return scene_from_dict({
        "scene": {"name": "tube", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [length] + [0.002] * (dim - 1)},
        "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 253300.0},
        "initial": {"profile": "rest"}, "walls": walls,
        "sources": [{"type": "piston", "wall": side, "history": "step", "v0": V0}],
        "time": {"end": t_end}, "record": {"snapshots": [t_end]}})


# ------------------------------------------------------------------ (a) convergence

# t_end avoids the extrema of cos(omega t), where the phase error would cancel to first order
CONVERGENCE = [(1, (1,), "rigid", (16, 32, 64)), (2, (1, 1), "rigid", (16, 32, 64)),
               (3, (1, 1, 1), "rigid", (8, 16, 32)), (2, (2, 2), "periodic", (32, 64, 128))]


@pytest.mark.parametrize("dim,mode,walls,sizes", CONVERGENCE)
def test_second_order_convergence_on_a_standing_mode(dim, mode, walls, sizes):
    scene = box(dim, mode, t_end=0.77, walls=walls)
    errors = []
    for n in sizes:
        snap = fdtd.run(scene, settings(dx=1.0 / n)).snapshots[-1]
        errors.append(np.abs(snap.p - exact.pressure(scene, snap.x, snap.t)).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # band for a second-order scheme at these (coarse) resolutions: 1.8 .. 2.2
    assert np.all((orders > 1.8) & (orders < 2.2)), (errors, orders)
    assert errors[-1] < 6e-3                     # and the error itself is small


# ------------------------------------------------------------------ (b) piston

def test_piston_scene_at_1mm_reproduces_the_step(tmp_path):
    scene = load_scene(PISTON_TOML)
    z_v0 = scene.medium.impedance * V0
    dx = 1e-3
    result = fdtd.run(scene, settings(dx=dx), out_dir=tmp_path)
    back = load_result(tmp_path)
    assert back.meta["status"] == "ok" and [s.t for s in back.snapshots] == list(scene.snapshots)
    for snap in back.snapshots:
        x = snap.x[:, 0]
        front = scene.medium.c * snap.t
        behind, ahead = x < front - 10 * dx, x > front + 10 * dx
        assert abs(snap.p[behind].mean() / z_v0 - 1.0) < 0.01
        assert abs(snap.v[behind, 0].mean() / V0 - 1.0) < 0.01
        assert np.abs(snap.p[ahead]).max() < 0.01 * z_v0
        # line samples are the node values interpolated (nodes every 1 mm, samples 0.25 mm)
        np.testing.assert_allclose(snap.extra["line0_p"][::4], snap.p, rtol=1e-12, atol=1e-15)
    # probes every step; the probe at 10.5 mm sees Z v0 once the front has passed it, and
    # nothing before the front reaches it
    probes = result.probes
    assert len(probes) == result.cost["steps"] + 1
    late = probes["t"] > (0.0105 + 10 * dx) / scene.medium.c
    early = probes["t"] < (0.0105 - 10 * dx) / scene.medium.c
    assert abs(probes.loc[late, "p_probe0"].mean() / z_v0 - 1.0) < 0.01
    assert probes.loc[early, "p_probe0"].abs().max() < 0.01 * z_v0
    assert result.cost["dof"] == 101 and result.cost["compile_time_s"] >= 0.0


@pytest.mark.parametrize("side,dim", [("x_lower", 1), ("x_upper", 1), ("x_lower", 2)])
def test_piston_plateau_doubles_after_reflection(side, dim):
    length, dx = 0.02, 2e-4
    c = 253300.0 ** 0.5 * (1.4 * 0.4) ** 0.5
    t_end = 1.5 * length / c                 # the reflected front is half-way back
    scene = tube(side, length, t_end, dim)
    z_v0 = scene.medium.impedance * V0
    snap = fdtd.run(scene, settings(dx=dx)).snapshots[-1]
    xi = snap.x[:, 0] if side == "x_lower" else length - snap.x[:, 0]
    back = 2 * length - c * t_end
    assert abs(snap.p[xi > back + 10 * dx].mean() / (2 * z_v0) - 1.0) < 0.01
    assert abs(snap.p[xi < back - 10 * dx].mean() / z_v0 - 1.0) < 0.01
    assert abs(snap.v[xi > back + 10 * dx, 0].mean()) < 0.01 * V0         # rigid end: v = 0
    if dim == 2:                             # a plane wave stays plane: no v_y, p(x) only
        assert np.abs(snap.v[:, 1]).max() == 0.0
        p = snap.p.reshape(-1, 11)
        assert np.abs(p - p[:, :1]).max() <= 1e-12 * z_v0


# ------------------------------------------------------------------ (c) energy

def _energy_drift(n, periods=4):
    t_end = periods * np.sqrt(2.0)          # mode (1, 1) of the unit box, c = 1
    diag = fdtd.run(box(2, (1, 1), t_end), settings(dx=1.0 / n, guard_interval=5)).diagnostics
    e = diag["acoustic_energy"].to_numpy()
    return e, e[-1] / e[0] - 1.0


def test_energy_of_a_closed_rigid_box_is_conserved_up_to_third_order_damping():
    e32, drift32 = _energy_drift(32)
    _, drift64 = _energy_drift(64)
    # measured: -1.31e-3 (32^2 nodes, 4 periods) and -1.64e-4 (64^2); Lax-Wendroff-type
    # damping of a resolved mode goes as dx^3 over a fixed time
    assert -2e-3 < drift32 < 0.0
    assert 6.0 < drift32 / drift64 < 10.0
    assert np.all(np.diff(e32) <= 1e-12 * e32[0])           # never grows
    # the exact energy of the mode: amplitude^2 / (2 rho0 c^2) * area / 4
    assert e32[0] == pytest.approx(1.0 / 8.0, rel=1e-12)


# ------------------------------------------------------------------ (d) stability limit

@pytest.mark.parametrize("dim", [1, 2, 3])
def test_check_rejects_dt_above_the_cfl_limit(dim):
    scene = box(dim, (1,) * dim, 0.1)
    dx = 1.0 / 16
    limit = fdtd.CFL[dim] * dx / scene.medium.c
    fdtd.check(scene, settings(dx=dx, dt=0.99 * limit))
    with pytest.raises(ConfigError) as err:
        fdtd.check(scene, settings(dx=dx, dt=1.01 * limit))
    assert err.value.key == "fdtd.dt" and "fdtd.dt" in str(err.value)
    assert "CFL limit" in str(err.value)
    # the default is half the limit; the c override changes the limit
    fdtd.check(scene, settings(dx=dx))
    with pytest.raises(ConfigError):
        fdtd.check(scene, settings(dx=dx, dt=0.9 * limit, c=1.2))


def test_check_rejects_bad_dx():
    scene = box(2, (1, 1), 0.1)
    for dx in (0.3, 0.6):          # 1 / 0.3 is not an integer; 0.6 > L / 2
        with pytest.raises(ConfigError) as err:
            fdtd.check(scene, settings(dx=dx))
        assert err.value.key == "fdtd.dx"


def _noise_run(dim, frac, steps):
    """A periodic box started from white noise, stepped at frac x the CFL limit."""
    n = {1: 64, 2: 32, 3: 16}[dim]
    dx = 1.0 / n
    dt = frac * fdtd.cfl_limit(dim, dx, 1.0)
    p0 = np.random.default_rng(0).standard_normal(n ** dim)
    return fdtd.solve((0.0,) * dim, (1.0,) * dim, dx, dt, 1.0, 1.0, walls_all(dim, "periodic"),
                      p_init=p0, times=[steps * dt * (1 - 1e-9)], guard_interval=100)


@pytest.mark.parametrize("dim,above,steps", [(1, 1.02, 2000), (2, 1.2, 5000), (3, 1.2, 5000)])
def test_the_stated_cfl_limit_is_the_real_one(dim, above, steps):
    # just below the limit: bounded, the energy only decays
    sol = _noise_run(dim, 0.98, steps)
    e = sol.diagnostics["acoustic_energy"].to_numpy()
    assert sol.steps == steps and e.max() <= e[0] * (1 + 1e-12)
    # above it: the guard stops the run (von Neumann amplitude growth per step: 1-D 8 % at
    # 1.02x, 2-D / 3-D 3e-3 at 1.2x, i.e. blow-up within a few thousand steps)
    with pytest.raises(UnstableRunError) as err:
        _noise_run(dim, above, steps)
    assert "CFL limit" in str(err.value) and "step" in str(err.value)
    assert err.value.partial.steps < steps


def test_guard_writes_what_was_recorded_and_marks_the_run_unstable(tmp_path, monkeypatch):
    scene = load_scene(PISTON_TOML)
    monkeypatch.setitem(fdtd.CFL, 1, 2.0)           # let check() pass an unstable step
    dt = 1.2 * 1e-3 / scene.medium.c
    with pytest.raises(UnstableRunError) as err:
        fdtd.run(scene, settings(dx=1e-3, dt=dt, guard_interval=10), out_dir=tmp_path)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "unstable" and "worst node" in meta["message"]
    assert meta["cost"]["steps"] == err.value.partial.steps
    assert (tmp_path / "probes.csv").exists() and (tmp_path / "diagnostics.csv").exists()


# ------------------------------------------------------------------ (e) numba vs numpy

MIXED = [
    (1, {"x_lower": "piston", "x_upper": "rigid"}),
    (2, {"x_lower": "rigid", "x_upper": "piston", "y_lower": "periodic", "y_upper": "periodic"}),
    (3, {"x_lower": "periodic", "x_upper": "periodic", "y_lower": "piston", "y_upper": "rigid",
         "z_lower": "rigid", "z_upper": "piston"}),
]


@pytest.mark.parametrize("dim,walls", MIXED)
@pytest.mark.parametrize("direction", [0, 1])
def test_numba_step_matches_numpy_reference(dim, walls, direction):
    grid, kinds = fdtd.make_grid((0.0,) * dim, (1.0, 0.75, 0.5)[:dim], 0.125, walls)
    rng = np.random.default_rng(dim + 10 * direction)
    q = rng.standard_normal(grid.storage_shape(1 + dim))
    v_now, v_next = rng.standard_normal(6), rng.standard_normal(6)
    args = (0.31, 0.27, direction, grid.n, kinds, dim, v_now, v_next)
    a, b = fdtd.kernel_step(q, *args), fdtd.reference_step(q, *args)
    assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
    assert np.abs(a - q).max() > 0.1                         # it did step


# ------------------------------------------------------------------ time grid, walls

def test_snapshots_are_hit_exactly_and_match_the_exact_solution():
    times = [0.0, 0.1234, 0.5, 0.77]
    scene = box(1, (2,), 0.9, snapshots=times)
    dx = 1.0 / 64
    result = fdtd.run(scene, settings(dx=dx))
    assert [s.t for s in result.snapshots] == times
    dt = 0.5 * dx                                         # half the 1-D limit, c = 1
    intervals = np.diff([0.0] + times + [0.9])
    assert result.cost["steps"] == sum(int(np.ceil(d / dt - 1e-9)) for d in intervals)
    assert result.probes is not None and result.probes["t"].iloc[-1] == pytest.approx(0.9)
    first = result.snapshots[0]
    np.testing.assert_allclose(first.p, exact.pressure(scene, first.x, 0.0), atol=1e-14)
    for snap in result.snapshots:
        assert np.abs(snap.p - exact.pressure(scene, snap.x, snap.t)).max() < 1e-2
        assert np.abs(snap.v[[0, -1], 0]).max() == 0.0     # rigid walls: v_n = 0 at the nodes


def test_piston_cannot_drive_a_periodic_axis():
    with pytest.raises(ConfigError) as err:
        fdtd.solve((0.0,), (1.0,), 0.1, 0.05, 1.0, 1.0,
                   {"x_lower": "piston", "x_upper": "periodic"}, {"x_lower": lambda t: 1.0},
                   times=[0.1])
    assert "periodic" in str(err.value)
