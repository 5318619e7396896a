"""Cell-linked lists by counting sort, the one traversal of a cell's stencil, the pair-list
scan built on it, the conflict-free slab schedule of the threaded pair sums, and a brute-force
reference to test them against.

Every neighbour search (the pair-list build, `count_neighbours`, the Adami wall sums) visits
the same stencil: cells of size radius / CELL_DIV, +-reach cells per existing axis, row by row
(a row: consecutive cells along x, whose particles are contiguous in cell order).
`stencil_row(k, ...)` gives the particle range of row k, in the order z, then y; the forward
half (the own row from i + 1, then the rows above) lists each pair once.
"""
from __future__ import annotations

import functools

import numba as nb
import numpy as np


CELL_DIV = 2          # cells of support / CELL_DIV: a (2 CELL_DIV + 1)^d stencil holds fewer
                      # candidates than 3^d cells of the full support (216 vs 373 in 3-D)


@nb.njit(cache=True, inline="always")
def stencil_size(reach, dim, forward):
    """Rows in the stencil of +-reach cells: all (2 reach + 1)^(dim - 1), or the forward half
    (reach + 1 rows of the own layer, from the own row up, then all rows of the reach layers
    above)."""
    ry = reach if dim >= 2 else 0
    rz = reach if dim >= 3 else 0
    if forward:
        return ry + 1 + rz * (2 * ry + 1)
    return (2 * rz + 1) * (2 * ry + 1)


@nb.njit(cache=True, inline="always")
def stencil_row(k, i, cx, cy, cz, ncell, cell_start, reach, dim, forward):
    """Particles [j0, j1) of row k of the stencil of cell (cx, cy, cz) (empty where the row
    lies outside the grid). Rows go by z, then y, both ascending; in the forward half row 0 is
    the own row, from particle i + 1 (the later particles of the cell and those to its right)."""
    ry = reach if dim >= 2 else 0
    rz = reach if dim >= 3 else 0
    wy = 2 * ry + 1
    if forward:
        if k <= ry:
            dz, dy = 0, k
        else:
            dz, dy = 1 + (k - ry - 1) // wy, (k - ry - 1) % wy - ry
    else:
        dz, dy = k // wy - rz, k % wy - ry
    nx, ny, nz = ncell[0], ncell[1], ncell[2]
    z, y = cz + dz, cy + dy
    if z < 0 or z >= nz or y < 0 or y >= ny:
        return 0, 0
    row = nx * (y + ny * z)
    j1 = cell_start[row + min(cx + reach, nx - 1) + 1]
    if forward and k == 0:
        return i + 1, j1
    return cell_start[row + max(cx - reach, 0)], j1


@nb.njit(cache=True, inline="always")
def distance2(xs, j, xi0, xi1, xi2, dim):
    """|x_i - x_j|^2 (x_i given by its coordinates), summed x, then y, then z."""
    d0 = xi0 - xs[j, 0]
    r2 = d0 * d0
    if dim >= 2:
        d1 = xi1 - xs[j, 1]
        r2 += d1 * d1
    if dim >= 3:
        d2 = xi2 - xs[j, 2]
        r2 += d2 * d2
    return r2


def pair_scan(dim, par, fill):
    """The pair-list build, serial or threaded: `fill` False sizes each particle's list, True
    writes it into the offsets made from those sizes (one scan, compiled both ways)."""
    return _make_scan(int(dim), bool(par), bool(fill))


