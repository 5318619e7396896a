"""Initial particle sets: a cell-centred lattice of fluid, plus fixed boundary layers."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FLUID, FIXED = 0, 1


@dataclass
class Particles:
    x: np.ndarray        # (N, dim) positions [m]
    v: np.ndarray        # (N, dim) velocities [m/s]
    rho: np.ndarray      # (N,) density [kg/m^3]
    u: np.ndarray        # (N,) specific internal energy [J/kg]
    m: np.ndarray        # (N,) mass [kg]
    kind: np.ndarray     # (N,) FLUID or FIXED
    x_init: np.ndarray   # (N, dim) start positions (fixed layers on a piston move from these)

    @property
    def n(self):
        return self.x.shape[0]


def lattice_counts(scene, spacing):
    return [int(round(L / spacing)) for L in scene.length]


def build_particles(scene, settings, terms):
    """The run's particles before any relaxation: `lattice` with its state (`particles_at`).
    A run with sph.relax_steps shifts the positions in between (relax.relaxed_particles)."""
    x, kind = lattice(scene, settings, terms.wall)
    return particles_at(x, kind, scene, settings)


def lattice(scene, settings, wall):
    """(positions, kind): fluid on the cell-centred lattice of the domain, disordered by
    sph.disorder; with a wall treatment that has fixed rows (wall.fixed_rows()), FIXED
    particles continue that lattice outside every non-periodic wall (corners too), thinned to
    the points wall.keep_lattice keeps."""
    s = settings["spacing"]
    pad = []
    for a in range(scene.dim):
        lo_w, hi_w = scene.wall(a, "lower"), scene.wall(a, "upper")
        nl = wall.fixed_rows()
        pad.append((nl if lo_w != "periodic" else 0, nl if hi_w != "periodic" else 0))
    axes = []
    for a, n in enumerate(lattice_counts(scene, s)):
        i = np.arange(-pad[a][0], n + pad[a][1])
        axes.append(scene.lower[a] + (i + 0.5) * s)
    grids = np.meshgrid(*axes, indexing="ij")
    x = np.stack([g.ravel(order="F") for g in grids], axis=1)   # x fastest
    outside = (x < np.asarray(scene.lower)) | (x > np.asarray(scene.upper))
    kind = np.where(outside.any(axis=1), FIXED, FLUID).astype(np.int64)
    keep = wall.keep_lattice(outside)
    if keep is not None:
        x, kind = x[keep], kind[keep]
    if settings.get("disorder", 0.0) > 0:
        x = _disorder(x, kind, scene, s, settings["disorder"], settings["disorder_seed"])
    return x, kind


def particles_at(x, kind, scene, settings):
    """Particles at positions x with the scene's initial field evaluated there."""
    s, dim = settings["spacing"], scene.dim
    med = scene.medium
    v, p_gauge = scene.initial.fields(x, scene)
    v[kind == FIXED] = 0.0
    # isentropic start from the initial gauge pressure: p = p0 (rho/rho0)^gamma
    # [[media]]: each particle starts at its medium's rho0 (all share p0); the mass below then
    # follows, m = rho s^dim. A Tait-type liquid (stiffened gas, p_inf > 0, its own gamma):
    # p + p_inf = (p0 + p_inf) (rho/rho0)^gamma, u = (p + gamma p_inf) / ((gamma - 1) rho)
    rho0, gamma, p_inf = med.rho0, med.gamma, 0.0
    if scene.media:
        prop = scene.medium_properties(x)
        rho0 = prop["rho0"]
        if prop["p_inf"].any():
            gamma, p_inf = prop["gamma"], prop["p_inf"]
    ratio = 1.0 + p_gauge / (med.p0 + p_inf)
    rho = rho0 * ratio ** (1.0 / gamma)
    u = ((med.p0 + p_inf) * ratio + (gamma - 1.0) * p_inf) / ((gamma - 1.0) * rho)
    mass = settings["mass"] if settings["mass"] is not None else med.rho0 * s**dim
    # mass follows density on the lattice, so every particle's volume m / rho is the lattice
    # cell: an initial density bump with equal masses would put a spurious p0 / rho^2
    # gradient into the full-pressure momentum equation (no effect at uniform density)
    m = mass * rho / med.rho0
    return Particles(x=x, v=v, rho=rho, u=u, m=m, kind=kind, x_init=x.copy())


def _disorder(x, kind, scene, s, amount, seed):
    """Fluid particles moved by a seeded uniform displacement in +-amount * s per axis, kept
    a twentieth of a spacing inside the walls; fixed particles stay on the lattice."""
    rng = np.random.default_rng(seed)
    x = x.copy()
    fluid = kind == FLUID
    x[fluid] += rng.uniform(-amount * s, amount * s, (int(fluid.sum()), x.shape[1]))
    lo, hi = np.asarray(scene.lower), np.asarray(scene.upper)
    for a in range(scene.dim):
        if scene.wall(a, "lower") != "periodic":
            x[fluid, a] = np.clip(x[fluid, a], lo[a] + 0.05 * s, hi[a] - 0.05 * s)
    return x
