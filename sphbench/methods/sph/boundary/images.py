"""Ghost particles: mirror images about rigid and piston walls, periodic images.

Each ghost copies the state of a source particle and differs only in position and velocity
(mirror: x' = 2 x_w - x, v_n' = 2 v_w - v_n; periodic: x' = x +- L); axes are imaged one after
the other, with or without images of images in edges and corners. docs/sph-walls.md has the
rules; the treatments in this package decide which images a run has.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .planes import wall_positions

# how a ghost is made from its source along one axis (rates.py remakes ghosts with these)
NONE, MIRROR_LO, MIRROR_HI, SHIFT_UP, SHIFT_DOWN = 0, 1, 2, 3, 4


@nb.njit(cache=True)
def _images(x, v, gx, gv, gs, a, periodic, lo, hi, shift_or_vw_lo, shift_or_vw_hi, radius,
            of_ghosts, skip):
    """gx, gv, gs followed by the images along axis a of the real particles and (of_ghosts) of
    the ghosts so far: first those of the lower end, then those of the upper end, each in index
    order. Real particles with skip[k] (fixed corner particles) are not imaged.
    periodic: lo, hi are the thresholds x < lo, x > hi and the shifts +-L move the copies;
    mirror: lo, hi are the wall positions, the normal velocity becomes 2 v_w - v_n."""
    n, dim = x.shape
    ng = gx.shape[0]
    nsrc = n + ng if of_ghosts else n
    out_n = ng
    for end in range(2):
        for k in range(nsrc):
            if k < n and skip[k]:
                continue
            xa = x[k, a] if k < n else gx[k - n, a]
            out_n += _selected(xa, end, periodic, lo, hi, radius)
    ox = np.empty((out_n, dim))
    ov = np.empty((out_n, dim))
    os_ = np.empty(out_n, dtype=np.int64)
    ox[:ng] = gx
    ov[:ng] = gv
    os_[:ng] = gs
    m = ng
    for end in range(2):
        w = lo if end == 0 else hi
        sv = shift_or_vw_lo if end == 0 else shift_or_vw_hi
        for k in range(nsrc):
            if k < n and skip[k]:
                continue
            xa = x[k, a] if k < n else gx[k - n, a]
            if not _selected(xa, end, periodic, lo, hi, radius):
                continue
            for d in range(dim):
                ox[m, d] = x[k, d] if k < n else gx[k - n, d]
                ov[m, d] = v[k, d] if k < n else gv[k - n, d]
            os_[m] = k if k < n else gs[k - n]
            if periodic:
                ox[m, a] += sv
            else:
                ox[m, a] = 2.0 * w - ox[m, a]
                ov[m, a] = 2.0 * sv - ov[m, a]
            m += 1
    return ox, ov, os_


@nb.njit(cache=True, inline="always")
def _selected(xa, end, periodic, lo, hi, radius):
    # the same comparisons as the numpy form they replace, so the same particles are chosen
    if periodic:
        return xa < lo if end == 0 else xa > hi
    return (xa - lo) < radius if end == 0 else -1.0 * (xa - hi) < radius


def make_ghosts(x, v, scene, radius, t, fixed=None, mirror=False, corners=True):
    """Ghost positions, velocities and the index of each ghost's real source particle:
    periodic images along periodic axes, and with `mirror` mirror images about the rigid and
    piston walls (with `corners` also of the ghosts made so far, so edges and corners fill).
    `fixed` (bool per real particle) marks fixed particles, which mirrors do not image."""
    x = np.ascontiguousarray(x, dtype=float)
    v = np.ascontiguousarray(v, dtype=float)
    gx, gv, gs = x[:0], v[:0], np.zeros(0, dtype=np.int64)
    none = np.zeros(x.shape[0], dtype=np.bool_)
    skip = none if fixed is None else np.ascontiguousarray(fixed, dtype=np.bool_)
    walls = wall_positions(scene, t) if mirror else None
    for a in range(scene.dim):
        if scene.wall(a, "lower") == "periodic":
            L = scene.length[a]
            gx, gv, gs = _images(x, v, gx, gv, gs, a, True, scene.lower[a] + radius,
                                 scene.upper[a] - radius, float(L), float(-L), radius, True,
                                 none)
        elif mirror:
            (xlo, vlo), (xhi, vhi) = walls[(a, "lower")], walls[(a, "upper")]
            gx, gv, gs = _images(x, v, gx, gv, gs, a, False, float(xlo), float(xhi),
                                 float(vlo), float(vhi), float(radius), corners,
                                 skip)
    return gx, gv, gs


def ghost_codes(x, gx, gsrc, scene, mirror=False):
    """Per-axis transform that makes each ghost from its source (see rates.py): NONE,
    MIRROR_LO / MIRROR_HI about the lower / upper wall, SHIFT_UP / SHIFT_DOWN by +L / -L. Each
    axis images a particle at most once, so the transforms of the axes compose independently."""
    dim = scene.dim
    code = np.zeros((gx.shape[0], dim), dtype=np.int8)
    src = x[gsrc]
    for a in range(dim):
        diff = gx[:, a] - src[:, a]
        if scene.wall(a, "lower") == "periodic":
            L = scene.length[a]
            code[diff > 0.5 * L, a] = SHIFT_UP
            code[diff < -0.5 * L, a] = SHIFT_DOWN
        elif mirror:
            # a mirror image lies beyond its wall: below the source for the lower wall
            code[diff < 0.0, a] = MIRROR_LO
            code[diff > 0.0, a] = MIRROR_HI
    return code
