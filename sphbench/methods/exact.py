"""Exact solutions of linear acoustics for the scenes that have one.

Linear acoustics about a gas at rest: p_t = -rho0 c^2 div v, v_t = -grad p / rho0, with p the
gauge pressure p - p0 and Z = rho0 c = gamma p0 / c the impedance.

* A piston on x_lower or x_upper of a tube whose far end is rigid and whose side walls are
  rigid (or periodic: a plane wave does not see them): d'Alembert's solution with the far end
  and the piston face as mirrors -- the paper's Eq. 17, p = p0 + Z v0 sigma(t - x/c), with its
  doubling on every reflection at the closed end.
* A standing mode (profile "standing_mode") in a box whose axes are rigid, or periodic where
  the mode number along that axis is even.
* A Gaussian pulse (profile "gaussian_pressure" or "gaussian_velocity") in a box whose walls
  are all rigid or periodic ("box_modal"): the cosine / Fourier mode series of
  `sphbench.methods.modal`, converged in the number of modes (chosen automatically from the
  coefficients' spectral decay; see that module), with the velocity's vortical part kept.
* A gas at rest without pistons stays at rest.
* A plane pulse (profile "plane_pulse") crossing into one [[media]] box: reflected and
  transmitted pulses, `sphbench.interface` (no wave-speed override there).

Every function takes an optional wave-speed override `c` (default: the medium's) so that the
paper's c = 388 m/s can be reproduced; the impedance is then rho0 * c.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd

from .. import interface
from ..errors import ConfigError
from ..result import Result, RunWriter, Snapshot
from . import modal
from ..settings import Option

# how a scene is discretised with this method: `sphbench settings --method exact`
SETTINGS = (
    Option("spacing", "number", None, "sampling spacing [m]; default: 400 points per axis "
           "in 1-D and 2-D, 100 in 3-D", positive=True, optional=True),
    Option("c", "number", None, "wave speed override [m/s]; default from the medium",
           positive=True, optional=True),
)


DEFAULT_POINTS = {1: 400, 2: 400, 3: 100}   # 400^3 samples would be ~3.6 GB per snapshot
MIN_PROBE_SAMPLES = 1000


# --------------------------------------------------------------------------- dispatch

def _fail(scene, key, value, why):
    raise ConfigError(scene.source, key, value, f"no exact solution implemented for {why}")


def kind(scene):
    """'piston', 'standing_mode', 'box_modal', 'rest' or 'interface' (a plane pulse crossing
    into one [[media]] box: sphbench.interface); ConfigError if there is no exact solution
    for this scene."""
    prof = scene.initial.profile
    if scene.media:
        interface.geometry(scene)        # ConfigError naming the key that rules it out
        return "interface"
    if scene.pistons:
        walls = [p.wall for p in scene.pistons]
        if len(scene.pistons) > 1:
            _fail(scene, "sources", walls, "more than one piston (supported: one piston on "
                                           "x_lower or x_upper)")
        piston = scene.pistons[0]
        if piston.axis != 0:
            _fail(scene, "sources", walls, f"a piston on {piston.wall} (supported: a piston "
                                           "on x_lower or x_upper)")
        if prof != "rest":
            _fail(scene, "initial.profile", prof, "a piston driving a disturbed gas "
                                                  "(supported with a piston: profile = 'rest')")
        far = "x_upper" if piston.wall == "x_lower" else "x_lower"
        if scene.walls[far] != "rigid":
            _fail(scene, "sources", walls, f"a piston with {far} = {scene.walls[far]!r} "
                                           "(the far end must be rigid)")
        return "piston"
    if prof == "standing_mode":
        mode = scene.initial.params["mode"]
        for a in range(scene.dim):
            lo, hi = scene.wall(a, "lower"), scene.wall(a, "upper")
            if lo == hi == "rigid" or (lo == hi == "periodic" and mode[a] % 2 == 0):
                continue
            _fail(scene, "initial.profile", prof,
                  f"a standing mode with mode[{a}] = {mode[a]} between {lo!r} and {hi!r} walls "
                  "(each axis needs rigid walls, or periodic walls and an even mode number)")
        return "standing_mode"
    if prof in ("gaussian_velocity", "gaussian_pressure"):
        for side, wall in scene.walls.items():
            if wall not in ("rigid", "periodic"):
                _fail(scene, f"walls.{side}", wall, f"a {prof} pulse with {side} = {wall!r} "
                                                   "(supported: rigid or periodic walls)")
        return "box_modal"
    if prof == "rest":
        return "rest"
    _fail(scene, "initial.profile", prof, f"profile {prof!r} (supported: 'rest', "
                                          "'standing_mode', 'gaussian_pressure', "
                                          "'gaussian_velocity', or 'rest' with one piston on "
                                          "axis 0)")


def _points(x, scene):
    """Points as (N, dim); a 1-D scene also accepts plain coordinates (N,)."""
    x = np.asarray(x, dtype=float)
    if scene.dim == 1 and x.ndim <= 1:
        return x.reshape(-1, 1)
    return np.atleast_2d(x)


def _speed(scene, c):
    return scene.medium.c if c is None else float(c)


# --------------------------------------------------------------------------- piston

def _images(xi, t, length, c, piston):
    """Sums over the mirror images: (outgoing + returning, outgoing - returning) velocities.

    xi: distance from the piston face, t: time; both broadcast. Image n travels 2nL + xi
    (outgoing) or 2(n+1)L - xi (returning from the rigid far end).
    """
    xi, t = np.broadcast_arrays(np.asarray(xi, float), np.asarray(t, float))
    plus = np.zeros(xi.shape)
    minus = np.zeros(xi.shape)
    reach = c * (np.max(t, initial=0.0) - piston.t_start)
    for n in range(max(int(reach // (2.0 * length)), 0) + 1):
        out = piston.velocity(t - (2 * n * length + xi) / c)
        back = piston.velocity(t - (2 * (n + 1) * length - xi) / c)
        plus += out + back
        minus += out - back
    return plus, minus


def _piston_setup(scene):
    if kind(scene) != "piston":
        raise ConfigError(scene.source, "sources", [], "the scene has no piston")
    piston = scene.pistons[0]
    return piston, scene.length[0]


def _piston_xi(x0, scene, piston):
    return x0 - scene.lower[0] if piston.inward > 0 else scene.upper[0] - x0


def piston_pressure(x, t, scene, c=None):
    """Gauge pressure (N,) at points x (N, dim) and time t for the scene's piston."""
    c = _speed(scene, c)
    piston, length = _piston_setup(scene)
    xi = _piston_xi(_points(x, scene)[:, 0], scene, piston)
    plus, _ = _images(xi, t, length, c, piston)
    return scene.medium.rho0 * c * plus


