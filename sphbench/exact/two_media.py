"""A plane pulse crossing the interface between two media: the exact reflected and transmitted
pulses (R = (Z2 - Z1) / (Z2 + Z1), T = 1 + R) while no wall echo has come back, and R and T
measured on a run. Scenes, validity and the measures: docs/two-media.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

TAIL = math.sqrt(math.log(1e9))    # a Gaussian is below 1e-9 of its peak beyond 4.55 widths
WINDOW = 6.0                       # measurement half-window, in widths of each pulse


def coefficients(z1, z2):
    """Pressure reflection and transmission coefficients (R, T) from medium 1 into 2."""
    return (z2 - z1) / (z2 + z1), 2.0 * z2 / (z2 + z1)


@dataclass(frozen=True)
class Interface:
    axis: int
    x: float            # interface coordinate along the axis
    s: int              # direction of the incident pulse (+1: towards +axis)
    m1: object          # Medium of the incident pulse
    m2: object          # Medium beyond the interface
    center: float
    width: float
    amplitude: float
    l1: float           # distance interface - wall on the incident side
    l2: float           # distance interface - wall beyond

    @property
    def R(self):
        return coefficients(self.m1.impedance, self.m2.impedance)[0]

    @property
    def T(self):
        return coefficients(self.m1.impedance, self.m2.impedance)[1]

    @property
    def ratio(self):
        """c2 / c1: the transmitted pulse's width over the incident's."""
        return self.m2.c / self.m1.c

    @property
    def d(self):
        """Distance of the initial pulse centre from the interface."""
        return abs(self.center - self.x)

    @property
    def t_cross(self):
        """When the incident pulse's trailing tail (TAIL widths) has passed the interface."""
        return (self.d + TAIL * self.width) / self.m1.c

    @property
    def t_valid(self):
        """Last time before a reflected or transmitted pulse comes within TAIL widths of a
        wall (the solution has no wall echoes)."""
        w, c1, c2 = self.width, self.m1.c, self.m2.c
        t_r = (self.l1 + self.d - TAIL * w) / c1
        t_t = (self.d - TAIL * w) / c1 + self.l2 / c2
        return min(t_r, t_t)

    def xi(self, x):
        """Signed distance from the interface, > 0 in medium 2."""
        return self.s * (np.asarray(x, float) - self.x)

    def profile(self, zeta):
        return self.amplitude * np.exp(-((zeta + self.d) / self.width) ** 2)

    def fields(self, xi, t):
        """Gauge pressure and axial velocity (along +axis) at distances xi, times t."""
        xi, t = np.broadcast_arrays(np.asarray(xi, float), np.asarray(t, float))
        c1, c2, z1, z2 = self.m1.c, self.m2.c, self.m1.impedance, self.m2.impedance
        inc = self.profile(xi - c1 * t)
        ref = self.R * self.profile(-xi - c1 * t)
        tra = self.T * self.profile(xi * c1 / c2 - c1 * t)
        one = xi < 0
        p = np.where(one, inc + ref, tra)
        v = self.s * np.where(one, (inc - ref) / z1, tra / z2)
        return p, v

    def centres(self, t):
        """xi of the reflected and the transmitted pulse centres at time t (after crossing)."""
        return self.d - self.m1.c * t, self.ratio * (self.m1.c * t - self.d)

    def energy0(self):
        """Initial acoustic energy per unit cross-section: simple wave, int p^2 / K dx."""
        k1 = self.m1.rho0 * self.m1.c ** 2
        return self.amplitude ** 2 * self.width * math.sqrt(math.pi / 2.0) / k1


def _fail(scene, key, value, why):
    raise ConfigError(scene.source, key, value, f"no two-media exact solution: {why}")


