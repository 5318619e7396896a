"""Metrics of two hard cases of the stability suite, as plain dicts for a study table.

* Disordered and relaxed particles (`relax_metrics`): how uniform the initial set is before
  and after `sph.relax_steps` shifting iterations (methods/sph/relax.py), and what that does to
  the error and the particle noise of the run.
* The tensile-instability regime (`tensile_metrics`): clumping (the smallest pair distance),
  the growth of the kernel-sum noise, spurious speed, and the error against the exact solution,
  per snapshot of an SPH run.

Both take a scene and an SPH `Result` (with its settings) and only read them.
"""
from __future__ import annotations

import numpy as np

from .. import exact, metrics
from ..errors import ConfigError
from ..methods import exact as exact_method
from ..methods.sph.particles import FLUID, build_particles
from ..methods.sph.relax import disorder_metrics, relaxed_particles
from ..methods.sph.terms import select_terms
from ..sampling import sample_pressure


def _geometry(result):
    st = result.settings
    return st["kernel"], st["h"], st["spacing"]


def _exact_pressure(scene, x, t):
    try:
        return exact.pressure(scene, x, t)
    except ConfigError:
        return None


def particle_noise(scene, snap, p_scale):
    """RMS over the fluid particles of (p_i - p_exact(x_i)), relative to p_scale: the error
    where the particles are, before any smoothing by sampling (NaN without an exact solution)."""
    fluid = snap.extra["kind"] == FLUID
    pe = _exact_pressure(scene, snap.x[fluid], snap.t)
    if pe is None or not p_scale:
        return float("nan")
    return float(np.sqrt(np.mean((snap.p[fluid] - pe) ** 2)) / p_scale)


def relax_metrics(scene, result, t=None, ordered=None, points=None):
    """Disorder of the initial set before and after relaxation, and the run's accuracy at
    time t (default: the last snapshot).

    before / after: `relax.disorder_metrics` of the set built with relax_steps = 0 and with
    the run's settings (the same seed, so the same displacement); max_shift_over_s: the
    largest distance a particle moved while relaxing. At t, over `points` (default: a
    cell-centred grid at half the spacing): l2_error against the exact solution,
    particle_noise (`particle_noise`, relative to max |p_exact|), and with `ordered` (a run of
    the same scene on the undisturbed lattice) deviation_from_ordered, ||p - p_ordered|| /
    ||p_ordered|| on the points.
    """
    st = dict(result.settings)
    kern, h, s = _geometry(result)
    terms = select_terms(scene, st)
    raw = build_particles(scene, st, terms)           # the lattice before relaxation
    relaxed = relaxed_particles(scene, st, terms)
    out = {"disorder": st.get("disorder", 0.0), "relax_steps": st.get("relax_steps", 0)}
    for tag, P in (("before", raw), ("after", relaxed)):
        for k, v in disorder_metrics(P.x, P.kind, scene, kern, h, s).items():
            out[f"{k}_{tag}"] = v
    out["max_shift_over_s"] = float(np.max(np.abs(relaxed.x - raw.x)) / s)
    snap = result.snapshots[-1] if t is None else result.snapshot_at(t)
    out["t"] = snap.t
    if points is None:
        points, _ = exact_method.sample_grid(scene, 0.5 * s)
    p = sample_pressure(result, snap, points, scene)
    pe = _exact_pressure(scene, points, snap.t)
    scale = float(np.max(np.abs(pe))) if pe is not None else 0.0
    out["l2_error"] = metrics.rel_l2(p, pe) if scale > 0 else float("nan")
    out["particle_noise"] = particle_noise(scene, snap, scale)
    if ordered is not None:
        p_ord = sample_pressure(ordered, ordered.snapshot_at(snap.t), points, scene)
        out["deviation_from_ordered"] = metrics.rel_l2(p, p_ord)
    return out


