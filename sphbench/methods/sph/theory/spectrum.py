"""Linear stability of the SPH rest state: eigenvalues of the semi-discrete system.

The Jacobian of the solver's own rates (`solver.ParticleSystem.evaluate`, walls and all) about
the rest state, by central differences, and its eigenvalues: max Re(lambda) > 0 means the rest
state itself is unstable; max |Im(lambda)| = omega_max bounds the default (verlet) time step
(omega_max dt < 2). Why (density jumps between [[media]]) and what was measured:
docs/sph-rest-spectrum.md.

The von Neumann amplification factor of each integrator (`amplification`): the linear map of
one step of the solver's own step function (`solver.STEPS`) on the deviations from rest, with
the rates replaced by J, and its spectral radius |g|. `python -m
sphbench.methods.sph.theory.spectrum` prints the table of docs/sph-integrators.md.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

MAX_UNKNOWNS = 4000     # the Jacobian is dense: (2 dim + 2) N columns of RHS evaluations


def rest_jacobian(scene, settings, rel_step=1e-7):
    """Jacobian of the SPH rates about the scene's rest state (fields of `initial` ignored),
    over the movable particles' (x, v, rho, u); returns (J, state names)."""
    from ..particles import FIXED
    from ..solver import ParticleSystem
    st = dict(settings)
    st.setdefault("dt_used", float("nan"))
    sysm = ParticleSystem(scene, st)
    P = sysm.parts
    dim, n = scene.dim, P.n
    if (2 * dim + 2) * n > MAX_UNKNOWNS:
        raise ValueError(f"{(2 * dim + 2) * n} unknowns: at most {MAX_UNKNOWNS} (a small scene)")
    prop = scene.medium_properties(P.x)
    rho0, u0 = prop["rho0"], prop["u0"]
    free = P.kind != FIXED
    y0 = np.concatenate([P.x.ravel(), np.zeros(n * dim), rho0, u0])
    s = settings["spacing"]
    scale = np.concatenate([np.full(n * dim, s), np.full(n * dim, np.sqrt(scene.medium.p0
                                                                           / rho0.min())),
                            rho0, u0]) * rel_step

    def rates(y):
        x = y[:n * dim].reshape(n, dim).copy()
        v = y[n * dim:2 * n * dim].reshape(n, dim).copy()
        rho, u = y[2 * n * dim:2 * n * dim + n].copy(), y[2 * n * dim + n:].copy()
        drho, acc, du = sysm.evaluate(x, v, rho, u, 0.0)
        v[~free] = 0.0
        acc[~free] = 0.0
        drho, du = np.where(free, drho, 0.0), np.where(free, du, 0.0)
        return np.concatenate([v.ravel(), acc.ravel(), drho, du])

    keep = np.concatenate([np.repeat(free, dim), np.repeat(free, dim), free, free])
    cols = np.flatnonzero(keep)
    J = np.empty((len(cols), len(cols)))
    for k, c in enumerate(cols):
        e = np.zeros_like(y0)
        e[c] = scale[c]
        J[:, k] = ((rates(y0 + e) - rates(y0 - e)) / (2 * scale[c]))[cols]
    return J


def rest_spectrum(scene, settings, dt=None):
    """{'growth': max Re(lambda) [1/s], 'omega_max': max |Im(lambda)| [1/s],
    'dt_stable': 2 / omega_max [s] (the verlet step's limit; the leapfrog step has none),
    'step_radius': spectral radius of one leapfrog step of dt (default: the solver's, half the
    stability limit)} of the rest state (module docstring)."""
    J = rest_jacobian(scene, settings)
    lam = scipy.linalg.eigvals(J)
    omega = float(np.max(np.abs(lam.imag)))
    return {"growth": float(np.max(lam.real)), "omega_max": omega,
            "dt_stable": 2.0 / omega if omega > 0 else float("inf"),
            "step_radius": _step_radius(J, lam, scene, settings, dt)}


def step_radius(scene, settings, dt=None):
    """Spectral radius of one leapfrog step of dt (default: the solver's) on the linearised
    rates about the rest state; > 1: that mode grows by it per step."""
    J = rest_jacobian(scene, settings)
    return _step_radius(J, scipy.linalg.eigvals(J), scene, settings, dt)


