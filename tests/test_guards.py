"""The runtime guards of every method with a time step: a run forced past its stability limit
(check() bypassed) stops with UnstableRunError naming the step, the time and a likely cause,
marks its run directory "unstable", and keeps the snapshot it finished before the blow-up,
with finite values.

sph, fdtd and pypde blow up from the time step alone (3 x the stated limit: the guard fires at
the first or second check, steps 5-15; sph with its leapfrog, pinned here: the default verlet is
still neutral at 3 x, omega_max dt = 1.86 < 2, docs/sph-integrators.md). k-Wave's k-space-corrected scheme does not: in this
homogeneous lossless medium every mode obeys p^{n+1} - 2 cos(c|k|dt) p^n + p^{n-1} = 0, bounded
at any dt, so its stated limit 2 / (pi sqrt(d)) is an accuracy limit (checked below at 10 x the
limit: energy kept to 1e-12, no guard stop); its guard is tested by an injected growth of the
engine's state, and by an injected non-finite value.
"""
import json

import numpy as np
import pytest

from sphbench.errors import UnstableRunError
from sphbench.methods import fdtd, kwave, pypde
from sphbench.methods.sph import solver as sph
from sph_helpers import box_scene
from sphbench.settings import resolve

# Hand-made scenes here are formula and scheme checks (some with a slow gas or a large
# amplitude to keep numbers simple); the nonlinearity estimate rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")

L, DX = 0.02, 1e-3
GUARD = 5
FORCE = 3.0                  # dt = FORCE x the stated limit


def pulse_box(dim, snaps, t_end):
    return box_scene(dim, "rigid", length=L, t_end=t_end, snapshots=snaps)


def _check_stopped_run(out_dir, err, first_t, cause):
    msg = str(err.value)
    meta = json.loads((out_dir / "meta.json").read_text())
    assert meta["status"] == "unstable" and meta["message"] == msg
    steps = meta["cost"]["steps"]
    assert steps > 0
    assert f"step {steps}" in msg and "t = " in msg
    assert cause in msg, msg
    # only the snapshot finished before the failure, readable and finite
    assert [s["t"] for s in meta["snapshots"]] == [pytest.approx(first_t)]
    with np.load(out_dir / meta["snapshots"][0]["file"]) as z:
        assert float(z["t"]) == pytest.approx(first_t)
        for key in ("p", "v", "x"):
            assert z[key].size and np.all(np.isfinite(z[key]))
    assert (out_dir / "diagnostics.csv").exists()
    return msg, meta


# method, settings, stated limit (from the method's exports), text of the likely cause
def _sph(scene):
    st = resolve("sph", [("t", {"spacing": DX, "h": 1.3 * DX, "guard_interval": GUARD,
                                "integrator": "leapfrog"})])
    return st, sph.stability_limit(scene, st), "likely causes: time step"


def _fdtd(scene):
    st = resolve("fdtd", [("t", {"dx": DX, "guard_interval": GUARD})])
    return st, fdtd.cfl_limit(scene.dim, DX, scene.medium.c), "above the CFL limit"


def _pypde(scene):
    st = resolve("pypde", [("t", {"dx": DX, "backend": "numpy", "guard_interval": GUARD})])
    return st, pypde.stability_limit(scene.dim, DX, scene.medium.c), "above the stability limit"


CASES = {"sph": (sph, _sph), "fdtd": (fdtd, _fdtd), "pypde": (pypde, _pypde)}


@pytest.mark.parametrize("method", list(CASES))
def test_guard_stops_a_run_forced_above_its_limit(method, tmp_path, monkeypatch):
    module, make = CASES[method]
    probe = pulse_box(1, [1.0], 1.0)
    st, limit, cause = make(probe)
    dt = FORCE * limit
    first, end = 2 * dt, 400 * dt            # first snapshot after 2 steps; blow-up later
    scene = pulse_box(1, [first, end], end)
    monkeypatch.setattr(module, "check", lambda scene, settings: None)   # let dt through
    st = dict(st, dt=dt)
    with pytest.raises(UnstableRunError) as err:
        module.run(scene, st, out_dir=tmp_path)
    msg, meta = _check_stopped_run(tmp_path, err, first, cause)
    assert meta["cost"]["steps"] < 400
    if method == "sph":
        assert "particle" in msg and f"limit {limit:.3g} s" in msg
    else:
        assert ("worst node" in msg) if method == "fdtd" else ("energy" in msg)
        assert f"{FORCE * (1.0 if method == 'fdtd' else 2 ** 0.5):.4g}" in msg   # c dt/dx


