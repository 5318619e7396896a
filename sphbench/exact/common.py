"""Small helpers every exact solution uses: sample points as (N, dim), and the wave speed with
its optional override."""
from __future__ import annotations

import numpy as np


def as_points(x, scene):
    """Points as (N, dim); a 1-D scene also accepts plain coordinates (N,)."""
    x = np.asarray(x, dtype=float)
    if scene.dim == 1 and x.ndim <= 1:
        return x.reshape(-1, 1)
    return np.atleast_2d(x)


def wave_speed(scene, c):
    """The override c [m/s] if given, else the medium's sound speed."""
    return scene.medium.c if c is None else float(c)
