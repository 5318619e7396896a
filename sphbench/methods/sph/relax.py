"""Relaxation of disordered particles towards uniform volume, before a run.

Particle shifting (Lind et al. 2012, J. Comput. Phys. 231, 1499), iterated with the acoustic
field off: every fluid particle moves by dr_i = -A h^2 grad C_i, C_i = sum_j V_j W_ij the
kernel sum of volumes, computed by the compiled momentum right-hand side at a uniform pressure
with the run's walls and images (or those its treatment's `relaxation()` names). The solver
runs it as its own step between building the lattice and setting the initial field
(`relaxed_particles`). docs/sph-relax.md has the derivation and the measured range of A.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ...errors import ConfigError
from .kernels import W, Smoothing, support
from .pairs.pair_list import pair_rates
from .pairs.reference import pair_geometry
from .pairs.pair_loop import make_pair_loop
from .particles import FLUID, lattice, particles_at
from .terms import Terms

MAX_STEP = 0.1   # largest shift of one iteration, in spacings
DEFAULT_A = 0.25  # D = A h^2 (see above)
MAX_A = 0.5


def _relax_terms(terms, scene):
    """The run's walls and images with every optional physics term off: P_i + P_j exactly.
    The walls are those the treatment's `relaxation()` names (a wall the run models without
    particles, a repulsive force, is mirrored: the kernel deficit at a bare wall would pull
    the particles onto it)."""
    off = {f: False for f in ("artificial_viscosity", "background_pressure",
                              "gradient_correction") if hasattr(terms, f)}
    return dataclasses.replace(terms, wall=terms.wall.relaxation(), **off)


def check(scene, settings):
    """The shift is an explicit iteration: too large a step amplifies the shortest modes."""
    A = settings.get("relax_coefficient", DEFAULT_A)
    if A > MAX_A:
        raise ConfigError(scene.source, "sph.relax_coefficient", A,
                          f"must be in (0, {MAX_A}]: a larger shift per iteration amplifies "
                          "the shortest lattice modes instead of damping them (measured: "
                          "0.75 at h/s = 1 in 2-D)")


def shift_direction(x, kind, scene, settings, terms):
    """-grad C_i (N, dim) at positions x (zero for fixed particles), through the compiled RHS
    with the run's ghosts; C uses the lattice volume s^dim for every particle."""
    dim = scene.dim
    kern, h, s = settings["kernel"], settings["h"], settings["spacing"]
    rt = _relax_terms(terms, scene)
    loop = make_pair_loop(Terms(dim=dim, kernel=kern))
    fixed = kind != FLUID
    n = x.shape[0]
    X = x
    if rt.wall.has_ghosts:   # images at the walls' t = 0 positions
        gx, _, _ = rt.wall.ghosts(x, np.zeros_like(x), support(kern) * h, 0.0, fixed)
        X = np.concatenate([x, gx])
    total = X.shape[0]
    ones = np.ones(total)
    _, acc, _, _ = pair_rates(loop, np.ascontiguousarray(X), np.zeros_like(X), ones,
                              0.5 * ones, np.full(total, s**dim), n,
                              smoothing=Smoothing.of(kern, dim, h), p0=0.0, gamma=1.4,
                              alpha=0.0, beta=0.0, eta2=0.01)
    acc[fixed] = 0.0
    return acc


def shift_direction_numpy(x, kind, kernel, h, spacing):
    """Dense numpy reference of `shift_direction` for a set without ghosts (small N)."""
    dx, _, g = pair_geometry(x, kernel, h)
    out = -spacing**x.shape[1] * np.sum(g[:, :, None] * dx, axis=1)
    out[kind != FLUID] = 0.0
    return out


def _keep_inside(x, fluid, scene, s):
    lo, hi = np.asarray(scene.lower), np.asarray(scene.upper)
    for a in range(scene.dim):
        if scene.wall(a, "lower") == "periodic":
            x[fluid, a] = lo[a] + np.mod(x[fluid, a] - lo[a], hi[a] - lo[a])
        else:
            x[fluid, a] = np.clip(x[fluid, a], lo[a] + 0.05 * s, hi[a] - 0.05 * s)


