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

Particles arrive sorted by cell (x fastest), so the cells of a row along x are one contiguous
range. Each pair is evaluated once, from its earlier particle i over the forward half of the
stencil, and added to both ends (grad_j W_ji = -grad_i W_ij; the other factors are symmetric).
Conflicting writes are avoided by slabs along the slowest axis, run even ones then odd ones,
with no atomics and no per-thread copies; the order of every sum is fixed by the grid, not by
the thread count.
"""
from __future__ import annotations

import functools

import numba as nb
import numpy as np

from ...kernels import shape_df, shape_f


PARALLEL_MIN = 4096   # below this many particles, threads cost more than they save
MAX_SLABS = 256       # parallel work items per evaluation: enough to balance the threads
CELL_DIV = 2          # cells of support / CELL_DIV: a (2 CELL_DIV + 1)^d stencil holds fewer
                      # candidates than 3^d cells of the full support (216 vs 373 in 3-D)


def make_rhs(dim, kid, av, bg):
    """The right-hand side for one configuration: a serial variant for small particle sets and
    a parallel one for large sets; `rhs(...)` picks by size."""
    serial = _make_rhs(dim, kid, av, bg, False)
    parallel = _make_rhs(dim, kid, av, bg, True)

    def rhs(xs, *args):
        return (parallel if xs.shape[0] >= PARALLEL_MIN else serial)(xs, *args)
    rhs.serial, rhs.parallel = serial, parallel
    return rhs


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


@nb.njit(cache=True)
def _widest_row(cell_start, ncell, d):
    """Most particles in 2 d + 1 consecutive cells of one row: bounds a stencil row."""
    nx = ncell[0]
    most = 0
    for row in range(0, ncell[0] * ncell[1] * ncell[2], nx):
        for cx in range(nx):
            k = cell_start[row + min(cx + d, nx - 1) + 1] - cell_start[row + max(cx - d, 0)]
            most = max(most, k)
    return most


def record_columns(dim, av, bg):
    """Column of each per-particle input in the packed record (one row per particle, so the
    physics pass reads one or two cache lines per neighbour): velocity, P_mom, P_energy, mass,
    sound speed, density; absent terms have no column (-1)."""
    pm = dim
    pe = pm + 1 if bg else pm          # without subtraction both pressures are the same column
    m = pe + 1
    cs = m + 1 if av else -1
    rho = m + 2 if av else -1
    return pm, pe, m, cs, rho, m + 1 + 2 * int(av)


@functools.lru_cache(maxsize=None)
def _make_rhs(dim, kid, av, bg, par):
    """Compile (or load from numba's cache) one variant. Every argument is frozen into the
    compiled code, so a switched-off term leaves no trace in it."""
    DIM, KID, AV, BG, PAR = int(dim), int(kid), bool(av), bool(bg), bool(par)
    D = CELL_DIV
    YR = D if DIM >= 2 else 0   # neighbour-cell offsets only along existing axes
    ZR = D if DIM >= 3 else 0
    SA = DIM - 1                # slab axis: the slowest-varying axis of the cell order
    PM, PE, M, CS, RH, _ = record_columns(DIM, AV, BG)
    NROWS = (1 + YR) + ZR * (2 * YR + 1)   # rows of the forward half stencil
    DR, DU, A = 0, 1, 2         # output columns: drho, du, acc[0:DIM]

    # contract: fused multiply-adds only (rounding differs by an ulp, no reassociation)
    @nb.njit(parallel=PAR, cache=True, fastmath={"contract"})
    def rhs(xs, rec, active, cell_start, ncell, h, support, sig, alpha, beta, eta2, out,
            npairs):
        """Rates of the particles in cell order (xs positions, rec the packed record of
        record_columns, active: rates wanted) into out[:, (drho, du, acc...)]; npairs sums to
        the directed neighbour pairs with an active first particle."""
        # numba's cache tells closures apart by the values their body reads: without this
        # line the serial and parallel variants share one cache entry (the first compiled)
        parallel_variant = PAR  # noqa: F841
        n = xs.shape[0]
        nx, ny, nz = ncell[0], ncell[1], ncell[2]
        r2max = (support * h) ** 2
        inv_h = 1.0 / h
        gfac = sig / h ** (DIM + 1)
        h2eta = eta2 * h * h
        # sums are accumulated in place (i and j of each pair), so start from zero
        for i in nb.prange(n):
            for c in range(DIM + 2):
                out[i, c] = 0.0
            npairs[i] = 0
        # Slabs of at least D cell layers along the slab axis: a pair starting in slab s writes
        # only to slabs s and s + 1, so all even slabs run concurrently, then all odd ones.
        # The slabs follow from the grid alone and each is visited in a fixed order, so the
        # sums do not depend on the thread count.
        cap = NROWS * _widest_row(cell_start, ncell, D)
        nslab = max(min(ncell[SA] // D, MAX_SLABS), 1)
        thick = ncell[SA] // nslab
        stride = 1 if SA == 0 else (nx if SA == 1 else nx * ny)   # cells per layer
        for phase in range(2):
            for k in nb.prange((nslab - phase + 1) // 2):
                s = 2 * k + phase
                c0 = s * thick * stride
                c1 = ncell[SA] * stride if s == nslab - 1 else (s + 1) * thick * stride
                # candidates that pass the distance test, per particle (sized once: growing it
                # in the loop would cost reference counting on every row). Unsigned indices
                # spare numba's negative-index wraparound on every access.
                nbr = np.empty(cap, dtype=np.uint64)
                for c in range(c0, c1):
                    cx = c % nx
                    cy = (c // nx) % ny
                    cz = c // (nx * ny)
                    xhi = min(cx + D, nx - 1) + 1
                    xlo = max(cx - D, 0)
                    for i in range(cell_start[c], cell_start[c + 1]):
                        act_i = active[i]
                        xi0 = xs[i, 0]
                        xi1 = xs[i, 1] if DIM >= 2 else 0.0
                        xi2 = xs[i, 2] if DIM >= 3 else 0.0
                        # pass 1: branch-free compaction of the forward half of the stencil
                        # (later particles of the own row, then whole rows above), keeping
                        # pairs within the support with at least one active end
                        cnt = 0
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
                                # ghosts pair only with active particles: test that only here
                                if act_i:
                                    for j in range(np.uint64(j0), np.uint64(j1)):
                                        nbr[cnt] = j
                                        cnt += _dist2(xs, j, xi0, xi1, xi2, DIM) < r2max
                                else:
                                    for j in range(np.uint64(j0), np.uint64(j1)):
                                        nbr[cnt] = j
                                        cnt += (_dist2(xs, j, xi0, xi1, xi2, DIM) < r2max) \
                                            & active[j]
                        # pass 2: the physics of each pair, once, into both ends
                        vi0 = rec[i, 0]
                        vi1 = rec[i, 1] if DIM >= 2 else 0.0
                        vi2 = rec[i, 2] if DIM >= 3 else 0.0
                        Pmi = rec[i, PM]
                        Pei = rec[i, PE]
                        mi = rec[i, M]
                        csi = rec[i, CS] if AV else 0.0
                        rhoi = rec[i, RH] if AV else 0.0
                        a0 = 0.0
                        a1 = 0.0
                        a2 = 0.0
                        dr = 0.0
                        de = 0.0
                        nact = 0
                        for q in range(cnt):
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
                            r = np.sqrt(r2)
                            # grad_i W = dW/dr * x_ij / r = -grad_j W
                            g = gfac * shape_df(KID, r * inv_h, DIM) / r
                            vdotx = (vi0 - rec[j, 0]) * d0
                            if DIM >= 2:
                                vdotx += (vi1 - rec[j, 1]) * d1
                            if DIM >= 3:
                                vdotx += (vi2 - rec[j, 2]) * d2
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
                            w = 0.5 * pe * vdotg
                            f = pij * g
                            dr += mj * vdotg
                            de += mj * w
                            out[j, DR] += mi * vdotg
                            out[j, DU] += mi * w
                            fd = f * d0
                            a0 -= mj * fd
                            out[j, A] += mi * fd
                            if DIM >= 2:
                                fd = f * d1
                                a1 -= mj * fd
                                out[j, A + 1] += mi * fd
                            if DIM >= 3:
                                fd = f * d2
                                a2 -= mj * fd
                                out[j, A + 2] += mi * fd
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

    return rhs


@nb.njit(cache=True)
def shepard_sample(points, xs, ms, rhos, fs, h, support, sig, kid):
    """Shepard-normalised kernel interpolation of f at points (brute force over particles)."""
    npt, dim = points.shape
    out = np.full(npt, np.nan)
    r2max = (support * h) ** 2
    for k in range(npt):
        num = 0.0
        den = 0.0
        for j in range(xs.shape[0]):
            r2 = 0.0
            for d in range(dim):
                t = points[k, d] - xs[j, d]
                r2 += t * t
            if r2 < r2max:
                w = ms[j] / rhos[j] * shape_f(kid, np.sqrt(r2) / h, dim)
                num += w * fs[j]
                den += w
        if den > 0.0:
            out[k] = num / den
    return out