def piston_velocity(x, t, scene, c=None):
    """Velocity (N, dim): along axis 0 only, positive along +x."""
    c = _speed(scene, c)
    piston, length = _piston_setup(scene)
    pts = _points(x, scene)
    _, minus = _images(_piston_xi(pts[:, 0], scene, piston), t, length, c, piston)
    v = np.zeros(pts.shape)
    v[:, 0] = piston.inward * minus
    return v


# --------------------------------------------------------------------------- standing mode

def _mode(scene, c):
    prm = scene.initial.params
    k = np.array([m * np.pi / length for m, length in zip(prm["mode"], scene.length)])
    return prm["amplitude"], k, c * float(np.sqrt(np.sum(k ** 2)))


def standing_mode_pressure(x, t, scene, c=None):
    """p = A prod_d cos(k_d (x_d - lower_d)) cos(omega t), k_d = n_d pi / L_d, omega = c |k|."""
    amp, k, omega = _mode(scene, _speed(scene, c))
    xi = _points(x, scene) - np.asarray(scene.lower)
    return amp * np.prod(np.cos(k * xi), axis=1) * np.cos(omega * t)


def standing_mode_velocity(x, t, scene, c=None):
    """v_d = A k_d / (rho0 omega) sin(k_d xi_d) prod_{e != d} cos(k_e xi_e) sin(omega t).

    From v_t = -grad p / rho0 with v = 0 at t = 0; zero for the uniform mode (omega = 0).
    """
    amp, k, omega = _mode(scene, _speed(scene, c))
    xi = _points(x, scene) - np.asarray(scene.lower)
    v = np.zeros(xi.shape)
    if omega == 0.0:
        return v
    cos = np.cos(k * xi)
    for d in range(xi.shape[1]):
        others = np.prod(np.delete(cos, d, axis=1), axis=1)
        v[:, d] = amp * k[d] / (scene.medium.rho0 * omega) * np.sin(k[d] * xi[:, d]) * others
    return v * np.sin(omega * t)


