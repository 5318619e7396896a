"""Error and wave metrics: pure functions of arrays (no I/O).

Pressures are gauge values p - p0 [Pa] throughout (as in `Snapshot.p`), so a relative error is
measured against the acoustic signal, not against the 1e5 Pa background.
"""
from __future__ import annotations

import numpy as np


# ---------------------------------------------------------------- field errors
def _pair(num, ref):
    num = np.asarray(num, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if num.shape != ref.shape:
        raise ValueError(f"shapes differ: num {num.shape}, ref {ref.shape}")
    return num.ravel(), ref.ravel()


def rel_l2(num, ref):
    """||num - ref||_2 / ||ref||_2."""
    num, ref = _pair(num, ref)
    den = np.linalg.norm(ref)
    if den == 0:
        raise ValueError("reference is identically zero: relative error undefined")
    return float(np.linalg.norm(num - ref) / den)


def rel_linf(num, ref):
    """max|num - ref| / max|ref|."""
    num, ref = _pair(num, ref)
    den = np.max(np.abs(ref)) if ref.size else 0.0
    if den == 0:
        raise ValueError("reference is identically zero: relative error undefined")
    return float(np.max(np.abs(num - ref)) / den)


# ---------------------------------------------------------------- coordinates
def _coord(x, axis=0):
    """Coordinate along `axis` from points (N,) or (N, dim)."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        if axis != 0:
            raise ValueError(f"1-D points have only axis 0, got axis={axis}")
        return x
    if x.ndim == 2:
        return x[:, axis]
    raise ValueError(f"points must be (N,) or (N, dim), got shape {x.shape}")


def _profile(x, f):
    """Finite samples sorted by x, samples sharing one x averaged (2-D/3-D points projected on
    an axis): a strictly increasing profile safe to interpolate."""
    x = np.asarray(x, dtype=float)
    f = np.asarray(f, dtype=float)
    if x.shape != f.shape:
        raise ValueError(f"coordinates {x.shape} and values {f.shape} differ in shape")
    ok = np.isfinite(x) & np.isfinite(f)
    xu, inv = np.unique(x[ok], return_inverse=True)
    fu = np.bincount(inv, weights=f[ok], minlength=xu.size) / np.bincount(inv, minlength=xu.size)
    return xu, fu


# ---------------------------------------------------------------- step (paper §3.2)
def plateau_mean(x, p, n=10, axis=0):
    """Mean gauge pressure of the n points with the smallest coordinate along `axis`
    (the paper's p_high: the first ten particles next to the piston)."""
    xa = _coord(x, axis)
    p = np.asarray(p, dtype=float)
    if p.shape != xa.shape:
        raise ValueError(f"{xa.size} points but p has shape {p.shape}")
    if not 1 <= n <= xa.size:
        raise ValueError(f"n = {n} must be in 1..{xa.size}")
    idx = np.argsort(xa, kind="stable")[:n]
    return float(np.mean(p[idx]))


def wave_speed_eq18(p_high_gauge, gamma, p0, v0):
    """Paper Eq. 18: c = gamma p0 v0 / (p_high - p0); the argument is already p_high - p0."""
    dp = np.asarray(p_high_gauge, dtype=float)
    if np.any(dp == 0):
        raise ValueError("p_high - p0 = 0: no step to measure a speed from")
    out = gamma * p0 * v0 / dp
    return out if out.ndim else float(out)


def front_position(x, p, level=None, axis=0):
    """Position of the front of a right-travelling step: the largest x at which p, linearly
    interpolated between the sorted samples, falls through `level` (from >= level to < level).
    For a rarefaction (level < 0) signs are flipped: the largest x where p rises through it.

    Robustness: the rightmost crossing is the one met first when scanning in from the
    undisturbed region. Gibbs overshoot and plateau noise lie behind the front and stay far
    from a half-height level, and several crossings caused by noise on the front itself resolve
    to the leading one; only precursors ahead of the front that reach `level` would be taken
    for it. `level` defaults to half the plateau (`plateau_mean`). Returns nan if p never
    falls through `level` (no front in the samples)."""
    xa = _coord(x, axis)
    if level is None:
        level = 0.5 * plateau_mean(xa, p)
    xs, ps = _profile(xa, p)
    sgn = 1.0 if level >= 0 else -1.0
    ps, level = sgn * ps, sgn * level
    above = ps >= level
    down = np.flatnonzero(above[:-1] & ~above[1:])
    if down.size == 0:
        return float("nan")
    i = down[-1]
    # linear interpolation inside the crossing interval (ps[i] >= level > ps[i+1])
    frac = (ps[i] - level) / (ps[i] - ps[i + 1])
    return float(xs[i] + frac * (xs[i + 1] - xs[i]))


def front_speed(x, p, t, level=None, x0=0.0, axis=0):
    """(front_position - x0) / t: mean speed of the front since it left x0 at t = 0."""
    if not t > 0:
        raise ValueError(f"t must be > 0, got {t}")
    return (front_position(x, p, level, axis) - x0) / t


def equivalent_front_position(x, p, p_high, x0=None, axis=0):
    """Front of the exact step with the same area: x0 + integral(p dx) / p_high.

    Insensitive to dispersive ripples and noise (they carry no net area), so for a linear
    dispersive scheme it travels at the long-wave speed, where the half-level crossing of
    `front_position` lags by the front's spread. Integrates the sorted samples with the
    trapezoid rule, holding the first value down to x0 (the wall; default: the first sample).
    Valid while nothing but the one front lies in the samples."""
    xs, ps = _profile(_coord(x, axis), p)
    x0 = xs[0] if x0 is None else float(x0)
    if x0 > xs[0]:
        raise ValueError(f"x0 = {x0} lies inside the samples (first at {xs[0]})")
    if p_high == 0:
        raise ValueError("p_high = 0: no step")
    area = np.sum(0.5 * (ps[1:] + ps[:-1]) * np.diff(xs)) + ps[0] * (xs[0] - x0)
    return float(x0 + area / p_high)


# ---------------------------------------------------------------- convergence
def _positive_pairs(h_values, errors):
    h = np.asarray(h_values, dtype=float).ravel()
    e = np.asarray(errors, dtype=float).ravel()
    if h.size != e.size or h.size < 2:
        raise ValueError(f"need >= 2 matching (h, error) pairs, got {h.size} and {e.size}")
    if np.any(h <= 0) or np.any(e <= 0):
        raise ValueError("resolutions and errors must be > 0 for a log-log order")
    return h, e


def observed_order(h_values, errors):
    """Order between successive resolutions: log(e_i / e_{i+1}) / log(h_i / h_{i+1})."""
    h, e = _positive_pairs(h_values, errors)
    return np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])


