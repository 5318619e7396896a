"""SPH method: `check(scene, settings)` before any work, `run(scene, settings, out_dir)`.

Time integration: kick-drift-kick leapfrog with one right-hand-side evaluation per step:
  v, rho, u += dt/2 * F_n;  x += dt * v;  F_{n+1} = RHS(x, v + dt/2 a_n, ...);  v, rho, u +=
  dt/2 * F_{n+1}.
The right-hand side at n+1 needs velocities and densities at n+1, which are predicted with the
old rates (the usual SPH leapfrog; Monaghan 2005, §7).
"""
from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd

from ...errors import ConfigError, UnstableRunError
from ...kernels import kernel_id, sigma, support
from ...result import Result, RunWriter, Snapshot
from .particles import FIXED, FLUID, build_particles, lattice_counts
from .integrate import drift, kick, predict
from .rates import pair_rates
from .rhs import PARALLEL_MIN, make_rhs, shepard_sample
from .terms import select_terms
from .walls import make_ghosts

CFL = 0.4          # dt <= CFL * h / (c + v_max): the limit `check` enforces
H_OVER_S_MAX = 8.0
MIN_SUPPORT_OVER_S = 1.5   # the kernel must reach past the nearest lattice neighbours


def stability_limit(scene, settings):
    h = settings["h"]
    vmax = max([abs(p.v0) for p in scene.pistons] + [0.0])
    if scene.initial.profile == "gaussian_velocity":
        vmax = max(vmax, max(abs(a) for a in scene.initial.params["amplitude"]))
    return CFL * h / (scene.medium.c + vmax)


def check(scene, settings):
    """Reject settings the solver cannot run well, naming the key and the allowed range."""
    src = scene.source
    s, h, kern = settings["spacing"], settings["h"], settings["kernel"]
    for a, L in enumerate(scene.length):
        n = L / s
        if abs(n - round(n)) > 1e-6 * n or round(n) < 1:
            raise ConfigError(src, "sph.spacing", s, f"must divide the domain length "
                              f"{L} m along {'xyz'[a]} into a whole number of particles")
    lo = MIN_SUPPORT_OVER_S / support(kern)
    if not lo <= h / s <= H_OVER_S_MAX:
        raise ConfigError(src, "sph.h", h, f"h / spacing = {h / s:.4g} is outside the sensible "
                          f"range [{lo:.4g}, {H_OVER_S_MAX}] for {kern} (support {support(kern)} h "
                          f"must reach past {MIN_SUPPORT_OVER_S} spacings)")
    limit = stability_limit(scene, settings)
    dt = settings["dt"]
    if dt is not None and dt > limit * (1 + 1e-12):
        raise ConfigError(src, "sph.dt", dt, f"must be <= the stability limit {limit:.4g} s "
                          f"({CFL} h / (c + v_max), h = {h}, c = {scene.medium.c:.5g} m/s)")
    radius = support(kern) * h
    for a, L in enumerate(scene.length):
        if scene.wall(a, "lower") == "periodic" and L < 2 * radius:
            raise ConfigError(src, "sph.h", h, f"periodic axis {'xyz'[a]} of length {L} m must "
                              f"be at least twice the kernel support ({radius:.4g} m)")
    if settings["disorder"] >= 0.5:
        raise ConfigError(src, "sph.disorder", settings["disorder"],
                          "must be in [0, 0.5): a larger displacement can swap neighbours")
    terms = select_terms(scene, settings)
    if terms.fixed_layers and settings["fixed_layers"] * s < radius * (1 - 1e-9):
        need = math.ceil(radius / s - 1e-9)
        raise ConfigError(src, "sph.fixed_layers", settings["fixed_layers"],
                          f"too few layers to fill the kernel support {radius:.4g} m: "
                          f"need >= {need} at spacing {s}")


