"""Wall treatments that are neither images nor integrated particles (sph.boundary):

repulsive  Monaghan (1994) repulsive boundary forces, in planar form. No ghosts and no fixed
           particles: a fluid particle at distance d < r0 from a rigid or piston wall plane
           (d measured to the wall's current position) gets the acceleration along the inward
           normal
               f(d) = D / d [(r0 / d)^p1 - (r0 / d)^p2],   p1 = 12, p2 = 4,
           Monaghan's Lennard-Jones law with his boundary particles on the wall replaced by
           the wall plane itself (the same law in the wall-normal distance, without the
           ripple of period s along the wall that discrete boundary particles add).
           D: sph.repulsive_D, default c^2. Monaghan takes D of the order
           of the square of the largest speed in the flow; in acoustics that speed is c, and
           c^2 = dp/drho is the scale on which the fluid pushes back, so the wall force is
           comparable with the pressure force the missing kernel half-support would supply.
           r0: sph.repulsive_r0 spacings, default 1/2. Monaghan takes r0 = the initial
           distance of the fluid from the boundary particles; on this cell-centred lattice the
           first row sits s/2 from the wall, so r0 = s/2 starts force-free, whereas r0 = s puts
           f(s/2) = 8160 D / s on that row at t = 0, an impulse whose stiffness allows steps
           of only 1.2e-8 s at s = 1 mm (against 1e-6 s for the SPH terms). Even at r0 = s/2
           the wall force bounds the time step (repulsive_dt_limit; the default dt respects
           it, `check` refuses a larger one).
           The force is conservative, with potential (zero for d >= r0)
               phi(d) = D [((r0/d)^p1 - 1) / p1 - ((r0/d)^p2 - 1) / p2],
           so with full pressure KE + internal energy + sum m phi is conserved between rigid
           walls (with background subtraction the energy equation's p0 work on the truncated
           support is not balanced by the momentum equation, and the energy is not).
           The wall takes no part in the pair sums: the kernel support of particles within
           2 h of it is truncated (no neighbours beyond the wall), which under the full
           pressure p0 pushes them towards the wall; with background subtraction
           (sph.background_pressure) only the gauge pressure is missing.

adami      The generalised wall boundary of Adami, Hu & Adams (2012, J. Comput. Phys. 231,
           7057): fixed wall particles on the lattice continued outside the walls (the layers
           of boundary "fixed_layers", corners filled), whose state is extrapolated from the
           fluid before every right-hand-side evaluation (their Eq. 27, no gravity):
               p_w = (sum_f p_f W_wf - a_w . sum_f rho_f r_wf W_wf) / sum_f W_wf,
           r_wf = x_w - x_f, a_w the wall particle's acceleration (zero on rigid walls and for
           a step piston after its impulsive start, whose delta acceleration a state sampled
           at the evaluation times cannot carry: the velocity jump enters through v_w; the
           sine piston's a_w = dV/dt is used). rho_w from the isentropic equation of state
           p = p0 (rho / rho0)^gamma, u_w = p_w / ((gamma - 1) rho_w), mass rho_w V_w with
           the wall particle's volume V_w = m / rho at the start (spacing^dim by default)
           fixed. Velocity free-slip (inviscid acoustics): along each axis on which the wall
           particle lies outside the domain, v_w = 2 V_wall - vtilde, vtilde the Shepard
           average of the fluid velocity, other components vtilde; so the continuity and
           energy sums see the mirrored normal velocity. A wall particle with no fluid
           neighbour acts on no fluid particle; it gets (p0, rho0, V_wall).

Each kernel is numba (cache=True) with a plain numpy reference beside it for the tests.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .kernels import f_numpy, shape_f
from .pairs.cells import cell_sort
from .walls import wall_positions

P1, P2 = 12.0, 4.0        # Monaghan's exponents
D_MIN = 1e-2              # a particle at or past the plane gets the (huge, finite) force at
                          # d = D_MIN r0; it has already left the gas, which the guard reports


# ---------------------------------------------------------------- Monaghan repulsive walls
def solid_planes(scene, t):
    """(axis, x_w, inward sign) of every rigid or piston wall at time t, as arrays."""
    walls = wall_positions(scene, t)
    ax, xw, sg = [], [], []
    for a in range(scene.dim):
        for end, sign in (("lower", 1.0), ("upper", -1.0)):
            if scene.wall(a, end) in ("rigid", "piston"):
                ax.append(a)
                xw.append(float(walls[(a, end)][0]))
                sg.append(sign)
    return np.array(ax, dtype=np.int64), np.array(xw, dtype=float), np.array(sg, dtype=float)


def repulsive_strength(settings, medium):
    """D [m^2/s^2]: the setting, or c^2 of the medium (see the module note)."""
    D = settings.get("repulsive_D")
    return medium.c ** 2 if D is None else float(D)


def repulsive_stiffness(d, r0, D):
    """-df/dd [1/s^2]: the wall force near distance d acts as a spring of this stiffness."""
    q = r0 / d
    return D / d**2 * ((P1 + 1) * q**P1 - (P2 + 1) * q**P2)


def repulsive_dt_limit(scene, settings):
    """Largest leapfrog step the wall force allows (inf without repulsive walls): the spring of
    stiffness k at the first lattice row's distance d0 = min(s/2, r0) needs dt sqrt(k) <= 2
    (at d0 = r0, k = (p1 - p2) D / r0^2; with D = c^2, r0 = s/2 that is dt <= 0.71 s / c,
    tighter than the SPH limit 0.4 h / c once h > 1.77 s). Returns (limit, d0, k)."""
    walls = set(scene.walls.values())
    if settings["boundary"] != "repulsive" or not walls & {"rigid", "piston"}:
        return math.inf, math.nan, 0.0
    s = settings["spacing"]
    r0 = settings["repulsive_r0"] * s
    d0 = min(0.5 * s, r0)
    k = repulsive_stiffness(d0, r0, repulsive_strength(settings, scene.medium))
    return 2.0 / math.sqrt(k), d0, k


@nb.njit(cache=True)
def repulsive_acc(x, active, axis, xw, sign, r0, D, acc):
    """acc[i] += the wall force per unit mass on each active particle, in place."""
    n = x.shape[0]
    for i in range(n):
        if not active[i]:
            continue
        for k in range(axis.shape[0]):
            a = axis[k]
            d = sign[k] * (x[i, a] - xw[k])
            if d < r0:
                d = max(d, D_MIN * r0)
                q = r0 / d
                q4 = q * q * q * q
                acc[i, a] += sign[k] * D / d * (q4 * q4 * q4 - q4)


def repulsive_acc_numpy(x, active, axis, xw, sign, r0, D):
    """Reference for `repulsive_acc`: the added acceleration (n, dim)."""
    out = np.zeros(x.shape)
    for a, w, s in zip(axis, xw, sign):
        d = s * (x[:, a] - w)
        near = active & (d < r0)
        dd = np.maximum(d[near], D_MIN * r0)
        out[near, a] += s * D / dd * ((r0 / dd) ** P1 - (r0 / dd) ** P2)
    return out


def repulsive_potential(x, active, axis, xw, sign, r0, D):
    """Potential energy per unit mass of each particle in the wall field (energy checks)."""
    out = np.zeros(x.shape[0])
    for a, w, s in zip(axis, xw, sign):
        d = s * (x[:, a] - w)
        near = active & (d < r0)
        q = r0 / np.maximum(d[near], D_MIN * r0)
        out[near] += D * ((q**P1 - 1) / P1 - (q**P2 - 1) / P2)
    return out


# ---------------------------------------------------------------- Adami wall state
@nb.njit(cache=True)
def _wall_sums(xs, vs, rhos, ps, fluid, wall, cc, cell_start, ncell, h, radius, sig, kid,
               reach):
    """For every (sorted) wall particle the fluid sums sum W, sum p W, sum rho r W,
    sum v W over the fluid particles within radius (stencil as count_neighbours). Serial: a
    threaded variant over the wall particles measured 1.4-3x slower on the shared 2-core
    machine (27,136 particles, 6-13 ms serial)."""
    n, dim = xs.shape
    sw = np.zeros(n)
    spw = np.zeros(n)
    srw = np.zeros((n, dim))
    svw = np.zeros((n, dim))
    r2max = radius * radius
    norm = sig / h ** dim
    ry = reach if dim >= 2 else 0
    rz = reach if dim >= 3 else 0
    for i in range(n):
        if not wall[i]:
            continue
        cx, cy, cz = cc[i, 0], cc[i, 1], cc[i, 2]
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
    from .pairs.cells import CELL_DIV
    x = np.ascontiguousarray(x, dtype=float)
    radius = kappa * h
    order, cell_start, ncell = cell_sort(x, radius / CELL_DIV, parallel=False)
    lin = np.repeat(np.arange(int(ncell.prod())), np.diff(cell_start))
    cc = np.stack([lin % ncell[0], (lin // ncell[0]) % ncell[1],
                   lin // (ncell[0] * ncell[1])], axis=1)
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


def warmup(dim, kid):
    """Compile (or load from the cache) both kernels on a tiny set."""
    x = np.random.default_rng(0).random((8, dim))
    ones = np.ones(8)
    wall = np.zeros(8, dtype=np.bool_)
    wall[:4] = True
    wall_sums(x, np.zeros_like(x), ones, ones, wall, 0.3, 2.0, 1.0, kid)
    repulsive_acc(x, ~wall, np.zeros(1, dtype=np.int64), np.zeros(1), np.ones(1), 0.1, 1.0,
                  np.zeros_like(x))
