"""From a particle set to its rates: cell sort, per-particle precomputation, compiled sums."""
from __future__ import annotations

import numpy as np

from .neighbours import cell_coords, counting_sort, grid_for
from .rhs import CELL_DIV


def pair_rates(rhs, x, v, rho, p, m, n_active, *, h, kappa, sig, p0, gamma, alpha, beta, eta2,
               terms):
    """Rates of the first `n_active` particles; the rest (ghosts) only act as neighbours.

    Returns drho (n,), acc (n, dim), du (n,) in the input order, and the number of
    (directed) neighbour pairs evaluated.
    """
    origin, inv, ncell = grid_for(x, kappa * h / CELL_DIV)
    cc = cell_coords(x, origin, inv, ncell)
    order, cell_start = counting_sort(cc, ncell)
    xs = np.ascontiguousarray(x[order])
    vs = np.ascontiguousarray(v[order])
    rhos, ps = rho[order], p[order]
    # per-particle terms outside the pair loop
    Pe = ps / rhos**2
    Pm = (ps - p0) / rhos**2 if terms.background_pressure else Pe
    cs = np.sqrt(gamma * ps / rhos) if terms.artificial_viscosity else rhos
    active = order < n_active
    total, dim = xs.shape
    drho_s, du_s = np.zeros(total), np.zeros(total)
    acc_s = np.zeros((total, dim))
    npairs = np.zeros(total, dtype=np.int64)
    rhs(xs, vs, rhos, Pm, Pe, cs, m[order], active, cc[order], cell_start, ncell, h, kappa, sig,
        alpha, beta, eta2, drho_s, acc_s, du_s, npairs)
    real = order[active]
    drho, du = np.empty(n_active), np.empty(n_active)
    acc = np.empty((n_active, dim))
    drho[real], du[real], acc[real] = drho_s[active], du_s[active], acc_s[active]
    return drho, acc, du, int(npairs.sum())
