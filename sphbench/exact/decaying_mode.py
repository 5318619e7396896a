"""A standing mode of a rigid / periodic box in a thermoviscous gas: the decaying mode.

The linearised Navier-Stokes-Fourier equations of an ideal gas (p = (gamma - 1) rho u,
u = c_v T, c_v = c_p / gamma), for the irrotational velocity of a standing mode,

    p_t       = -rho0 c^2 div v + (gamma - 1) kappa lap T,
    rho0 v_t  = -grad p + (4/3 mu + mu_B) grad div v,
    rho0 u_t  = -p0 div v + kappa lap T,

keep the mode's shape: p = P(t) Phi, u - u0 = U(t) Phi, v_d = V(t) (k_d / |k|) sin(k_d xi_d)
prod_{e != d} cos(k_e xi_e), Phi = prod_d cos(k_d xi_d), and (P, V, U) obey a 3 x 3 linear
system, solved here exactly (eigen-decomposition). From the isentropic start of the lossless
mode (P = A, V = 0, U = p0 A / (rho0^2 c^2)) it is the damped acoustic oscillation plus a
non-propagating entropy (thermal) part where kappa > 0. Without conduction P obeys the damped
oscillator P'' + k^2 delta P' + omega^2 P = 0 exactly (closed form: `damped_oscillator`); to
first order in omega delta / c^2 the acoustic part decays at alpha_t = k^2 delta / 2 with
delta = `Absorption.diffusivity`, viscous and thermal alike. Derivation: docs/exact-solutions.md.
"""
from __future__ import annotations

import numpy as np

from .common import as_points, wave_speed
from .standing_mode import mode_parameters


def _coefficients(scene, c):
    """(rho0, p0, gamma, nu = (4/3 mu + mu_B), chi = kappa / c_v, c) of the scene."""
    ab, med = scene.physics.absorption, scene.medium
    nu = 4.0 / 3.0 * ab.shear_viscosity + ab.bulk_viscosity
    chi = (ab.thermal_conductivity * med.gamma / ab.heat_capacity_cp
           if ab.thermal_conductivity > 0 else 0.0)
    return med.rho0, med.p0, med.gamma, nu, chi, wave_speed(scene, c)


def mode_matrix(scene, c=None):
    """M with d(P, V, U)/dt = M (P, V, U) for the scene's mode, and the initial (P, V, U)."""
    rho0, p0, gamma, nu, chi, c = _coefficients(scene, c)
    amp, k, _ = mode_parameters(scene, c)
    kk = float(np.sqrt(np.sum(k ** 2)))
    m = np.array([
        [0.0, -rho0 * c ** 2 * kk, -(gamma - 1.0) * chi * kk ** 2],
        [kk / rho0, -nu * kk ** 2 / rho0, 0.0],
        [0.0, -p0 * kk / rho0, -chi * kk ** 2 / rho0]])
    return m, np.array([amp, 0.0, p0 * amp / (rho0 ** 2 * c ** 2)])


def amplitudes(scene, times, c=None):
    """(P, V, U) at the times: (T, 3), exact for the linear system (`mode_matrix`)."""
    m, y0 = mode_matrix(scene, c)
    lam, vec = np.linalg.eig(m)
    coef = np.linalg.solve(vec, y0.astype(complex))
    t = np.atleast_1d(np.asarray(times, dtype=float))
    y = (np.exp(np.outer(t, lam)) * coef[None, :]) @ vec.T
    return y.real


def decay_rate(scene, c=None):
    """(alpha_t, omega_d): decay rate [1/s] and angular frequency of the acoustic pair of
    eigenvalues, exact for the linear system."""
    lam = np.linalg.eigvals(mode_matrix(scene, c)[0])
    acoustic = lam[np.argmax(np.abs(lam.imag))]
    return float(-acoustic.real), float(abs(acoustic.imag))


def first_order_rate(scene, c=None):
    """alpha_t = k^2 delta / 2 (= c alpha(omega)), first order in omega delta / c^2."""
    _, k, _ = mode_parameters(scene, wave_speed(scene, c))
    return float(np.sum(k ** 2)) * scene.physics.absorption.diffusivity(scene.medium) / 2.0


def damped_oscillator(scene, times, c=None):
    """P(t) / A without heat conduction, closed form: exp(-b t) (cos w t + b / w sin w t),
    b = k^2 delta / 2, w = sqrt(omega^2 - b^2) (underdamped modes)."""
    _, k, omega = mode_parameters(scene, wave_speed(scene, c))
    b = first_order_rate(scene, c)
    w = np.sqrt(omega ** 2 - b ** 2)
    t = np.asarray(times, dtype=float)
    return np.exp(-b * t) * (np.cos(w * t) + b / w * np.sin(w * t))


def _shapes(x, scene, k):
    xi = as_points(x, scene) - np.asarray(scene.lower)
    cos = np.cos(k * xi)
    phi = np.prod(cos, axis=1)
    kk = float(np.sqrt(np.sum(k ** 2)))
    psi = np.zeros(xi.shape)
    if kk > 0:
        for d in range(xi.shape[1]):
            psi[:, d] = k[d] / kk * np.sin(k[d] * xi[:, d]) * np.prod(np.delete(cos, d, axis=1),
                                                                       axis=1)
    return phi, psi


def decaying_mode_pressure(x, t, scene, c=None):
    """Gauge pressure P(t) Phi(x) at points x and one time t."""
    _, k, _ = mode_parameters(scene, wave_speed(scene, c))
    return amplitudes(scene, t, c)[0, 0] * _shapes(x, scene, k)[0]


def decaying_mode_velocity(x, t, scene, c=None):
    """Velocity V(t) Psi(x) (N, dim) at points x and one time t."""
    _, k, _ = mode_parameters(scene, wave_speed(scene, c))
    return amplitudes(scene, t, c)[0, 1] * _shapes(x, scene, k)[1]


def decaying_mode_pressure_history(point, times, scene, c=None):
    """Gauge pressure (T,) at one point over the times (T,)."""
    _, k, _ = mode_parameters(scene, wave_speed(scene, c))
    phi = _shapes(np.array([point], dtype=float), scene, k)[0][0]
    return amplitudes(scene, times, c)[:, 0] * phi


def decaying_mode_energy(scene, t, c=None):
    """Acoustic energy int p^2 / (2 rho0 c^2) + rho0 |v|^2 / 2 dV at time t: (P^2 / (2 rho0
    c^2) + rho0 V^2 / 2) times prod_d L_d / (1 + [n_d > 0]) (Phi and Psi have the same mean
    square)."""
    c = wave_speed(scene, c)
    p, v, _ = amplitudes(scene, t, c)[0]
    vol = np.prod([L if m == 0 else 0.5 * L for m, L in zip(scene.initial.params["mode"],
                                                           scene.length)])
    return float(vol * (p ** 2 / (2 * scene.medium.rho0 * c ** 2) + 0.5 * scene.medium.rho0
                        * v ** 2))