class _System:
    """State and compiled kernels of one SPH run."""

    def __init__(self, scene, settings):
        self.scene, self.settings = scene, settings
        self.terms = select_terms(scene, settings)
        self.parts = build_particles(scene, settings, self.terms)
        self.h = settings["h"]
        self.kid = kernel_id(settings["kernel"])
        self.kappa = support(settings["kernel"])
        self.sig = sigma(settings["kernel"], scene.dim)
        self.radius = self.kappa * self.h
        self.rhs = make_rhs(scene.dim, self.kid, self.terms.artificial_viscosity,
                            self.terms.background_pressure)
        self.gamma, self.p0 = scene.medium.gamma, scene.medium.p0
        self.fixed = self.parts.kind == FIXED
        self.fixed_idx = np.flatnonzero(self.fixed)
        self.has_ghosts = self.terms.mirror_walls or self.terms.periodic
        self.identity = np.arange(self.parts.n)
        # fixed layers beyond a piston move with it
        self.piston_fixed = []
        for pist in scene.pistons:
            a = pist.axis
            xw = scene.lower[a] if pist.inward > 0 else scene.upper[a]
            beyond = self.fixed & (pist.inward * (self.parts.x[:, a] - xw) < 0)
            self.piston_fixed.append((pist, beyond))
        self.pairs = 0
        self.periodic_axes = [a for a in range(scene.dim) if scene.wall(a, "lower") == "periodic"]

    # ------------------------------------------------------------------ evaluation
    def pressure(self, rho, u):
        return (self.gamma - 1.0) * rho * u

    def evaluate(self, x, v, rho, u, t):
        """Rates (drho, acc, du) of the real particles at state (x, v, rho, u), time t."""
        n = x.shape[0]
        p = self.pressure(rho, u)
        m = self.parts.m
        if self.has_ghosts:
            gx, gv, gsrc = make_ghosts(x, v, self.scene, self.terms, self.radius, t, self.fixed)
            idx = np.concatenate([np.arange(n), gsrc])
            X, V = np.concatenate([x, gx]), np.concatenate([v, gv])
            rho, p, m = rho[idx], p[idx], m[idx]
        else:      # fixed layers only: no images to make or copy
            idx, X, V = self.identity, x, v
        st = self.settings
        drho, acc, du, pairs = pair_rates(
            self.rhs, X, V, rho, p, m, n,
            h=self.h, kappa=self.kappa, sig=self.sig, p0=self.p0, gamma=self.gamma,
            alpha=st["alpha"], beta=st["beta"], eta2=st["eta2"], terms=self.terms)
        self.pairs += pairs
        if self.fixed_idx.size:
            acc[self.fixed_idx] = 0.0
        self._last = (X, idx)    # sampled (probes, lines) before the next drift moves x
        return drho, acc, du

    def wrap_periodic(self, x):
        """Keep particles inside periodic boxes (the images are made from the box)."""
        for a in self.periodic_axes:
            lo, L = self.scene.lower[a], self.scene.length[a]
            x[:, a] = lo + np.mod(x[:, a] - lo, L)

    def impose_walls(self, x, v, t):
        """Fixed particles stay put; those beyond a piston follow it."""
        for pist, sel in self.piston_fixed:
            if sel.any():
                a = pist.axis
                x[sel, a] = self.parts.x_init[sel, a] + pist.inward * pist.displacement(t)
                v[sel, a] = pist.inward * pist.velocity(t)

    # ------------------------------------------------------------------ sampling
    def sample(self, points, field, rho):
        """Shepard interpolation of a per-particle field at points, over real + ghost particles."""
        X, idx = self._last
        return shepard_sample(np.ascontiguousarray(points, dtype=float), X, self.parts.m[idx],
                              rho[idx], field[idx], self.h, self.kappa, self.sig, self.kid)


def _snapshot(sysm, t, x, v, rho, u):
    p = sysm.pressure(rho, u) - sysm.p0
    extra = {"rho": rho.copy(), "u": u.copy(), "kind": sysm.parts.kind.copy(),
             "m": sysm.parts.m.copy()}
    for k, line in enumerate(sysm.scene.lines):
        pts = line.points()
        extra[f"line{k}_x"] = pts
        extra[f"line{k}_p"] = sysm.sample(pts, p, rho)
    return Snapshot(t=t, x=x.copy(), p=p, v=v.copy(), extra=extra)


def _diagnostics(sysm, t, x, v, rho, u):
    m = sysm.parts.m
    ke = 0.5 * np.sum(m * np.sum(v * v, axis=1))
    row = {"t": t, "mass": m.sum(), "kinetic_energy": ke,
           "total_energy": ke + np.sum(m * u), "volume": np.sum(m / rho),
           "max_speed": float(np.sqrt(np.max(np.sum(v * v, axis=1)))),
           "min_rho": float(rho.min()), "max_rho": float(rho.max())}
    for d in range(x.shape[1]):
        row[f"momentum_{'xyz'[d]}"] = float(np.sum(m * v[:, d]))
    return row


