"""The field a method's linear dispersion relation predicts for a scene's initial state, made
by Fourier propagation on a periodic grid much larger than the box (so no wrap-around and no
wall within the recorded times): FDTD's per-mode amplification matrices (which equal running
the scheme), the SPH lattice relation, or the continuum omega = c |k|. Fed to the same speed
estimators as the method's own run, it says what the dispersion relation alone makes them
measure. Derivation: docs/wave-speed.md, "Propagated-field predictions".
"""
from __future__ import annotations

import numpy as np

from ..methods import fdtd, fdtd_dispersion
from ..methods.common import plan_steps, sound_speed
from ..methods.sph.boundary import treatment
from ..methods.sph.particles import lattice
from ..methods.sph.theory import dispersion
from ..result import Result, Snapshot

PAD_FACTOR = 2     # periodic grid: at least this many times the box per axis


# ---------------------------------------------------------------- FDTD: exact scheme propagation
def _thetas(shape):
    """theta = k dx (shape..., dim) of the FFT modes of a periodic grid (numpy's convention:
    node j of mode theta carries e^{+i theta j})."""
    axes = [2.0 * np.pi * np.fft.fftfreq(n) for n in shape]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def fdtd_amplification(shape, courant, steps, first=0):
    """Product (shape..., 1+dim, 1+dim) of the step matrices of `steps` steps from global step
    `first` (predictor forward on even steps, as fdtd._advance), per FFT mode."""
    theta = _thetas(shape)
    eye = np.broadcast_to(np.eye(1 + len(shape)), theta.shape[:-1] + (1 + len(shape),) * 2)
    total = np.array(eye, dtype=complex)
    if steps > 0 and first % 2 == 1:                  # an odd start: its backward step alone
        total = fdtd_dispersion.step_matrix(theta, courant, 0) @ total
        steps -= 1
    cycles, tail = divmod(steps, 2)
    if cycles:
        total = np.linalg.matrix_power(fdtd_dispersion.cycle_matrix(theta, courant),
                                       cycles) @ total
    if tail:
        total = fdtd_dispersion.step_matrix(theta, courant, 1) @ total
    return total


def fdtd_periodic(p, v, rho0, c, courant, steps, first=0, amplification=None):
    """FDTD's state after `steps` steps on a periodic node grid, by Fourier propagation:
    p (shape), v (shape..., dim) on the nodes ('ij' axes) -> (p, v). amplification: the
    matrices of `fdtd_amplification` for these arguments, if already at hand."""
    p, v = np.asarray(p, float), np.asarray(v, float)
    dim = p.ndim
    axes = tuple(range(dim))
    q = np.concatenate([(p / (rho0 * c))[..., None], v], axis=-1)     # the scaled state
    q_hat = np.fft.fftn(q, axes=axes)
    g = (fdtd_amplification(p.shape, courant, steps, first) if amplification is None
         else amplification)
    q = np.real(np.fft.ifftn(np.einsum("...ab,...b->...a", g, q_hat), axes=axes))
    return q[..., 0] * rho0 * c, q[..., 1:]


def _padded_nodes(lower, spacing, n, offset):
    """Axes of a periodic grid of PAD_FACTOR x n (+ even) nodes per axis with the box's n nodes
    (at lower + (i + offset) spacing) in its middle; (axes, index of the box's first node)."""
    axes, first = [], []
    for lo, m in zip(lower, n):
        big = PAD_FACTOR * m + (PAD_FACTOR * m) % 2
        start = (big - m) // 2
        axes.append(lo + (np.arange(big) - start + offset) * spacing)
        first.append(start)
    return axes, first


def _mesh(axes):
    g = np.meshgrid(*axes, indexing="ij")
    return np.stack([a.ravel() for a in g], axis=1)


def fdtd_field(scene, settings):
    """A Result of method 'fdtd' whose snapshots (the scene's times, on the box's nodes) are
    what the scheme gives from the scene's initial state with no walls: Fourier propagation on
    a periodic grid PAD_FACTOR times the box, with the run's dx and per-interval steps."""
    c, dx = sound_speed(scene, settings), float(settings["dx"])
    dt = fdtd._time_step(scene, settings)
    grid, _ = fdtd.make_grid(scene.lower, scene.upper, dx, scene.walls, scene.source)
    axes, first = _padded_nodes(scene.lower, dx, grid.n, 0.0)
    shape = tuple(len(a) for a in axes)
    v, p = scene.initial.fields(_mesh(axes), scene)
    p = np.broadcast_to(np.asarray(p, float), (len(v),)).reshape(shape)
    v = np.asarray(v, float).reshape(shape + (scene.dim,))
    box = tuple(slice(f, f + m) for f, m in zip(first, grid.n))
    snaps, step, rho0 = [], 0, scene.medium.rho0
    wanted = set(scene.snapshots)
    made = {}                        # equal intervals share their matrices
    for t1, m, h, _, _ in plan_steps(sorted(wanted | {scene.t_end}), dt):
        key = (m, h, step % 2)
        if key not in made:
            made[key] = fdtd_amplification(shape, c * h / dx, m, step)
        p, v = fdtd_periodic(p, v, rho0, c, c * h / dx, m, step, made[key])
        step += m
        if t1 in wanted:
            snaps.append(Snapshot(t1, grid.points(), p[box].ravel().copy(),
                                  v[box].reshape(-1, scene.dim).copy()))
    return Result(method="fdtd", scene=scene.name, settings=dict(settings), snapshots=snaps)


# ---------------------------------------------------------------- SPH lattice and continuum
def _wave_vectors(shape, spacing):
    """Physical wave vectors k (shape..., dim) [1/m] of a periodic grid's FFT modes, each
    component in [-pi, pi) / spacing (the lattice's first Brillouin zone)."""
    return _thetas(shape) / spacing