def tensile_metrics(scene, result, p_scale=None):
    """Clumping and noise of an SPH run, per snapshot and in summary.

    Per snapshot (lists, in snapshot order): t, min_pair_over_s, kernel_sum_rms (kernel sum of
    the particle volumes m / rho; see `relax.disorder_metrics`), error (`particle_noise`
    relative to p_scale, default max |p_exact| over the fluid particles at that snapshot, or
    the scene's largest exact pressure over all snapshots when that is zero). Summary:
    min_pair_min (over snapshots), min_pair_final, kernel_sum_rms_first / _final, error_final,
    max_speed (the diagnostics' largest particle speed over the run).
    """
    kern, h, s = _geometry(result)
    rows = {"t": [], "min_pair_over_s": [], "kernel_sum_rms": [], "error": []}
    scales = []
    for snap in result.snapshots:
        fluid = snap.extra["kind"] == FLUID
        pe = _exact_pressure(scene, snap.x[fluid], snap.t)
        scales.append(float(np.max(np.abs(pe))) if pe is not None else 0.0)
    default = max(scales, default=0.0)
    for snap, sc in zip(result.snapshots, scales):
        m = disorder_metrics(snap.x, snap.extra["kind"], scene, kern, h, s,
                             m=snap.extra["m"], rho=snap.extra["rho"])
        rows["t"].append(snap.t)
        rows["min_pair_over_s"].append(m["min_pair_over_s"])
        rows["kernel_sum_rms"].append(m["kernel_sum_rms"])
        rows["error"].append(particle_noise(scene, snap, p_scale or sc or default))
    out = dict(rows)
    out.update(min_pair_min=min(rows["min_pair_over_s"]),
               min_pair_final=rows["min_pair_over_s"][-1],
               kernel_sum_rms_first=rows["kernel_sum_rms"][0],
               kernel_sum_rms_final=rows["kernel_sum_rms"][-1],
               error_final=rows["error"][-1],
               max_speed=float(result.diagnostics["max_speed"].max()))
    return out


def suction_plateau(scene):
    """Gauge pressure behind the front of a piston withdrawn at constant speed |v0|: the
    linear -rho0 c |v0| and the isentropic simple wave's p0 ((1 - (gamma-1)/2 |v0|/c)^(2
    gamma/(gamma-1)) - 1) (Courant & Friedrichs), as (linear, isentropic)."""
    piston = scene.pistons[0]
    med = scene.medium
    w = abs(piston.v0)
    g = med.gamma
    iso = med.p0 * ((1.0 - 0.5 * (g - 1.0) * w / med.c) ** (2.0 * g / (g - 1.0)) - 1.0)
    return -med.impedance * w, float(iso)


def grid_scale_noise(x, p, h, kernel="cubic_spline"):
    """RMS of p minus its kernel average over the neighbours within the support of h
    (p_bar_i = sum_j W_ij p_j / sum_j W_ij, self included): the part of the field at the scale
    of the particle or node spacing, which a resolved acoustic field does not have. Works on
    particles and on grid nodes alike (same spacing-sized h)."""
    from scipy.spatial import cKDTree

    from ..methods.sph.kernels import W, support
    x = np.atleast_2d(np.asarray(x, dtype=float))
    if x.shape[0] == 1 and np.ndim(p) == 1 and len(p) > 1:
        x = x.T
    tree = cKDTree(x)
    pairs = tree.query_pairs(support(kernel) * h, output_type="ndarray")
    dim = x.shape[1]
    w0 = float(W(kernel, np.zeros(1), h, dim)[0])
    num = w0 * np.asarray(p, dtype=float).copy()
    den = np.full(len(x), w0)
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        w = W(kernel, np.linalg.norm(x[i] - x[j], axis=1), h, dim)
        np.add.at(num, i, w * p[j])
        np.add.at(num, j, w * p[i])
        np.add.at(den, i, w)
        np.add.at(den, j, w)
    return float(np.sqrt(np.mean((p - num / den) ** 2)))