def _guard(sysm, step, t, x, v, rho, u, ke_limit):
    """Return a diagnosis string if the state has gone wrong, else None."""
    scene, st = sysm.scene, sysm.settings
    cause = (f"likely causes: time step (dt = {st['dt_used']:.3g} s, limit "
             f"{stability_limit(scene, st):.3g} s), h/s = {st['h'] / st['spacing']:.3g}"
             + ("" if sysm.terms.background_pressure or scene.dim == 1 else
                " with full pressure (a square lattice under p0 can be unstable; try "
                "sph.background_pressure=true)")
             + (f", wall treatment '{st['boundary']}'"
                if sysm.terms.mirror_walls or sysm.terms.fixed_layers else ""))
    for name, arr in (("position", x), ("velocity", v), ("density", rho), ("energy", u)):
        bad = ~np.isfinite(arr if arr.ndim == 1 else arr.sum(axis=1))
        if bad.any():
            i = int(np.argmax(bad))
            return f"non-finite {name} at particle {i} (x = {x[i].tolist()}); {cause}"
    if rho.min() <= 0 or u.min() <= 0:
        i = int(np.argmin(np.minimum(rho, u)))
        return f"non-positive density or energy at particle {i} (x = {x[i].tolist()}); {cause}"
    fluid = sysm.parts.kind == FLUID
    s = st["spacing"]
    from .walls import wall_positions
    walls = wall_positions(scene, t)
    for a in range(scene.dim):
        if scene.wall(a, "lower") == "periodic":
            continue
        lo, hi = walls[(a, "lower")][0] - s, walls[(a, "upper")][0] + s
        out = fluid & ((x[:, a] < lo) | (x[:, a] > hi))
        if out.any():
            i = int(np.argmax(out))
            return f"particle {i} escaped through a {'xyz'[a]} wall (x = {x[i].tolist()}); {cause}"
    ke = 0.5 * np.sum(sysm.parts.m * np.sum(v * v, axis=1))
    if ke > ke_limit:
        i = int(np.argmax(np.sum(v * v, axis=1)))
        return (f"kinetic energy {ke:.3g} J exceeds the bound {ke_limit:.3g} J (fastest particle "
                f"{i} at x = {x[i].tolist()}); {cause}")
    return None


def warmup(scene, settings, n_particles=0):
    """Compile (or load from numba's cache) every kernel a run of this configuration uses, by
    one evaluation of a tiny particle set through the same path (ghosts, cell sort, gather,
    pair sums, scatter, sampling); the threaded variants too when the run is large enough to
    use them. Returns the seconds it took, which runs report as compile_time_s."""
    t0 = time.perf_counter()
    terms = select_terms(scene, settings)
    dim = scene.dim
    kern = settings["kernel"]
    rhs = make_rhs(dim, kernel_id(kern), terms.artificial_viscosity, terms.background_pressure)
    lo, L = np.asarray(scene.lower), np.asarray(scene.length)
    x = lo + L * np.random.default_rng(0).random((8, dim))
    v = np.zeros_like(x)
    h = 0.1 * float(L.min())
    gx, gv, gsrc = make_ghosts(x, v, scene, terms, support(kern) * h, 0.0)
    X, V = np.concatenate([x, gx]), np.concatenate([v, gv])
    ones = np.ones(len(X))
    for par in (False, True) if n_particles >= PARALLEL_MIN else (False,):
        pair_rates(rhs, X, V, ones, ones * scene.medium.p0, ones * 1e-3, len(x),
                   h=h, kappa=support(kern), sig=sigma(kern, dim), p0=scene.medium.p0,
                   gamma=scene.medium.gamma, alpha=settings["alpha"], beta=settings["beta"],
                   eta2=settings["eta2"], terms=terms, parallel=par)
    shepard_sample(x[:1].copy(), X, ones, ones, ones, h, support(kern), 1.0, kernel_id(kern))
    z = np.zeros(len(x))
    kick(v, z, z.copy(), v.copy(), z.copy(), z.copy(), 0.0)
    predict(v, z, z, v, z, z, 0.0, v.copy(), z.copy(), z.copy())
    drift(x.copy(), v, 0.0, np.ones(len(x), dtype=np.bool_))
    return time.perf_counter() - t0


def _schedule(scene, dt):
    """Steps of equal length inside each interval between recorded times, hitting them exactly."""
    stops = [t for t in scene.snapshots if t > 0] + [scene.t_end]
    stops = sorted(set(stops))
    out, t = [], 0.0
    for stop in stops:
        k = max(1, math.ceil((stop - t) / dt - 1e-9))
        out.append((stop, k, (stop - t) / k))
        t = stop
    return out


