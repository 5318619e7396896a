"""A plane travelling wave of a periodic box (profile "travelling_wave"), linear acoustics:

    p' = A sin(k.xi - omega t),  v = p' / (rho0 c) k / |k|,  rho' = p' / c^2,
    xi = x - lower,  k_d = 2 pi m_d / L_d,  omega = c |k|.

Formulas and checks: docs/exact-solutions.md."""
from __future__ import annotations

import numpy as np

from ..scene import travelling_wave_vector
from .common import as_points, wave_speed


def wave_parameters(scene, c=None):
    """(A, k (dim,) [1/m], omega [1/s]) at wave speed c (default the medium's)."""
    k = travelling_wave_vector(scene)
    return (scene.initial.params["amplitude"], k,
            wave_speed(scene, c) * float(np.linalg.norm(k)))


def wavelength(scene):
    """2 pi / |k| [m]."""
    return 2.0 * np.pi / float(np.linalg.norm(travelling_wave_vector(scene)))


def period(scene, c=None):
    """2 pi / omega [s]: the time the wave takes to travel one wavelength."""
    return 2.0 * np.pi / wave_parameters(scene, c)[2]


def phase(scene, x, t, c=None):
    """k.(x - lower) - omega t at points x (N, dim) and time(s) t (broadcast)."""
    _, k, omega = wave_parameters(scene, c)
    xi = as_points(x, scene) - np.asarray(scene.lower)
    return xi @ k - omega * np.asarray(t, dtype=float)


def travelling_wave_pressure(x, t, scene, c=None):
    """p' = A sin(k.xi - omega t) (N,)."""
    return scene.initial.params["amplitude"] * np.sin(phase(scene, x, t, c))


def travelling_wave_velocity(x, t, scene, c=None):
    """v = p' / (rho0 c) k / |k| (N, dim): the momentum equation rho0 v_t = -grad p'."""
    _, k, omega = wave_parameters(scene, c)
    c = wave_speed(scene, c)
    p = travelling_wave_pressure(x, t, scene, c)
    return (p / (scene.medium.rho0 * c))[:, None] * (k / np.linalg.norm(k))[None, :]


def travelling_wave_density(x, t, scene, c=None):
    """rho' = p' / c^2 (N,): the linearised equation of state."""
    return travelling_wave_pressure(x, t, scene, c) / wave_speed(scene, c) ** 2


def travelling_wave_pressure_history(point, times, scene, c=None):
    """Gauge pressure (T,) at one point over the times (T,)."""
    amp = scene.initial.params["amplitude"]
    pt = np.asarray(point, dtype=float).reshape(1, scene.dim)
    _, k, omega = wave_parameters(scene, c)
    return amp * np.sin(float(((pt - np.asarray(scene.lower)) @ k)[0])
                        - omega * np.asarray(times, dtype=float))


def travelling_wave_energy(scene, c=None):
    """Acoustic energy of the box, constant in time: potential and kinetic halves equal,
    2 x A^2 / 2 / (2 rho0 c^2) prod_d L_d = A^2 V / (2 rho0 c^2)."""
    c = wave_speed(scene, c)
    amp = scene.initial.params["amplitude"]
    return float(amp ** 2 * np.prod(scene.length) / (2 * scene.medium.rho0 * c ** 2))
