"""From a particle set to its rates: pair list, per-particle precomputation, compiled sums.

`PairList` keeps one neighbour list (and the cell order it was built in) for as long as its
owner says it is valid; `pair_rates` is the one-shot form (a fresh list without skin).
Between rebuilds the ghosts of a list keep their identity: each sorted entry k is the image of
a source particle src[k] under a per-axis transform code (0 none, 1 mirror about the lower
wall, 2 mirror about the upper wall, 3 shift by +L, 4 by -L), applied at the walls' current
positions and velocities, so a gather makes the ghosts of the current state directly.
"""
from __future__ import annotations

import functools

import numba as nb
import numpy as np

from .neighbours import cell_sort
from .rhs import CELL_DIV, PairKernels, _slabs, invert_moments, n_moments, \
    record_columns, visit_order

from .walls import MIRROR_HI, MIRROR_LO, SHIFT_DOWN, SHIFT_UP


@functools.lru_cache(maxsize=None)
def _helpers(par):
    """Gather and scatter, threaded or not: on small sets a parallel launch costs more than the
    loop, and far more while other processes hold the cores."""
    PAR = bool(par)

    @nb.njit(parallel=PAR, cache=True)
    def gather(src, code, x, v, rho, p, m, wpos, wvel, plen, p0, gamma, cols, xs, rec, vol):
        """Inputs in list order: positions and velocities (ghosts transformed from their
        sources), and the packed per-particle record with the terms made outside the pair
        loop (P = p / rho^2, (p - p0) / rho^2, sound speed, volume)."""
        parallel_variant = PAR  # noqa: F841  (numba's cache key, see rhs._make_build)
        pm, pe, mc, cs, rh, lc, width = cols
        total, dim = xs.shape
        for k in nb.prange(total):
            i = src[k]
            for d in range(dim):
                xd, vd, c = x[i, d], v[i, d], code[k, d]
                if c == MIRROR_LO:
                    xd, vd = 2.0 * wpos[d, 0] - xd, 2.0 * wvel[d, 0] - vd
                elif c == MIRROR_HI:
                    xd, vd = 2.0 * wpos[d, 1] - xd, 2.0 * wvel[d, 1] - vd
                elif c == SHIFT_UP:
                    xd += plen[d]
                elif c == SHIFT_DOWN:
                    xd -= plen[d]
                xs[k, d] = xd
                rec[k, d] = vd
            r, pi = rho[i], p[i]
            rec[k, pe] = pi / r**2
            if pm != pe:
                rec[k, pm] = (pi - p0) / r**2
            rec[k, mc] = m[i]
            if cs >= 0:
                rec[k, cs] = np.sqrt(gamma * pi / r)
                rec[k, rh] = r
            if lc >= 0:
                vol[k] = m[i] / r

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


@nb.njit(cache=True)
def _ghost_corrections(L, rec, lc, src, code, inv, n_active, active):
    """Correction matrices into the record: a ghost takes its source's L reflected by its
    mirrors (L_ab -> f_a f_b L_ab, f = -1 across a mirror); one without a real source, the
    identity."""
    total, nm = L.shape
    dim = code.shape[1]
    for k in range(total):
        if active[k]:
            for c in range(nm):
                rec[k, lc + c] = L[k, c]
            continue
        s = src[k]
        if s >= n_active:
            c = 0
            for a in range(dim):
                for b in range(a, dim):
                    rec[k, lc + c] = 1.0 if a == b else 0.0
                    c += 1
            continue
        ks = inv[s]
        c = 0
        for a in range(dim):
            fa = -1.0 if (code[k, a] == MIRROR_LO or code[k, a] == MIRROR_HI) else 1.0
            for b in range(a, dim):
                fb = -1.0 if (code[k, b] == MIRROR_LO or code[k, b] == MIRROR_HI) else 1.0
                rec[k, lc + c] = fa * fb * L[ks, c]
                c += 1


