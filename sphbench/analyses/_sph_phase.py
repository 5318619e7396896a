"""The phase and amplitude error of an SPH travelling wave predicted by the lattice dispersion
relation (`methods.sph.theory.dispersion`) and the integrator's step map, for the ppw study.

Semi-discrete: the acoustic branch omega_h(k) of the regular lattice along the wave vector
(full or background-subtracted momentum equation); the kernel-gradient correction of a regular
lattice is the scalar 1 / a1 on every gradient (its moment matrix is a1 I), so with
background subtraction omega_h -> omega_h / a1. Fully discrete, per step of dt: verlet (and
the leapfrog with the full pressure, whose x-v pair both integrate like a mechanical
oscillator) cos(Omega dt) = 1 - (omega_h dt)^2 / 2, |g| = 1; the leapfrog with background
subtraction the larger root g of g^2 - (1 + 3 z / 2) g + z / 2 = 0, z = i omega_h dt (the 2 x 2
map of docs/sph-integrators.md), Omega = arg(g) / dt. Derivation: docs/exact-solutions.md,
"Points per wavelength".
"""
from __future__ import annotations

import math

import numpy as np

from ..exact.travelling_wave import wave_parameters
from ..methods.sph import solver
from ..methods.sph.theory import dispersion


def formulation(settings):
    return "background-subtracted" if settings.get("background_pressure") else "full"


def gradient_moment(kernel, h_over_s, dim, direction):
    """a1 along n: -sum_r (n.r)(n.grad W(r)) on the unit lattice (1 in the continuum)."""
    n = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    r, dist, w1, _ = dispersion.lattice_offsets(kernel, h_over_s, dim)
    return float(-np.sum((r @ n) ** 2 * w1 / dist))


def semi_discrete_omega(scene, settings):
    """omega_h [1/s] of the lattice's acoustic branch at the scene's wave vector; nan where the
    theory does not cover the settings (gradient correction with the full pressure)."""
    k = wave_parameters(scene)[1]
    s, h, kern = settings["spacing"], settings["h"], settings["kernel"]
    form = formulation(settings)
    if settings.get("gradient_correction") and form == "full":
        return math.nan
    knorm = float(np.linalg.norm(k))
    w2 = dispersion.omega_squared_nd(kern, h / s, k * s, scene.dim, form, scene.medium)[0] / s**2
    omega = math.sqrt(max(w2, 0.0))
    if settings.get("gradient_correction"):
        omega /= gradient_moment(kern, h / s, scene.dim, k / knorm)
    return omega


def step_factor(omega_h, dt, settings):
    """Complex amplification g of one step on the mode exp(-i omega t): (Omega dt, |g|)."""
    y = omega_h * dt
    if settings["integrator"] == "leapfrog" and formulation(settings) != "full":
        z = 1j * y
        roots = np.roots([1.0, -(1.0 + 1.5 * z), 0.5 * z])
        g = roots[np.argmax(np.abs(roots))]
        return abs(float(np.angle(g))), float(abs(g))
    return float(np.arccos(1.0 - 0.5 * y * y)), 1.0


def predicted_errors(scene, settings, t):
    """(phase error [rad], amplitude ratio A'/A) at the recorded time t, over the run's own
    step plan (`solver.step_plan`: equal steps inside each interval between recorded times):
    phi = omega t - sum_i k_i Omega(dt_i) dt_i (> 0: lagging, as `metrics.fit_sine_phase`),
    A'/A = prod_i |g(dt_i)|^k_i."""
    omega = wave_parameters(scene)[2]
    omega_h = semi_discrete_omega(scene, settings)
    if not math.isfinite(omega_h):
        return math.nan, math.nan
    turned, log_growth = 0.0, 0.0
    for stop in solver.step_plan(scene, solver.time_step(scene, settings)):
        if stop.t > t * (1 + 1e-12):
            break
        angle, radius = step_factor(omega_h, stop.dt, settings)
        turned += stop.steps * angle
        log_growth += stop.steps * math.log(radius)
    return omega * t - turned, math.exp(log_growth)
