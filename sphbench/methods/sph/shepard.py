"""Shepard-normalised kernel interpolation of particle fields at points (lines, probes)."""
from __future__ import annotations

import numba as nb
import numpy as np

from .kernels import shape_f


@nb.njit(cache=True)
def shepard_sample(points, xs, src, cstart, cand, ms, rhos, fs, h, support, sig, kid):
    """Shepard-normalised kernel interpolation of f at points, over the candidate particles
    cand[cstart[k]:cstart[k + 1]] of point k (indices into xs; particle j carries the mass,
    density and f of source src[j])."""
    npt, dim = points.shape
    out = np.full(npt, np.nan)
    r2max = (support * h) ** 2
    for k in range(npt):
        num = 0.0
        den = 0.0
        for q in range(cstart[k], cstart[k + 1]):
            j = cand[q]
            r2 = 0.0
            for d in range(dim):
                t = points[k, d] - xs[j, d]
                r2 += t * t
            if r2 < r2max:
                i = src[j]
                w = ms[i] / rhos[i] * shape_f(kid, np.sqrt(r2) / h, dim)
                num += w * fs[i]
                den += w
        if den > 0.0:
            out[k] = num / den
    return out


def sample_candidates(points, xs, reach):
    """Candidates of `shepard_sample`: for each point the particles within `reach` (a k-d
    tree query), as (cstart, cand)."""
    from scipy.spatial import cKDTree
    found = cKDTree(xs).query_ball_point(points, reach)
    sizes = np.array([len(f) for f in found], dtype=np.int64)
    cstart = np.zeros(len(found) + 1, dtype=np.int64)
    np.cumsum(sizes, out=cstart[1:])
    cand = (np.concatenate([np.asarray(f, dtype=np.int64) for f in found]) if len(found)
            else np.zeros(0, dtype=np.int64))
    return cstart, cand
