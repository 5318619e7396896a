"""The core columns every method writes to diagnostics.csv, so runs of different methods can be
plotted and compared by the same names; each method adds its own columns after these.

  t                time [s]
  step             time steps taken (0 for exact)
  acoustic_energy  sum over the method's points of V (p^2 / (2 K) + rho0 |v|^2 / 2) [J m^(dim-3)],
                   K = rho0 c^2 of the medium there; grid methods use their own quadrature
  max_abs_p        largest |p - p0| [Pa]
  max_speed        largest |v| [m/s]

py-pde carries no velocity between outputs (it reconstructs one per snapshot): its rows between
outputs hold NaN in acoustic_energy and max_speed.
"""
from __future__ import annotations

import numpy as np

CORE = ("t", "step", "acoustic_energy", "max_abs_p", "max_speed")


def acoustic_energy(p, v, volume, rho0, K):
    """sum volume (p^2 / (2 K) + rho0 |v|^2 / 2); volume, rho0, K scalars or per point."""
    v = np.asarray(v).reshape(len(p), -1)
    return float(np.sum(volume * (p ** 2 / (2.0 * K) + 0.5 * rho0 * np.sum(v * v, axis=1))))


def extremes(p, v):
    """(max |p|, max |v|) of fields p (N,), v (N, dim); 0 for no points."""
    if len(p) == 0:
        return 0.0, 0.0
    v = np.asarray(v).reshape(len(p), -1)
    return float(np.max(np.abs(p))), float(np.sqrt(np.max(np.sum(v * v, axis=1))))


def core_row(t, step, p, v, volume, rho0, K):
    """The core columns as a dict, from the fields at one time."""
    max_p, max_v = extremes(p, v)
    return {"t": float(t), "step": int(step), "acoustic_energy": acoustic_energy(p, v, volume, rho0, K),
            "max_abs_p": max_p, "max_speed": max_v}