class PairList:
    """A neighbour list over real particles and ghosts, built once and used until its owner
    rebuilds it. Pairs within support * h * (1 + skin) are listed; the rates use those within
    the support."""

    def __init__(self, kernels, h, kappa, skin=0.0, parallel=None):
        self.kernels, self.h, self.kappa, self.skin = kernels, h, kappa, skin
        self.parallel = parallel
        self.list_radius = kappa * h * (1.0 + skin)

    def build(self, X, n_active, src=None, code=None):
        """List the pairs of positions X (real particles first, n_active of them), where entry
        i is the image of src[i] under code[i] (identity by default)."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        total, dim = X.shape
        if src is None:
            src = np.arange(total)
        if code is None:
            code = np.zeros((total, dim), dtype=np.int8)
        k = self.kernels
        var = k.pick(total) if self.parallel is None else (k.parallel if self.parallel
                                                          else k.serial)
        self.var = var
        order, cell_start, ncell = cell_sort(X, self.list_radius / CELL_DIV, var.par)
        xs = np.ascontiguousarray(X[order])
        active = order < n_active
        sizes = np.empty(total, dtype=np.int64)
        r2max = self.list_radius ** 2
        var.count(xs, active, cell_start, ncell, r2max, sizes, sizes)
        start = np.zeros(total + 1, dtype=np.int64)
        np.cumsum(sizes, out=start[1:])
        nbr = np.empty(int(start[-1]), dtype=np.int64 if total >= 2**31 else np.uint32)
        var.fill(xs, active, cell_start, ncell, r2max, start, nbr)
        self.order, self.cell_start, self.ncell = order, cell_start, ncell
        self.start, self.nbr, self.active = start, nbr, active
        self.slabs = _slabs(ncell, dim)
        self.visit = visit_order(cell_start, ncell, self.slabs, dim)
        self.src = np.ascontiguousarray(src[order])
        self.code = np.ascontiguousarray(code[order], dtype=np.int8)
        self.n_active, self.total, self.dim = n_active, total, dim
        inv = np.zeros(n_active, dtype=np.int64)
        real = order < n_active
        inv[order[real]] = np.flatnonzero(real)
        self.inv = inv
        cols = record_columns(dim, k.av, k.bg, k.cg)
        self.cols = cols
        self.xs = np.empty((total, dim))
        self.rec = np.empty((total, cols[-1]))
        self.vol = np.empty(total if k.cg else 0)
        self.mom = np.empty((total if k.cg else 0, n_moments(dim)))   # M_i, then L_i = M_i^-1
        self.L = np.empty_like(self.mom)
        self.use = None           # where L is computed (active, not fixed): set on first use
        self.out = np.empty((total, dim + 2))
        self.npairs = np.empty(total, dtype=np.int64)
        return self

    @property
    def entries(self):
        return int(self.start[-1])

    def rates(self, x, v, rho, p, m, *, sig, p0, gamma, alpha, beta, eta2, wpos=None,
              wvel=None, plen=None, fixed=None, part=0):
        """Rates (drho, acc, du) of the active particles at state (x, v, rho, p, m) of the
        source particles (ghosts made from them by the list's transforms with walls at wpos,
        moving at wvel; periodic lengths plen), and the directed pairs evaluated. `fixed`
        (per source) marks particles whose correction matrix is the identity. part 1: only
        drho and du (acc is zero), part 2: only acc (drho and du are zero)."""
        dim, var, k = self.dim, self.var, self.kernels
        z = np.zeros((dim, 2))
        wpos = z if wpos is None else wpos
        wvel = z if wvel is None else wvel
        plen = np.zeros(dim) if plen is None else plen
        gather, scatter = _helpers(var.par)
        gather(self.src, self.code, x, v, rho, p, m, wpos, wvel, plen, float(p0),
               float(gamma), self.cols, self.xs, self.rec, self.vol)
        h, kappa = self.h, self.kappa
        if k.cg:
            var.moments(self.xs, self.vol, self.start, self.nbr, self.cell_start, self.slabs,
                        self.visit, h, kappa, sig, self.mom)
            if self.use is None:     # the run's fixed particles do not change
                self.use = self.active.copy()
                if fixed is not None:
                    self.use &= ~np.asarray(fixed, dtype=bool)[np.minimum(self.src,
                                                                          len(fixed) - 1)]
            invert_moments(self.mom, self.use, self.L)
            _ghost_corrections(self.L, self.rec, self.cols[5], self.src, self.code, self.inv,
                               self.n_active, self.active)
        kernel = (var.rates, var.continuity, var.momentum)[part]
        kernel(self.xs, self.rec, self.active, self.start, self.nbr, self.cell_start,
               self.slabs, self.visit, h, kappa, sig, alpha, beta, eta2, self.out, self.npairs)
        drho, acc, du = scatter(self.order, self.n_active, self.out)
        return drho, acc, du, int(self.npairs.sum())

    def sorted_sources(self):
        """Positions in list order (as last gathered) and the source of each."""
        return self.xs, self.src


def pair_rates(rhs, x, v, rho, p, m, n_active, *, h, kappa, sig, p0, gamma, alpha, beta, eta2,
               parallel=None, fixed=None):
    """Rates of the first `n_active` particles; the rest (ghosts) only act as neighbours.
    `rhs` is a `make_rhs` result, or one of its variants (serial / parallel) to force it.

    Returns drho (n,), acc (n, dim), du (n,) in the input order, and the number of
    (directed) neighbour pairs evaluated.
    """
    if not isinstance(rhs, PairKernels):          # a variant: find its family
        kern, parallel = rhs.family, rhs.par
    else:
        kern = rhs
    x = np.ascontiguousarray(x, dtype=np.float64)
    pl = PairList(kern, h, kappa, 0.0, parallel).build(x, n_active)
    return pl.rates(x, np.ascontiguousarray(v, dtype=np.float64), np.asarray(rho, float),
                    np.asarray(p, float), np.asarray(m, float), sig=sig, p0=p0, gamma=gamma,
                    alpha=alpha, beta=beta, eta2=eta2, fixed=fixed)