def run(scene, settings, out_dir=None, progress=False):
    check(scene, settings)
    settings = dict(settings)
    dt = settings["dt"] if settings["dt"] is not None else 0.5 * stability_limit(scene, settings)
    settings["dt_used"] = dt
    sysm = _System(scene, settings)
    compile_time = warmup(scene, settings, sysm.parts.n)
    writer = RunWriter(out_dir)
    t_wall = time.perf_counter()
    P = sysm.parts
    x, v, rho, u = P.x.copy(), P.v.copy(), P.rho.copy(), P.u.copy()
    t = 0.0
    sysm.impose_walls(x, v, t)
    drho, acc, du = sysm.evaluate(x, v, rho, u, t)

    result = Result(method="sph", scene=scene.name, settings=settings,
                    meta={"terms": list(sysm.terms.names()), "particles": int(P.n),
                          "fluid_particles": int(np.sum(P.kind == FLUID)),
                          "lattice": lattice_counts(scene, settings["spacing"])})
    probes = np.asarray(scene.probes, dtype=float).reshape(-1, scene.dim)
    probe_rows, diag_rows = [], []

    def record_probes(tt):
        if probes.shape[0]:
            vals = sysm.sample(probes, sysm.pressure(rho, u) - sysm.p0, rho)
            probe_rows.append([tt, *vals])

    record_probes(t)
    diag_rows.append(_diagnostics(sysm, t, x, v, rho, u))
    if 0.0 in scene.snapshots:
        snap = _snapshot(sysm, 0.0, x, v, rho, u)
        result.snapshots.append(snap), writer.snapshot(snap)
    # the energy the scene puts in: initial kinetic + acoustic potential energy, piston motion
    med = scene.medium
    p_gauge0 = sysm.pressure(rho, u) - med.p0
    potential = np.sum(P.m / rho * p_gauge0**2) / (2 * med.rho0 * med.c**2)
    ke_scale = max(diag_rows[0]["kinetic_energy"] + potential,
                   0.5 * P.m.sum() * max([abs(p.v0) for p in scene.pistons] + [0.0]) ** 2,
                   1e-300)
    # a linear run never holds more than a few times the energy put in; 100x is a blow-up
    ke_limit = 100.0 * ke_scale
    interval = settings["guard_interval"]
    steps = 0
    schedule = _schedule(scene, dt)
    total = sum(k for _, k, _ in schedule)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, desc=f"sph {scene.name}", unit="step", leave=False)
    movable = ~sysm.fixed
    vp, rhop, up = np.empty_like(v), np.empty_like(rho), np.empty_like(u)
    for stop, k, h_dt in schedule:
        for _ in range(k):
            half = 0.5 * h_dt
            kick(v, rho, u, acc, drho, du, half)
            drift(x, v, h_dt, movable)
            sysm.wrap_periodic(x)
            t += h_dt
            sysm.impose_walls(x, v, t)
            predict(v, rho, u, acc, drho, du, half, vp, rhop, up)
            drho, acc, du = sysm.evaluate(x, vp, rhop, up, t)
            kick(v, rho, u, acc, drho, du, half)
            sysm.impose_walls(x, v, t)
            steps += 1
            record_probes(t)
            if steps % interval == 0 or steps == total:
                diag_rows.append(_diagnostics(sysm, t, x, v, rho, u))
                why = _guard(sysm, steps, t, x, v, rho, u, ke_limit)
                if why is not None:
                    msg = f"SPH run unstable at step {steps} (t = {t:.6g} s): {why}"
                    result.probes = pd.DataFrame(probe_rows, columns=_probe_cols(probes))
                    result.diagnostics = pd.DataFrame(diag_rows)
                    result.cost = _cost(t_wall, compile_time, steps, sysm)
                    writer.finish(result, status="unstable", message=msg)
                    raise UnstableRunError(msg)
            if bar is not None:
                bar.update(1)
        t = stop   # exact, not accumulated
        if stop in scene.snapshots:
            snap = _snapshot(sysm, stop, x, v, rho, u)
            result.snapshots.append(snap), writer.snapshot(snap)
    if bar is not None:
        bar.close()
    result.probes = pd.DataFrame(probe_rows, columns=_probe_cols(probes))
    result.diagnostics = pd.DataFrame(diag_rows)
    result.cost = _cost(t_wall, compile_time, steps, sysm)
    writer.finish(result)
    return result


def _probe_cols(probes):
    return ["t"] + [f"p{i}" for i in range(probes.shape[0])]


def _cost(t_wall, compile_time, steps, sysm):
    return {"wall_time_s": time.perf_counter() - t_wall, "compile_time_s": compile_time,
            "steps": steps, "dof": int(sysm.parts.n), "particles": int(sysm.parts.n),
            "pair_interactions": int(sysm.pairs)}
