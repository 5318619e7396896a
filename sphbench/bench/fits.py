"""Numbers of the scaling study: exponent of time against size, memory per particle."""
from __future__ import annotations

import math

import numpy as np


def bytes_per_particle(base_bytes, peak_bytes, n):
    """Memory the particles added, per particle: (peak - base) / N."""
    return (peak_bytes - base_bytes) / n


def fit_exponent(n, t, n_min=0):
    """Least-squares slope of log t against log n over n >= n_min (NaN with < 2 points)."""
    n, t = np.asarray(n, float), np.asarray(t, float)
    keep = (n >= n_min) & (t > 0)
    if keep.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(n[keep]), np.log(t[keep]), 1)[0])


def fit_memory(n, peak_bytes, n_min=0):
    """(slope [bytes / particle], intercept [bytes]) of peak memory against n over n >= n_min."""
    n, m = np.asarray(n, float), np.asarray(peak_bytes, float)
    keep = n >= n_min
    if keep.sum() < 2:
        return math.nan, math.nan
    slope, icpt = np.polyfit(n[keep], m[keep], 1)
    return float(slope), float(icpt)
