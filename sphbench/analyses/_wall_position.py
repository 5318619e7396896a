"""Where a method's rigid walls reflect: the wall offset delta (every wall moved outward by
delta) fitted together with the wave speed c' on snapshots after the reflection, against the
exact mode series in the widened box, with a free amplitude per snapshot, and the conditioning
of that fit. Derivation and what the numbers mean: docs/wave-speed.md ("Where the walls
reflect").
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

DELTA_BOUNDS = (-2.0, 4.0)    # spacings: the offsets searched; a fit on an edge is nan
SPEED_SPAN = 0.15             # c' searched in (1 -+ SPEED_SPAN) c
STEP_SPEED = 1e-4             # central-difference steps of the Jacobian: relative speed ...
STEP_DELTA = 1e-3             # ... and spacings (the residual is smooth on both scales)


def widened(scene, delta):
    """The scene with every wall moved outward by delta [m] (negative: inward); the pulse, its
    centre and the medium unchanged."""
    return dataclasses.replace(scene, lower=tuple(x - delta for x in scene.lower),
                               upper=tuple(x + delta for x in scene.upper))


def projected(p, q):
    """(residual vector p - a q, a) for the best amplitude a = <p, q> / <q, q>."""
    qq = float(q @ q)
    a = float(p @ q) / qq if qq > 0 else 0.0
    return p - a * q, a


@dataclasses.dataclass
class WallFit:
    """One fit: c' [m/s], delta [m] and the spacing s [m] it is counted in, the amplitudes,
    ||r|| / ||p||, and (2-parameter fit only) the conditioning of the Gauss-Newton normal
    matrix H = J^T J of the two parameters: the condition number of H scaled to a unit
    diagonal (unit-free; (1 + |rho|) / (1 - |rho|)), the correlation coefficient rho of the
    two estimates (from H^-1), and the trade-off -H_12 / H_11: by how much of c the best c'
    moves when the wall is moved by one spacing."""
    speed: float
    delta: float
    spacing: float
    amplitudes: list
    rel_residual: float
    condition: float = math.nan
    correlation: float = math.nan
    trade_off: float = math.nan

    @property
    def delta_spacings(self):
        return self.delta / self.spacing


def _residuals(fields, model, cp, delta):
    """Stacked projected residuals over the snapshots and the amplitudes."""
    parts, amps = [], []
    for k, p in enumerate(fields):
        r, a = projected(p, model(k, cp, delta))
        parts.append(r)
        amps.append(a)
    return np.concatenate(parts), amps


def conditioning(fields, model, c, spacing, cp, delta):
    """(condition number, correlation, trade-off) of H = J^T J at (cp, delta), J the
    Jacobian of the projected residual in (c'/c, delta/s), by central differences."""
    def r(x, y):
        return _residuals(fields, model, c * x, spacing * y)[0]
    x0, y0 = cp / c, delta / spacing
    jx = (r(x0 + STEP_SPEED, y0) - r(x0 - STEP_SPEED, y0)) / (2 * STEP_SPEED)
    jy = (r(x0, y0 + STEP_DELTA) - r(x0, y0 - STEP_DELTA)) / (2 * STEP_DELTA)
    H = np.array([[jx @ jx, jx @ jy], [jx @ jy, jy @ jy]])
    d = np.sqrt(np.diag(H))
    w = np.linalg.eigvalsh(H / np.outer(d, d))
    cond = float(w[-1] / w[0]) if w[0] > 0 else math.inf
    corr = float(-H[0, 1] / (d[0] * d[1]))
    return cond, corr, float(-H[0, 1] / H[0, 0])


def _on_edge(value, lo, hi, tol):
    return min(value - lo, hi - value) < tol


def fit_offset(fields, model, c, spacing, speed):
    """The 1-parameter fit: delta minimising sum_k min_a_k ||p_k - a_k q_k(speed, delta)||^2
    with the speed held; model(k, c', delta) returns q_k on the points of fields[k]."""
    lo, hi = DELTA_BOUNDS

    def cost(y):
        r, _ = _residuals(fields, model, speed, y * spacing)
        return float(r @ r)
    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-5})
    y = float(res.x)
    r, amps = _residuals(fields, model, speed, y * spacing)
    rel = float(np.linalg.norm(r) / np.linalg.norm(np.concatenate(fields)))
    delta = math.nan if _on_edge(y, lo, hi, 1e-3) else y * spacing
    return WallFit(speed, delta, spacing, amps, rel)


def fit_offset_and_speed(fields, model, c, spacing, start):
    """The 2-parameter fit of (c', delta) from start = (c', delta) [m/s, m], with its
    conditioning; nan where the best fit lies on an edge of the searched ranges."""
    lo = [1.0 - SPEED_SPAN, DELTA_BOUNDS[0]]
    hi = [1.0 + SPEED_SPAN, DELTA_BOUNDS[1]]
    x0 = np.clip([start[0] / c, start[1] / spacing], np.add(lo, 1e-6), np.subtract(hi, 1e-6))

    def fun(x):
        return _residuals(fields, model, c * x[0], spacing * x[1])[0]
    res = least_squares(fun, x0, bounds=(lo, hi), x_scale=[0.01, 1.0], xtol=1e-10,
                        ftol=1e-12, gtol=1e-12, diff_step=[1e-6, 1e-5])
    x, y = (float(v) for v in res.x)
    r, amps = _residuals(fields, model, c * x, spacing * y)
    rel = float(np.linalg.norm(r) / np.linalg.norm(np.concatenate(fields)))
    cond, corr, slope = conditioning(fields, model, c, spacing, c * x, spacing * y)
    edge = (_on_edge(x, lo[0], hi[0], 1e-3 * SPEED_SPAN) or _on_edge(y, lo[1], hi[1], 1e-3))
    return WallFit(math.nan if edge else c * x, math.nan if edge else y * spacing, spacing,
                   amps, rel, cond, corr, slope)
