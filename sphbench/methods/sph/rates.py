"""From a particle set to its rates: cell sort, per-particle precomputation, compiled sums."""
from __future__ import annotations

import numba as nb
import numpy as np

from .neighbours import cell_sort
from .rhs import CELL_DIV


@nb.njit(parallel=True, cache=True)
def _gather(order, n_active, x, v, rho, p, m, p0, gamma, bg, av):
    """Per-particle inputs in cell order, with the per-particle terms made outside the pair
    loop: P = p / rho^2, (p - p0) / rho^2 and the sound speed."""
    total, dim = x.shape
    xs = np.empty((total, dim))
    vs = np.empty((total, dim))
    rhos = np.empty(total)
    Pe = np.empty(total)
    Pm = np.empty(total) if bg else Pe
    cs = np.empty(total) if av else rhos
    ms = np.empty(total)
    active = np.empty(total, dtype=np.bool_)
    for k in nb.prange(total):
        i = order[k]
        for d in range(dim):
            xs[k, d] = x[i, d]
            vs[k, d] = v[i, d]
        r, pi = rho[i], p[i]
        rhos[k] = r
        Pe[k] = pi / r**2
        if bg:
            Pm[k] = (pi - p0) / r**2
        if av:
            cs[k] = np.sqrt(gamma * pi / r)
        ms[k] = m[i]
        active[k] = i < n_active
    return xs, vs, rhos, Pm, Pe, cs, ms, active


@nb.njit(parallel=True, cache=True)
def _scatter(order, n_active, drho_s, acc_s, du_s):
    """Rates back to the input order, real particles only."""
    total, dim = acc_s.shape
    drho = np.empty(n_active)
    du = np.empty(n_active)
    acc = np.empty((n_active, dim))
    for k in nb.prange(total):
        i = order[k]
        if i < n_active:
            drho[i] = drho_s[k]
            du[i] = du_s[k]
            for d in range(dim):
                acc[i, d] = acc_s[k, d]
    return drho, acc, du


def pair_rates(rhs, x, v, rho, p, m, n_active, *, h, kappa, sig, p0, gamma, alpha, beta, eta2,
               terms):
    """Rates of the first `n_active` particles; the rest (ghosts) only act as neighbours.

    Returns drho (n,), acc (n, dim), du (n,) in the input order, and the number of
    (directed) neighbour pairs evaluated.
    """
    order, cell_start, ncell = cell_sort(x, kappa * h / CELL_DIV)
    xs, vs, rhos, Pm, Pe, cs, ms, active = _gather(
        order, n_active, x, v, rho, p, m, p0, gamma, terms.background_pressure,
        terms.artificial_viscosity)
    total, dim = xs.shape
    drho_s, du_s = np.empty(total), np.empty(total)
    acc_s = np.empty((total, dim))
    npairs = np.empty(total, dtype=np.int64)
    rhs(xs, vs, rhos, Pm, Pe, cs, ms, active, cell_start, ncell, h, kappa, sig,
        alpha, beta, eta2, drho_s, acc_s, du_s, npairs)
    drho, acc, du = _scatter(order, n_active, drho_s, acc_s, du_s)
    return drho, acc, du, int(npairs.sum())
