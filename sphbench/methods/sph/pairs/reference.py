"""Plain numpy right-hand side: the reference the compiled kernel is tested against.

Same equations as `rhs.py`, written over all pairs with dense arrays (small N only).
"""
from __future__ import annotations

import numpy as np

from ...kernels import dWdr


def pair_geometry(x, kernel, h):
    """x_ij = x_i - x_j, r_ij (inf on the diagonal) and g_ij with grad_i W_ij = g_ij x_ij."""
    dim = x.shape[1]
    dx = x[:, None, :] - x[None, :, :]
    r = np.sqrt(np.sum(dx**2, axis=-1))
    np.fill_diagonal(r, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(np.isfinite(r), dWdr(kernel, np.where(np.isfinite(r), r, 0.0), h, dim) / r,
                     0.0)
    return dx, r, g


def correction_numpy(x, rho, m, active, *, kernel, h):
    """Correction matrices L_i = M_i^-1, M_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij, for the
    active particles; the identity for the others (ghosts without a real source)."""
    n, dim = x.shape
    dx, r, g = pair_geometry(x, kernel, h)
    grad = g[:, :, None] * dx
    vol = m / rho
    M = np.einsum("j,ija,ijb->iab", vol, -dx, grad)
    L = np.tile(np.eye(dim), (n, 1, 1))
    L[active] = np.linalg.inv(M[active])
    return L


def rhs_numpy(x, v, rho, p, c, m, active, *, kernel, h, p0, alpha, beta, eta2,
              background_pressure, gradient_correction=False):
    """Derivatives (drho, acc, du) for the particles flagged active; the others only act as
    neighbours (ghosts)."""
    n, dim = x.shape
    dx, r, g = pair_geometry(x, kernel, h)
    grad = g[:, :, None] * dx                          # grad_i W_ij
    if gradient_correction:                            # (L_i + L_j) / 2 grad_i W_ij
        L = correction_numpy(x, rho, m, active, kernel=kernel, h=h)
        grad = 0.5 * np.einsum("ijab,ijb->ija", L[:, None] + L[None, :], grad)
    dv = v[:, None, :] - v[None, :, :]
    vdotg = np.sum(dv * grad, axis=-1)
    vdotx = np.sum(dv * dx, axis=-1)
    P_full = p / rho**2
    P_mom = (p - p0) / rho**2 if background_pressure else P_full
    pij = P_mom[:, None] + P_mom[None, :]
    pe = P_full[:, None] + P_full[None, :]
    if alpha > 0 or beta > 0:
        rf = np.where(np.isfinite(r), r, 0.0)
        mu = h * vdotx / (rf**2 + eta2 * h * h)
        visc = (-alpha * 0.5 * (c[:, None] + c[None, :]) * mu + beta * mu**2) / (
            0.5 * (rho[:, None] + rho[None, :]))
        visc = np.where((vdotx < 0) & np.isfinite(r), visc, 0.0)
        pij = pij + visc
        pe = pe + visc
    drho = np.sum(m[None, :] * vdotg, axis=1)
    acc = -np.sum((m[None, :] * pij)[:, :, None] * grad, axis=1)
    du = 0.5 * np.sum(m[None, :] * pe * vdotg, axis=1)
    return drho[active], acc[active], du[active]
