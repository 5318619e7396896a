"""Conservation laws of the SPH solver over 1000 steps.

Tolerances (stated, checked):
- mass: the particle masses never change, so the total is exact (to round-off);
- momentum in a periodic box (no wall acts): the pair forces are antisymmetric, so the total
  stays at round-off, |P| <= 1e-10 * sum(m |v|);
- total energy sum m (u + v^2/2) in a closed box: the integrator's error, relative to the
  largest kinetic energy of the run, below 2 % in 1-D (h/s = 1.3) and 5 % in 2-D (h/s = 1.2;
  measured with the leapfrog 1.3 % and 3.5 %, with the default verlet 0.53 % and 1.2 %) at
  dt = 5e-7 s, and falling at least 3.5x when dt halves (second order or better; measured
  ~8x with either). The largest kinetic energy is the scale because the total is ~1e9
  times larger (internal energy); a run whose kinetic energy grows (lattice instability) is
  stopped by the guard instead;
- with background-pressure subtraction the momentum equation drops the p0 terms that the
  energy equation keeps, so the conserved quantity is E + p0 * sum(m / rho) (the work against the
  background): checked the same way, below 5 % (1-D) and 10 % (2-D) at dt = 5e-7 s (measured 3.2 %
  and 6.1 % with the leapfrog, 0.52 % and 0.99 % with verlet), falling ~8x per halving of dt.
"""
import numpy as np
import pytest

from sphbench.methods.sph import solver
from sph_helpers import box_scene, sph_settings

# Hand-made scenes here are formula and scheme checks (some with a slow gas or a large
# amplitude to keep numbers simple); the nonlinearity estimate rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")


def _energy_error(dim, walls, dt, bg=False):
    steps = int(round(1000 * 5e-7 / dt))
    # 2-D full pressure at h/s = 1.3 is the unstable lattice (test_sph_stability.py): use 1.2
    h = 1.2e-3 if (dim == 2 and not bg) else 1.3e-3
    r = solver.run(box_scene(dim, walls, steps=steps, dt=dt),
                   sph_settings(h=h, dt=dt, background_pressure=bg, guard_interval=10))
    d = r.diagnostics
    E = d.total_energy.to_numpy()
    if bg:
        E = E + 101320.0 * d.volume.to_numpy()
    return np.max(np.abs(E - E[0])) / d.kinetic_energy.max(), r


@pytest.mark.parametrize("dim,bg,tol", [(1, False, 0.02), (2, False, 0.05),
                                        (1, True, 0.05), (2, True, 0.1)])
def test_total_energy_in_closed_box(dim, bg, tol):
    err, r = _energy_error(dim, "rigid", 5e-7, bg)
    assert r.cost["steps"] == 1000
    assert err < tol
    err_half, _ = _energy_error(dim, "rigid", 2.5e-7, bg)
    assert err_half < err / 3.5
    d = r.diagnostics
    assert np.all(d.mass.to_numpy() == d.mass.iloc[0])


# In 2-D, full pressure on a square lattice is unstable for h/s = 1.3 (a transverse lattice mode
# grows from step ~800; tests/test_sph_stability.py pins it), so that case runs at h/s = 1.2.
@pytest.mark.parametrize("dim,bg,h", [(1, False, 1.3e-3), (1, True, 1.3e-3),
                                      (2, False, 1.2e-3), (2, True, 1.3e-3)])
def test_momentum_in_periodic_box(dim, bg, h):
    profile = {"profile": "gaussian_velocity", "amplitude": [0.3, -0.2][:dim],
               "center": [0.008] * dim, "width": 0.003}
    r = solver.run(box_scene(dim, "periodic", profile=profile),
                   sph_settings(h=h, background_pressure=bg, guard_interval=50))
    d = r.diagnostics
    scale = d.mass.iloc[0] * 0.3
    mom = d[[c for c in d.columns if c.startswith("momentum_")]].to_numpy()
    assert r.cost["steps"] == 1000
    assert np.max(np.abs(mom - mom[0])) <= 1e-10 * scale
    assert np.max(np.abs(mom[0])) > 1e-3 * scale   # the box does carry momentum


def test_artificial_viscosity_conserves_total_energy_and_dissipates_motion():
    """Monaghan viscosity turns kinetic into internal energy: the total stays (leapfrog error
    only: measured 0.13 % of the initial kinetic energy over 2000 steps; the bound is the
    leapfrog's, pinned here: verlet's is 0.60 %) while the motion decays to ~2 % of its start
    (no viscosity: ~50 %, the energy moving between kinetic and internal forms)."""
    profile = {"profile": "gaussian_velocity", "amplitude": [2.0], "center": [0.008],
               "width": 0.002}
    late = {}
    for alpha in (0.0, 1.0):
        r = solver.run(box_scene(1, "rigid", profile=profile, steps=2000),
                       sph_settings(alpha=alpha, beta=2.0 * alpha, guard_interval=10,
                                    integrator="leapfrog"))
        d = r.diagnostics
        ke = d.kinetic_energy.to_numpy()
        late[alpha] = ke[-50:].mean() / ke[0]     # the last quarter of the run
        if alpha > 0:
            E = d.total_energy.to_numpy()
            assert np.max(np.abs(E - E[0])) < 5e-3 * ke[0]
    assert late[1.0] < 0.05 and late[0.0] > 0.3
