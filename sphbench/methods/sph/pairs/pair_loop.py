"""The compiled SPH right-hand side, built per (dimension, kernel, active terms).

Standard symmetrized forms (Monaghan 2005; Liu & Liu 2003), summed over neighbours j of i:
  d rho_i/dt = sum_j m_j (v_i - v_j) . grad_i W_ij
  d v_i/dt   = -sum_j m_j (P_i + P_j + Pi_ij) grad_i W_ij,   P = p / rho^2, or (p - p0) / rho^2
                                                               with background subtraction
  d u_i/dt   = 1/2 sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) (v_i - v_j) . grad_i W_ij
  Pi_ij = (-alpha cbar_ij mu_ij + beta mu_ij^2) / rhobar_ij  if v_ij . x_ij < 0 else 0,
  mu_ij = h v_ij . x_ij / (|x_ij|^2 + eta^2 h^2)            (Monaghan artificial viscosity)
The energy equation always uses the full pressure: it is thermodynamics (du = -p dV), while the
momentum equation only needs the pressure gradient, to which a constant p0 adds nothing in the
continuum.

Kernel-gradient correction (corrected SPH, Bonet & Lok 1999): with it on, every grad_i W_ij
above becomes (L_i + L_j) / 2 grad_i W_ij, where L_i = M_i^-1 and M_i = sum_j V_j (x_j - x_i)
(x) grad_i W_ij (V = m / rho), so that sum_j V_j (x_j - x_i) (x) L_i grad_i W_ij = I: the
gradient of a linear field is exact at particle i, on any arrangement and where the support is
cut by a wall. The averaged gradient stays antisymmetric in i and j, so mass, momentum and
energy stay conserved to round-off.

Neighbours come from a pair list (`build_list`): particles in cell order (x fastest), and for
each particle i the candidates of the forward half of its cell stencil (later particles of its
own row, then whole rows above) within the list radius, with at least one active end. Each pair
is evaluated once, from i, and added to both ends (grad_j W_ji = -grad_i W_ij; the other
factors are symmetric). The list radius may exceed the support by a skin, so that one list
serves many steps (`rates.PairList`); pairs beyond the support are skipped. Conflicting writes
are avoided by slabs along the slowest axis, run even ones then odd ones, with no atomics and
no per-thread copies; the order of every sum is fixed by the list, not by the thread count.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numba as nb
import numpy as np

from ...kernels import shape_df, shape_f


PARALLEL_MIN = 4096   # below this many particles, threads cost more than they save
MAX_SLABS = 256       # parallel work items per evaluation: enough to balance the threads
CELL_DIV = 2          # cells of support / CELL_DIV: a (2 CELL_DIV + 1)^d stencil holds fewer
                      # candidates than 3^d cells of the full support (216 vs 373 in 3-D)


@dataclass
class Variant:
    """The compiled kernels of one configuration, serial or threaded."""
    par: bool
    count: object        # pair-list sizes per particle
    fill: object         # pair-list entries
    rates: object        # the right-hand side over a pair list
    moments: object      # M_i of the gradient correction (None without it)
    continuity: object = None   # drho and du only (the split passes of the Verlet step)
    momentum: object = None     # acc only
    family: object = None   # the PairKernels it belongs to


class PairKernels:
    """Both variants of one configuration; `pick(total)` chooses by particle count."""

    def __init__(self, dim, kid, av, bg, cg):
        self.dim, self.kid, self.av, self.bg, self.cg = dim, kid, av, bg, cg
        self.serial = _variant(dim, kid, av, bg, cg, False)
        self.parallel = _variant(dim, kid, av, bg, cg, True)
        self.serial.family = self.parallel.family = self

    def pick(self, total):
        return self.parallel if total >= PARALLEL_MIN else self.serial


def make_rhs(dim, kid, av, bg, cg=False):
    """The kernels for one configuration (dimension, kernel id, artificial viscosity,
    background subtraction, gradient correction)."""
    return PairKernels(int(dim), int(kid), bool(av), bool(bg), bool(cg))


def _variant(dim, kid, av, bg, cg, par):
    count, fill = _make_build(dim, par)
    moments = _make_moments(dim, kid, par) if cg else None
    return Variant(par, count, fill, _make_rates(dim, kid, av, bg, cg, par), moments,
                   _make_rates(dim, kid, av, bg, cg, par, 1),
                   _make_rates(dim, kid, av, bg, cg, par, 2))


def n_moments(dim):
    """Entries of a symmetric dim x dim matrix: (00), (00 01 11), (00 01 02 11 12 22)."""
    return dim * (dim + 1) // 2


def record_columns(dim, av, bg, cg=False):
    """Column of each per-particle input in the packed record (one row per particle, so the
    physics pass reads one or two cache lines per neighbour): velocity, P_mom, P_energy, mass,
    sound speed, density, the correction matrix L (symmetric, n_moments entries); absent terms
    have no column (-1). The last entry is the record width."""
    pm = dim
    pe = pm + 1 if bg else pm          # without subtraction both pressures are the same column
    m = pe + 1
    nxt = m + 1
    cs = rho = lc = -1
    if av:
        cs, rho = nxt, nxt + 1
        nxt += 2
    if cg:
        lc = nxt
        nxt += n_moments(dim)
    return pm, pe, m, cs, rho, lc, nxt


@nb.njit(cache=True, inline="always")
def _dist2(xs, j, xi0, xi1, xi2, dim):
    d0 = xi0 - xs[j, 0]
    r2 = d0 * d0
    if dim >= 2:
        d1 = xi1 - xs[j, 1]
        r2 += d1 * d1
    if dim >= 3:
        d2 = xi2 - xs[j, 2]
        r2 += d2 * d2
    return r2


def _make_build(dim, par):
    """Pair-list construction: `count` sizes each particle's forward half-stencil list, `fill`
    writes it into the offsets made from those sizes (one scan, compiled both ways)."""
    return _make_scan(dim, par, False), _make_scan(dim, par, True)


@functools.lru_cache(maxsize=None)
def _make_scan(dim, par, fill):
    DIM, PAR, FILL = int(dim), bool(par), bool(fill)
    D = CELL_DIV
    YR = D if DIM >= 2 else 0   # neighbour-cell offsets only along existing axes
    ZR = D if DIM >= 3 else 0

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
            xhi, xlo = min(cx + D, nx - 1) + 1, max(cx - D, 0)
            for i in range(cell_start[c], cell_start[c + 1]):
                act_i = active[i]
                xi0 = xs[i, 0]
                xi1 = xs[i, 1] if DIM >= 2 else 0.0
                xi2 = xs[i, 2] if DIM >= 3 else 0.0
                q = start[i] if FILL else 0
                for dz in range(0, ZR + 1):
                    z = cz + dz
                    if z >= nz:
                        break
                    for dy in range(-YR if dz > 0 else 0, YR + 1):
                        y = cy + dy
                        if y < 0 or y >= ny:
                            continue
                        row = nx * (y + ny * z)
                        j1 = cell_start[row + xhi]
                        j0 = i + 1 if (dz == 0 and dy == 0) else cell_start[row + xlo]
                        for j in range(j0, j1):
                            keep = (_dist2(xs, j, xi0, xi1, xi2, DIM) < r2max) \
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


@nb.njit(cache=True)
def _slabs(ncell, dim):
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


@functools.lru_cache(maxsize=None)
def _make_moments(dim, kid, par):
    """M_i = -sum_j V_j g_ij x_ij x_ij^T (x_ij = x_i - x_j, grad_i W_ij = g_ij x_ij), the
    moment matrix of the gradient correction, over the pair list (both ends of each pair)."""
    DIM, KID, PAR = int(dim), int(kid), bool(par)
    NM = n_moments(DIM)

    @nb.njit(parallel=PAR, cache=True, fastmath={"contract"})
    def moments(xs, vol, start, nbr, cell_start, slabs, visit, h, support, sig, out):
        parallel_variant = PAR  # noqa: F841
        n = xs.shape[0]
        r2max = (support * h) ** 2
        inv_h = 1.0 / h
        gfac = sig / h ** (DIM + 1)
        for i in nb.prange(n):
            for c in range(NM):
                out[i, c] = 0.0
        nslab = slabs.shape[0] - 1
        for phase in range(2):
            for k in nb.prange((nslab - phase + 1) // 2):
                s = 2 * k + phase
                for q0 in range(cell_start[slabs[s]], cell_start[slabs[s + 1]]):
                    i = visit[q0]
                    vi = vol[i]
                    for q in range(start[i], start[i + 1]):
                        j = nbr[q]
                        d0 = xs[i, 0] - xs[j, 0]
                        d1 = xs[i, 1] - xs[j, 1] if DIM >= 2 else 0.0
                        d2 = xs[i, 2] - xs[j, 2] if DIM >= 3 else 0.0
                        r2 = d0 * d0 + d1 * d1 + d2 * d2
                        if r2 >= r2max:
                            continue
                        r = np.sqrt(r2)
                        g = gfac * shape_df(KID, r * inv_h, DIM) / r
                        wi, wj = -vol[j] * g, -vi * g
                        out[i, 0] += wi * d0 * d0
                        out[j, 0] += wj * d0 * d0
                        if DIM >= 2:
                            out[i, 1] += wi * d0 * d1
                            out[j, 1] += wj * d0 * d1
                        if DIM == 2:
                            out[i, 2] += wi * d1 * d1
                            out[j, 2] += wj * d1 * d1
                        if DIM == 3:
                            out[i, 2] += wi * d0 * d2
                            out[j, 2] += wj * d0 * d2
                            out[i, 3] += wi * d1 * d1
                            out[j, 3] += wj * d1 * d1
                            out[i, 4] += wi * d1 * d2
                            out[j, 4] += wj * d1 * d2
                            out[i, 5] += wi * d2 * d2
                            out[j, 5] += wj * d2 * d2

    return moments


@functools.lru_cache(maxsize=None)
def _make_rates(dim, kid, av, bg, cg, par, part=0):
    """Compile (or load from numba's cache) one right-hand-side variant. Every argument is
    frozen into the compiled code, so a switched-off term leaves no trace in it. part: 0 all
    rates, 1 continuity and energy only, 2 momentum only (numba compiles a variant on its first
    call, so the split ones cost nothing unless the Verlet integrator asks for them)."""
    DIM, KID, AV, BG, CG, PAR = int(dim), int(kid), bool(av), bool(bg), bool(cg), bool(par)
    PART = int(part)
    CONT, MOM = PART != 2, PART != 1
    PM, PE, M, CS, RH, LC, _ = record_columns(DIM, AV, BG, CG)
    DR, DU, A = 0, 1, 2         # output columns: drho, du, acc[0:DIM]
    # symmetric L entries: (00), (00 01 11), (00 01 02 11 12 22)
    L01 = LC + 1
    L11 = LC + (2 if DIM == 2 else 3)
    L02, L12, L22 = LC + 2, LC + 4, LC + 5

    # contract: fused multiply-adds only (rounding differs by an ulp, no reassociation)
    @nb.njit(parallel=PAR, cache=True, fastmath={"contract"})
    def rates(xs, rec, active, start, nbr, cell_start, slabs, visit, h, support, sig, alpha, beta,
              eta2, out, npairs):
        """Rates of the particles in cell order (xs positions, rec the packed record of
        record_columns, active: rates wanted) over the pair list (start, nbr) into
        out[:, (drho, du, acc...)]; npairs sums to the directed neighbour pairs within the
        support with an active first particle."""
        parallel_variant = PAR  # noqa: F841  (numba's cache key, see _make_build)
        correction = CG  # noqa: F841
        which = PART  # noqa: F841
        n = xs.shape[0]
        r2max = (support * h) ** 2
        inv_h = 1.0 / h
        gfac = sig / h ** (DIM + 1)
        h2eta = eta2 * h * h
        # sums are accumulated in place (i and j of each pair), so start from zero
        for i in nb.prange(n):
            for c in range(DIM + 2):
                out[i, c] = 0.0
            npairs[i] = 0
        nslab = slabs.shape[0] - 1
        for phase in range(2):
            for k in nb.prange((nslab - phase + 1) // 2):
                s = 2 * k + phase
                for q0 in range(cell_start[slabs[s]], cell_start[slabs[s + 1]]):
                    i = visit[q0]
                    act_i = active[i]
                    xi0 = xs[i, 0]
                    xi1 = xs[i, 1] if DIM >= 2 else 0.0
                    xi2 = xs[i, 2] if DIM >= 3 else 0.0
                    vi0 = rec[i, 0]
                    vi1 = rec[i, 1] if DIM >= 2 else 0.0
                    vi2 = rec[i, 2] if DIM >= 3 else 0.0
                    Pmi = rec[i, PM]
                    Pei = rec[i, PE]
                    mi = rec[i, M]
                    csi = rec[i, CS] if AV else 0.0
                    rhoi = rec[i, RH] if AV else 0.0
                    li00 = rec[i, LC] if CG else 0.0
                    li01 = rec[i, L01] if CG and DIM >= 2 else 0.0
                    li11 = rec[i, L11] if CG and DIM >= 2 else 0.0
                    li02 = rec[i, L02] if CG and DIM >= 3 else 0.0
                    li12 = rec[i, L12] if CG and DIM >= 3 else 0.0
                    li22 = rec[i, L22] if CG and DIM >= 3 else 0.0
                    a0 = 0.0
                    a1 = 0.0
                    a2 = 0.0
                    dr = 0.0
                    de = 0.0
                    cnt = 0
                    nact = 0
                    for q in range(start[i], start[i + 1]):
                        j = nbr[q]
                        d0 = xi0 - xs[j, 0]
                        r2 = d0 * d0
                        d1 = 0.0
                        d2 = 0.0
                        if DIM >= 2:
                            d1 = xi1 - xs[j, 1]
                            r2 += d1 * d1
                        if DIM >= 3:
                            d2 = xi2 - xs[j, 2]
                            r2 += d2 * d2
                        if r2 >= r2max:      # in the list's skin, not in the support
                            continue
                        r = np.sqrt(r2)
                        # grad_i W = dW/dr * x_ij / r = -grad_j W
                        g = gfac * shape_df(KID, r * inv_h, DIM) / r
                        dv0 = vi0 - rec[j, 0]
                        dv1 = (vi1 - rec[j, 1]) if DIM >= 2 else 0.0
                        dv2 = (vi2 - rec[j, 2]) if DIM >= 3 else 0.0
                        vdotx = dv0 * d0
                        if DIM >= 2:
                            vdotx += dv1 * d1
                        if DIM >= 3:
                            vdotx += dv2 * d2
                        if CG:
                            # corrected gradient (L_i + L_j) / 2 grad_i W_ij
                            gx0 = g * d0
                            gx1 = g * d1
                            gx2 = g * d2
                            l00 = 0.5 * (li00 + rec[j, LC])
                            e0 = l00 * gx0
                            e1 = 0.0
                            e2 = 0.0
                            if DIM >= 2:
                                l01 = 0.5 * (li01 + rec[j, L01])
                                l11 = 0.5 * (li11 + rec[j, L11])
                                e0 += l01 * gx1
                                e1 = l01 * gx0 + l11 * gx1
                            if DIM >= 3:
                                l02 = 0.5 * (li02 + rec[j, L02])
                                l12 = 0.5 * (li12 + rec[j, L12])
                                l22 = 0.5 * (li22 + rec[j, L22])
                                e0 += l02 * gx2
                                e1 += l12 * gx2
                                e2 = l02 * gx0 + l12 * gx1 + l22 * gx2
                            vdotg = dv0 * e0 + dv1 * e1 + dv2 * e2
                        else:
                            vdotg = vdotx * g      # the same seen from j: v_ji . grad_j W
                        pij = Pmi + rec[j, PM]
                        pe = (Pei + rec[j, PE]) if BG else pij
                        if AV:
                            # mu = 0 for receding pairs makes Pi_ij exactly 0 without a
                            # (badly predicted) branch
                            mu = h * min(vdotx, 0.0) / (r2 + h2eta)
                            visc = (-alpha * 0.5 * (csi + rec[j, CS]) * mu
                                    + beta * mu * mu) / (0.5 * (rhoi + rec[j, RH]))
                            pij += visc
                            pe += visc
                        mj = rec[j, M]
                        if CONT:
                            w = 0.5 * pe * vdotg
                            dr += mj * vdotg
                            de += mj * w
                            out[j, DR] += mi * vdotg
                            out[j, DU] += mi * w
                        if MOM:
                            if CG:
                                fd = pij * e0
                            else:
                                f = pij * g
                                fd = f * d0
                            a0 -= mj * fd
                            out[j, A] += mi * fd
                            if DIM >= 2:
                                fd = pij * e1 if CG else f * d1
                                a1 -= mj * fd
                                out[j, A + 1] += mi * fd
                            if DIM >= 3:
                                fd = pij * e2 if CG else f * d2
                                a2 -= mj * fd
                                out[j, A + 2] += mi * fd
                        cnt += 1
                        nact += active[j]
                    out[i, DR] += dr
                    out[i, DU] += de
                    out[i, A] += a0
                    if DIM >= 2:
                        out[i, A + 1] += a1
                    if DIM >= 3:
                        out[i, A + 2] += a2
                    # directed pairs with an active end: their total is what is reported
                    npairs[i] += (cnt if act_i else 0) + nact

    return rates


@nb.njit(cache=True)
def invert_moments(mom, use, out):
    """L = M^-1 for the symmetric matrices in `mom` (n_moments columns) where use[k]; the
    identity elsewhere, and where M is singular (a particle with no neighbours)."""
    n, nm = mom.shape
    for k in range(n):
        if nm == 1:
            a = mom[k, 0]
            ok = use[k] and abs(a) > 1e-12
            out[k, 0] = 1.0 / a if ok else 1.0
        elif nm == 3:
            a, b, d = mom[k, 0], mom[k, 1], mom[k, 2]
            det = a * d - b * b
            if use[k] and abs(det) > 1e-12 * max(a * d, 1e-300):
                out[k, 0], out[k, 1], out[k, 2] = d / det, -b / det, a / det
            else:
                out[k, 0], out[k, 1], out[k, 2] = 1.0, 0.0, 1.0
        else:
            a, b, c, d, e, f = (mom[k, 0], mom[k, 1], mom[k, 2], mom[k, 3], mom[k, 4],
                                mom[k, 5])
            # cofactors of [[a b c] [b d e] [c e f]]
            c00 = d * f - e * e
            c01 = c * e - b * f
            c02 = b * e - c * d
            det = a * c00 + b * c01 + c * c02
            if use[k] and abs(det) > 1e-12 * max(abs(a * d * f), 1e-300):
                out[k, 0] = c00 / det
                out[k, 1] = c01 / det
                out[k, 2] = c02 / det
                out[k, 3] = (a * f - c * c) / det
                out[k, 4] = (b * c - a * e) / det
                out[k, 5] = (a * d - b * b) / det
            else:
                out[k, 0], out[k, 1], out[k, 2] = 1.0, 0.0, 0.0
                out[k, 3], out[k, 4], out[k, 5] = 1.0, 0.0, 1.0


@nb.njit(cache=True)
def shepard_sample(points, xs, src, cstart, cand, ms, rhos, fs, h, support, sig, kid):
    """Shepard-normalised kernel interpolation of f at points, over the candidate particles
    cand[cstart[k]:cstart[k + 1]] of point k (indices into xs; particle j carries the mass,
    density and f of source src[j])."""
    npt, dim = points.shape
    out = np.full(npt, np.nan)
    r2max = (support * h) ** 2
    for k in range(npt):
        num = 0.0
        den = 0.0
        for q in range(cstart[k], cstart[k + 1]):
            j = cand[q]
            r2 = 0.0
            for d in range(dim):
                t = points[k, d] - xs[j, d]
                r2 += t * t
            if r2 < r2max:
                i = src[j]
                w = ms[i] / rhos[i] * shape_f(kid, np.sqrt(r2) / h, dim)
                num += w * fs[i]
                den += w
        if den > 0.0:
            out[k] = num / den
    return out


def sample_candidates(points, xs, reach):
    """Candidates of `shepard_sample`: for each point the particles within `reach` (a k-d
    tree query), as (cstart, cand)."""
    from scipy.spatial import cKDTree
    found = cKDTree(xs).query_ball_point(points, reach)
    sizes = np.array([len(f) for f in found], dtype=np.int64)
    cstart = np.zeros(len(found) + 1, dtype=np.int64)
    np.cumsum(sizes, out=cstart[1:])
    cand = (np.concatenate([np.asarray(f, dtype=np.int64) for f in found]) if len(found)
            else np.zeros(0, dtype=np.int64))
    return cstart, cand
