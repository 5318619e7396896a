"""k-Wave adapter (k-wave-python NumPy backend): standing modes of rigid boxes to rounding
error, an initial velocity against an FFT solution and against fine FDTD, the equivalence
with kspaceFirstOrder(backend="python"), the offline import, and the refusals of check()."""
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sphbench import methods
from sphbench.errors import ConfigError
from sphbench import exact
from sphbench.methods import fdtd
from sphbench.methods import kwave as K
from sphbench.result import load_result
from sphbench.scene import scene_from_dict
from sphbench.settings import resolve

# Hand-made scenes here are formula and scheme checks (some with a slow gas or a large
# amplitude to keep numbers simple); the nonlinearity estimate rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")

ROOT = Path(__file__).resolve().parents[1]
MEDIUM = {"gamma": 1.4, "rho0": 1.2, "u0": 1.0 / 0.56}       # c = 1 m/s
EXACT_TOL = 1e-12        # measured: <= 3e-15 (pressure), 1.5e-14 (velocity) relative


def _walls(dim, kinds):
    kinds = [kinds] * dim if isinstance(kinds, str) else kinds
    return {f"{a}_{e}": kinds[i] for i, a in enumerate("xyz"[:dim]) for e in ("lower", "upper")}


def standing(dim, mode, walls="rigid", t_end=1.0, snaps=(0.0, 0.25, 0.5, 1.0), probes=(),
             lines=()):
    rec = {"snapshots": list(snaps), "probes": [list(p) for p in probes],
           "lines": [dict(ln) for ln in lines]}
    return scene_from_dict({
        "scene": {"name": "mode", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [1.0 + 0.25 * a for a in range(dim)]},
        "medium": MEDIUM, "initial": {"profile": "standing_mode", "mode": list(mode),
                                      "amplitude": 1.5},
        "walls": _walls(dim, walls), "time": {"end": t_end}, "record": rec})


def gaussian_velocity(dim, walls, amplitude, center, width=0.08, t_end=0.6,
                      snaps=(0.0, 0.3, 0.6), probes=(), lines=()):
    return scene_from_dict({
        "scene": {"name": "gv", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [1.0] * dim},
        "medium": MEDIUM, "initial": {"profile": "gaussian_velocity", "center": list(center),
                                      "width": width, "amplitude": list(amplitude)},
        "walls": _walls(dim, walls), "time": {"end": t_end},
        "record": {"snapshots": list(snaps), "probes": [list(p) for p in probes],
                   "lines": [dict(ln) for ln in lines]}})


def settings(**kw):
    return resolve("kwave", [("test", kw)])


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


# =========================================================================== standing modes

def _check_standing(scene, res, amp=1.5):
    for snap in res.snapshots:
        p_ex = exact.standing_mode_pressure(snap.x, snap.t, scene)
        assert np.max(np.abs(snap.p - p_ex)) / amp < EXACT_TOL, snap.t
        v_ex = exact.standing_mode_velocity(snap.x, snap.t, scene)
        vmax = np.max(np.abs(exact.standing_mode_velocity(snap.x, 0.25 / np.pi, scene)))
        assert np.max(np.abs(snap.v - v_ex)) / vmax < EXACT_TOL, snap.t
        for k, _ in enumerate(scene.lines):
            pts = snap.extra[f"line{k}_x"]
            assert np.max(np.abs(snap.extra[f"line{k}_p"]
                                 - exact.standing_mode_pressure(pts, snap.t, scene))) / amp \
                < EXACT_TOL
    for k, pt in enumerate(scene.probes):
        hist = exact.pressure_history(scene, pt, res.probes["t"].to_numpy(), None)
        assert np.max(np.abs(res.probes[f"p_probe{k}"].to_numpy() - hist)) / amp < EXACT_TOL
    e = res.diagnostics["acoustic_energy"].to_numpy()
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-12