def relax_positions(x, kind, scene, settings, terms, steps=None, coefficient=None):
    """Fluid positions after `steps` shifting iterations (default: the settings'
    relax_steps and relax_coefficient A); fixed particles unchanged."""
    steps = settings.get("relax_steps", 0) if steps is None else steps
    A = settings.get("relax_coefficient", DEFAULT_A) if coefficient is None else coefficient
    h, s = settings["h"], settings["spacing"]
    x = np.array(x, dtype=float, copy=True)
    fluid = kind == FLUID
    cap = MAX_STEP * s
    for _ in range(int(steps)):
        dr = A * h * h * shift_direction(x, kind, scene, settings, terms)
        size = np.sqrt(np.sum(dr * dr, axis=1))
        dr *= np.minimum(1.0, cap / np.maximum(size, 1e-300))[:, None]
        x[fluid] += dr[fluid]
        _keep_inside(x, fluid, scene, s)
    return x


def relaxed_particles(scene, settings, terms):
    """The run's particles: the lattice (`particles.lattice`), shifted by sph.relax_steps
    iterations when there are any, then the initial field at the final positions."""
    x, kind = lattice(scene, settings, terms.wall)
    if settings.get("relax_steps", 0) > 0:   # shift towards uniform volume, field off
        x = relax_positions(x, kind, scene, settings, terms)
    return particles_at(x, kind, scene, settings)


# ---------------------------------------------------------------- how disordered a set is
def interior(x, scene, margin):
    """Points farther than `margin` from every rigid or piston wall (periodic axes: all)."""
    keep = np.ones(len(x), dtype=bool)
    for a in range(scene.dim):
        if scene.wall(a, "lower") != "periodic":
            keep &= (x[:, a] > scene.lower[a] + margin) & (x[:, a] < scene.upper[a] - margin)
    return keep


def _periodic_images(x, scene, radius):
    """x followed by its periodic images within `radius` of the box (source index of each)."""
    X, src = x, np.arange(len(x))
    for a in range(scene.dim):
        if scene.wall(a, "lower") != "periodic":
            continue
        L, lo, hi = scene.length[a], scene.lower[a], scene.upper[a]
        lo_sel, hi_sel = X[:, a] < lo + radius, X[:, a] > hi - radius
        up, dn = X[lo_sel].copy(), X[hi_sel].copy()
        up[:, a] += L
        dn[:, a] -= L
        X = np.concatenate([X, up, dn])
        src = np.concatenate([src, src[lo_sel], src[hi_sel]])
    return X, src


def disorder_metrics(x, kind, scene, kernel, h, spacing, m=None, rho=None):
    """How far a particle set is from uniform volume, over the fluid particles at least one
    kernel support from every rigid or piston wall (there all neighbours are real particles
    or periodic images):
      kernel_sum_rms   RMS of C_i / mean(C) - 1 with C_i = sum_j V_j W_ij the kernel sum of
                       volumes V_j = m_j / rho_j (s^dim without m, rho): 0 on a lattice, and
                       a smooth acoustic field changes it only at O(h^2), since volumes and
                       distances shrink together
      kernel_sum_max   the largest |C_i / mean(C) - 1|
      min_pair_over_s  the smallest distance between two fluid particles, in spacings
                       (anywhere in the domain: clumping shows here first)
    """
    from scipy.spatial import cKDTree
    dim = scene.dim
    radius = support(kernel) * h
    fluid = kind == FLUID
    vol = (np.full(len(x), spacing**dim) if m is None
           else np.asarray(m, float) / np.asarray(rho, float))
    X, src = _periodic_images(x, scene, radius)
    tree = cKDTree(X)
    sel = np.flatnonzero(fluid & interior(x, scene, radius))
    C = np.empty(sel.size)
    for k, nb in enumerate(tree.query_ball_point(x[sel], radius)):
        r = np.linalg.norm(X[nb] - x[sel[k]], axis=1)
        C[k] = np.dot(vol[src[nb]], W(kernel, r, h, dim))
    dev = C / C.mean() - 1.0 if C.size else np.array([np.nan])
    xf, _ = _periodic_images(x[fluid], scene, 2.0 * spacing)
    d, _ = cKDTree(xf).query(x[fluid], k=2)
    return {"kernel_sum_rms": float(np.sqrt(np.mean(dev**2))),
            "kernel_sum_max": float(np.max(np.abs(dev))),
            "min_pair_over_s": float(d[:, 1].min() / spacing)}


def kernel_sum_numpy(x, vol, kernel, h):
    """Dense reference: C_i = sum_j V_j W_ij over all pairs (self included), no images."""
    dim = x.shape[1]
    r = np.sqrt(np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1))
    return np.sum(vol[None, :] * W(kernel, r, h, dim), axis=1)
