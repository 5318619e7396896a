"""Two independent estimators of the wave speed a method propagates a Gaussian pulse at, each
against the exact solution run at a trial speed c', used only where no wall has yet reflected
anything (so the wall's position plays no part). Derivation and choices: docs/wave-speed.md.

- field fit: the c' minimising sum_k min_a ||p_k - a p_exact(c', t_k)||^2 over the unreflected
  points of the chosen snapshots (a free amplitude per snapshot: an amplitude error does not
  bias the speed);
- front slope: the peak radius of |p| along a ray from the pulse centre, against time, over
  several snapshots; the c' whose exact solution, sampled the same way (same points, same peak
  finder), moves its peak the same way up to a constant offset.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.optimize import minimize_scalar

REFLECTION_MARGIN = 2.5   # pulse widths ahead of c t still counted as reached (exp(-6.25))
MIN_PEAK_RADIUS = 2.0     # pulse widths: closer to the centre the peak has not separated
RAY_STEP = 0.1            # ray sampling, in pulse widths
AGREEMENT = 0.003         # the two estimators agree when their speeds differ by <= 0.3 %

DIRECTIONS = {"x": (1.0, 0.0), "diagonal": (1.0 / math.sqrt(2.0), 1.0 / math.sqrt(2.0))}
DIRECTION_NAMES = {"x": "x axis", "diagonal": "diagonal"}     # for text: "along the x axis"


def pulse_geometry(scene):
    """(centre, width) of the scene's Gaussian pulse."""
    prm = scene.initial.params
    if scene.initial.profile not in ("gaussian_velocity", "gaussian_pressure"):
        raise ValueError(f"scene {scene.name!r} has no Gaussian pulse")
    return np.asarray(prm["center"], dtype=float), float(prm["width"])


def image_centres(scene):
    """The pulse centre mirrored in every combination of rigid walls (the sources of every
    reflection a linear solution in the box holds, up to one reflection per axis)."""
    centre, _ = pulse_geometry(scene)
    per_axis = []
    for a in range(scene.dim):
        opts = [None]
        for end, x_wall in (("lower", scene.lower[a]), ("upper", scene.upper[a])):
            if scene.wall(a, end) != "periodic":
                opts.append(2.0 * x_wall - centre[a])
        per_axis.append(opts)
    out = []
    for combo in itertools.product(*per_axis):
        if all(c is None for c in combo):
            continue
        out.append([centre[a] if c is None else c for a, c in enumerate(combo)])
    return np.asarray(out, dtype=float).reshape(-1, scene.dim)


def unreflected(scene, points, t, c):
    """Points that no reflection can have reached by time t at wave speed c: farther than
    c t + REFLECTION_MARGIN widths from every image of the pulse centre."""
    _, width = pulse_geometry(scene)
    reach = c * t + REFLECTION_MARGIN * width
    d = np.linalg.norm(points[:, None, :] - image_centres(scene)[None, :, :], axis=2)
    return np.all(d > reach, axis=1)


def sector(scene, points, direction, half_angle=math.pi / 8):
    """Points within half_angle of the ray from the pulse centre along `direction` (either sign
    of each component: the four lattice axes, or the four diagonals)."""
    centre, _ = pulse_geometry(scene)
    rel = points - centre
    r = np.linalg.norm(rel, axis=1)
    n = np.abs(np.asarray(direction, dtype=float))
    cosang = np.abs(rel) @ n / np.maximum(r, 1e-300)
    if n[0] > 0 and n[1] == 0:                   # the axes: x or y alike
        cosang = np.maximum(np.abs(rel[:, 0]), np.abs(rel[:, 1])) / np.maximum(r, 1e-300)
    return cosang >= math.cos(half_angle)