class _LinearRates:
    """Stands in for `solver.ParticleSystem` in a step function: the rates are J times the
    deviation (x, v, rho, u) from rest; walls and periodic wraps do nothing to deviations."""

    def __init__(self, J, keep, n, dim):
        self.J, self.keep, self.n, self.dim = J, keep, n, dim

    def evaluate(self, x, v, rho, u, t, part=0):
        n, nx = self.n, self.n * self.dim
        y = np.concatenate([x.ravel(), v.ravel(), rho, u])
        r = np.zeros_like(y)
        r[self.keep] = self.J @ y[self.keep]
        acc = r[nx:2 * nx].reshape(n, self.dim).copy()
        drho, du = r[2 * nx:2 * nx + n].copy(), r[2 * nx + n:].copy()
        if part == 1:
            acc[:] = 0.0
        elif part == 2:
            drho[:], du[:] = 0.0, 0.0
        return drho, acc, du

    def wrap_periodic(self, x):
        pass

    def impose_walls(self, x, v, t):
        pass


def step_matrix(J, free, dim, dt, integrator):
    """The matrix of one step of `solver.STEPS[integrator]` with the linear rates J (over the
    movable particles' x, v, rho, u, as `rest_jacobian`) on the state (x, v, rho, u) and the
    stored rates (acc, drho, du) of the movable particles: the step function run on each unit
    vector."""
    from ..solver import STEPS, _StepBuffers
    n = free.size
    keep = np.concatenate([np.repeat(free, dim), np.repeat(free, dim), free, free])
    sysm = _LinearRates(J, keep, n, dim)
    # state layout: x (n dim), v (n dim), rho (n), u (n), acc (n dim), drho (n), du (n)
    mask = np.concatenate([keep, np.repeat(free, dim), free, free])
    cols = np.flatnonzero(mask)
    nx = n * dim
    cut = np.cumsum([nx, nx, n, n, nx, n])
    step = STEPS[integrator]
    movable = free.copy()
    buf = _StepBuffers(np.zeros((n, dim)), np.zeros(n), np.zeros(n))
    M = np.empty((len(cols), len(cols)))
    for k, c in enumerate(cols):
        e = np.zeros(mask.size)
        e[c] = 1.0
        x, v, rho, u, acc, drho, du = np.split(e, cut)
        x, v, acc = (a.reshape(n, dim).copy() for a in (x, v, acc))
        rho, u, drho, du = rho.copy(), u.copy(), drho.copy(), du.copy()
        drho, acc, du = step(sysm, x, v, rho, u, (drho, acc, du), dt, 0.0, movable, buf)
        M[:, k] = np.concatenate([x.ravel(), v.ravel(), rho, u, acc.ravel(), drho, du])[cols]
    return M


def amplification(scene, settings, dts, integrators=None):
    """|g| = spectral radius of one step of each integrator (default: all of `solver.STEPS`)
    at each dt, on the linearised rates about rest; rows {integrator, dt, omega_max_dt,
    g_max}. |g| <= 1: every mode of the lattice stays bounded; > 1: the fastest-growing one
    grows by that factor per step. 'two-step' is the candidate y+ = y- + 2 dt F(y), from J's
    eigenvalues (roots of g^2 - 2 z g - 1 = 0, z = lambda dt): not one of the solver's."""
    from ..particles import FIXED
    from ..solver import STEPS
    st = dict(settings)
    st.setdefault("dt_used", float("nan"))
    J = rest_jacobian(scene, st)
    lam = scipy.linalg.eigvals(J)
    omega = float(np.max(np.abs(lam.imag)))
    from ..solver import ParticleSystem
    free = ParticleSystem(scene, st).parts.kind != FIXED
    rows = []
    for name in integrators or list(STEPS) + ["two-step"]:
        for dt in dts:
            if name == "two-step":
                z = lam * dt
                roots = np.stack([z + np.sqrt(z * z + 1), z - np.sqrt(z * z + 1)])
                g = float(np.abs(roots).max())
            else:
                g = float(np.abs(scipy.linalg.eigvals(
                    step_matrix(J, free, scene.dim, dt, name))).max())
            rows.append({"integrator": name, "dt": dt, "omega_max_dt": omega * dt, "g_max": g})
    return rows


