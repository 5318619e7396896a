"""Staggered-grid (Yee-type) leapfrog FDTD: its exact discrete energy conserved to rounding
(rigid walls, several media, periodic axes) and balanced by the pistons' discrete work,
second-order convergence on standing modes, the stated CFL limit, the numba kernel against the
numpy step, and two media against the exact R and T."""
import numpy as np
import pytest

from sphbench import exact
from sphbench.errors import ConfigError, UnstableRunError
from sphbench.exact import two_media
from sphbench.methods import fdtd_staggered as fs
from sphbench.scene import load_scene, scene_from_dict
from sphbench.settings import resolve
from test_fdtd import PISTON_TOML, ROOT, V0, box, tube, walls_all

# Hand-made scenes here are formula and scheme checks (some with a slow gas or a large
# amplitude to keep numbers simple); the nonlinearity estimate rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")

NAME = "fdtd-staggered"


def settings(**kw):
    return resolve(NAME, [("<test>", kw)])


def pulse_box(walls, media=()):
    """A 2-D box of 24 x 16 cells (c = 1 in [medium]) with an off-centre Gaussian velocity
    pulse: every mode of the grid is excited, none is a symmetric special case."""
    return scene_from_dict({
        "scene": {"name": "pulse", "dim": 2},
        "domain": {"lower": [0.0, 0.0], "upper": [1.5, 1.0]},
        "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 1.0 / 0.56},
        "media": list(media),
        "initial": {"profile": "gaussian_velocity", "amplitude": [0.3, -0.2],
                    "center": [0.55, 0.4], "width": 0.15},
        "walls": walls, "time": {"end": 120.0}, "record": {"snapshots": [120.0]}})


# ------------------------------------------------------------------ (a) exact energy

DENSE = {"name": "dense", "lower": [0.9, 0.0], "upper": [1.5, 1.0], "rho0": 4.0,
         "u0": 1.0 / 2.24}          # same p0, c = 1/2: impedance ratio 2


@pytest.mark.parametrize("walls,media", [
    (walls_all(2, "rigid"), ()),
    ({"x_lower": "rigid", "x_upper": "rigid", "y_lower": "periodic", "y_upper": "periodic"},
     (DENSE,)),
])
def test_discrete_energy_is_conserved_to_rounding(walls, media):
    # 120 time units at half the CFL limit: 5,431 steps, about 80 crossings of the box
    result = fs.run(pulse_box(walls, media), settings(dx=1.0 / 16, guard_interval=20))
    e = result.diagnostics["acoustic_energy"].to_numpy()
    assert result.cost["steps"] > 5000 and len(e) > 250
    # measured: 3e-15 (rigid), 4e-15 (two media, periodic y)
    assert np.abs(e - e[0]).max() <= 1e-12 * e[0]
    assert np.all(result.diagnostics["piston_work"] == 0.0)


def test_piston_work_balances_the_energy_change_to_rounding():
    length = 0.02
    c = (253300.0 * 1.4 * 0.4) ** 0.5
    t_end = 1.5 * length / c                 # the reflected front is half-way back
    scene = tube("x_lower", length, t_end)
    result = fs.run(scene, settings(dx=2e-4, guard_interval=5))
    d = result.diagnostics
    balance = d.acoustic_energy - d.acoustic_energy[0] - d.piston_work
    assert d.piston_work.iloc[-1] > 0.0
    assert np.abs(balance).max() <= 1e-12 * d.piston_work.iloc[-1]     # measured 8e-16
    # the plateau rho0 c V0 behind the front, doubled at the rigid end: measured 0.99991 and
    # 0.99965 of the linear values (their means, 10 cells clear of the reflected front)
    z_v0 = scene.medium.impedance * V0
    back = 2 * length - c * t_end
    snap = result.snapshots[-1]
    x = snap.x[:, 0]
    assert abs(snap.p[x > back + 10 * 2e-4].mean() / (2 * z_v0) - 1.0) < 0.01
    assert abs(snap.p[x < back - 10 * 2e-4].mean() / z_v0 - 1.0) < 0.01


