"""Von Neumann analysis of the FDTD scheme (`fdtd.py`): its amplification matrix per step and
per two-step cycle for a Fourier mode, and the numerical phase speed it gives.

A step with predictor direction o (1: forward differences, 0: backward; the direction
alternates, forward on even steps) maps a mode q e^{i k.x} to G_o q with
G_o = (I + (I - L_{1-o})(I - L_o)) / 2, L_o the symbol of the stage differences; the two-step
cycle G_0 G_1 is the scheme's period, and its acoustic eigenvalues e^{-i omega 2 dt} give the
numerical omega. Derivation and numbers: docs/fdtd.md, "Dispersion".
"""
from __future__ import annotations

import numpy as np

from .fdtd import CFL, DEFAULT_CFL_FRACTION


def _unit(direction, dim):
    n = np.asarray(direction, dtype=float).ravel()
    if n.shape != (dim,) or not np.linalg.norm(n) > 0:
        raise ValueError(f"direction {direction!r}: a nonzero vector of {dim} components")
    return n / np.linalg.norm(n)


def stage_symbol(theta, o):
    """Symbol of the stage difference src[i+o] - src[i+o-1] per axis at theta = k dx (..., dim):
    e^{i theta} - 1 (o = 1, forward) or 1 - e^{-i theta} (o = 0, backward)."""
    theta = np.asarray(theta, dtype=float)
    return np.exp(1j * theta) - 1.0 if o == 1 else 1.0 - np.exp(-1j * theta)


def step_matrix(theta, courant, o):
    """Amplification matrix (..., 1+dim, 1+dim) of one step for the scaled state
    (p / (rho0 c), v) at theta = k dx (..., dim), courant = c dt / dx (rho0 drops out)."""
    theta = np.asarray(theta, dtype=float)
    dim = theta.shape[-1]
    eye = np.eye(1 + dim)

    def stage(o_):
        d = courant * stage_symbol(theta, o_)
        L = np.zeros(theta.shape[:-1] + (1 + dim, 1 + dim), complex)
        L[..., 0, 1:] = d             # p row: lp (D v_x + D v_y + ...)
        L[..., 1:, 0] = d             # v_a rows: lv D_a p
        return L

    return 0.5 * (eye + (eye - stage(1 - o)) @ (eye - stage(o)))


def cycle_matrix(theta, courant):
    """Two steps from an even step: forward predictor, then backward (G_0 G_1)."""
    return step_matrix(theta, courant, 0) @ step_matrix(theta, courant, 1)


def acoustic_mode(theta, courant):
    """(lambda, e): the cycle eigenvalue of the wave travelling along +k (arg lambda < 0 for
    modes e^{i(k.x - omega t)}) and its eigenvector (scaled state, |e| = 1), for one theta
    (dim,). The acoustic pair are the eigenvectors with the largest pressure part."""
    lam, vec = np.linalg.eig(cycle_matrix(theta, courant))
    pair = np.argsort(-np.abs(vec[0]))[:2]
    pick = pair[np.argmin(np.angle(lam[pair]))]
    return lam[pick], vec[:, pick] / np.linalg.norm(vec[:, pick])


def phase_speed(k, direction, dx, dt, c):
    """Numerical phase speed [m/s] of the scheme for |k| = k [1/m] (array) along `direction`
    (dim components, dim = 1, 2, 3): |arg lambda| / (2 dt |k|), lambda the acoustic eigenvalue of
    the two-step cycle; c at k = 0. Valid while 2 omega dt < pi (below the stability limit)."""
    k = np.asarray(k, dtype=float)
    n = _unit(direction, len(np.atleast_1d(direction)))
    courant = c * dt / dx
    out = np.empty(k.shape)
    for idx, kk in np.ndenumerate(k):
        if kk == 0:                   # a consistent scheme: long waves travel at c
            out[idx] = c
            continue
        lam, _ = acoustic_mode(kk * dx * n, courant)
        out[idx] = -np.angle(lam) / (2.0 * dt * kk)
    return out if out.ndim else float(out)


def amplification_per_step(k, direction, dx, dt, c):
    """|lambda|^(1/2): the acoustic mode's amplitude factor per step (< 1: damped)."""
    k = np.asarray(k, dtype=float)
    n = _unit(direction, len(np.atleast_1d(direction)))
    out = np.empty(k.shape)
    for idx, kk in np.ndenumerate(k):
        out[idx] = np.sqrt(np.abs(acoustic_mode(kk * dx * n, c * dt / dx)[0]))
    return out if out.ndim else float(out)


def default_dt(dim, dx, c):
    """The solver's default step: DEFAULT_CFL_FRACTION of the stability limit."""
    return DEFAULT_CFL_FRACTION * CFL[dim] * dx / c
