"""Cell-linked lists by counting sort (cell size = kernel support), and a brute-force reference."""
from __future__ import annotations

import functools

import numba as nb
import numpy as np


def grid_for(x, cell_size):
    """Origin, inverse cell size and cell counts (always 3 entries; unused axes have 1 cell)."""
    dim = x.shape[1]
    lo = x.min(axis=0) - 1e-12
    hi = x.max(axis=0) + 1e-12
    ncell = np.ones(3, dtype=np.int64)
    origin = np.zeros(3)
    origin[:dim] = lo
    ncell[:dim] = np.maximum(1, np.floor((hi - lo) / cell_size).astype(np.int64) + 1)
    return origin, 1.0 / cell_size, ncell


@nb.njit(cache=True)
def cell_coords(x, origin, inv_cell, ncell):
    n, dim = x.shape
    cc = np.zeros((n, 3), dtype=np.int64)
    for i in range(n):
        for d in range(dim):
            c = int((x[i, d] - origin[d]) * inv_cell)
            cc[i, d] = min(max(c, 0), ncell[d] - 1)
    return cc


@nb.njit(cache=True)
def counting_sort(cc, ncell):
    """Order particles by linear cell id (x fastest); returns (order, cell_start)."""
    n = cc.shape[0]
    ntot = ncell[0] * ncell[1] * ncell[2]
    counts = np.zeros(ntot + 1, dtype=np.int64)
    lin = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cc[i, 0] + ncell[0] * (cc[i, 1] + ncell[1] * cc[i, 2])
        lin[i] = c
        counts[c + 1] += 1
    for c in range(ntot):
        counts[c + 1] += counts[c]
    cell_start = counts.copy()
    fill = counts[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = lin[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, cell_start


@nb.njit(cache=True)
def count_neighbours(xs, cc_sorted, cell_start, ncell, radius):
    """Neighbours of every (sorted) particle within radius, via the cell list (for testing)."""
    n, dim = xs.shape
    out = np.zeros(n, dtype=np.int64)
    r2max = radius * radius
    for i in range(n):
        cx, cy, cz = cc_sorted[i, 0], cc_sorted[i, 1], cc_sorted[i, 2]
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= ncell[2]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= ncell[1]:
                    continue
                row = ncell[0] * (y + ncell[1] * z)
                j0 = cell_start[row + max(cx - 1, 0)]
                j1 = cell_start[row + min(cx + 1, ncell[0] - 1) + 1]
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
    """The same cells as grid_for + cell_coords + counting_sort, without the (n, 3) cell
    coordinates: (order, cell_start, ncell)."""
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


def sorted_cells(x, cell_size):
    """Sort particles into cells: (order, xs, cc_sorted, cell_start, grid)."""
    origin, inv, ncell = grid_for(x, cell_size)
    cc = cell_coords(x, origin, inv, ncell)
    order, cell_start = counting_sort(cc, ncell)
    return order, cc[order], cell_start, (origin, inv, ncell)


def neighbour_counts(x, radius):
    """Neighbour count per particle (original order) using the cell list."""
    order, cc_sorted, cell_start, (_, _, ncell) = sorted_cells(x, radius)
    counts_sorted = count_neighbours(np.ascontiguousarray(x[order]), cc_sorted, cell_start,
                                     ncell, radius)
    out = np.empty_like(counts_sorted)
    out[order] = counts_sorted
    return out


def brute_force_counts(x, radius):
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    np.fill_diagonal(d2, np.inf)
    return np.sum(d2 < radius * radius, axis=1)
