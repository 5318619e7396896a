"""Sample any method's snapshot at arbitrary points, so methods compare on common ground.

- SPH: Shepard-normalised kernel interpolation, p(x) = sum_j V_j p_j W(x - x_j) /
  sum_j V_j W(x - x_j) with V_j = m_j / rho_j, over the particles of the snapshot (fluid and
  fixed) plus, for mirror walls, their mirror images (made exactly as the solver makes them).
- Grid methods (FDTD nodes, k-Wave and py-pde cells): cubic interpolation on their regular
  grid (scipy RegularGridInterpolator), so the interpolation error (O(dx^4)) stays below the
  methods' own errors; points outside the grid's hull are clamped to it.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import RegularGridInterpolator
from scipy.sparse.linalg import spsolve
from scipy.spatial import cKDTree

from .methods.sph.kernels import W, support


def sample_pressure(result, snap, points, scene):
    """Gauge pressure of `snap` (a Snapshot of `result`) at points (N, dim)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    if result.method == "sph":
        return _shepard(result, snap, points, scene)
    return _grid(snap.x, snap.p, points)


def _grid(x, p, points):
    axes = [np.unique(x[:, d]) for d in range(x.shape[1])]
    shape = tuple(len(a) for a in axes)
    if np.prod(shape) != len(p):
        raise ValueError("snapshot points are not a full regular grid")
    idx = tuple(np.searchsorted(a, x[:, d]) for d, a in enumerate(axes))
    grid = np.empty(shape)
    grid[idx] = p
    method = "cubic" if min(shape) >= 4 else "linear"
    clamped = np.stack([np.clip(points[:, d], a[0], a[-1]) for d, a in enumerate(axes)], axis=1)
    # a direct sparse solve for the spline coefficients: the default iterative solver stops
    # at ~1e-6 relative, far above the errors being measured
    kw = {"solver": spsolve} if method == "cubic" else {}
    return RegularGridInterpolator(axes, grid, method=method, **kw)(clamped)


def _shepard(result, snap, points, scene):
    from .methods.sph.boundary import treatment
    st = result.settings
    kern, h = st["kernel"], st["h"]
    dim = points.shape[1]
    rho = snap.extra["rho"]
    if "m" in snap.extra:
        mass = snap.extra["m"]
    else:   # runs written before masses were stored: uniform mass
        m0 = st["mass"] if st.get("mass") is not None else scene.medium.rho0 * st["spacing"] ** dim
        mass = np.full(len(rho), m0)
    x, p = snap.x, snap.p
    wall = treatment(scene, st)
    if wall.has_ghosts:
        fixed = snap.extra["kind"] != 0 if "kind" in snap.extra else None
        gx, _, src = wall.ghosts(x, snap.v, support(kern) * h, snap.t, fixed)
        x = np.concatenate([x, gx])
        p = np.concatenate([p, p[src]])
        rho = np.concatenate([rho, rho[src]])
        mass = np.concatenate([mass, mass[src]])
    tree = cKDTree(x)
    radius = support(kern) * h
    num = np.zeros(len(points))
    den = np.zeros(len(points))
    for k, nbrs in enumerate(tree.query_ball_point(points, radius)):
        if nbrs:
            nbrs = np.asarray(nbrs)
            r = np.linalg.norm(x[nbrs] - points[k], axis=1)
            w = mass[nbrs] / rho[nbrs] * W(kern, r, h, dim)
            num[k], den[k] = np.dot(w, p[nbrs]), w.sum()
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)