def fit_field_speed(fields, exact_field, c, span=0.15):
    """(c', amplitudes) minimising sum_k min_a_k ||p_k - a_k q_k(c')||^2 over c' in
    (1 -+ span) c, where fields = [p_k] and exact_field(k, c') returns q_k on the same points;
    c' is nan when the best fit lies on the edge of the range."""
    fields = [np.asarray(p, dtype=float) for p in fields]

    def residual(cp):
        total = 0.0
        for k, p in enumerate(fields):
            q = exact_field(k, cp)
            qq = float(q @ q)
            total += float(p @ p) - (float(p @ q) ** 2 / qq if qq > 0 else 0.0)
        return total

    lo, hi = (1 - span) * c, (1 + span) * c
    res = minimize_scalar(residual, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-6 * c})
    cp = float(res.x)
    amps = []
    for k, p in enumerate(fields):
        q = exact_field(k, cp)
        amps.append(float(p @ q) / float(q @ q))
    if min(cp - lo, hi - cp) < 1e-3 * c:
        return math.nan, amps
    return cp, amps


def ray_points(scene, direction, t_max, c):
    """Points along a ray from the pulse centre, spaced RAY_STEP widths, up to the last point
    no reflection reaches by t_max; their radii."""
    centre, width = pulse_geometry(scene)
    n = np.asarray(direction, dtype=float)
    r = np.arange(0.0, 2.0 * max(scene.length), RAY_STEP * width)
    pts = centre + r[:, None] * n[None, :]
    inside = np.all((pts >= np.asarray(scene.lower)) & (pts <= np.asarray(scene.upper)), axis=1)
    keep = inside & unreflected(scene, pts, t_max, c)
    last = np.flatnonzero(~keep)
    stop = last[0] if last.size else len(r)
    return pts[:stop], r[:stop]


def peak_radius(r, p):
    """Radius of the largest |p| along a ray, refined by a parabola through it and its two
    neighbours; nan when it sits at either end (the peak has not separated, or left the ray)."""
    a = np.abs(np.asarray(p, dtype=float))
    k = int(np.argmax(a))
    if k == 0 or k == len(a) - 1:
        return math.nan
    y0, y1, y2 = a[k - 1], a[k], a[k + 1]
    den = y0 - 2.0 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    return float(r[k] + shift * (r[k + 1] - r[k]))


def front_times(scene, times, c):
    """The snapshot times at which the exact pulse's peak has separated from the centre
    (c t >= MIN_PEAK_RADIUS widths) and has no reflection ahead of it along any ray."""
    centre, width = pulse_geometry(scene)
    out = []
    for t in times:
        if c * t < MIN_PEAK_RADIUS * width:
            continue
        ok = True
        for n in DIRECTIONS.values():
            _, r = ray_points(scene, n, t, c)
            if r.size == 0 or r[-1] < c * t + REFLECTION_MARGIN * width:
                ok = False
        if ok:
            out.append(t)
    return out


def front_speed(times, r_num, exact_radius, c, span=0.15):
    """The c' whose exact peak radii exact_radius(t, c') follow the method's r_num(t) best up
    to a constant offset (least squares over c' and the offset): the slope over the snapshots,
    converted with the exact solution sampled the same way, so neither a constant bias of the
    peak finder nor the pulse's own non-uniform peak speed biases it. nan with fewer than three
    usable snapshots, or when the best c' lies on the edge of (1 -+ span) c."""
    t = np.asarray(times, dtype=float)
    rn = np.asarray(r_num, dtype=float)
    use = np.isfinite(rn)
    if use.sum() < 3:
        return math.nan
    t, rn = t[use], rn[use]

    def residual(cp):
        re = np.array([exact_radius(tk, cp) for tk in t])
        if not np.all(np.isfinite(re)):
            return math.inf
        d = rn - re
        return float(np.sum((d - d.mean()) ** 2))

    lo, hi = (1 - span) * c, (1 + span) * c
    res = minimize_scalar(residual, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-6 * c})
    if min(res.x - lo, hi - res.x) < 1e-3 * c:
        return math.nan
    return float(res.x)


def agree(a, b, c, tolerance=AGREEMENT):
    """Whether two speed estimates agree to `tolerance` of c (False when either is nan)."""
    return bool(math.isfinite(a) and math.isfinite(b) and abs(a - b) <= tolerance * c)
