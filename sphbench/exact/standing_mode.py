"""A standing mode (profile "standing_mode") in a box whose axes are rigid, or periodic where
the mode number along that axis is even: p = A prod_d cos(k_d xi_d) cos(omega t). Formulas:
docs/exact-solutions.md."""
from __future__ import annotations

import numpy as np

from .common import as_points, wave_speed


def mode_parameters(scene, c):
    """(A, k, omega) of the scene's mode: amplitude, wavenumbers k_d = n_d pi / L_d (dim,) and
    angular frequency omega = c |k|, at wave speed c [m/s] (already resolved)."""
    prm = scene.initial.params
    k = np.array([m * np.pi / length for m, length in zip(prm["mode"], scene.length)])
    return prm["amplitude"], k, c * float(np.sqrt(np.sum(k ** 2)))


def standing_mode_pressure(x, t, scene, c=None):
    """p = A prod_d cos(k_d (x_d - lower_d)) cos(omega t), k_d = n_d pi / L_d, omega = c |k|."""
    amp, k, omega = mode_parameters(scene, wave_speed(scene, c))
    xi = as_points(x, scene) - np.asarray(scene.lower)
    return amp * np.prod(np.cos(k * xi), axis=1) * np.cos(omega * t)


def standing_mode_velocity(x, t, scene, c=None):
    """v_d = A k_d / (rho0 omega) sin(k_d xi_d) prod_{e != d} cos(k_e xi_e) sin(omega t).

    From v_t = -grad p / rho0 with v = 0 at t = 0; zero for the uniform mode (omega = 0).
    """
    amp, k, omega = mode_parameters(scene, wave_speed(scene, c))
    xi = as_points(x, scene) - np.asarray(scene.lower)
    v = np.zeros(xi.shape)
    if omega == 0.0:
        return v
    cos = np.cos(k * xi)
    for d in range(xi.shape[1]):
        others = np.prod(np.delete(cos, d, axis=1), axis=1)
        v[:, d] = amp * k[d] / (scene.medium.rho0 * omega) * np.sin(k[d] * xi[:, d]) * others
    return v * np.sin(omega * t)


def standing_mode_pressure_history(point, times, scene, c=None):
    """Gauge pressure (T,) at one point over the times (T,)."""
    omega = mode_parameters(scene, wave_speed(scene, c))[2]
    return standing_mode_pressure(np.array([point]), 0.0, scene, c)[0] * np.cos(omega * times)


def standing_mode_energy(scene, c=None):
    """Acoustic energy of the closed box, constant in time: A^2 prod_d (L_d / (1 + [n_d > 0]))
    / (2 rho0 c^2)."""
    c = wave_speed(scene, c)
    prm = scene.initial.params
    vol = np.prod([L if m == 0 else 0.5 * L for m, L in zip(prm["mode"], scene.length)])
    return float(prm["amplitude"] ** 2 * vol / (2 * scene.medium.rho0 * c ** 2))