def geometry(scene):
    """The Interface of a scene, or ConfigError naming the key that rules it out."""
    prof = scene.initial.profile
    if prof != "plane_pulse":
        _fail(scene, "initial.profile", prof, "it needs profile = 'plane_pulse'")
    if len(scene.media) != 1:
        _fail(scene, "media", len(scene.media), "it needs exactly one [[media]] box")
    if scene.pistons:
        _fail(scene, "sources", [p.wall for p in scene.pistons], "pistons are not supported")
    prm = scene.initial.params
    a = prm["axis"]
    reg = scene.media[0]
    for b in range(scene.dim):
        if b != a and (reg.lower[b] > scene.lower[b] or reg.upper[b] < scene.upper[b]):
            _fail(scene, "media[0].lower", list(reg.lower), f"the box must span the domain "
                  f"along {'xyz'[b]}, across the pulse axis {'xyz'[a]}")
    at_lo, at_hi = reg.lower[a] <= scene.lower[a], reg.upper[a] >= scene.upper[a]
    if at_lo == at_hi:
        _fail(scene, "media[0].lower", list(reg.lower), f"the box must touch exactly one end "
              f"of the domain along {'xyz'[a]} (one interface)")
    x_i = reg.upper[a] if at_lo else reg.lower[a]
    s = prm["direction"]
    if (s > 0) != (prm["center"] < x_i) or (s > 0) == at_lo:
        _fail(scene, "initial.direction", s, "the pulse must start outside the [[media]] box "
              "and travel towards it")
    w = prm["width"]
    near = scene.lower[a] if s > 0 else scene.upper[a]
    far = scene.upper[a] if s > 0 else scene.lower[a]
    if abs(x_i - prm["center"]) < TAIL * w or abs(prm["center"] - near) < TAIL * w:
        _fail(scene, "initial.center", prm["center"], f"the pulse must start at least "
              f"{TAIL:.3g} widths ({TAIL * w:.4g} m) from the interface at {x_i} and the wall")
    return Interface(axis=a, x=x_i, s=s, m1=scene.medium, m2=reg.medium, center=prm["center"],
                     width=w, amplitude=prm["amplitude"], l1=abs(x_i - near),
                     l2=abs(far - x_i))


def _check_time(geo, t):
    if np.max(t) > geo.t_valid * (1 + 1e-12):
        raise ValueError(f"t = {np.max(t):.6g} s is past the two-media solution's validity "
                         f"{geo.t_valid:.6g} s (a pulse reaches a wall: no echoes in it)")


def pressure(scene, x, t):
    """Exact gauge pressure at points x (N, dim) (1-D: also (N,)) and time(s) t."""
    geo = geometry(scene)
    _check_time(geo, t)
    x = np.asarray(x, float).reshape(-1, scene.dim)
    return geo.fields(geo.xi(x[:, geo.axis]), t)[0]


def velocity(scene, x, t):
    """Exact velocity (N, dim) at points x and time t."""
    geo = geometry(scene)
    _check_time(geo, t)
    x = np.asarray(x, float).reshape(-1, scene.dim)
    out = np.zeros(x.shape)
    out[:, geo.axis] = geo.fields(geo.xi(x[:, geo.axis]), t)[1]
    return out


def energy(scene):
    """Acoustic energy [J/m^(3-dim)] of the closed pipe: the initial simple wave's, which the
    crossing conserves."""
    geo = geometry(scene)
    return geo.energy0() * float(np.prod([L for b, L in enumerate(scene.length)
                                          if b != geo.axis]))


# --------------------------------------------------------------------------- measurement

def _pick_snapshot(result, geo, t):
    snaps = result.snapshots
    if t is not None:
        for sn in snaps:
            if abs(sn.t - t) <= 1e-12 * max(abs(t), 1e-300):
                return sn
        raise ValueError(f"no snapshot at t = {t:.6g} s (have {[s.t for s in snaps]})")
    ok = [sn for sn in snaps if geo.t_cross <= sn.t <= geo.t_valid * (1 + 1e-12)]
    if not ok:
        raise ValueError(f"no snapshot between the end of the crossing ({geo.t_cross:.6g} s) "
                         f"and the first wall echo ({geo.t_valid:.6g} s); have "
                         f"{[s.t for s in snaps]}")
    return ok[-1]


def _weights(xi):
    """Trapezoid weights of scattered points (any order)."""
    order = np.argsort(xi)
    xs = xi[order]
    w = np.zeros(len(xi))
    if len(xi) > 1:
        gaps = np.diff(xs)
        w[order[:-1]] += 0.5 * gaps
        w[order[1:]] += 0.5 * gaps
    return w


