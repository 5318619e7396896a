"""Monaghan (1994) repulsive walls, in planar form: no ghosts and no fixed particles; a fluid
particle at distance d < r0 from a rigid or piston wall plane gets the acceleration along the
inward normal f(d) = D / d [(r0 / d)^12 - (r0 / d)^4]. D (sph.repulsive_D) defaults to c^2,
r0 (sph.repulsive_r0, in spacings) to 1/2, so the lattice's first row starts force-free. The
force is a stiff spring near the wall and bounds the time step (`spring_limit`).
docs/sph-walls.md has the choice of D and r0, the potential and the energy balance.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from ....errors import ConfigError
from ....settings import Option
from ..particles import FIXED
from .base import WallTreatment
from .mirror import Mirror
from .planes import solid_planes

P1, P2 = 12.0, 4.0        # Monaghan's exponents
D_MIN = 1e-2              # a particle at or past the plane gets the (huge, finite) force at
                          # d = D_MIN r0; it has already left the gas, which the guard reports

OPTIONS = (
    Option("repulsive_D", "number", None, "strength D [m^2/s^2] of the repulsive wall force "
           "(boundary = repulsive); default c^2 of the medium", positive=True, optional=True),
    Option("repulsive_r0", "number", 0.5, "range r0 of the repulsive wall force, in "
           "spacings (boundary = repulsive); 0.5: the lattice's first row, at s/2 from the "
           "wall, starts force-free", positive=True),
)


class Repulsive(WallTreatment):
    TERMS = ("repulsive_walls",)
    OPTIONS = OPTIONS
    SUMMARY = "Monaghan 1994 wall forces"

    def __init__(self, scene, settings):
        super().__init__(scene, settings)
        self.r0 = settings["repulsive_r0"] * settings["spacing"]
        self.D = repulsive_strength(settings, scene.medium)

    def dt_limit(self):
        return spring_limit(self.scene, self.settings)[0] if self.solid else math.inf

    def validate(self):
        dt = self.settings["dt"]
        if not self.solid or dt is None:
            return
        wall_dt, d0, k = spring_limit(self.scene, self.settings)
        if dt > wall_dt * (1 + 1e-12):
            raise ConfigError(self.scene.source, "sph.dt", dt, f"must be <= {wall_dt:.4g} s "
                              f"for the repulsive walls: their force is a spring of stiffness "
                              f"{k:.4g} 1/s^2 at the first row's distance {d0:.4g} m, and the "
                              f"leapfrog needs dt sqrt(k) <= 2 (or lower sph.repulsive_D, or "
                              f"raise sph.repulsive_r0)")

    def attach(self, parts):
        self.fluid = ~(parts.kind == FIXED)

    def after_rates(self, x, drho, acc, du, t, part):
        if self.solid and part != 1:
            ax, xw, sg = solid_planes(self.scene, t)
            repulsive_acc(x, self.fluid, ax, xw, sg, self.r0, self.D, acc)

    def relaxation(self):
        # mirrored: the kernel deficit at a bare wall would pull the particles onto it
        return Mirror(self.scene, {**self.settings, "boundary": "mirror"})

    def warmup(self):
        if not self.solid:
            return
        x = np.random.default_rng(0).random((8, self.scene.dim))
        active = np.zeros(8, dtype=np.bool_)
        active[4:] = True
        repulsive_acc(x, active, np.zeros(1, dtype=np.int64), np.zeros(1), np.ones(1), 0.1,
                      1.0, np.zeros_like(x))


def repulsive_strength(settings, medium):
    """D [m^2/s^2]: the setting, or c^2 of the medium (docs/sph-walls.md)."""
    D = settings.get("repulsive_D")
    return medium.c ** 2 if D is None else float(D)


def repulsive_stiffness(d, r0, D):
    """-df/dd [1/s^2]: the wall force near distance d acts as a spring of this stiffness."""
    q = r0 / d
    return D / d**2 * ((P1 + 1) * q**P1 - (P2 + 1) * q**P2)


def spring_limit(scene, settings):
    """Largest leapfrog step the wall force allows: the spring of stiffness k at the first
    lattice row's distance d0 = min(s/2, r0) needs dt sqrt(k) <= 2 (at d0 = r0,
    k = (p1 - p2) D / r0^2; with D = c^2, r0 = s/2 that is dt <= 0.71 s / c, tighter than the
    SPH limit 0.4 h / c once h > 1.77 s). Returns (limit, d0, k)."""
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
