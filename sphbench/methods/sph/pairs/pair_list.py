"""From a particle set to its rates: the pair list, and the compiled pair loop run over it.

`PairList` keeps one neighbour list (and the cell order it was built in) for as long as its
owner says it is valid; `pair_rates` is the one-shot form (a fresh list without skin).
Between rebuilds the ghosts of a list keep their identity: each sorted entry k is the image of
a source particle src[k] under a per-axis transform code (0 none, 1 mirror about the lower
wall, 2 mirror about the upper wall, 3 shift by +L, 4 by -L), applied at the walls' current
positions and velocities, so a gather makes the ghosts of the current state directly.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ..boundary.images import MIRROR_HI, MIRROR_LO
from .cells import CELL_DIV, cell_slabs, cell_sort, pair_scan, visit_order
from ..kernels import shape_f
from .pair_loop import PairLoop, invert_moments, n_moments, record_columns, record_io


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


_NO_TEMPERATURE = np.zeros(1)      # loops without heat conduction read no temperature
_NO_PHYSICAL = np.zeros(4)         # nor physical viscosity coefficients


class PairList:
    """A neighbour list over real particles and ghosts, built once and used until its owner
    rebuilds it, and the pair loop (`pair_loop.PairLoop`) run over it. Pairs within the
    smoothing's support radius times (1 + skin) are listed; the rates use those within the
    support."""

    def __init__(self, loop, smoothing, skin=0.0, parallel=None):
        self.loop, self.smoothing, self.skin = loop, smoothing, skin
        self.parallel = parallel
        self.list_radius = smoothing.kappa * smoothing.h * (1.0 + skin)

    def build(self, X, n_active, src=None, code=None):
        """List the pairs of positions X (real particles first, n_active of them), where entry
        i is the image of src[i] under code[i] (identity by default)."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        total, dim = X.shape
        if src is None:
            src = np.arange(total)
        if code is None:
            code = np.zeros((total, dim), dtype=np.int8)
        k = self.loop
        var = k.pick(total) if self.parallel is None else (k.parallel if self.parallel
                                                          else k.serial)
        self.var = var
        order, cell_start, ncell = cell_sort(X, self.list_radius / CELL_DIV, var.par)
        xs = np.ascontiguousarray(X[order])
        active = order < n_active
        sizes = np.empty(total, dtype=np.int64)
        r2max = self.list_radius ** 2
        pair_scan(dim, var.par, False)(xs, active, cell_start, ncell, r2max, sizes, sizes)
        start = np.zeros(total + 1, dtype=np.int64)
        np.cumsum(sizes, out=start[1:])
        nbr = np.empty(int(start[-1]), dtype=np.int64 if total >= 2**31 else np.uint32)
        pair_scan(dim, var.par, True)(xs, active, cell_start, ncell, r2max, start, nbr)
        self.order, self.cell_start, self.ncell = order, cell_start, ncell
        self.start, self.nbr, self.active = start, nbr, active
        self.slabs = cell_slabs(ncell, dim)
        self.visit = visit_order(cell_start, ncell, self.slabs, dim)
        self.src = np.ascontiguousarray(src[order])
        self.code = np.ascontiguousarray(code[order], dtype=np.int8)
        self.n_active, self.total, self.dim = n_active, total, dim
        inv = np.zeros(n_active, dtype=np.int64)
        real = order < n_active
        inv[order[real]] = np.flatnonzero(real)
        self.inv = inv
        cols = record_columns(dim, k.av, k.bg, k.cg, k.pv, k.hc)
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

    def rates(self, x, v, rho, p, m, *, p0, gamma, alpha, beta, eta2, wpos=None,
              wvel=None, plen=None, fixed=None, part=0, stress=None, physical=None,
              temperature=None):
        """Rates (drho, acc, du) of the active particles at state (x, v, rho, p, m) of the
        source particles (ghosts made from them by the list's transforms with walls at wpos,
        moving at wvel; periodic lengths plen), and the directed pairs evaluated. `fixed`
        (per source) marks particles whose correction matrix is the identity. part 1: only
        drho and du (acc is zero), part 2: only acc (drho and du are zero). stress: (eps, n,
        dp) of the artificial stress, for a loop compiled with it (f_ij = W(r_ij) / W(dp)).
        physical: (A, B, 2 kappa, eta^2) of the physical viscosity and heat conduction, temperature
        (per source) for the latter, for a loop compiled with them."""
        dim, var, k = self.dim, self.var, self.loop
        z = np.zeros((dim, 2))
        wpos = z if wpos is None else wpos
        wvel = z if wvel is None else wvel
        plen = np.zeros(dim) if plen is None else plen
        gather, scatter = record_io(var.par)
        if k.hc and temperature is None:
            raise ValueError("a loop with heat conduction needs the particles' temperature")
        temp = _NO_TEMPERATURE if temperature is None else np.asarray(temperature, float)
        gather(self.src, self.code, x, v, rho, p, m, wpos, wvel, plen, float(p0),
               float(gamma), self.cols, self.xs, self.rec, self.vol, temp)
        sm = self.smoothing
        h, kappa, sig = sm.h, sm.kappa, sm.sigma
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
        st = np.zeros(3)
        if k.ast:
            eps, n_exp, dp = stress
            st[:] = eps, n_exp, 1.0 / shape_f(sm.kid, dp / h, dim)
        ph = _NO_PHYSICAL if physical is None else np.asarray(physical, float)
        sums = (var.rates, var.continuity, var.momentum)[part]
        sums(self.xs, self.rec, self.active, self.start, self.nbr, self.cell_start,
               self.slabs, self.visit, h, kappa, sig, alpha, beta, eta2, st, ph, self.out,
               self.npairs)
        drho, acc, du = scatter(self.order, self.n_active, self.out)
        return drho, acc, du, int(self.npairs.sum())

    def sorted_sources(self):
        """Positions in list order (as last gathered) and the source of each."""
        return self.xs, self.src


def pair_rates(loop, x, v, rho, p, m, n_active, *, smoothing, p0, gamma, alpha, beta, eta2,
               parallel=None, fixed=None, stress=None, physical=None, temperature=None):
    """Rates of the first `n_active` particles; the rest (ghosts) only act as neighbours.
    `loop` is a `make_pair_loop` result, or one of its variants (serial / parallel) to force
    it; `smoothing` a `kernels.Smoothing`.

    Returns drho (n,), acc (n, dim), du (n,) in the input order, and the number of
    (directed) neighbour pairs evaluated.
    """
    if not isinstance(loop, PairLoop):          # a variant: find its family
        loop, parallel = loop.family, loop.par
    x = np.ascontiguousarray(x, dtype=np.float64)
    pl = PairList(loop, smoothing, 0.0, parallel).build(x, n_active)
    return pl.rates(x, np.ascontiguousarray(v, dtype=np.float64), np.asarray(rho, float),
                    np.asarray(p, float), np.asarray(m, float), p0=p0, gamma=gamma,
                    alpha=alpha, beta=beta, eta2=eta2, fixed=fixed, stress=stress,
                    physical=physical, temperature=temperature)