def test_standing_mode_in_rigid_2d_box_is_exact_to_rounding():
    scene = standing(2, (3, 2), probes=[(0.3, 0.7), (0.0, 1.25)],
                     lines=[{"start": [0.0, 0.1], "end": [1.0, 1.1], "n": 37}])
    res = K.run(scene, settings(dx=1 / 40))
    assert [s.t for s in res.snapshots] == [0.0, 0.25, 0.5, 1.0]
    assert res.meta["grid"] == [40, 50] and res.meta["grid_simulated"] == [80, 100]
    assert res.snapshots[0].x.shape == (2000, 2)
    np.testing.assert_allclose(res.snapshots[0].x[0], [1 / 80, 1 / 80])   # cell centres
    _check_standing(scene, res)
    cost = res.cost
    assert cost["dof"] == 2000 and cost["dof_simulated"] == 8000
    assert cost["steps"] == round(1.0 / res.meta["dt"]) and cost["wall_time_s"] > 0


def test_standing_mode_1d_and_mixed_rigid_periodic_box():
    s1 = standing(1, (5,), probes=[(0.0,), (0.61,)],
                  lines=[{"start": [0.0], "end": [1.0], "n": 11}])
    _check_standing(s1, K.run(s1, settings(dx=1 / 32)))
    s2 = standing(2, (1, 2), walls=["rigid", "periodic"], snaps=(0.3, 0.7), t_end=0.7)
    res = K.run(s2, settings(dx=1 / 16, interpolation="linear"))
    assert res.meta["grid_simulated"] == [32, 20] and res.meta["rigid_axes"] == ["x"]
    _check_standing(s2, res)


# =========================================================================== initial velocity

def _fft_solution(scene, x, t, n):
    """Exact periodic solution on the n^dim sample grid: p = -rho c^2 (i k . u0^) sin(wt)/w,
    v = u0 - u0_par + u0_par cos(wt), per Fourier mode (Nyquist derivative taken as 0)."""
    v0, _ = scene.initial.fields(x, scene)
    rho, c, d = scene.medium.rho0, scene.medium.c, scene.dim
    shape = (n,) * d
    k1 = 2 * np.pi * np.fft.fftfreq(n, 1.0 / n)
    k = np.meshgrid(*([k1] * d), indexing="ij")
    kd = [np.where(np.abs(kk) >= np.pi * n * (1 - 1e-12), 0.0, kk) for kk in k]
    w = c * np.sqrt(sum(kk ** 2 for kk in k))
    uh = [np.fft.fftn(v0[:, a].reshape(shape)) for a in range(d)]
    div = sum(kd[a] * uh[a] for a in range(d))
    kd2 = sum(kk ** 2 for kk in kd)
    sinc = np.where(w > 0, np.sin(w * t) / np.where(w > 0, w, 1.0), t)
    p = np.real(np.fft.ifftn(-rho * c ** 2 * 1j * div * sinc)).ravel()
    par = np.where(kd2 > 0, div / np.where(kd2 > 0, kd2, 1.0), 0.0)
    v = [np.real(np.fft.ifftn(uh[a] + kd[a] * par * (np.cos(w * t) - 1.0))).ravel()
         for a in range(d)]
    return p, np.stack(v, axis=1)


def test_initial_velocity_periodic_2d_matches_the_fft_solution():
    n = 48
    scene = gaussian_velocity(2, "periodic", [1e-3, -5e-4], [0.5, 0.45],
                              probes=[(0.3, 0.3)])
    res = K.run(scene, settings(dx=1 / n))
    assert res.meta["initial_route"] == ["u"]
    for snap in res.snapshots[1:]:
        p_ex, v_ex = _fft_solution(scene, snap.x, snap.t, n)
        assert rel(snap.p, p_ex) < EXACT_TOL             # measured ~5e-15
        assert rel(snap.v, v_ex) < EXACT_TOL
    np.testing.assert_array_equal(res.snapshots[0].p, 0.0)
    v0, _ = scene.initial.fields(res.snapshots[0].x, scene)
    assert rel(res.snapshots[0].v, v0) < EXACT_TOL
    e = res.diagnostics["acoustic_energy"].to_numpy()
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-12


