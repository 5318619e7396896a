"""Linear stability of the SPH rest state: eigenvalues of the semi-discrete system.

The Jacobian of the solver's own rates (`solver.ParticleSystem.evaluate`, walls and all) about
the rest state, by central differences, and its eigenvalues: max Re(lambda) > 0 means the rest
state itself is unstable; max |Im(lambda)| = omega_max bounds the leapfrog's time step
(omega_max dt < 2). Why (density jumps between [[media]]) and what was measured:
docs/sph-rest-spectrum.md.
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
    'dt_leapfrog': 2 / omega_max [s], 'step_radius': spectral radius of one solver step of dt
    (default: the solver's, half the stability limit)} of the rest state (module docstring)."""
    J = rest_jacobian(scene, settings)
    lam = scipy.linalg.eigvals(J)
    omega = float(np.max(np.abs(lam.imag)))
    return {"growth": float(np.max(lam.real)), "omega_max": omega,
            "dt_leapfrog": 2.0 / omega if omega > 0 else float("inf"),
            "step_radius": _step_radius(J, lam, scene, settings, dt)}


def step_radius(scene, settings, dt=None):
    """Spectral radius of one solver step of dt (default: the solver's) on the linearised
    rates about the rest state; > 1: that mode grows by it per step."""
    J = rest_jacobian(scene, settings)
    return _step_radius(J, scipy.linalg.eigvals(J), scene, settings, dt)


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
