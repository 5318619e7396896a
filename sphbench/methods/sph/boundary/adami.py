"""The generalised wall boundary of Adami, Hu & Adams (2012, J. Comput. Phys. 231, 7057): the
fixed layers outside the walls hold a state extrapolated from the fluid before every
right-hand side (their Eq. 27, no gravity), pressure from a kernel average with the wall's
acceleration, free-slip velocity mirrored across the wall. docs/sph-walls.md has the formulas.
Each kernel is numba (cache=True) with a plain numpy reference beside it for the tests.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..kernels import f_numpy, kernel_id, shape_f, sigma, support
from ..pairs.cells import CELL_DIV, cell_coords, cell_sort, stencil_row, stencil_size
from ..particles import FIXED
from .fixed_layers import FixedLayers
from .planes import wall_positions


class Adami(FixedLayers):
    """Fixed layers whose state is refilled from the fluid at each evaluation, not integrated;
    probes and lines sample the fluid only."""
    TERMS = ("fixed_layers", "adami_walls")
    SUMMARY = "Adami, Hu & Adams 2012 extrapolated wall particles on the fixed layers"

    def attach(self, parts):
        st = self.settings
        kern = st["kernel"]
        self.fixed = parts.kind == FIXED
        self.fixed_idx = np.flatnonzero(self.fixed)
        self.identity = np.arange(parts.n)
        self.state = (AdamiWalls(self.scene, parts, self.fixed, st["h"], support(kern),
                                sigma(kern, self.scene.dim), kernel_id(kern))
                     if self.solid else None)

    def before_rates(self, x, v, rho, p, m, t):
        if self.state is None:
            return rho, p, m, v
        # fixed particles only: no ghosts in the sums
        return self.state.fill(x, v, rho, p, m, self.identity, t)

    def after_rates(self, x, drho, acc, du, t, part):
        if self.state is not None and self.fixed_idx.size:
            drho[self.fixed_idx] = 0.0     # the wall state is refilled, not integrated
            du[self.fixed_idx] = 0.0

    def sample_mass(self, m):
        return np.where(self.fixed, 0.0, m) if self.state is not None else m

    def warmup(self):
        if not self.solid:
            return
        x = np.random.default_rng(0).random((8, self.scene.dim))
        ones = np.ones(8)
        wall = np.zeros(8, dtype=np.bool_)
        wall[:4] = True
        wall_sums(x, np.zeros_like(x), ones, ones, wall, 0.3, 2.0, 1.0,
                  kernel_id(self.settings["kernel"]))


# ---------------------------------------------------------------- the wall state
@nb.njit(cache=True)
def _wall_sums(xs, vs, rhos, ps, fluid, wall, cc, cell_start, ncell, h, radius, sig, kid,
               reach):
    """For every (sorted) wall particle the fluid sums sum W, sum p W, sum rho r W,
    sum v W over the fluid particles within radius (the cell stencil of pairs/cells.py). Serial: a
    threaded variant was measured slower (docs/sph-walls.md)."""
    n, dim = xs.shape
    sw = np.zeros(n)
    spw = np.zeros(n)
    srw = np.zeros((n, dim))
    svw = np.zeros((n, dim))
    r2max = radius * radius
    norm = sig / h ** dim
    for i in range(n):
        if not wall[i]:
            continue
        cx, cy, cz = cc[i, 0], cc[i, 1], cc[i, 2]
        for k in range(stencil_size(reach, dim, False)):
            j0, j1 = stencil_row(k, i, cx, cy, cz, ncell, cell_start, reach, dim, False)
            for j in range(j0, j1):
                if not fluid[j]:
                    continue
                r2 = 0.0
                for d in range(dim):
                    t = xs[i, d] - xs[j, d]
                    r2 += t * t
                if r2 < r2max:
                    w = norm * shape_f(kid, math.sqrt(r2) / h, dim)
                    sw[i] += w
                    spw[i] += ps[j] * w
                    for d in range(dim):
                        srw[i, d] += rhos[j] * (xs[i, d] - xs[j, d]) * w
                        svw[i, d] += vs[j, d] * w
    return sw, spw, srw, svw


def wall_sums(x, v, rho, p, wall, h, kappa, sig, kid):
    """(sum W, sum p W, sum rho r W, sum v W) over the fluid (~wall) neighbours of each wall
    particle, in input order (zero rows for fluid particles), through cell lists."""
    x = np.ascontiguousarray(x, dtype=float)
    radius = kappa * h
    order, cell_start, ncell = cell_sort(x, radius / CELL_DIV, parallel=False)
    cc = cell_coords(cell_start, ncell)
    ws = np.ascontiguousarray(wall[order], dtype=np.bool_)
    sums = _wall_sums(
        np.ascontiguousarray(x[order]), np.ascontiguousarray(v[order]),
        np.ascontiguousarray(rho[order]), np.ascontiguousarray(p[order]), ~ws, ws, cc,
        cell_start, ncell, float(h), float(radius), float(sig), int(kid), CELL_DIV)
    out = []
    for s in sums:
        o = np.empty_like(s)
        o[order] = s
        out.append(o)
    return tuple(out)


def wall_sums_numpy(x, v, rho, p, wall, h, kappa, sig, kernel):
    """Brute-force reference for `wall_sums` (kernel by name)."""
    dim = x.shape[1]
    r = x[:, None, :] - x[None, :, :]                      # r_wf = x_w - x_f
    q = np.sqrt(np.sum(r * r, axis=-1)) / h
    W = sig / h**dim * f_numpy(kernel, q, dim) * (q < kappa)
    W = W * (wall[:, None] & ~wall[None, :])
    sw = W.sum(axis=1)
    spw = W @ p
    srw = np.einsum("ij,ijd->id", W * rho[None, :], r)
    svw = W @ v
    return sw, spw, srw, svw


def adami_state(sums, a_w, v_wall, outside, p0, rho0, gamma, vol):
    """Wall state (rho, p, u, m, v) from the fluid sums of `wall_sums` (rows of wall
    particles): a_w (n, dim) wall acceleration, v_wall (n, dim) wall velocity, outside (n, dim)
    the axes on which each lies outside the domain, vol (n,) fixed volumes."""
    sw, spw, srw, svw = sums
    seen = sw > 0.0
    safe = np.where(seen, sw, 1.0)
    p = np.where(seen, (spw - np.sum(a_w * srw, axis=1)) / safe, p0)
    vt = np.where(seen[:, None], svw / safe[:, None], v_wall)
    v = np.where(outside, 2.0 * v_wall - vt, vt)
    rho = rho0 * (p / p0) ** (1.0 / gamma)
    u = p / ((gamma - 1.0) * rho)
    return rho, p, u, rho * vol, v


def piston_acceleration(piston, t):
    """dV/dt of a piston (into the domain) at t: zero for a step after its start."""
    if piston.history == "step" or t < piston.t_start:
        return 0.0
    w = 2.0 * math.pi * piston.frequency
    return piston.v0 * w * math.cos(w * (t - piston.t_start))


class AdamiWalls:
    """Fills the state of the fixed (wall) particles before each right-hand side."""

    def __init__(self, scene, parts, fixed, h, kappa, sig, kid):
        self.scene, self.fixed = scene, fixed
        self.h, self.kappa, self.sig, self.kid = h, kappa, sig, kid
        self.vol = parts.m / parts.rho          # wall particle volume, fixed (s^dim)
        med = scene.medium
        self.p0, self.rho0, self.gamma = med.p0, med.rho0, med.gamma
        self.solid = [a for a in range(scene.dim) if scene.wall(a, "lower") != "periodic"]

    def fill(self, X, V, rho, p, m, idx, t):
        """Copies of (rho, p, m, V) over the particle set X (idx: the real source of each row;
        the solver passes the real particles only, so next to a periodic seam a wall particle
        misses the fluid across it) with the wall rows replaced by the extrapolated state."""
        wall = self.fixed[idx]
        rows = np.flatnonzero(wall)
        if rows.size == 0:
            return rho, p, m, V
        sums = wall_sums(X, V, rho, p, wall, self.h, self.kappa, self.sig, self.kid)
        sums = tuple(s[rows] for s in sums)
        dim = X.shape[1]
        xw = X[rows]
        walls = wall_positions(self.scene, t)
        outside = np.zeros((rows.size, dim), dtype=bool)
        v_wall = np.zeros((rows.size, dim))
        a_w = np.zeros((rows.size, dim))
        for a in self.solid:
            (lo, vlo), (hi, vhi) = walls[(a, "lower")], walls[(a, "upper")]
            below, above = xw[:, a] < lo, xw[:, a] > hi
            outside[:, a] = below | above
            v_wall[below, a], v_wall[above, a] = vlo, vhi
            for end, sel in (("lower", below), ("upper", above)):
                pist = self.scene.piston_on(f"{'xyz'[a]}_{end}")
                if pist is not None:
                    a_w[sel, a] = pist.inward * piston_acceleration(pist, t)
        rw, pw, _, mw, vw = adami_state(sums, a_w, v_wall, outside, self.p0, self.rho0,
                                        self.gamma, self.vol[idx[rows]])
        rho, p, m, V = rho.copy(), p.copy(), m.copy(), V.copy()
        rho[rows], p[rows], m[rows], V[rows] = rw, pw, mw, vw
        return rho, p, m, V