def scalar_pressure(v0, p0, k, omega2, times, rho0, c):
    """Linear acoustics mode by mode with the given omega^2(k): p_hat(t) = p0_hat cos(omega t)
    + f_hat sin(omega t) / omega, f = -rho0 c^2 div v0 (div spectral, continuum); a mode with
    omega^2 < 0 (unstable) grows as cosh / sinh. v0 (shape..., dim), p0 (shape), k and omega2
    on the FFT modes; a list of p (shape) per time."""
    dim = p0.ndim
    v_hat = np.fft.fftn(v0, axes=tuple(range(dim)))
    f_hat = -rho0 * c ** 2 * 1j * np.sum(k * v_hat, axis=-1)
    p_hat0 = np.fft.fftn(p0)
    rate = np.sqrt(np.abs(omega2))
    safe = np.where(rate > 0, rate, 1.0)
    out = []
    for t in times:
        if np.all(omega2 >= 0):
            cos_t, sin_t = np.cos(rate * t), np.sin(rate * t)
        else:
            cos_t = np.where(omega2 >= 0, np.cos(rate * t), np.cosh(rate * t))
            sin_t = np.where(omega2 >= 0, np.sin(rate * t), np.sinh(rate * t))
        p_hat = p_hat0 * cos_t + f_hat * np.where(rate > 0, sin_t / safe, t)
        out.append(np.real(np.fft.ifftn(p_hat)))
    return out


def sph_lattice_omega2(k, settings, scene):
    """omega^2(k) [1/s^2] of the SPH lattice's acoustic branch (methods/sph/theory/
    dispersion.py, the 2-D/3-D lattice relation) at wave vectors k (..., dim) [1/m] in the
    first Brillouin zone, for the case's kernel, h/s and formulation (raw: the full
    formulation's is negative near the zone's corners, where a resolved pulse carries
    nothing)."""
    s = float(settings["spacing"])
    form = "background-subtracted" if settings.get("background_pressure") else "full"
    return dispersion.omega_squared_nd(settings["kernel"], settings["h"] / s, k * s, scene.dim,
                                       form, scene.medium, spacing=s)[..., 0]


def continuum_omega2(k, c):
    return c ** 2 * np.sum(k * k, axis=-1)


def _lattice_state(scene, spacing):
    """Cell-centred periodic lattice PAD_FACTOR times the box: its axes and the initial
    (v0, p0) on it."""
    cells = [int(round(L / spacing)) for L in scene.length]
    axes, _ = _padded_nodes(scene.lower, spacing, cells, 0.5)
    shape = tuple(len(a) for a in axes)
    v, p = scene.initial.fields(_mesh(axes), scene)
    p = np.broadcast_to(np.asarray(p, float), (len(v),)).reshape(shape)
    return axes, np.asarray(v, float).reshape(shape + (scene.dim,)), p


def propagated_pressure(scene, spacing, omega2_of_k, times=None):
    """(axes, [p (shape) per time]) of the scene's initial state propagated with omega^2(k) on a
    cell-centred periodic lattice of the given spacing, PAD_FACTOR times the box."""
    axes, v0, p0 = _lattice_state(scene, spacing)
    k = _wave_vectors(p0.shape, spacing)
    times = scene.snapshots if times is None else times
    return axes, scalar_pressure(v0, p0, k, omega2_of_k(k), times, scene.medium.rho0,
                                 scene.medium.c)


def sph_field(scene, settings, omega2_of_k=None):
    """A Result of method 'sph' whose snapshots hold, on the run's undisplaced particle lattice
    (fluid and fixed rows), the pressure the SPH lattice relation (or omega2_of_k) predicts:
    sampled by the same Shepard interpolation as a run's snapshots (unit volumes:
    m = rho0 s^dim, rho = rho0)."""
    s = float(settings["spacing"])
    if omega2_of_k is None:
        def omega2_of_k(k):
            return sph_lattice_omega2(k, settings, scene)
    axes, fields = propagated_pressure(scene, s, omega2_of_k)
    x, kind = lattice(scene, dict(settings, disorder=0.0), treatment(scene, settings))
    idx = tuple(np.rint((x[:, a] - axes[a][0]) / s).astype(int) for a in range(scene.dim))
    rho0 = scene.medium.rho0
    extra = {"m": np.full(len(x), rho0 * s ** scene.dim), "rho": np.full(len(x), rho0),
             "kind": kind}
    snaps = [Snapshot(t, x, f[idx].copy(), np.zeros_like(x), dict(extra))
             for t, f in zip(scene.snapshots, fields)]
    return Result(method="sph", scene=scene.name, settings=dict(settings), snapshots=snaps)


def continuum_field(scene, spacing, margin=4):
    """A Result (grid-sampled, cubic) holding the continuum's omega = c |k| propagation on the
    cell-centred lattice of `spacing`, restricted to the box's cells plus `margin` each side:
    the exact free-space solution, for checking this machinery and the estimators."""
    c = scene.medium.c
    axes, fields = propagated_pressure(scene, spacing, lambda k: continuum_omega2(k, c))
    keep = [(a >= lo - margin * spacing) & (a <= hi + margin * spacing)
            for a, lo, hi in zip(axes, scene.lower, scene.upper)]
    x = _mesh([a[m] for a, m in zip(axes, keep)])
    snaps = [Snapshot(t, x, f[np.ix_(*keep)].ravel().copy(), np.zeros_like(x))
             for t, f in zip(scene.snapshots, fields)]
    return Result(method="continuum", scene=scene.name, settings={"spacing": spacing},
                  snapshots=snaps)