@functools.lru_cache(maxsize=None)
def _make_scan(dim, par, fill):
    DIM, PAR, FILL = dim, par, fill
    D = CELL_DIV

    @nb.njit(parallel=PAR, cache=True)
    def scan(xs, active, cell_start, ncell, r2max, start, out):
        """Candidates of the forward half stencil (later particles of the own row, then whole
        rows above) within sqrt(r2max), with at least one active end (ghosts pair only with
        active particles): their number into out[i] (count), or the candidates themselves
        into out[start[i]:start[i + 1]] (fill)."""
        # numba's cache tells closures apart by the values their body reads: without these
        # lines the variants would share one cache entry (the first compiled)
        parallel_variant = PAR  # noqa: F841
        filling = FILL  # noqa: F841
        nx, ny, nz = ncell[0], ncell[1], ncell[2]
        for c in nb.prange(nx * ny * nz):
            cx, cy, cz = c % nx, (c // nx) % ny, c // (nx * ny)
            for i in range(cell_start[c], cell_start[c + 1]):
                act_i = active[i]
                xi0 = xs[i, 0]
                xi1 = xs[i, 1] if DIM >= 2 else 0.0
                xi2 = xs[i, 2] if DIM >= 3 else 0.0
                q = start[i] if FILL else 0
                for k in range(stencil_size(D, DIM, True)):
                    j0, j1 = stencil_row(k, i, cx, cy, cz, ncell, cell_start, D, DIM, True)
                    for j in range(j0, j1):
                        keep = (distance2(xs, j, xi0, xi1, xi2, DIM) < r2max) \
                            & (act_i | active[j])
                        if FILL:
                            if keep:
                                out[q] = j
                                q += 1
                        else:
                            q += keep
                if not FILL:
                    out[i] = q

    return scan


# ---------------------------------------------------------------- conflict-free schedule
MAX_SLABS = 256       # parallel work items per evaluation: enough to balance the threads


@nb.njit(cache=True)
def cell_slabs(ncell, dim):
    """Slabs of at least CELL_DIV cell layers along the slowest axis: a pair starting in slab
    s writes only to slabs s and s + 1, so all even slabs can run concurrently, then all odd
    ones. Returns the first cell of each slab and one past the last."""
    sa = dim - 1
    nslab = max(min(ncell[sa] // CELL_DIV, MAX_SLABS), 1)
    thick = ncell[sa] // nslab
    stride = 1
    for a in range(sa):
        stride *= ncell[a]
    bounds = np.empty(nslab + 1, dtype=np.int64)
    for s in range(nslab):
        bounds[s] = s * thick * stride
    bounds[nslab] = ncell[sa] * stride
    return bounds


TILE_ROWS = 8     # 3-D: a slab is visited in tiles of this many cell rows across y, all its
                  # z-layers each, so the rows a particle's pairs write to are still in cache
                  # (memory order alone revisits them only a whole z-layer later)


@nb.njit(cache=True)
def visit_order(cell_start, ncell, slabs, dim):
    """The order in which the sums visit the particles (all indices, each once): memory order
    in 1-D and 2-D; in 3-D, within each slab, tiles of TILE_ROWS y-rows, each over the slab's
    z-layers. Slabs keep their particle sets, so the conflict-free scheme is unchanged."""
    total = cell_start[-1]
    out = np.empty(total, dtype=np.int64)
    if dim < 3:
        for k in range(total):
            out[k] = k
        return out
    nx, ny = ncell[0], ncell[1]
    layer = nx * ny
    q = 0
    for s in range(slabs.shape[0] - 1):
        z0, z1 = slabs[s] // layer, slabs[s + 1] // layer
        for y0 in range(0, ny, TILE_ROWS):
            for z in range(z0, z1):
                for y in range(y0, min(y0 + TILE_ROWS, ny)):
                    row = nx * (y + ny * z)
                    for i in range(cell_start[row], cell_start[row + nx]):
                        out[q] = i
                        q += 1
    return out


@nb.njit(cache=True)
def count_neighbours(xs, cc_sorted, cell_start, ncell, radius, reach):
    """Neighbours of every (sorted) particle within radius, through the cell list, with the
    solver's stencil of +-reach cells per axis (for testing the lists against brute force)."""
    n, dim = xs.shape
    out = np.zeros(n, dtype=np.int64)
    r2max = radius * radius
    for i in range(n):
        cx, cy, cz = cc_sorted[i, 0], cc_sorted[i, 1], cc_sorted[i, 2]
        for k in range(stencil_size(reach, dim, False)):
            j0, j1 = stencil_row(k, i, cx, cy, cz, ncell, cell_start, reach, dim, False)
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
        parallel_variant = PAR  # noqa: F841  (numba's cache key, see pair_loop._make_scan)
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


def cell_coords(cell_start, ncell):
    """(cx, cy, cz) of the cell of every particle in cell order, (n, 3)."""
    lin = np.repeat(np.arange(int(ncell.prod())), np.diff(cell_start))
    return np.stack([lin % ncell[0], (lin // ncell[0]) % ncell[1],
                     lin // (ncell[0] * ncell[1])], axis=1)


def neighbour_counts(x, radius):
    """Neighbour count per particle (original order) through the solver's cell lists
    (`cell_sort` with cells of radius / CELL_DIV and its stencil)."""
    order, cell_start, ncell = cell_sort(x, radius / CELL_DIV, parallel=False)
    cc = cell_coords(cell_start, ncell)
    counts_sorted = count_neighbours(np.ascontiguousarray(x[order]), cc, cell_start, ncell,
                                     radius, CELL_DIV)
    out = np.empty_like(counts_sorted)
    out[order] = counts_sorted
    return out


def brute_force_counts(x, radius):
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    np.fill_diagonal(d2, np.inf)
    return np.sum(d2 < radius * radius, axis=1)
