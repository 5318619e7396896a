"""Nonlinear steepening of a finite-amplitude sine piston wave before the shock forms: the exact
simple-wave (Riemann) solution of an ideal gas, its shock-formation point, and metrics of how
a run steepens. Derivation, formation estimate and validity: docs/simple-wave.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import ConfigError
from .common import as_points
from .piston import piston_setup

FIT_WINDOW = 0.65     # steepening clock r up to which snapshots enter the formation fit


@dataclass(frozen=True)
class SimpleWave:
    """The simple wave of one sine piston u(tau) = v0 sin(w tau), tau = t - t_start >= 0."""
    gamma: float
    rho0: float
    p0: float
    c0: float
    v0: float
    omega: float
    t_start: float = 0.0
    length: float = math.inf       # pipe length: the front must not reach the far wall
    origin: float = 0.0            # the piston's rest position (lab x)
    inward: float = 1.0            # +1: piston on x_lower, -1: on x_upper

    @property
    def beta(self):
        return 0.5 * (self.gamma + 1.0)

    # ---------------------------------------------------------------- the piston
    def X(self, tau):
        tau = np.maximum(tau, 0.0)
        return self.v0 * (1.0 - np.cos(self.omega * tau)) / self.omega

    def U(self, tau):
        return np.where(tau >= 0.0, self.v0 * np.sin(self.omega * np.maximum(tau, 0.0)), 0.0)

    def dU(self, tau):
        w = self.omega
        return np.where(tau >= 0.0, self.v0 * w * np.cos(w * np.maximum(tau, 0.0)), 0.0)

    # ---------------------------------------------------------------- characteristics
    def char_xi(self, tau, tt):
        """Position at time tt (since t_start) of the C+ characteristic that left at tau."""
        return self.X(tau) + (self.c0 + self.beta * self.U(tau)) * (tt - tau)

    def dxi_dtau(self, tau, tt):
        """d xi / d tau at fixed tt: negative until characteristics cross."""
        return -(self.c0 + (self.beta - 1.0) * self.U(tau)) + self.beta * self.dU(tau) * (tt - tau)

    def crossing_time(self, tau):
        """t_s(tau) - t_start: when the characteristic from tau meets its neighbours (inf where
        u' <= 0, an expansion)."""
        tau = np.asarray(tau, dtype=float)
        du = self.dU(tau)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = tau + (self.c0 + (self.beta - 1.0) * self.U(tau)) / (self.beta * du)
        return np.where(du > 0, out, np.inf)

    def classical(self):
        """(t_s - t_start, xi_s) of the classical estimate x_s = c0^2 / (beta w |v0|)."""
        x = self.c0**2 / (self.beta * self.omega * abs(self.v0))
        return x / self.c0, x

    def cycle_envelope(self, n):
        """(tau, t_s - t_start, xi_s) of the first crossing of the characteristics of the n-th
        compression (v0 > 0: tau near n T; v0 < 0: near (n + 1/2) T), from the characteristic
        map: t_s(tau) minimised over that compression (golden section, to round-off)."""
        T = 2 * math.pi / self.omega
        centre = (n + (0.0 if self.v0 > 0 else 0.5)) * T
        a, b = max(centre - 0.25 * T, 0.0), centre + 0.25 * T
        f = self.crossing_time
        # t_s is smooth and unimodal on a compression phase (u' > 0 there)
        g = (math.sqrt(5.0) - 1.0) / 2.0
        lo, hi = a, b
        for _ in range(200):
            m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
            if f(m1) <= f(m2):
                hi = m2
            else:
                lo = m1
            if hi - lo <= 1e-15 * T:
                break
        tau = 0.5 * (lo + hi)
        if f(a) <= f(tau):        # the minimum sits on the phase's start (the front, tau = 0)
            tau = a
        ts = float(f(tau))
        return tau, ts, float(self.char_xi(tau, ts))

    def formation(self):
        """(tau, t_s - t_start, xi_s) of the first crossing of any two characteristics: the
        earliest of the first compressions' envelopes (the later cycles form later still)."""
        return self._formation

    @cached_property
    def _formation(self):
        return min((self.cycle_envelope(n) for n in range(3)), key=lambda e: e[1])

    # ---------------------------------------------------------------- the field
    def _tt(self, t):
        tt = float(t) - self.t_start
        ts = self.formation()[1]
        if tt >= ts:
            raise ValueError(f"t = {t} s is past the shock formation (t_start + {ts:.6g} s): "
                             "characteristics have crossed, the simple wave is multivalued")
        if self.c0 * tt > self.length * (1 + 1e-12):
            raise ValueError(f"t = {t} s: the front reached the far wall at t = "
                             f"{self.t_start + self.length / self.c0:.6g} s; no reflection "
                             "modelled")
        return tt

    def invert(self, xi, t):
        """tau (since t_start) of the characteristic through (xi, t); nan behind the piston
        face, -inf ahead of the front (gas at rest)."""
        tt = self._tt(t)
        xi = np.asarray(xi, dtype=float)
        tau = np.full(xi.shape, np.nan)
        if tt <= 0:
            tau[xi >= 0] = -np.inf
            return tau
        ahead = xi >= self.c0 * tt
        inside = ~ahead & (xi >= self.X(tt))
        tau[ahead] = -np.inf
        lo = np.zeros(int(inside.sum()))
        hi = np.full(lo.shape, tt)
        target = xi[inside]
        # xi(tau) falls monotonically from c0 tt (tau = 0) to X(tt) (tau = tt) before formation
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if np.all((mid == lo) | (mid == hi)):     # the brackets are adjacent doubles
                break
            right = self.char_xi(mid, tt) > target
            lo = np.where(right, mid, lo)
            hi = np.where(right, hi, mid)
        tau[inside] = 0.5 * (lo + hi)
        return tau

    def u_xi(self, xi, t):
        """Gas speed into the domain (along xi) at distance xi from the piston's rest position."""
        tau = self.invert(xi, t)
        u = self.U(np.where(np.isfinite(tau), tau, 0.0))
        u = np.where(np.isneginf(tau), 0.0, u)          # ahead of the front: at rest
        return np.where(np.isnan(tau), np.nan, u)       # behind the piston face: no gas

    def gauge_pressure(self, u):
        c = self.c0 + 0.5 * (self.gamma - 1.0) * np.asarray(u, dtype=float)
        return self.p0 * ((c / self.c0) ** (2.0 * self.gamma / (self.gamma - 1.0)) - 1.0)

    def density(self, u):
        c = self.c0 + 0.5 * (self.gamma - 1.0) * np.asarray(u, dtype=float)
        return self.rho0 * (c / self.c0) ** (2.0 / (self.gamma - 1.0))

    def riemann_velocity(self, p_gauge):
        """The u whose simple-wave pressure is p_gauge (inverse of `gauge_pressure`)."""
        ratio = 1.0 + np.asarray(p_gauge, dtype=float) / self.p0
        return 2.0 * self.c0 / (self.gamma - 1.0) * (
            ratio ** ((self.gamma - 1.0) / (2.0 * self.gamma)) - 1.0)

    def clock(self, t):
        """Steepening clock r = (t - t_start - tau*) / (t_s - tau*): 0 when the characteristic
        that forms the shock leaves the piston, 1 at formation."""
        tau, ts, _ = self.formation()
        return (float(t) - self.t_start - tau) / (ts - tau)

    def xi(self, x):
        return self.inward * (np.asarray(x, dtype=float) - self.origin)

    def impedance(self, u):
        """rho c at gas speed u: dp = rho c du along the simple wave."""
        c = self.c0 + 0.5 * (self.gamma - 1.0) * np.asarray(u, dtype=float)
        return self.density(u) * c

    def max_slope(self, t, field="p", n=20001):
        """(S, xi) of the largest compressive slope at time t and where it is: S = -dp/dxi
        [Pa/m] (field "p") or -du/dxi [1/s] (field "u"), the max over the characteristics
        emitted so far of [rho c] u' / (-d xi / d tau), sampled densely and refined by golden
        section around the best sample."""
        tt = self._tt(t)
        if tt <= 0:
            return 0.0, 0.0

        def s(tau):
            out = self.dU(tau) / -self.dxi_dtau(tau, tt)
            return out * self.impedance(self.U(tau)) if field == "p" else out
        taus = np.linspace(0.0, tt, n)
        k = int(np.argmax(s(taus)))
        lo, hi = taus[max(k - 1, 0)], taus[min(k + 1, n - 1)]
        g = (math.sqrt(5.0) - 1.0) / 2.0
        for _ in range(100):
            m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
            if s(m1) >= s(m2):
                hi = m2
            else:
                lo = m1
        best = max([taus[k], 0.5 * (lo + hi)], key=lambda tau: float(s(tau)))
        return float(s(best)), float(self.char_xi(best, tt))


def simple_wave(scene):
    """The SimpleWave of a scene with one sine piston on x_lower / x_upper and gas at rest."""
    piston, length = piston_setup(scene)
    if piston.history != "sine":
        raise ConfigError(scene.source, "sources[0].history", piston.history,
                          "the simple-wave solution needs a piston with history = 'sine'")
    if piston.v0 == 0:
        raise ConfigError(scene.source, "sources[0].v0", piston.v0,
                          "a piston at rest makes no wave (v0 must be nonzero)")
    med = scene.medium
    inward = piston.inward
    origin = scene.lower[0] if inward > 0 else scene.upper[0]
    return SimpleWave(gamma=med.gamma, rho0=med.rho0, p0=med.p0, c0=med.c, v0=piston.v0,
                      omega=2 * math.pi * piston.frequency, t_start=piston.t_start,
                      length=length, origin=origin, inward=inward)


def velocity(x, t, scene):
    """Exact gas velocity along +x at points x ((N,) or (N, dim)); nan behind the piston face."""
    sw = simple_wave(scene)
    return sw.inward * sw.u_xi(sw.xi(as_points(x, scene)[:, 0]), t)


def pressure(x, t, scene):
    """Exact gauge pressure p - p0 at points x; nan behind the piston face."""
    sw = simple_wave(scene)
    return sw.gauge_pressure(sw.u_xi(sw.xi(as_points(x, scene)[:, 0]), t))


def formation(scene):
    """Shock formation of the scene's piston: dict with the classical estimate and the first
    envelope point of the characteristic map (times absolute, distances from the piston's rest
    position), and the envelope of the second compression (the periodic steady state)."""
    sw = simple_wave(scene)
    t_c, x_c = sw.classical()
    _, t_e, x_e = sw.formation()
    tau1, t1, x1 = sw.cycle_envelope(1)
    return {"t_classical": sw.t_start + t_c, "x_classical": x_c,
            "t_exact": sw.t_start + t_e, "x_exact": x_e,
            "t_cycle1": sw.t_start + t1, "x_cycle1": x1,
            "x_cycle1_travelled": x1 - float(sw.X(tau1))}


# ------------------------------------------------------------------------ measuring a run

def _fluid(snap):
    x, v, p = snap.x[:, 0], snap.v[:, 0], snap.p
    if "kind" in snap.extra:
        keep = snap.extra["kind"] == 0
        x, v, p = x[keep], v[keep], p[keep]
    return x, v, p


def measured_max_slope(xi, f, lo=-math.inf, hi=math.inf):
    """(S, xi) of the largest compressive slope -df/dxi of samples (xi, f) (any order) with
    midpoint in [lo, hi]: finite differences of neighbours in xi, placed at their midpoints."""
    order = np.argsort(xi, kind="stable")
    xs, fs = np.asarray(xi, float)[order], np.asarray(f, float)[order]
    dx = np.diff(xs)
    mid = 0.5 * (xs[:-1] + xs[1:])
    ok = (dx > 0) & (mid >= lo) & (mid <= hi)
    if not ok.any():
        raise ValueError(f"no pair of samples with midpoint in [{lo}, {hi}]")
    s = -np.diff(fs)[ok] / dx[ok]
    k = int(np.argmax(s))
    return float(s[k]), float(mid[ok][k])


def formation_estimate(times, slopes, positions):
    """(t_est, xi_est) from measured (t_k, S_k, xi_k): 1 / S fitted by a line in t and
    extrapolated to zero; xi fitted by a line and evaluated there. inf when 1 / S does not
    fall (no steepening: linear acoustics)."""
    t = np.asarray(times, float)
    inv = 1.0 / np.asarray(slopes, float)
    if t.size < 2:
        raise ValueError("need at least two snapshots inside the fit window")
    a, b = np.polyfit(t, inv, 1)            # inv = a t + b
    if not a < 0:
        return math.inf, math.inf
    t_est = -b / a
    c, d = np.polyfit(t, np.asarray(positions, float), 1)
    return float(t_est), float(c * t_est + d)


def steepening_table(scene, result, window=FIT_WINDOW):
    """One row per snapshot before formation (0 < t - t_start < t_s): t, the steepening clock
    r, relative L2 of the gauge pressure and of the velocity against the simple wave (on the
    run's own points), measured and exact max slope -du/dxi (measured on the Riemann velocity
    of the pressure, within a quarter wavelength of the exact steepest point), their ratio,
    where the steepest point is, and whether the snapshot enters the formation fit
    (0 < r <= window)."""
    import pandas as pd
    from .. import metrics

    sw = simple_wave(scene)
    ts = sw.formation()[1]
    rows = []
    for snap in result.snapshots:
        tt = snap.t - sw.t_start
        if not 0 < tt < ts:
            continue
        x, v, p = _fluid(snap)
        xi = sw.xi(x)
        u_ref = sw.u_xi(xi, snap.t)
        ok = np.isfinite(u_ref)
        p_ref = sw.gauge_pressure(u_ref[ok])
        s_ex, xi_ex = sw.max_slope(snap.t, field="u")
        # search a quarter wavelength either side of the exact steepest point: the compression
        # that forms the shock, not the noise of a wall (SPH particles can pair at a piston)
        q = 0.5 * math.pi * sw.c0 / sw.omega
        s_num, xi_num = measured_max_slope(xi[ok], sw.riemann_velocity(p[ok]),
                                           xi_ex - q, xi_ex + q)
        r = sw.clock(snap.t)
        rows.append({"t": snap.t, "r": r,
                     "rel_l2_p": metrics.rel_l2(p[ok], p_ref),
                     "rel_l2_u": metrics.rel_l2(sw.inward * v[ok], u_ref[ok]),
                     "slope": s_num, "slope_exact": s_ex, "slope_ratio": s_num / s_ex,
                     "xi_slope": xi_num, "xi_slope_exact": xi_ex,
                     "in_fit": bool(0 < r <= window)})
    return pd.DataFrame(rows)


def steepening_metrics(scene, result, window=FIT_WINDOW):
    """Scalars for a study table: the pressure error against the simple wave before formation,
    and the measured formation distance against the exact and the classical one.

      rel_l2_p_fit     worst relative L2 of p over the snapshots in the fit window
      rel_l2_p_last    relative L2 of p at the last snapshot before formation
      r_last           that snapshot's steepening clock
      slope_ratio_fit  measured / exact max slope in the fit window: the extreme (furthest
                       from 1) of them
      x_form_exact, t_form_exact, x_form_classical (from the piston's rest position; times
                       absolute)
      t_form_est, x_form_est   from `formation_estimate` over the fit window
      x_form_rel_err   x_form_est / x_form_exact - 1
      x_form_rel_err_classical   x_form_est / x_form_classical - 1
      fit_snapshots    how many snapshots the fit used (nan estimates below two)
    """
    table = steepening_table(scene, result, window)
    sw = simple_wave(scene)
    _, ts, xs = sw.formation()
    _, xc = sw.classical()
    out = {"x_form_exact": xs, "t_form_exact": sw.t_start + ts, "x_form_classical": xc}
    if table.empty:
        raise ValueError("the run has no snapshot between t_start and the shock formation "
                         f"(t_s = {sw.t_start + ts:.6g} s)")
    fit = table[table.in_fit]
    last = table.iloc[-1]
    ratio = fit.slope_ratio.to_numpy()
    out.update({"rel_l2_p_fit": float(fit.rel_l2_p.max()) if len(fit) else math.nan,
                "rel_l2_p_last": float(last.rel_l2_p), "r_last": float(last.r),
                "slope_ratio_fit": float(ratio[np.argmax(np.abs(np.log(ratio)))])
                if len(fit) else math.nan,
                "fit_snapshots": int(len(fit))})
    t_est = x_est = math.nan
    if len(fit) >= 2:
        t_est, x_est = formation_estimate(fit.t - sw.t_start, fit.slope, fit.xi_slope)
        t_est += sw.t_start
    out.update({"t_form_est": t_est, "x_form_est": x_est,
                "x_form_rel_err": x_est / xs - 1.0, "x_form_rel_err_classical": x_est / xc - 1.0})
    return out
