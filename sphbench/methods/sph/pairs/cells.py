"""Cell-linked lists by counting sort, and a brute-force reference to test them against."""
from __future__ import annotations

import functools

import numba as nb
import numpy as np


@nb.njit(cache=True)
def count_neighbours(xs, cc_sorted, cell_start, ncell, radius, reach):
    """Neighbours of every (sorted) particle within radius, through the cell list, with the
    solver's stencil of +-reach cells per axis (for testing the lists against brute force)."""
    n, dim = xs.shape
    out = np.zeros(n, dtype=np.int64)
    r2max = radius * radius
    ry = reach if dim >= 2 else 0
    rz = reach if dim >= 3 else 0
    for i in range(n):
        cx, cy, cz = cc_sorted[i, 0], cc_sorted[i, 1], cc_sorted[i, 2]
        for dz in range(-rz, rz + 1):
            z = cz + dz
            if z < 0 or z >= ncell[2]:
                continue
            for dy in range(-ry, ry + 1):
                y = cy + dy
                if y < 0 or y >= ncell[1]:
                    continue
                row = ncell[0] * (y + ncell[1] * z)
                j0 = cell_start[row + max(cx - reach, 0)]
                j1 = cell_start[row + min(cx + reach, ncell[0] - 1) + 1]
                for j in range(j0, j1):
                    if j == i:
                        continue
                    r2 = 0.0
                    for d in range(dim):
                        t = xs[i, d] - xs[j, d]
                        r2 += t * t
                    if r2 < r2max:
                        out[i] += 1
    return out


@nb.njit(cache=True)
def _bounds(x):
    n, dim = x.shape
    lo = np.full(dim, np.inf)
    hi = np.full(dim, -np.inf)
    for i in range(n):
        for d in range(dim):
            lo[d] = min(lo[d], x[i, d])
            hi[d] = max(hi[d], x[i, d])
    return lo, hi


@functools.lru_cache(maxsize=None)
def _cell_ids(par):
    """Linear cell id (x fastest) of every particle; threaded or not (small sets)."""
    PAR = bool(par)

    @nb.njit(parallel=PAR, cache=True)
    def cell_ids(x, origin, inv_cell, ncell):
        parallel_variant = PAR  # noqa: F841  (numba's cache key, see rhs._make_rhs)
        n, dim = x.shape
        lin = np.empty(n, dtype=np.int64)
        for i in nb.prange(n):
            c = 0
            for d in range(dim - 1, -1, -1):
                k = min(max(int((x[i, d] - origin[d]) * inv_cell), 0), ncell[d] - 1)
                c = c * ncell[d] + k
            lin[i] = c
        return lin
    return cell_ids


@nb.njit(cache=True)
def _sort_ids(lin, ntot):
    """Counting sort of cell ids: (order, cell_start), stable."""
    n = lin.shape[0]
    cell_start = np.zeros(ntot + 1, dtype=np.int64)
    for i in range(n):
        cell_start[lin[i] + 1] += 1
    for c in range(ntot):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = lin[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, cell_start


def cell_sort(x, cell_size, parallel=True):
    """Counting sort of particles into cells of `cell_size` over their bounding box (x fastest;
    axes beyond dim have one cell): (order, cell_start, ncell)."""
    dim = x.shape[1]
    lo, hi = _bounds(x)
    lo, hi = lo - 1e-12, hi + 1e-12
    ncell = np.ones(3, dtype=np.int64)
    origin = np.zeros(3)
    origin[:dim] = lo
    ncell[:dim] = np.maximum(1, np.floor((hi - lo) / cell_size).astype(np.int64) + 1)
    lin = _cell_ids(parallel)(x, origin, 1.0 / cell_size, ncell)
    order, cell_start = _sort_ids(lin, int(ncell.prod()))
    return order, cell_start, ncell


def neighbour_counts(x, radius):
    """Neighbour count per particle (original order) through the solver's cell lists
    (`cell_sort` with cells of radius / CELL_DIV and its stencil)."""
    from .rhs import CELL_DIV
    order, cell_start, ncell = cell_sort(x, radius / CELL_DIV, parallel=False)
    lin = np.repeat(np.arange(int(ncell.prod())), np.diff(cell_start))   # cell of each sorted
    cc = np.stack([lin % ncell[0], (lin // ncell[0]) % ncell[1],
                   lin // (ncell[0] * ncell[1])], axis=1)
    counts_sorted = count_neighbours(np.ascontiguousarray(x[order]), cc, cell_start, ncell,
                                     radius, CELL_DIV)
    out = np.empty_like(counts_sorted)
    out[order] = counts_sorted
    return out


def brute_force_counts(x, radius):
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    np.fill_diagonal(d2, np.inf)
    return np.sum(d2 < radius * radius, axis=1)
