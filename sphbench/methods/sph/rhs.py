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
range. Each particle gathers its own sums (no atomics): pairs are visited from both
sides, which costs twice the arithmetic but parallelises without conflicts.
"""
from __future__ import annotations

import functools

import numba as nb
import numpy as np

from ...kernels import shape_df, shape_f


PARALLEL_MIN = 4096   # below this many particles, threads cost more than they save
BLOCK = 64            # particles per parallel work item (one neighbour buffer each)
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


@functools.lru_cache(maxsize=None)
def _make_rhs(dim, kid, av, bg, par):
    """Compile (or load from numba's cache) one variant. Every argument is frozen into the
    compiled code, so a switched-off term leaves no trace in it."""
    DIM, KID, AV, BG, PAR = int(dim), int(kid), bool(av), bool(bg), bool(par)
    D = CELL_DIV
    YR = D if DIM >= 2 else 0   # neighbour-cell offsets only along existing axes
    ZR = D if DIM >= 3 else 0

    @nb.njit(parallel=PAR, cache=True, fastmath=False)
    def rhs(xs, vs, rhos, Pm, Pe, cs, ms, active, cc, cell_start, ncell, h, support, sig,
            alpha, beta, eta2, drho, acc, du, npairs):
        n = xs.shape[0]
        r2max = (support * h) ** 2
        inv_h = 1.0 / h
        gfac = sig / h ** (DIM + 1)
        nblocks = (n + BLOCK - 1) // BLOCK
        for b in nb.prange(nblocks):
            # candidates that pass the distance test, per particle; grown on demand
            nbr = np.empty(512, dtype=np.int64)
            for i in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
                if not active[i]:
                    continue
                xi0 = xs[i, 0]
                xi1 = xs[i, 1] if DIM >= 2 else 0.0
                xi2 = xs[i, 2] if DIM >= 3 else 0.0
                cx, cy, cz = cc[i, 0], cc[i, 1], cc[i, 2]
                # pass 1: branch-free compaction of the candidates within the support
                cnt = 0
                for dz in range(-ZR, ZR + 1):
                    z = cz + dz
                    if z < 0 or z >= ncell[2]:
                        continue
                    for dy in range(-YR, YR + 1):
                        y = cy + dy
                        if y < 0 or y >= ncell[1]:
                            continue
                        row = ncell[0] * (y + ncell[1] * z)
                        j0 = cell_start[row + max(cx - D, 0)]
                        j1 = cell_start[row + min(cx + D, ncell[0] - 1) + 1]
                        if cnt + (j1 - j0) > nbr.size:
                            grown = np.empty(2 * (cnt + j1 - j0), dtype=np.int64)
                            grown[:cnt] = nbr[:cnt]
                            nbr = grown
                        for j in range(j0, j1):
                            d0 = xi0 - xs[j, 0]
                            r2 = d0 * d0
                            if DIM >= 2:
                                d1 = xi1 - xs[j, 1]
                                r2 += d1 * d1
                            if DIM >= 3:
                                d2 = xi2 - xs[j, 2]
                                r2 += d2 * d2
                            nbr[cnt] = j
                            cnt += (r2 < r2max) & (j != i)
                # pass 2: the physics, on neighbours only
                vi0 = vs[i, 0]
                vi1 = vs[i, 1] if DIM >= 2 else 0.0
                vi2 = vs[i, 2] if DIM >= 3 else 0.0
                Pmi = Pm[i]
                Pei = Pe[i] if BG else 0.0
                a0 = 0.0
                a1 = 0.0
                a2 = 0.0
                dr = 0.0
                de = 0.0
                for k in range(cnt):
                    j = nbr[k]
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
                    # grad_i W = dW/dr * x_ij / r
                    g = gfac * shape_df(KID, r * inv_h, DIM) / r
                    u0 = vi0 - vs[j, 0]
                    vdotx = u0 * d0
                    if DIM >= 2:
                        vdotx += (vi1 - vs[j, 1]) * d1
                    if DIM >= 3:
                        vdotx += (vi2 - vs[j, 2]) * d2
                    vdotg = vdotx * g
                    mj = ms[j]
                    pij = Pmi + Pm[j]
                    pe = (Pei + Pe[j]) if BG else pij
                    if AV:
                        if vdotx < 0.0:
                            mu = h * vdotx / (r2 + eta2 * h * h)
                            visc = (-alpha * 0.5 * (cs[i] + cs[j]) * mu + beta * mu * mu) \
                                / (0.5 * (rhos[i] + rhos[j]))
                            pij += visc
                            pe += visc
                    dr += mj * vdotg
                    de += 0.5 * mj * pe * vdotg
                    f = mj * pij * g
                    a0 -= f * d0
                    if DIM >= 2:
                        a1 -= f * d1
                    if DIM >= 3:
                        a2 -= f * d2
                drho[i] = dr
                du[i] = de
                acc[i, 0] = a0
                if DIM >= 2:
                    acc[i, 1] = a1
                if DIM >= 3:
                    acc[i, 2] = a2
                npairs[i] = cnt

    return rhs


@functools.lru_cache(maxsize=None)
def _make_rhs(dim, kid, av, bg, par):
    """Compile (or load from numba's cache) one variant. Every argument is frozen into the
    compiled code, so a switched-off term leaves no trace in it."""
    DIM, KID, AV, BG, PAR = int(dim), int(kid), bool(av), bool(bg), bool(par)
    D = CELL_DIV
    YR = D if DIM >= 2 else 0   # neighbour-cell offsets only along existing axes
    ZR = D if DIM >= 3 else 0

    @nb.njit(parallel=PAR, cache=True, fastmath=False)
    def rhs(xs, vs, rhos, Pm, Pe, cs, ms, active, cc, cell_start, ncell, h, support, sig,
            alpha, beta, eta2, drho, acc, du, npairs):
        n = xs.shape[0]
        r2max = (support * h) ** 2
        inv_h = 1.0 / h
        gfac = sig / h ** (DIM + 1)
        for i in nb.prange(n):
            if not active[i]:
                continue
            xi0 = xs[i, 0]
            xi1 = xs[i, 1] if DIM >= 2 else 0.0
            xi2 = xs[i, 2] if DIM >= 3 else 0.0
            vi0 = vs[i, 0]
            vi1 = vs[i, 1] if DIM >= 2 else 0.0
            vi2 = vs[i, 2] if DIM >= 3 else 0.0
            Pmi = Pm[i]
            Pei = Pe[i] if BG else 0.0
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            dr = 0.0
            de = 0.0
            cnt = 0
            cx, cy, cz = cc[i, 0], cc[i, 1], cc[i, 2]
            for dz in range(-ZR, ZR + 1):
                z = cz + dz
                if z < 0 or z >= ncell[2]:
                    continue
                for dy in range(-YR, YR + 1):
                    y = cy + dy
                    if y < 0 or y >= ncell[1]:
                        continue
                    row = ncell[0] * (y + ncell[1] * z)
                    j0 = cell_start[row + max(cx - D, 0)]
                    j1 = cell_start[row + min(cx + D, ncell[0] - 1) + 1]
                    for j in range(j0, j1):
                        d0 = xi0 - xs[j, 0]
                        r2 = d0 * d0
                        if DIM >= 2:
                            d1 = xi1 - xs[j, 1]
                            r2 += d1 * d1
                        else:
                            d1 = 0.0
                        if DIM >= 3:
                            d2 = xi2 - xs[j, 2]
                            r2 += d2 * d2
                        else:
                            d2 = 0.0
                        if r2 >= r2max or j == i:
                            continue
                        cnt += 1
                        r = np.sqrt(r2)
                        # grad_i W = dW/dr * x_ij / r
                        g = gfac * shape_df(KID, r * inv_h, DIM) / r
                        u0 = vi0 - vs[j, 0]
                        vdotg = u0 * d0
                        vdotx = u0 * d0
                        if DIM >= 2:
                            u1 = vi1 - vs[j, 1]
                            vdotg += u1 * d1
                            vdotx += u1 * d1
                        if DIM >= 3:
                            u2 = vi2 - vs[j, 2]
                            vdotg += u2 * d2
                            vdotx += u2 * d2
                        vdotg *= g
                        mj = ms[j]
                        pij = Pmi + Pm[j]
                        pe = (Pei + Pe[j]) if BG else pij
                        if AV:
                            if vdotx < 0.0:
                                mu = h * vdotx / (r2 + eta2 * h * h)
                                visc = (-alpha * 0.5 * (cs[i] + cs[j]) * mu + beta * mu * mu) \
                                    / (0.5 * (rhos[i] + rhos[j]))
                                pij += visc
                                pe += visc
                        dr += mj * vdotg
                        de += 0.5 * mj * pe * vdotg
                        f = mj * pij * g
                        a0 -= f * d0
                        if DIM >= 2:
                            a1 -= f * d1
                        if DIM >= 3:
                            a2 -= f * d2
            drho[i] = dr
            du[i] = de
            acc[i, 0] = a0
            if DIM >= 2:
                acc[i, 1] = a1
            if DIM >= 3:
                acc[i, 2] = a2
            npairs[i] = cnt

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

