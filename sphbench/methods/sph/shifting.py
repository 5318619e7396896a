"""Particle shifting during the run (Lind et al. 2012, J. Comput. Phys. 231, 1499), against
the clumping of particles in tension: after every step each fluid particle moves by
dr_i = -A h^2 grad C_i (C_i = sum_j V_j W_ij, V = m / rho, A = sph.shift_coefficient), and
its density and energy follow by a first-order Taylor step, f_i += dr_i . grad f_i (the
velocity is not corrected). The gradients come from the run's own pair list and compiled
pair loop (its walls, images and their positions at t), three passes a step (the variant
the run already compiled, so no new compilation). docs/sph-equations.md has the measured
effect.
"""
from __future__ import annotations

import numpy as np

from ...errors import ConfigError
from .pairs.reference import pair_geometry
from .particles import FLUID

MAX_STEP = 0.1   # largest shift of one step, in spacings (as in relax.py)


def check(scene, settings):
    if settings["boundary"] == "repulsive":
        raise ConfigError(scene.source, "sph.shift_coefficient", settings["shift_coefficient"],
                          "needs wall images or wall particles: with boundary = 'repulsive' "
                          "the kernel deficit at a bare wall would shift the particles onto it")


def gradients(sysm, x, vol, fields, t):
    """grad C_i (C_i = sum_j V_j W_ij) and the SPH gradients sum_j V_j (f_j - f_i) grad_i W_ij
    of `fields` (positive per-particle arrays) for volumes V, at the run's current pair list.
    The momentum pass with rho = 1, P_j = f_j, mass V_j and no viscosity gives
    a_i(f) = -sum_j V_j (f_i + f_j) grad_i W_ij, so a_i(1/2) = -grad C_i and the gradient is
    -a_i(f) + 2 f_i a_i(1/2)."""
    n, dim = x.shape
    wpos, wvel = sysm._wall_arrays(t)
    ones = np.ones(n)
    zero = np.zeros_like(x)
    kw = dict(p0=0.0, gamma=1.0, alpha=0.0, beta=0.0, eta2=sysm.settings["eta2"],
              wpos=wpos, wvel=wvel, plen=sysm.plen, fixed=sysm.fixed,
              stress=sysm.stress,
              temperature=ones if sysm.terms.heat_conduction else None)   # zero v: no viscosity
    _, half, _, _ = sysm.plist.rates(x, zero, ones, 0.5 * ones, vol, **kw)
    out = [-half]
    for f in fields:
        _, af, _, _ = sysm.plist.rates(x, zero, ones, f, vol, **kw)
        out.append(-af + 2.0 * f[:, None] * half)
    return out


def shift(sysm, x, rho, u, t):
    """One shifting step in place (fluid particles only)."""
    st = sysm.settings
    h, s = st["h"], st["spacing"]
    # V = m / rho: C = 1 for any density field the particles carry consistently, so a
    # compressed region (a shock) is not taken for a clump (s^dim would push particles out of it)
    grad_c, grad_rho, grad_u = gradients(sysm, x, sysm.parts.m / rho, (rho, u), t)
    dr = -st["shift_coefficient"] * h * h * grad_c
    size = np.sqrt(np.sum(dr * dr, axis=1))
    dr *= np.minimum(1.0, MAX_STEP * s / np.maximum(size, 1e-300))[:, None]
    dr[sysm.parts.kind != FLUID] = 0.0
    x += dr
    rho += np.sum(dr * grad_rho, axis=1)
    u += np.sum(dr * grad_u, axis=1)
    sysm.wrap_periodic(x)


def gradients_numpy(x, vol, f, kernel, h):
    """Dense numpy reference of `gradients` for a set without ghosts: (grad C, grad f)."""
    dx, _, g = pair_geometry(x, kernel, h)
    grad = g[:, :, None] * dx * vol[None, :, None]
    return np.sum(grad, axis=1), np.sum((f[None, :] - f[:, None])[:, :, None] * grad, axis=1)