def fit_order(h_values, errors):
    """Least-squares slope of log(error) against log(h)."""
    h, e = _positive_pairs(h_values, errors)
    return float(np.polyfit(np.log(h), np.log(e), 1)[0])


# ---------------------------------------------------------------- common points (1-D)
def _src_profile(x_src, f_src):
    xs, fs = _profile(_coord(x_src, 0), np.asarray(f_src, dtype=float).ravel())
    if xs.size == 0:
        raise ValueError("no finite source samples to interpolate")
    return xs, fs


def _dst(x_dst):
    x = np.asarray(x_dst, dtype=float)
    return x[:, 0] if x.ndim == 2 else x


def sample_1d(x_src, f_src, x_dst, extrapolate=False):
    """Linear interpolation of samples (x_src, f_src) at x_dst, e.g. SPH particles onto a
    reference grid. Points outside the source range get nan unless `extrapolate` (then the end
    values are held), so edge differences are never hidden."""
    xs, fs = _src_profile(x_src, f_src)
    xd = _dst(x_dst)
    out = np.interp(xd, xs, fs)
    if not extrapolate:
        out = np.where((xd < xs[0]) | (xd > xs[-1]), np.nan, out)
    return out


def nearest_interp_1d(x_src, f_src, x_dst, extrapolate=False):
    """Value of the nearest source sample at each x_dst (ties go to the left sample);
    nan outside the source range unless `extrapolate`."""
    xs, fs = _src_profile(x_src, f_src)
    xd = _dst(x_dst)
    if xs.size == 1:
        out = np.full(xd.shape, fs[0])
    else:
        right = np.clip(np.searchsorted(xs, xd), 1, xs.size - 1)
        left = right - 1
        pick = np.where(np.abs(xd - xs[left]) <= np.abs(xs[right] - xd), left, right)
        out = fs[pick]
    if not extrapolate:
        out = np.where((xd < xs[0]) | (xd > xs[-1]), np.nan, out)
    return out