# ------------------------------------------------------------------ k-Wave

def _kwave_settings(**kw):
    st = dict(resolve("kwave", [("t", {"dx": DX})]))
    st.update(kw)            # guard_interval: read by kwave.run (not in the settings schema)
    return st


def test_kwave_is_bounded_far_above_its_stated_limit(monkeypatch):
    scene = pulse_box(2, [0.0, 1e-4, 2e-4], 2e-4)
    limit = kwave.cfl_limit(2) * DX / scene.medium.c
    monkeypatch.setattr(kwave, "cfl_limit", lambda dim: 100.0)   # let 10 x through check()
    with pytest.warns(UserWarning, match="exceeds pseudospectral stability limit"):
        res = kwave.run(scene, _kwave_settings(dt=10 * limit, guard_interval=1))   # k-Wave warns
    e = res.diagnostics["acoustic_energy"].to_numpy()
    assert res.cost["steps"] <= 20 and np.all(np.abs(e / e[0] - 1) < 1e-12)


@pytest.mark.parametrize("inject", ["growth", "nan"])
def test_kwave_guard_stops_an_injected_instability(inject, tmp_path, monkeypatch):
    scene = pulse_box(2, [0.0, 2e-5, 2e-4], 2e-4)
    st = _kwave_settings(guard_interval=GUARD)
    dt = kwave.time_grid(scene, kwave._dt_max(scene, st))[0]
    first_step = round(2e-5 / dt)
    real_step = kwave._Run.step

    def unstable_step(self):          # from step first_step + 1 on: the state grows x 3 a step
        out = real_step(self)
        self.n_done = getattr(self, "n_done", -1) + 1
        if self.n_done > first_step:
            sim = self.sim
            if inject == "nan":
                sim.p[(0,) * sim.p.ndim] = np.nan
            else:
                sim.p *= 3.0
                for a in range(len(sim.u)):
                    sim.u[a] *= 3.0
                for a in range(len(sim.rho_split)):
                    sim.rho_split[a] *= 3.0
        return out

    monkeypatch.setattr(kwave._Run, "step", unstable_step)
    with pytest.raises(UnstableRunError) as err:
        kwave.run(scene, st, out_dir=tmp_path)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "unstable"
    # snapshots at 0 and at 2e-5 s were finished before the first injected step
    assert [s["t"] for s in meta["snapshots"]] == [0.0, pytest.approx(2e-5)]
    msg = str(err.value)
    steps = meta["cost"]["steps"]
    assert f"step {steps}" in msg and f"t = {steps * dt:.6g} s" in msg
    assert steps > first_step and steps % GUARD == 0
    assert "Likely cause" in msg and "within k-Wave's limit" in msg
    if inject == "nan":
        assert "non-finite pressure" in msg and steps == GUARD * (first_step // GUARD + 1)
    else:
        assert "exceeds 1000 x the initial energy" in msg and "worst cell" in msg
    for entry in meta["snapshots"]:
        with np.load(tmp_path / entry["file"]) as z:
            assert np.all(np.isfinite(z["p"])) and np.all(np.isfinite(z["v"]))
    assert (tmp_path / "probes.csv").exists() and (tmp_path / "diagnostics.csv").exists()


def test_sph_runaway_particle_stops_with_the_guard_message(tmp_path):
    """A particle thrown far outside the box within one step (a disordered lattice puts one past
    a repulsive wall's plane, whose force there is huge but finite) ends the run through the
    guard, naming the particle and its position, not in the cell sort's overflow."""
    scene = pulse_box(2, [2e-4], 2e-4)
    st = resolve("sph", [("test", {"spacing": DX, "h": 1.3 * DX, "boundary": "repulsive",
                                   "disorder": 0.3, "relax_steps": 5,
                                   "background_pressure": True})])
    with pytest.raises(UnstableRunError) as err:
        sph.run(scene, st, out_dir=tmp_path)
    msg = str(err.value)
    assert "step 1 " in msg and "escaped through a x wall" in msg, msg
    x_out = float(msg.split("(x = [")[1].split(",")[0])
    assert x_out < -L     # more than a box length outside: no list could hold it
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "unstable" and meta["message"] == msg