def test_initial_velocity_rigid_1d_agrees_with_fine_fdtd_and_converges_to_it():
    line = {"start": [0.0], "end": [1.0], "n": 201}      # FDTD nodes at dx = 1/2000
    scene = gaussian_velocity(1, "rigid", [1e-3], [0.4], width=0.06, t_end=1.5,
                              snaps=(0.5, 1.5), probes=[(0.0,), (0.77,)], lines=[line])
    kw = K.run(scene, settings(dx=1 / 100))
    kw2 = K.run(scene, settings(dx=1 / 200))
    errs = []
    for dx in (1 / 1000, 1 / 2000):
        fd = fdtd.run(scene, resolve("fdtd", [("test", {"dx": dx})]))
        errs.append([rel(a.extra["line0_p"], b.extra["line0_p"])
                     for a, b in zip(kw.snapshots, fd.snapshots)])
    for a, b in zip(kw.snapshots, kw2.snapshots):       # k-Wave: spectrally converged
        assert rel(a.extra["line0_p"], b.extra["line0_p"]) < 1e-12
    errs = np.array(errs)                                # measured 2.8e-4, 8.5e-4 at 1/2000
    assert np.all(errs[1] < 2e-3)
    assert np.all(errs[0] / errs[1] > 3.5)               # FDTD second order towards k-Wave


# =========================================================================== engine identity

def test_stepping_equals_kspaceFirstOrder_python_backend():
    kw, _ = K._import_kwave()
    from kwave.kspaceFirstOrder import kspaceFirstOrder
    box = K.Box((0.0, 0.0), 0.05, (12, 10), (True, False))
    x = box.points()
    q = box.extend(np.exp(-np.sum((x - [0.3, 0.2]) ** 2, axis=1) / 0.1 ** 2))
    nt = 25
    run = K._Run(kw, box, "p", q, 1.0, 1.2, 0.01, nt, None)
    for _ in range(nt):
        run.step()
    kgrid = kw["kWaveGrid"](list(box.shape), [0.05, 0.05])
    kgrid.setTime(nt, 0.01)
    src = kw["kSource"]()
    src.p0 = q
    out = kspaceFirstOrder(kgrid, kw["kWaveMedium"](sound_speed=1.0, density=1.2), src,
                           kw["kSensor"](record=["p_final"]), pml_size=0, pml_alpha=0.0,
                           smooth_p0=False, backend="python", quiet=True)
    np.testing.assert_array_equal(out["p_final"], run.sim.p)


# =========================================================================== offline import

OFFLINE = textwrap.dedent("""
    import json, socket, sys
    attempts = []
    def blocked(*args, **kwargs):
        attempts.append(repr(args[1:2]))
        raise OSError("network blocked by the test")
    socket.socket.connect = blocked
    socket.socket.connect_ex = blocked
    socket.getaddrinfo = blocked
    socket.create_connection = blocked
    import sphbench
    from sphbench import methods
    from sphbench.scene import scene_from_dict
    from sphbench.settings import resolve
    mod = methods.get("kwave")
    lazy = "kwave" not in sys.modules
    scene = scene_from_dict({
        "scene": {"name": "tiny", "dim": 1}, "domain": {"lower": [0.0], "upper": [1.0]},
        "medium": {"gamma": 1.4, "rho0": 1.2, "u0": 1.0 / 0.56},
        "initial": {"profile": "standing_mode", "mode": [2], "amplitude": 1.0},
        "walls": {"x_lower": "rigid", "x_upper": "rigid"}, "time": {"end": 0.5}})
    res = mod.run(scene, resolve("kwave", [("t", {"dx": 0.0625})]))
    import urllib.request, kwave
    print(json.dumps({"lazy": lazy, "attempts": attempts, "steps": res.cost["steps"],
                      "p": res.snapshots[-1].p.tolist(), "x": res.snapshots[-1].x[:, 0].tolist(),
                      "restored": kwave.urlretrieve is urllib.request.urlretrieve}))
""")