# --------------------------------------------------------------------------- box modes

_MODAL_CACHE = []           # [(scene, c, solution)], most recent last; scenes are not hashable
_MODAL_CACHE_SIZE = 8


def modal_solution(scene, c=None):
    """The converged mode series (`modal.BoxModes`) of a 'box_modal' scene, cached per scene
    object and wave speed."""
    if kind(scene) != "box_modal":
        raise ConfigError(scene.source, "initial.profile", scene.initial.profile,
                          "the mode series is used for Gaussian pulses in rigid/periodic boxes")
    c = _speed(scene, c)
    for i, (sc, cc, sol) in enumerate(_MODAL_CACHE):
        if sc is scene and cc == c:
            _MODAL_CACHE.append(_MODAL_CACHE.pop(i))
            return sol
    sol = modal.from_scene(scene, c=c)
    _MODAL_CACHE.append((scene, c, sol))
    del _MODAL_CACHE[:-_MODAL_CACHE_SIZE]
    return sol


# --------------------------------------------------------------------------- public

def pressure(scene, x, t, c=None):
    """Exact gauge pressure (N,) at points x (N, dim) and time t; ConfigError if none exists."""
    which = kind(scene)
    if which == "interface":
        return interface.pressure(scene, x, t)
    if which == "piston":
        return piston_pressure(x, t, scene, c)
    if which == "standing_mode":
        return standing_mode_pressure(x, t, scene, c)
    if which == "box_modal":
        return modal_solution(scene, c).pressure(_points(x, scene), t)
    return np.zeros(len(_points(x, scene)))


def velocity(scene, x, t, c=None):
    """Exact velocity (N, dim) at points x and time t."""
    which = kind(scene)
    if which == "interface":
        return interface.velocity(scene, x, t)
    if which == "piston":
        return piston_velocity(x, t, scene, c)
    if which == "standing_mode":
        return standing_mode_velocity(x, t, scene, c)
    if which == "box_modal":
        return modal_solution(scene, c).velocity(_points(x, scene), t)
    return np.zeros(_points(x, scene).shape)


def energy(scene, t, c=None):
    """Acoustic energy int p^2 / (2 rho0 c^2) + rho0 |v|^2 / 2 dV of a closed box [J/m^(3-dim)].

    'box_modal': Parseval sum of the mode series (constant in time); 'standing_mode': the
    closed form (A^2 prod_d L_d / (1 + [n_d > 0])) / (2 rho0 c^2); 'rest': 0. A piston does
    work on the gas, so its scenes are refused.
    """
    which = kind(scene)
    c = _speed(scene, c)
    if which == "interface":
        return interface.energy(scene)
    if which == "piston":
        raise ConfigError(scene.source, "sources", [p.wall for p in scene.pistons],
                          "the energy function is for closed boxes (no pistons)")
    if which == "box_modal":
        return modal_solution(scene, c).energy(t)
    if which == "standing_mode":
        prm = scene.initial.params
        vol = np.prod([L if m == 0 else 0.5 * L for m, L in zip(prm["mode"], scene.length)])
        return float(prm["amplitude"] ** 2 * vol / (2 * scene.medium.rho0 * c ** 2))
    return 0.0


def check(scene, settings):
    """Raise the ConfigError of `kind` before any work if the scene has no exact solution."""
    if kind(scene) == "interface" and settings.get("c") is not None:
        raise ConfigError(scene.source, "exact.c", settings["c"], "a wave-speed override is "
                          "not allowed with [[media]]: each medium has its own speed")


def grid_axes(scene, spacing=None):
    """Cell-centred sample coordinates along each axis (list of arrays)."""
    counts = []
    for length in scene.length:
        n = DEFAULT_POINTS[scene.dim] if spacing is None else math.ceil(length / spacing - 1e-9)
        counts.append(max(int(n), 1))
    return [lo + (np.arange(n) + 0.5) * length / n
            for lo, length, n in zip(scene.lower, scene.length, counts)]