# ------------------------------------------------------------------ (b) convergence

# t_end avoids the extrema of cos(omega t), where the phase error would cancel to first order
CONVERGENCE = [(1, (1,), "rigid", (16, 32, 64)), (2, (1, 1), "rigid", (16, 32, 64)),
               (3, (1, 1, 1), "rigid", (8, 16, 32)), (2, (2, 2), "periodic", (16, 32, 64))]


@pytest.mark.parametrize("dim,mode,walls,sizes", CONVERGENCE)
def test_second_order_convergence_on_a_standing_mode(dim, mode, walls, sizes):
    scene = box(dim, mode, t_end=0.77, walls=walls)
    errors = []
    for n in sizes:
        snap = fs.run(scene, settings(dx=1.0 / n)).snapshots[-1]
        errors.append(np.abs(snap.p - exact.pressure(scene, snap.x, snap.t)).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # measured: 2.00 2.01 (1-D), 1.98 2.00 (2-D), 1.95 1.98 (3-D), 1.93 1.98 (periodic)
    assert np.all((orders > 1.9) & (orders < 2.1)), (errors, orders)
    assert errors[-1] < 2e-3


def test_velocity_snapshot_is_time_centred_and_second_order():
    # mode (1,) of the unit pipe: u = A / (rho c) sin(pi x) sin(omega t)
    scene = box(1, (1,), t_end=0.77)
    errors = []
    for n in (32, 64):
        snap = fs.run(scene, settings(dx=1.0 / n)).snapshots[-1]
        ue = exact.velocity(scene, snap.x, snap.t)[:, 0]
        errors.append(np.abs(snap.v[:, 0] - ue).max() / np.abs(ue).max())
    assert errors[1] < 2e-3 and 3.5 < errors[0] / errors[1] < 4.5, errors


# ------------------------------------------------------------------ (c) stability limit

@pytest.mark.parametrize("dim", [1, 2, 3])
def test_check_rejects_dt_above_the_cfl_limit(dim):
    scene = box(dim, (1,) * dim, 0.1)
    dx = 1.0 / 16
    limit = dx / (scene.medium.c * np.sqrt(dim))
    fs.check(scene, settings(dx=dx, dt=0.99 * limit))
    with pytest.raises(ConfigError) as err:
        fs.check(scene, settings(dx=dx, dt=1.01 * limit))
    assert err.value.key == f"{NAME}.dt" and "CFL limit" in str(err.value)
    fs.check(scene, settings(dx=dx))                     # the default: half the limit


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_the_stated_cfl_limit_is_the_real_one(dim):
    n = {1: 64, 2: 24, 3: 8}[dim]
    dx = 1.0 / n

    def noise_run(frac, steps=1000):
        dt = frac * fs.cfl_limit(dim, dx, 1.0)
        p0 = np.random.default_rng(dim).standard_normal(n ** dim)
        return fs.solve((0.0,) * dim, (1.0,) * dim, dx, dt, 1.0, 1.0,
                        walls_all(dim, "periodic"), p_init=p0,
                        times=[steps * dt * (1 - 1e-12)], guard_interval=50)
    sol = noise_run(0.999)                 # at the limit: bounded, the energy kept
    e = sol.diagnostics["acoustic_energy"].to_numpy()
    assert sol.steps == 1000 and np.abs(e - e[0]).max() <= 1e-11 * e[0]
    with pytest.raises(UnstableRunError) as err:   # 2 % above: the checkerboard grows 1.5x/step
        noise_run(1.02)
    assert "CFL limit" in str(err.value) and err.value.partial.steps < 1000


def test_refusals_name_the_key():
    scene = box(1, (1,), 0.1)
    with pytest.raises(ConfigError) as err:
        fs.check(scene, settings(dx=0.3))
    assert err.value.key == f"{NAME}.dx"
    media = load_scene(ROOT / "studies" / "scenes" / "two-media-z2.toml")
    with pytest.raises(ConfigError) as err:
        fs.check(media, settings(dx=1e-3, c=300.0))
    assert err.value.key == f"{NAME}.c"
    with pytest.raises(ConfigError) as err:
        fs.solve((0.0,), (1.0,), 0.1, 0.05, 1.0, 1.0,
                 {"x_lower": "piston", "x_upper": "periodic"}, {"x_lower": lambda t: 1.0},
                 times=[0.1])
    assert "periodic" in str(err.value)


# ------------------------------------------------------------------ (d) numba vs numpy

MIXED = [
    (1, {"x_lower": "piston", "x_upper": "rigid"}),
    (2, {"x_lower": "rigid", "x_upper": "piston", "y_lower": "periodic", "y_upper": "periodic"}),
    (3, {"x_lower": "periodic", "x_upper": "periodic", "y_lower": "piston", "y_upper": "rigid",
         "z_lower": "rigid", "z_upper": "piston"}),
]


@pytest.mark.parametrize("dim,walls", MIXED)
def test_numba_step_matches_numpy_reference(dim, walls):
    grid, kinds = fs.make_grid((0.0,) * dim, (1.0, 0.75, 0.5)[:dim], 0.125, walls)
    rng = np.random.default_rng(dim)
    p = rng.standard_normal(grid.shape)
    kp = 1.0 + rng.random(grid.shape)                       # node-wise media
    u = [rng.standard_normal(grid.face_shape(a)) for a in range(dim)]
    r = [1.0 + rng.random(grid.face_shape(a)) for a in range(dim)]
    for a in range(dim):                                     # a periodic axis: face n = face 0
        if kinds[a] == fs.PERIODIC:
            w = np.moveaxis(u[a], 2 - a, 0)
            w[-1] = w[0]
    wall = rng.standard_normal(6)
    args = (p, u, kp, r, grid.n, kinds, dim, 0.07, wall)
    pa, ua, wa = fs.kernel_step(*args)
    pb, ub, wb = fs.reference_step(*args)
    assert np.abs(pa - pb).max() <= 1e-12 * np.abs(pb).max()
    for a in range(dim):
        assert np.abs(ua[a] - ub[a]).max() <= 1e-12 * np.abs(ub[a]).max()
    assert abs(wa - wb) <= 1e-12 * abs(wb) and wb != 0.0
    assert np.abs(pa - p).max() > 0.05                       # it did step


# ------------------------------------------------------------------ (e) two media

def test_two_media_reflection_and_transmission():
    scene = load_scene(ROOT / "studies" / "scenes" / "two-media-z2.toml")
    result = fs.run(scene, settings(dx=1e-4))
    m = two_media.rt_metrics(scene, result)
    # measured at 900 cells: R_err 1.9e-4, T_err 2.8e-5 (MacCormack at the same dx: 4e-5)
    assert m["R_err"] < 1e-3 and m["T_err"] < 1e-3
    e = result.diagnostics["acoustic_energy"].to_numpy()
    assert np.abs(e - e[0]).max() <= 1e-12 * e[0]


def test_piston_scene_runs_through_the_method_entry(tmp_path):
    from sphbench.result import load_result
    scene = load_scene(PISTON_TOML)
    fs.run(scene, settings(dx=1e-3), out_dir=tmp_path)
    back = load_result(tmp_path)
    assert back.meta["status"] == "ok" and back.method == NAME
    assert [s.t for s in back.snapshots] == list(scene.snapshots)
    # the plateau rho0 c V0 behind the front (the non-dissipative scheme rings behind a step,
    # so its mean is compared, 2 cm clear of the front and of the piston)
    snap = back.snapshots[-1]
    front = scene.medium.c * snap.t
    x = snap.x[:, 0]
    plateau = snap.p[(x > 0.01) & (x < front - 0.02)].mean()
    assert abs(plateau / (scene.medium.impedance * V0) - 1.0) < 0.01    # measured 0.9988
    assert np.abs(snap.p[x > front + 0.01]).max() < 0.05 * scene.medium.impedance * V0