CONTROL = textwrap.dedent("""
    import json, socket
    attempts = []
    def blocked(*args, **kwargs):
        attempts.append(1)
        raise OSError("network blocked by the test")
    socket.socket.connect = blocked
    socket.getaddrinfo = blocked
    try:
        import kwave
        ok = True
    except Exception:
        ok = False
    print(json.dumps({"ok": ok, "attempts": len(attempts)}))
""")


def _python(code):
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_imports_and_runs_with_sockets_blocked_and_imports_lazily():
    got = _python(OFFLINE)
    assert got["lazy"] and got["attempts"] == [] and got["restored"]
    assert got["steps"] > 0
    x = np.array(got["x"])
    np.testing.assert_allclose(got["p"], np.cos(2 * np.pi * x) * np.cos(np.pi), atol=1e-12)
    control = _python(CONTROL)          # a plain `import kwave` does reach for the network
    assert control["ok"] or control["attempts"] > 0


# =========================================================================== check / settings

def _piston_scene():
    return scene_from_dict({
        "scene": {"name": "tube", "dim": 1}, "domain": {"lower": [0.0], "upper": [1.0]},
        "medium": MEDIUM, "initial": {"profile": "rest"},
        "walls": {"x_lower": "piston", "x_upper": "rigid"},
        "sources": [{"type": "piston", "wall": "x_lower", "history": "step", "v0": 1e-3}],
        "time": {"end": 0.5}}, "tube.toml")


def test_check_rejects_pistons_bad_dx_large_cfl_and_incommensurate_snapshots():
    with pytest.raises(ConfigError) as err:
        K.check(_piston_scene(), settings(dx=0.1))
    assert err.value.key == "walls.x_lower" and err.value.source == "tube.toml"
    assert "k-Wave adapter supports rigid and periodic walls" in str(err.value)
    scene = standing(2, (1, 1))
    with pytest.raises(ConfigError) as err:
        K.check(scene, settings(dx=0.3))
    assert err.value.key == "kwave.dx"
    with pytest.raises(ConfigError) as err:
        K.check(scene, settings(dx=0.05, cfl=0.5))
    assert err.value.key == "kwave.cfl"
    with pytest.raises(ConfigError) as err:
        K.check(scene, settings(dx=0.05, dt=0.04))
    assert err.value.key == "kwave.dt"
    with pytest.raises(ConfigError) as err:
        K.check(standing(1, (1,), snaps=(1 / np.pi, 1.0)), settings(dx=0.05))
    assert err.value.key == "record.snapshots"
    with pytest.raises(ConfigError) as err:
        resolve("kwave", [("s.toml", {"spacing": 0.1})])
    assert err.value.key == "kwave.spacing"


def test_time_grid_hits_every_snapshot_and_run_directory_round_trips(tmp_path):
    scene = standing(1, (1,), t_end=1.0, snaps=(0.1, 0.35, 1.0))
    dt, n, at = K.time_grid(scene, 0.3 * (1 / 20))
    assert dt <= 0.015 and sorted(at) == [round(0.1 / dt), round(0.35 / dt), n]
    for step, ts in at.items():
        assert all(abs(step * dt - t) < 1e-12 for t in ts)
    res = methods.get("kwave").run(scene, settings(dx=0.05), out_dir=tmp_path / "run")
    back = load_result(tmp_path / "run")
    assert back.method == "kwave" and [s.t for s in back.snapshots] == [0.1, 0.35, 1.0]
    np.testing.assert_array_equal(back.snapshots[1].p, res.snapshots[1].p)
    assert back.cost["steps"] == n and back.meta["pml_active"] is False
