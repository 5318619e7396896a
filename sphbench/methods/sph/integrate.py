"""Leapfrog updates as compiled loops: one pass per update instead of numpy temporaries
(at 10^4 particles the numpy form cost as much as the pair sums' second thread saves)."""
from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def kick(v, rho, u, acc, drho, du, half):
    """v, rho, u += half * (acc, drho, du), in place."""
    n, dim = v.shape
    for i in range(n):
        for d in range(dim):
            v[i, d] += half * acc[i, d]
        rho[i] += half * drho[i]
        u[i] += half * du[i]


@nb.njit(cache=True)
def drift(x, v, dt, movable):
    """x += dt * v for the particles that move (not the fixed layers)."""
    n, dim = x.shape
    for i in range(n):
        if movable[i]:
            for d in range(dim):
                x[i, d] += dt * v[i, d]


@nb.njit(cache=True)
def predict(v, rho, u, acc, drho, du, half, vp, rhop, up):
    """(vp, rhop, up) = (v, rho, u) + half * rates: the state at the end of the step, for the
    rates there."""
    n, dim = v.shape
    for i in range(n):
        for d in range(dim):
            vp[i, d] = v[i, d] + half * acc[i, d]
        rhop[i] = rho[i] + half * drho[i]
        up[i] = u[i] + half * du[i]


@nb.njit(cache=True)
def max_displacement(x, x0):
    """Largest |x_i - x0_i| (the neighbour list's validity test, without temporaries)."""
    n, dim = x.shape
    most = 0.0
    for i in range(n):
        r2 = 0.0
        for d in range(dim):
            t = x[i, d] - x0[i, d]
            r2 += t * t
        if r2 != r2:           # a non-finite position: the caller must know
            return np.nan
        most = max(most, r2)
    return most ** 0.5
