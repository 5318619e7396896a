"""Linear acoustics of a piston on x_lower or x_upper of a tube with a rigid far end:
d'Alembert's solution with the far end and the piston face as mirrors (the paper's Eq. 17).
Derivation and validity: docs/exact-solutions.md."""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .common import as_points, wave_speed
from .kinds import kind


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


def piston_setup(scene):
    """(piston, tube length along x) of a scene whose exact kind is 'piston'; ConfigError
    otherwise (the reason `kind` gives, or "the scene has no piston")."""
    if kind(scene) != "piston":
        raise ConfigError(scene.source, "sources", [], "the scene has no piston")
    piston = scene.pistons[0]
    return piston, scene.length[0]


def distance_from_piston(x0, scene, piston):
    """Distance along x from the piston's rest position (its wall) into the gas."""
    return x0 - scene.lower[0] if piston.inward > 0 else scene.upper[0] - x0


def piston_pressure(x, t, scene, c=None):
    """Gauge pressure (N,) at points x (N, dim) and time t for the scene's piston."""
    c = wave_speed(scene, c)
    piston, length = piston_setup(scene)
    xi = distance_from_piston(as_points(x, scene)[:, 0], scene, piston)
    plus, _ = _images(xi, t, length, c, piston)
    return scene.medium.rho0 * c * plus


def piston_velocity(x, t, scene, c=None):
    """Velocity (N, dim): along axis 0 only, positive along +x."""
    c = wave_speed(scene, c)
    piston, length = piston_setup(scene)
    pts = as_points(x, scene)
    _, minus = _images(distance_from_piston(pts[:, 0], scene, piston), t, length, c, piston)
    v = np.zeros(pts.shape)
    v[:, 0] = piston.inward * minus
    return v


def piston_pressure_history(point, times, scene, c=None):
    """Gauge pressure (T,) at one point over the times (T,)."""
    times = np.asarray(times, dtype=float)
    c = wave_speed(scene, c)
    piston, length = piston_setup(scene)
    xi = distance_from_piston(float(point[0]), scene, piston)
    plus, _ = _images(np.full(times.shape, xi), times, length, c, piston)
    return scene.medium.rho0 * c * plus