def sample_grid(scene, spacing=None):
    """Cell-centred sample points (N, dim), 'ij' order, and the number per axis."""
    axes = grid_axes(scene, spacing)
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1), [len(a) for a in axes]


def probe_times(scene, c=None):
    """At least 1000 samples, and at least 100 per shortest transit time or wave period."""
    c = _speed(scene, c)
    scales = [min(scene.length) / c]
    scales += [1.0 / p.frequency for p in scene.pistons if p.history == "sine"]
    if scene.initial.profile == "standing_mode":
        omega = _mode(scene, c)[2]
        if omega > 0:
            scales.append(2 * np.pi / omega)
    if scene.initial.profile in ("gaussian_velocity", "gaussian_pressure"):
        scales.append(10.0 * scene.initial.params["width"] / c)   # >= 10 samples per w / c
    n = max(MIN_PROBE_SAMPLES, math.ceil(100 * scene.t_end / min(scales)) + 1)
    return np.linspace(0.0, scene.t_end, min(n, 1_000_000))


def pressure_history(scene, point, times, c=None):
    """Exact gauge pressure at one point over many times (T,)."""
    times = np.asarray(times, dtype=float)
    which = kind(scene)
    if which == "interface":
        return interface.pressure(scene, np.asarray(point, float).reshape(1, -1), times)
    if which == "piston":
        c = _speed(scene, c)
        piston, length = _piston_setup(scene)
        xi = _piston_xi(float(point[0]), scene, piston)
        plus, _ = _images(np.full(times.shape, xi), times, length, c, piston)
        return scene.medium.rho0 * c * plus
    if which == "standing_mode":
        omega = _mode(scene, _speed(scene, c))[2]
        return standing_mode_pressure(np.array([point]), 0.0, scene, c)[0] * np.cos(omega * times)
    if which == "box_modal":
        pts = np.asarray(point, dtype=float).reshape(1, scene.dim)
        return modal_solution(scene, c).pressure_history(pts, times)[:, 0]
    return np.zeros(times.shape)


def _probe_table(scene, c):
    t = probe_times(scene, c)
    cols = {"t": t}
    if scene.probes and kind(scene) == "box_modal":          # all probes in one product
        hist = modal_solution(scene, c).pressure_history(np.asarray(scene.probes), t)
        cols.update({f"p{k}": hist[:, k] for k in range(len(scene.probes))})
        return pd.DataFrame(cols)
    for k, pt in enumerate(scene.probes):
        cols[f"p{k}"] = pressure_history(scene, pt, t, c)
    return pd.DataFrame(cols)


def run(scene, settings, out_dir=None, progress=False):
    """Sample the exact solution at every snapshot time; writes the run like any method."""
    check(scene, settings)
    start = time.perf_counter()
    c = settings.get("c")               # not in the "exact" schema yet; honoured if present
    axes = grid_axes(scene, settings.get("spacing"))
    x, counts = sample_grid(scene, settings.get("spacing"))
    writer = RunWriter(out_dir)
    meta = {"grid": counts, "c": _speed(scene, c)}
    sol = None
    if kind(scene) == "box_modal":
        sol = modal_solution(scene, c)
        meta["modal"] = sol.describe()
    result = Result(method="exact", scene=scene.name, settings=dict(settings), meta=meta)
    for t in scene.snapshots:
        extra = {}
        for k, line in enumerate(scene.lines):
            pts = line.points()
            extra[f"line{k}_x"] = pts
            extra[f"line{k}_p"] = pressure(scene, pts, t, c)
        if sol is not None:           # tensor-grid evaluation: one matrix product per axis
            p_t = sol.pressure_grid(axes, t).reshape(-1)
            v_t = sol.velocity_grid(axes, t).reshape(-1, scene.dim)
        else:
            p_t, v_t = pressure(scene, x, t, c), velocity(scene, x, t, c)
        snap = Snapshot(t, x, p_t, v_t, extra)
        result.snapshots.append(snap)
        writer.snapshot(snap)
        if progress:
            print(f"exact: snapshot t = {t:.6g} s")
    result.probes = _probe_table(scene, c)
    result.cost = {"wall_time_s": time.perf_counter() - start, "compile_time_s": 0.0,
                   "steps": 0, "dof": int(len(x))}
    writer.finish(result)
    return result
