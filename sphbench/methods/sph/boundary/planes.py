"""Where the walls are: each wall's position and normal velocity at time t (pistons move)."""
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
