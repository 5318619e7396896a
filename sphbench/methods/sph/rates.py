"""From a particle set to its rates: cell sort, per-particle precomputation, compiled sums."""
from __future__ import annotations

import functools

import numba as nb
import numpy as np

from .neighbours import cell_sort
from .rhs import CELL_DIV, PARALLEL_MIN, record_columns


_scratch = {}


def _work(name, shape, dtype=np.float64):
    """A work array kept between calls of the same size: a fresh array of tens of MB costs its
    page faults again on every evaluation."""
    a = _scratch.get(name)
    if a is None or a.shape != shape or a.dtype != dtype:
        a = _scratch[name] = np.empty(shape, dtype)
    return a


@functools.lru_cache(maxsize=None)
def _helpers(par):
    """Gather and scatter, threaded or not: on small sets a parallel launch costs more than the
    loop, and far more while other processes hold the cores."""
    PAR = bool(par)

    @nb.njit(parallel=PAR, cache=True)
    def gather(order, n_active, x, v, rho, p, m, p0, gamma, cols, xs, rec, active):
        """Inputs in cell order: positions, activity, and the packed per-particle record with
        the terms made outside the pair loop (P = p / rho^2, (p - p0) / rho^2, sound speed)."""
        parallel_variant = PAR  # noqa: F841  (numba's cache key, see rhs._make_rhs)
        pm, pe, mc, cs, rh, width = cols
        total, dim = x.shape
        for k in nb.prange(total):
            i = order[k]
            for d in range(dim):
                xs[k, d] = x[i, d]
                rec[k, d] = v[i, d]
            r, pi = rho[i], p[i]
            rec[k, pe] = pi / r**2
            if pm != pe:
                rec[k, pm] = (pi - p0) / r**2
            rec[k, mc] = m[i]
            if cs >= 0:
                rec[k, cs] = np.sqrt(gamma * pi / r)
                rec[k, rh] = r
            active[k] = i < n_active

    @nb.njit(parallel=PAR, cache=True)
    def scatter(order, n_active, out):
        """Rates (columns drho, du, acc) back to the input order, real particles only."""
        parallel_variant = PAR  # noqa: F841
        total, width = out.shape
        dim = width - 2
        drho = np.empty(n_active)
        du = np.empty(n_active)
        acc = np.empty((n_active, dim))
        for k in nb.prange(total):
            i = order[k]
            if i < n_active:
                drho[i] = out[k, 0]
                du[i] = out[k, 1]
                for d in range(dim):
                    acc[i, d] = out[k, 2 + d]
        return drho, acc, du

    return gather, scatter


def pair_rates(rhs, x, v, rho, p, m, n_active, *, h, kappa, sig, p0, gamma, alpha, beta, eta2,
               terms, parallel=None):
    """Rates of the first `n_active` particles; the rest (ghosts) only act as neighbours.

    Returns drho (n,), acc (n, dim), du (n,) in the input order, and the number of
    (directed) neighbour pairs evaluated.
    """
    total, dim = x.shape
    par = total >= PARALLEL_MIN if parallel is None else bool(parallel)
    gather, scatter = _helpers(par)
    order, cell_start, ncell = cell_sort(x, kappa * h / CELL_DIV, par)
    cols = record_columns(dim, terms.artificial_viscosity, terms.background_pressure)
    xs, rec = _work("xs", (total, dim)), _work("rec", (total, cols[-1]))
    active = _work("active", (total,), np.bool_)
    gather(order, n_active, x, v, rho, p, m, float(p0), float(gamma), cols, xs, rec, active)
    out = _work("out", (total, dim + 2))
    npairs = _work("npairs", (total,), np.int64)
    kernel = rhs if parallel is None else (rhs.parallel if par else rhs.serial)
    kernel(xs, rec, active, cell_start, ncell, h, kappa, sig, alpha, beta, eta2, out, npairs)
    drho, acc, du = scatter(order, n_active, out)
    return drho, acc, du, int(npairs.sum())
