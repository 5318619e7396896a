"""Linear stability of the SPH rest state: eigenvalues of the semi-discrete system.

Why: at a density jump between [[media]] the standard SPH forms (continuity density, symmetric
p/rho^2 momentum with background subtraction, full-pressure energy; `rhs.py`) weight a
neighbour by its mass m_j = rho_j s^dim, so a light particle beside heavy ones is coupled
rho2/rho1 times more stiffly than in the bulk. This module measures what that does, without
time stepping: the Jacobian J of the rates (dx/dt = v, dv/dt, drho/dt, du/dt) about the rest
state (each particle at its medium's rho0, u0; v = 0), by central differences of the solver's
own right-hand side (`solver._System.evaluate`, walls and all), and its eigenvalues.

  * max Re(lambda) > 0: the rest state itself is unstable (growth whatever the time step);
  * max |Im(lambda)| = omega_max: kick-drift-kick leapfrog is stable for omega_max dt < 2.

Measured (1-D, 60 or 120 particles alike, cubic spline, rigid walls, c1 = 376.6 m/s,
s = 1e-4 m), in units of c1 / s: uniform gas omega_max = 0.81 (h/s = 1.3); density ratio 4:
1.50, growth < 1e-15; 9: 3.50, < 1e-15; 16: 6.38, growth 1.5e-4; 100: 41.2, growth 3.7e-2.
At h/s = 2 growth appears already at ratio 2 (3.8e-4), 9 (1.1e-2) and 100 (7.1e-2). The
solver's default time step is 0.2 h / c1 = 0.26 s / c1 at h/s = 1.3, so ratio 100 also breaks
the leapfrog limit (omega_max dt = 10.7).

The solver's step (`solver.run`: kick v, rho, u with the stored rates F_n; drift; rates at
the predicted v, rho, u + dt/2 F_n; kick) is not the symplectic leapfrog for the first-order
pair (rho, v): on an oscillation of frequency omega it amplifies by about 1 + (omega dt)^4 / 8
per step (scalar model: omega dt = 0.21 -> 1.00053). `step_radius` gives the spectral radius
of that step on the linearised system. Measured: uniform gas, default dt, h/s = 1.3: 1.00053,
and a solver run from random 1e-9 m/s noise grows at 5.1e-4 per step (kinetic energy x1.6e7
over 18,900 steps); density ratio 4: 1.0080 (the grid-scale noise that grows at the
interface of the two-media-z2 scene); ratio 100: 16.1, and still 1.0125 at dt / 25.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

MAX_UNKNOWNS = 4000     # the Jacobian is dense: (2 dim + 2) N columns of RHS evaluations


def rest_jacobian(scene, settings, rel_step=1e-7):
    """Jacobian of the SPH rates about the scene's rest state (fields of `initial` ignored),
    over the movable particles' (x, v, rho, u); returns (J, state names)."""
    from .particles import FIXED
    from .solver import _System
    st = dict(settings)
    st.setdefault("dt_used", float("nan"))
    sysm = _System(scene, st)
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
    from .solver import stability_limit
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
