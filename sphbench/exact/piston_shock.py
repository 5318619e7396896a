"""Exact piston-driven shock in an ideal gas (Rankine-Hugoniot), the large-amplitude limit of
the piston scenes, and a run's errors against it. Derivation and validity:
docs/piston-shock.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .common import as_points
from .piston import distance_from_piston, piston_setup


@dataclass(frozen=True)
class ShockState:
    S: float        # shock speed [m/s]
    p2: float       # absolute pressure behind the shock [Pa]
    rho2: float     # density behind the shock [kg/m^3]
    u2: float       # gas speed behind the shock, = u_p [m/s] (into the domain)
    p0: float       # pressure ahead [Pa]
    rho0: float     # density ahead [kg/m^3]

    @property
    def dp(self):
        """Gauge jump p2 - p0 [Pa]."""
        return self.p2 - self.p0


def shock_state(gamma, rho0, p0, u_p):
    """Post-shock state for a piston at speed u_p > 0 into gas (gamma, rho0, p0) at rest."""
    if not u_p > 0:
        raise ValueError(f"a piston drives a shock only moving into the gas (u_p > 0), got {u_p}")
    c0 = math.sqrt(gamma * p0 / rho0)
    a = 0.25 * (gamma + 1.0) * u_p / c0
    S = c0 * (a + math.sqrt(1.0 + a * a))
    return ShockState(S=S, p2=p0 + rho0 * S * u_p, rho2=rho0 * S / (S - u_p), u2=u_p,
                      p0=p0, rho0=rho0)


def _setup(scene):
    piston, length = piston_setup(scene)
    if piston.history != "step":
        raise ConfigError(scene.source, "sources[0].history", piston.history,
                          "the exact shock needs a piston with history = 'step'")
    if not piston.v0 > 0:
        raise ConfigError(scene.source, "sources[0].v0", piston.v0,
                          "the exact shock needs a piston moving into the gas (v0 > 0)")
    med = scene.medium
    return piston, length, shock_state(med.gamma, med.rho0, med.p0, piston.v0)


def piston_shock(scene):
    """(S, p2, rho2, u2) of the scene's piston: shock speed, absolute pressure, density and gas
    speed (into the domain) behind the shock."""
    _, _, st = _setup(scene)
    return st.S, st.p2, st.rho2, st.u2


def shock_position(scene, t):
    """Distance of the shock from the piston's start position at time t."""
    piston, _, st = _setup(scene)
    return st.S * max(t - piston.t_start, 0.0)


def piston_shock_pressure(x, t, scene):
    """Exact gauge pressure (N,) at points x (N, dim) or (N,) in 1-D, time t: p2 - p0 between the
    piston face and the shock, 0 ahead of it, nan behind the piston face (no gas there).
    ValueError once the shock has reached the far wall (reflections are not modelled)."""
    piston, length, st = _setup(scene)
    tau = max(t - piston.t_start, 0.0)
    if st.S * tau > length * (1 + 1e-12):
        raise ValueError(f"t = {t} s: the shock (S = {st.S:.6g} m/s) reached the far wall at "
                         f"t = {piston.t_start + length / st.S:.6g} s; no reflection modelled")
    xi = distance_from_piston(as_points(x, scene)[:, 0], scene, piston)
    out = np.where(xi < st.S * tau, st.dp, 0.0)
    return np.where(xi < piston.v0 * tau, np.nan, out)


def shock_errors(scene, h, result, t_mid=None):
    """Relative errors of a run against the exact shock: front position at the end, front speed
    between t_mid (default: the snapshot nearest half the run) and the end, plateau pressure
    (from 3 h ahead of the piston face to 10 h behind the front), and the energy gained against
    the piston's work p2 u_p t A (A the piston's area, 1 in 1-D). Fronts are where p - p0
    crosses half the exact jump. Positions are lab x: the piston on x_lower at x = 0, started
    at t = 0, as in the shock scenes."""
    from .. import metrics
    S, p2, _, _ = piston_shock(scene)
    dp, v0 = p2 - scene.medium.p0, scene.pistons[0].v0
    t_end = scene.t_end
    if t_mid is None:      # the recorded time nearest the middle of the run
        earlier = [t for t in scene.snapshots if 0 < t < t_end]
        if not earlier:
            raise ValueError(f"{scene.source}: the shock speed needs a snapshot before "
                             f"time.end = {t_end}")
        t_mid = min(earlier, key=lambda t: abs(t - 0.5 * t_end))
    xs = {}
    for t in (t_mid, t_end):
        snap = result.snapshot_at(t)
        xs[t] = metrics.front_position(snap.x, snap.p, level=0.5 * dp)
    snap = result.snapshot_at(t_end)
    x = snap.x[:, 0]
    plateau = (x > v0 * t_end + 3 * h) & (x < xs[t_end] - 10 * h)
    diag = result.diagnostics
    work = p2 * v0 * t_end * float(np.prod(scene.length[1:]))   # times the piston's area
    return {"position": xs[t_end] / t_end / S - 1,
            "speed": (xs[t_end] - xs[t_mid]) / (t_end - t_mid) / S - 1,
            "plateau": float(snap.p[plateau].mean() / dp - 1) if plateau.any() else math.nan,
            "work": (diag.total_energy.iloc[-1] - diag.total_energy.iloc[0]) / work - 1,
            "plateau_particles": int(plateau.sum())}