def _step_radius(J, lam, scene, settings, dt):
    """The step acts on the state y and the stored rates F (see the module docstring): kick
    w1 = w + dt/2 F, drift x += dt v1, F' = rates(x, w1 + dt/2 F), kick w2 = w1 + dt/2 F'
    (w = v, rho, u)."""
    from ..solver import stability_limit
    dt = 0.5 * stability_limit(scene, settings) if dt is None else float(dt)
    N = J.shape[0]
    nx = N // 2 - N // (2 * scene.dim + 2)    # x block: dim per particle, as v
    G = J.copy()
    G[:nx] = 0.0                              # stored rates: acc, drho, du (x moves by drift)
    if np.abs(G[:, :nx]).max() <= 1e-9 * np.abs(G).max():
        # rates independent of x (background subtraction at rest): per eigenvalue mu of J the
        # step is the 2 x 2 map (w, F) -> (w + dt/2 F + dt/2 mu (w + dt F), mu (w + dt F))
        mu = lam[:, None, None]
        one = np.ones_like(mu)
        step = np.block([[one + 0.5 * dt * mu, 0.5 * dt * one + 0.5 * dt * dt * mu],
                         [mu, dt * mu]])
        return float(np.abs(np.linalg.eigvals(step)).max())
    eye, zero = np.eye(N), np.zeros((N, N))
    drift = eye.copy()
    drift[:nx, nx:2 * nx] = dt * np.eye(nx)
    y1 = np.hstack([drift, 0.5 * dt * drift])          # kick with F_n, then drift
    f1 = G @ (y1 + np.hstack([zero, 0.5 * dt * eye]))   # rates at the predicted state
    step = np.vstack([y1 + 0.5 * dt * f1, f1])
    return float(np.abs(scipy.linalg.eigvals(step)).max())


def amplification_table(n=6, dim=2, h_over_s=4.0 / 3.0, fractions=(0.5, 0.9, 1.0, 2.0, 4.0, 4.5,
                                                                      5.0), alpha=0.0):
    """Markdown table of |g| per integrator against dt / stated limit on a rigid box of n^dim
    particles (mirror walls, background subtraction, cubic spline, the paper's gas): the
    table of docs/sph-integrators.md."""
    from ....scene import scene_from_dict
    from ....settings import resolve
    from ..solver import stability_limit
    L = 0.02
    scene = scene_from_dict({
        "scene": {"name": "rest-box", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [L] * dim},
        "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 253300.0},
        "initial": {"profile": "rest"},
        "walls": {f"{a}_{e}": "rigid" for a in "xyz"[:dim] for e in ("lower", "upper")},
        "time": {"end": 1e-6}}, "<amplification>")
    s = L / n
    st = resolve("sph", [("<amplification>", {"spacing": s, "h": h_over_s * s, "alpha": alpha,
                                              "background_pressure": True})])
    limit = stability_limit(scene, st)
    rows = amplification(scene, st, [f * limit for f in fractions])
    names = list(dict.fromkeys(r["integrator"] for r in rows))
    omega_dt = [r["omega_max_dt"] for r in rows[:len(fractions)]]
    head = ["dt / stated limit", *[f"{f:g}" for f in fractions]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
             "| omega_max dt | " + " | ".join(f"{w:.3f}" for w in omega_dt) + " |"]
    for name in names:
        g = [r["g_max"] for r in rows if r["integrator"] == name]
        lines.append(f"| {name} | " + " | ".join(_fmt_g(v) for v in g) + " |")
    return (f"{dim}-D rigid box, {n}^{dim} particles, h/s = {h_over_s:.4g}, alpha = {alpha:g}, "
            f"stated limit {limit:.4g} s; max |g| over the modes:\n\n" + "\n".join(lines))


def _fmt_g(g):
    """|g| as its distance from 1 (what matters over thousands of steps)."""
    d = g - 1.0
    if abs(d) < 1e-12:
        return f"1 {'+' if d >= 0 else '-'} {abs(d):.0e}"
    return f"{g:.6g}" if abs(d) < 1e-2 else f"{g:.4g}"


if __name__ == "__main__":     # python -m sphbench.methods.sph.theory.spectrum
    print(amplification_table())
    print()
    print(amplification_table(alpha=1.0, fractions=(0.5, 0.9, 1.0)))
