"""Wall treatments: mirror particles and periodic images, made fresh at every evaluation.

Each ghost copies the state of a source particle (density, energy, mass); only its position
and velocity differ:
  mirror   x' = 2 x_w - x, normal velocity v_n' = 2 v_w - v_n (v_w = 0 for a rigid wall, the
           piston's velocity for a moving one), tangential velocity unchanged;
  periodic x' = x +- L, same velocity.
Axes are treated one after the other, each over the real particles and the ghosts made so far,
so the corner regions are filled with images of images.
"""
from __future__ import annotations

import numpy as np


def wall_positions(scene, t):
    """Current position and normal velocity of each wall: {(axis, end): (x_w, v_w)}."""
    out = {}
    for a in range(scene.dim):
        for end, base in (("lower", scene.lower[a]), ("upper", scene.upper[a])):
            side = f"{'xyz'[a]}_{end}"
            piston = scene.piston_on(side)
            if piston is None:
                out[(a, end)] = (base, 0.0)
            else:
                sgn = piston.inward
                out[(a, end)] = (base + sgn * piston.displacement(t), sgn * piston.velocity(t))
    return out


def make_ghosts(x, v, scene, terms, radius, t):
    """Ghost positions, velocities and the index of each ghost's real source particle."""
    xs, vs, src = [x], [v], [np.arange(x.shape[0])]
    walls = wall_positions(scene, t) if terms.mirror_walls else None
    for a in range(scene.dim):
        X = np.concatenate(xs)
        V = np.concatenate(vs)
        S = np.concatenate(src)
        lo_type, hi_type = scene.wall(a, "lower"), scene.wall(a, "upper")
        if lo_type == "periodic":
            L = scene.length[a]
            for sel, shift in ((X[:, a] < scene.lower[a] + radius, L),
                               (X[:, a] > scene.upper[a] - radius, -L)):
                g = X[sel].copy()
                g[:, a] += shift
                xs.append(g), vs.append(V[sel]), src.append(S[sel])
        elif terms.mirror_walls:
            for end, sgn in (("lower", 1.0), ("upper", -1.0)):
                xw, vw = walls[(a, end)]
                sel = sgn * (X[:, a] - xw) < radius
                g = X[sel].copy()
                gv = V[sel].copy()
                g[:, a] = 2.0 * xw - g[:, a]
                gv[:, a] = 2.0 * vw - gv[:, a]
                xs.append(g), vs.append(gv), src.append(S[sel])
    if len(xs) == 1:
        return x[:0], v[:0], np.zeros(0, dtype=np.int64)
    return np.concatenate(xs[1:]), np.concatenate(vs[1:]), np.concatenate(src[1:])