# ---------------------------------------------------------------- plane-wave noise
def plane_wave_noise(x, p, v, p_exact, plateau, v0, axis=0, slab=None, margin=0.0,
                     fronts=()):
    """Noise of a plane wave along `axis` (all zero for the exact solution).

    Over the points farther than `margin` from every exact front position in `fronts`
    (where the exact field is flat):
      plateau_rms     RMS of (p - p_exact), relative to the plateau height
      cross_p_rms     RMS over slabs of width `slab` along the axis of the spread of p within
                      each slab (the cross-sectional variation), relative to the plateau
      transverse_rms  RMS of the velocity components across the axis, relative to v0
      plateau_error   mean of (p - p_exact) where p_exact != 0, relative to the plateau
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    xa = x[:, axis]
    keep = np.ones(len(xa), dtype=bool)
    for f in fronts:
        keep &= np.abs(xa - f) > margin
    dp = (p - p_exact)[keep]
    out = {"plateau_rms": float(np.sqrt(np.mean(dp**2))) / plateau if dp.size else np.nan}
    inside = keep & (np.abs(p_exact) > 0)
    out["plateau_error"] = (float(np.mean((p - p_exact)[inside])) / plateau
                            if inside.any() else np.nan)
    if slab:
        ids = np.floor((xa[keep] - xa.min()) / slab).astype(np.int64)
        pk = p[keep]
        counts = np.bincount(ids)
        sums = np.bincount(ids, pk)
        sq = np.bincount(ids, pk**2)
        ok = counts > 1
        var = np.maximum(sq[ok] / counts[ok] - (sums[ok] / counts[ok]) ** 2, 0.0)
        out["cross_p_rms"] = float(np.sqrt(np.mean(var))) / plateau if ok.any() else np.nan
    vt = np.delete(np.atleast_2d(v)[keep], axis, axis=1)
    out["transverse_rms"] = (float(np.sqrt(np.mean(np.sum(vt**2, axis=1)))) / abs(v0)
                             if vt.size else 0.0)
    return out


def growth_rate(t, values):
    """Least-squares slope of values against t [per second]: how fast a noise measure grows."""
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    ok = np.isfinite(values)
    if ok.sum() < 2:
        return np.nan
    return float(np.polyfit(t[ok], values[ok], 1)[0])


# ---------------------------------------------------------------- decaying oscillation
def damped_oscillation_fit(t, y, rate, omega):
    """Least-squares fit of y(t) = exp(-b t) (a cos(w t) + s sin(w t)) + d: (b, w, a, s, d),
    from the first guesses (rate, omega) (e.g. the exact mode's). For each (b, w) the linear
    amplitudes (a, s, d) are solved for exactly, so only b and w are iterated on. The offset d
    takes up a run's slow drift of the mean pressure (e.g. an entropy mode)."""
    from scipy.optimize import least_squares
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)

    def basis(b, w):
        e = np.exp(-b * t)
        return np.stack([e * np.cos(w * t), e * np.sin(w * t), np.ones_like(t)], axis=1)

    def residual(q):
        m = basis(q[0] * rate, q[1] * omega)
        return m @ np.linalg.lstsq(m, y, rcond=None)[0] - y

    q = least_squares(residual, [1.0, 1.0], x_scale=[1.0, 1e-3], xtol=1e-14, ftol=1e-14,
                      gtol=1e-14).x
    b, w = q[0] * rate, q[1] * omega
    a, s, d = np.linalg.lstsq(basis(b, w), y, rcond=None)[0]
    return float(b), float(w), float(a), float(s), float(d)


# ---------------------------------------------------------------- sine fits
def fit_sine_phase(theta, f):
    """Least-squares fit of f ~ A' sin(theta + phi) at given phases theta (N,): (A', phi).

    Linear in (a, b) = A' (cos phi, sin phi) on the basis sin theta, cos theta, so the fit is
    one 2 x 2 solve and exact (to rounding) for data of that form; phi in (-pi, pi].
    For a travelling wave theta = k.x - omega t: phi > 0 is a wave that lags behind the exact one
    (slower), phi / (2 pi) the lag as a fraction of a wavelength (docs/exact-solutions.md)."""
    theta, f = _pair(theta, f)
    if theta.size < 2:
        raise ValueError("a sine fit needs at least 2 points")
    basis = np.stack([np.sin(theta), np.cos(theta)], axis=1)
    (a, b), *_ = np.linalg.lstsq(basis, f, rcond=None)
    return float(np.hypot(a, b)), float(np.arctan2(b, a))


def unwrap_phase_series(times, phases):
    """Phases (T,) measured modulo 2 pi at increasing times (T,), unwrapped on the assumption
    that the true phase error grows linearly in time: each is taken nearest to the previous
    one scaled by t_n / t_{n-1} (the first as measured, in (-pi, pi])."""
    t = np.asarray(times, dtype=float)
    raw = np.asarray(phases, dtype=float)
    out = raw.copy()
    for n in range(1, len(raw)):
        guess = out[n - 1] * (t[n] / t[n - 1] if t[n - 1] > 0 else 1.0)
        out[n] = guess + (raw[n] - guess + np.pi) % (2 * np.pi) - np.pi
    return out
