"""Smoothing kernels W(r, h) = sigma_d / h^d * f(r / h), with numba scalar forms and numpy forms.

Kernel ids (compile-time constants in the compiled pair sums):
  0 cubic_spline   (Monaghan 1992; support 2h)
  1 wendland_c2    (Wendland 1995; support 2h; the 1-D C2 function differs from 2-D/3-D)
  2 quintic_spline (Morris 1996; support 3h)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

KERNELS = {"cubic_spline": 0, "wendland_c2": 1, "quintic_spline": 2}
SUPPORT = {"cubic_spline": 2.0, "wendland_c2": 2.0, "quintic_spline": 3.0}

# sigma_d such that the d-dimensional integral of sigma_d f(|x|) is 1 (h = 1).
_SIGMA = {
    "cubic_spline": (2.0 / 3.0, 10.0 / (7.0 * math.pi), 1.0 / math.pi),
    "wendland_c2": (5.0 / 8.0, 7.0 / (4.0 * math.pi), 21.0 / (16.0 * math.pi)),
    "quintic_spline": (1.0 / 120.0, 7.0 / (478.0 * math.pi), 1.0 / (120.0 * math.pi)),
}


def kernel_id(name):
    return KERNELS[name]


def sigma(name, dim):
    return _SIGMA[name][dim - 1]


def support(name):
    return SUPPORT[name]


@dataclass(frozen=True)
class Smoothing:
    """The smoothing of one run, made once and handed around as one value: smoothing length
    h [m], support kappa (W vanishes beyond kappa h), normalisation sigma_d and kernel id."""
    h: float
    kappa: float
    sigma: float
    kid: int

    @classmethod
    def of(cls, name, dim, h):
        return cls(float(h), support(name), sigma(name, dim), kernel_id(name))

    @property
    def radius(self):
        """The support radius kappa h [m]."""
        return self.kappa * self.h


# ---------------------------------------------------------------- numba scalar forms
@nb.njit(cache=True, inline="always")
def cubic_f(q):
    if q < 1.0:
        return 1.0 - 1.5 * q * q + 0.75 * q * q * q
    if q < 2.0:
        t = 2.0 - q
        return 0.25 * t * t * t
    return 0.0


@nb.njit(cache=True, inline="always")
def cubic_df(q):
    if q < 1.0:
        return -3.0 * q + 2.25 * q * q
    if q < 2.0:
        t = 2.0 - q
        return -0.75 * t * t
    return 0.0


@nb.njit(cache=True, inline="always")
def wendland_f(q, dim):
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    if dim == 1:
        return t * t * t * (1.5 * q + 1.0)
    return t * t * t * t * (2.0 * q + 1.0)


@nb.njit(cache=True, inline="always")
def wendland_df(q, dim):
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    if dim == 1:
        return -3.0 * q * t * t
    return -5.0 * q * t * t * t


@nb.njit(cache=True, inline="always")
def quintic_f(q):
    if q >= 3.0:
        return 0.0
    t3 = 3.0 - q
    out = t3 ** 5
    if q < 2.0:
        t2 = 2.0 - q
        out -= 6.0 * t2 ** 5
        if q < 1.0:
            t1 = 1.0 - q
            out += 15.0 * t1 ** 5
    return out


@nb.njit(cache=True, inline="always")
def quintic_df(q):
    if q >= 3.0:
        return 0.0
    t3 = 3.0 - q
    out = -5.0 * t3 ** 4
    if q < 2.0:
        t2 = 2.0 - q
        out += 30.0 * t2 ** 4
        if q < 1.0:
            t1 = 1.0 - q
            out -= 75.0 * t1 ** 4
    return out


@nb.njit(cache=True, inline="always")
def shape_f(kid, q, dim):
    if kid == 0:
        return cubic_f(q)
    if kid == 1:
        return wendland_f(q, dim)
    return quintic_f(q)


@nb.njit(cache=True, inline="always")
def shape_df(kid, q, dim):
    if kid == 0:
        return cubic_df(q)
    if kid == 1:
        return wendland_df(q, dim)
    return quintic_df(q)


# ---------------------------------------------------------------- numpy reference forms
def f_numpy(name, q, dim):
    q = np.asarray(q, dtype=float)
    if name == "cubic_spline":
        return np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3,
                        np.where(q < 2, 0.25 * np.clip(2 - q, 0, None) ** 3, 0.0))
    if name == "wendland_c2":
        t = np.clip(1 - 0.5 * q, 0, None)
        return t**3 * (1.5 * q + 1) if dim == 1 else t**4 * (2 * q + 1)
    if name == "quintic_spline":
        return (np.clip(3 - q, 0, None) ** 5 - 6 * np.clip(2 - q, 0, None) ** 5
                + 15 * np.clip(1 - q, 0, None) ** 5)
    raise KeyError(name)


def df_numpy(name, q, dim):
    q = np.asarray(q, dtype=float)
    if name == "cubic_spline":
        return np.where(q < 1, -3 * q + 2.25 * q**2,
                        np.where(q < 2, -0.75 * np.clip(2 - q, 0, None) ** 2, 0.0))
    if name == "wendland_c2":
        t = np.clip(1 - 0.5 * q, 0, None)
        return -3 * q * t**2 if dim == 1 else -5 * q * t**3
    if name == "quintic_spline":
        return (-5 * np.clip(3 - q, 0, None) ** 4 + 30 * np.clip(2 - q, 0, None) ** 4
                - 75 * np.clip(1 - q, 0, None) ** 4)
    raise KeyError(name)


def W(name, r, h, dim):
    """Kernel value at distance r [m] for smoothing length h [m] in dim dimensions."""
    return sigma(name, dim) / h**dim * f_numpy(name, np.asarray(r) / h, dim)


def dWdr(name, r, h, dim):
    """Radial derivative dW/dr."""
    return sigma(name, dim) / h ** (dim + 1) * df_numpy(name, np.asarray(r) / h, dim)