def _fit(xi, p, wq, centre, width, amp):
    """Least-squares amplitude (over amp) of amp exp(-((xi - centre - d) / width)^2), and the
    offset d / width in [-1, 1] that fits best."""
    from scipy.optimize import minimize_scalar

    def amplitude(d):
        g = np.exp(-((xi - centre - d * width) / width) ** 2)
        return np.sum(wq * p * g) / max(np.sum(wq * g * g), 1e-300)

    best = minimize_scalar(lambda d: -abs(amplitude(d)), bounds=(-1.0, 1.0), method="bounded",
                           options={"xatol": 1e-6})
    return float(amplitude(best.x) / amp), float(best.x)


def measure_rt(result, scene, t=None):
    """R and T (fit, integral, peak, energy and shape measures: docs/two-media.md) of a 1-D
    run's snapshot at t (default: the last one after the crossing and before a wall echo)."""
    geo = geometry(scene)
    if scene.dim != 1:
        raise ValueError("measure_rt works on 1-D runs (a plane wave along x)")
    snap = _pick_snapshot(result, geo, t)
    if snap.t < geo.t_cross or snap.t > geo.t_valid * (1 + 1e-12):
        raise ValueError(f"snapshot t = {snap.t:.6g} s is outside [{geo.t_cross:.6g}, "
                         f"{geo.t_valid:.6g}] s (crossing complete, no wall echo)")
    x, p, v = np.asarray(snap.x, float), np.asarray(snap.p, float), np.asarray(snap.v, float)
    if "kind" in snap.extra:                          # SPH: fluid particles only
        fluid = np.asarray(snap.extra["kind"]) == 0
        x, p, v = x[fluid], p[fluid], v[fluid]
    xi = geo.xi(x[:, geo.axis])
    prop = scene.medium_properties(x)
    e_dens = p ** 2 / (2 * prop["K"]) + 0.5 * prop["rho0"] * v[:, geo.axis] ** 2
    A, w, r = geo.amplitude, geo.width, geo.ratio
    xr, xt = geo.centres(snap.t)
    wins = {"R": (max(xr - WINDOW * w, -geo.l1), min(xr + WINDOW * w, -1e-300), xr, w, 1.0),
            "T": (max(xt - WINDOW * w * r, 0.0), min(xt + WINDOW * w * r, geo.l2), xt, w * r, r)}
    e0 = geo.energy0()
    out = {"t": float(snap.t), "R_exact": geo.R, "T_exact": geo.T,
           "E_reflected_exact": geo.R ** 2,
           "E_transmitted_exact": geo.T ** 2 * geo.m1.impedance / geo.m2.impedance}
    both = np.zeros(len(xi), dtype=bool)
    for key, (lo, hi, centre, width, scale) in wins.items():
        sel = (xi >= lo) & (xi <= hi)
        both |= sel
        xs, ps = xi[sel], p[sel]
        wq = _weights(xs)
        out[f"{key}_measured"], out[f"{key}_shift"] = _fit(xs, ps, wq, centre, width, A)
        out[f"{key}_integral"] = float(np.sum(wq * ps) / (A * w * math.sqrt(math.pi) * scale))
        out[f"{key}_peak"] = float(ps[np.argmax(np.abs(ps))] / A) if sel.any() else 0.0
        name = "E_reflected" if key == "R" else "E_transmitted"
        out[name] = float(np.sum(wq * e_dens[sel]) / e0)
    # shape: rms deviation from the exact field over both windows, over the amplitude
    out["rms_error"] = float(np.sqrt(np.mean((p[both] - geo.fields(xi[both], snap.t)[0]) ** 2))
                             / A)
    return out


def rt_metrics(scene, result, t=None):
    """measure_rt plus relative errors: R_err = |R_measured - R_exact| / |R_exact|, likewise
    T_err and the integral and peak measures' (R_integral_err, R_peak_err, ...);
    E_err = |E_reflected + E_transmitted - 1| (energy that left both pulses: dissipation,
    noise)."""
    m = measure_rt(result, scene, t)
    for key in ("R", "T"):
        ex = m[f"{key}_exact"]
        m[f"{key}_err"] = abs(m[f"{key}_measured"] - ex) / abs(ex)
        m[f"{key}_integral_err"] = abs(m[f"{key}_integral"] - ex) / abs(ex)
        m[f"{key}_peak_err"] = abs(m[f"{key}_peak"] - ex) / abs(ex)
    m["E_err"] = abs(m["E_reflected"] + m["E_transmitted"] - 1.0)
    return m
