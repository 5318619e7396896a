"""The piston's exact solution when the scene is declared nonlinear ([physics] nonlinear =
true): the Rankine-Hugoniot shock of a step into the gas (`piston_shock`) until the shock
reaches the far wall, or the simple wave of a sine piston (`simple_wave`) until its shock forms
or its front reaches the far wall. Outside those, `holds` says why there is none. Fields behind
the piston face (no gas there) are nan. docs/effects.md, piston-shock.md, simple-wave.md.
"""
from __future__ import annotations

import numpy as np

from . import simple_wave
from .common import as_points
from .piston import distance_from_piston, piston_setup
from .piston_shock import piston_shock, piston_shock_pressure


def holds(scene):
    """(solution, reason): solution "shock" or "simple_wave" when one holds over the whole
    run, else None and the reason (naming the key that rules it out)."""
    piston, length = piston_setup(scene)
    run = scene.t_end - piston.t_start
    if piston.history == "step":
        if not piston.v0 > 0:
            return None, (f"a withdrawing step (sources[0].v0 = {piston.v0:g}) makes a centred "
                          "rarefaction, which is not implemented")
        S = piston_shock(scene)[0]
        if S * run > length * (1 + 1e-12):
            return None, (f"the shock (S = {S:.6g} m/s) reaches the far wall at t = "
                          f"{piston.t_start + length / S:.6g} s, before time.end = "
                          f"{scene.t_end:g} s (no reflection modelled)")
        return "shock", ""
    sw = simple_wave.simple_wave(scene)
    t_s = sw.formation()[1]
    if run >= t_s:
        return None, (f"the simple wave holds until its shock forms at t = "
                      f"{piston.t_start + t_s:.6g} s, before time.end = {scene.t_end:g} s")
    if sw.c0 * run > length * (1 + 1e-12):
        return None, (f"the front reaches the far wall at t = "
                      f"{piston.t_start + length / sw.c0:.6g} s, before time.end = "
                      f"{scene.t_end:g} s (no reflection modelled)")
    return "simple_wave", ""


def pressure(scene, x, t, sw=None):
    """Gauge pressure (N,) at points x (N, dim) and time t (sw: the scene's SimpleWave, when
    already built)."""
    if sw is None and holds(scene)[0] == "shock":
        return piston_shock_pressure(x, t, scene)
    sw = sw or simple_wave.simple_wave(scene)
    return sw.gauge_pressure(sw.u_xi(sw.xi(as_points(x, scene)[:, 0]), t))


def velocity(scene, x, t):
    """Velocity (N, dim): along axis 0 only, positive along +x."""
    pts = as_points(x, scene)
    v = np.zeros(pts.shape)
    if holds(scene)[0] == "shock":
        piston, _ = piston_setup(scene)
        S, _, _, u2 = piston_shock(scene)
        tau = max(t - piston.t_start, 0.0)
        xi = distance_from_piston(pts[:, 0], scene, piston)
        u = np.where(xi < S * tau, u2, 0.0)
        v[:, 0] = piston.inward * np.where(xi < piston.v0 * tau, np.nan, u)
    else:
        v[:, 0] = simple_wave.velocity(pts, t, scene)
    return v


def pressure_history(scene, point, times):
    """Gauge pressure (T,) at one point over the times (T,)."""
    pt = np.asarray(point, dtype=float).reshape(1, -1)
    sw = None if holds(scene)[0] == "shock" else simple_wave.simple_wave(scene)
    return np.array([pressure(scene, pt, float(t), sw)[0] for t in np.asarray(times, float)])
