"""Plain numpy right-hand side: the reference the compiled pair loop is tested against.

Same equations as `pair_loop.py`, written over all pairs with dense arrays (small N only), one
function per physics term beside the compiled one of the same name; `rhs_numpy` assembles them.
"""
from __future__ import annotations

import numpy as np

from ..kernels import W, dWdr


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


# ---------------------------------------------------------------- one function per term
def pressure_terms(p, rho, p0, background_pressure):
    """(P for the momentum equation, P for the energy equation): p / rho^2 both, or
    (p - p0) / rho^2 for the momentum with background-pressure subtraction."""
    P_full = p / rho**2
    P_mom = (p - p0) / rho**2 if background_pressure else P_full
    return P_mom, P_full


def sound_speed(gamma, p, rho):
    return np.sqrt(gamma * p / rho)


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


def corrected_gradient(L, grad):
    """Gradient correction: (L_i + L_j) / 2 grad_i W_ij for all pairs (L: (n, dim, dim))."""
    return 0.5 * np.einsum("ijab,ijb->ija", L[:, None] + L[None, :], grad)


def artificial_viscosity(vdotx, r, c, rho, *, h, alpha, beta, eta2):
    """Monaghan's Pi_ij for all pairs (zero for receding pairs and on the diagonal)."""
    rf = np.where(np.isfinite(r), r, 0.0)
    mu = h * vdotx / (rf**2 + eta2 * h * h)
    visc = (-alpha * 0.5 * (c[:, None] + c[None, :]) * mu + beta * mu**2) / (
        0.5 * (rho[:, None] + rho[None, :]))
    return np.where((vdotx < 0) & np.isfinite(r), visc, 0.0)


def artificial_stress(P_mom, r, *, kernel, h, dim, eps, n, dp):
    """Monaghan's (R_i + R_j) f_ij^n for all pairs: R = eps |P| where the momentum
    equation's P < 0, f_ij = W(r_ij) / W(dp) (zero on the diagonal)."""
    R = eps * np.maximum(-P_mom, 0.0)
    rf = np.where(np.isfinite(r), r, 2.0 * dp + 10.0 * h)    # beyond every support
    f = W(kernel, rf, h, dim) / W(kernel, dp, h, dim)         # sigma / h^dim cancels
    return (R[:, None] + R[None, :]) * f**n


def physical_viscosity(dx, dv, r, g, rho, *, visc_a, visc_b, eta2, h):
    """Pair force per unit mass product f_ij = g r^2 / (r^2 + eta^2 h^2) / (rho_i rho_j)
    (A v_ij + B (v_ij . x_ij) x_ij / r^2) for all pairs, (n, n, dim); zero on the diagonal."""
    rf = np.where(np.isfinite(r), r, 0.0)
    r2 = rf ** 2
    w = g / ((r2 + eta2 * h * h) * rho[:, None] * rho[None, :])
    vdotx = np.sum(dv * dx, axis=-1)
    return w[:, :, None] * (visc_a * r2[:, :, None] * dv + visc_b * vdotx[:, :, None] * dx)


def viscous_acceleration(m, f):
    """d v_i / dt += sum_j m_j f_ij."""
    return np.sum(m[None, :, None] * f, axis=1)


def viscous_heating(m, f, dv):
    """d u_i / dt += -1/2 sum_j m_j f_ij . v_ij."""
    return -0.5 * np.sum(m[None, :] * np.sum(f * dv, axis=-1), axis=1)


def heat_conduction(m, temp, r, g, rho, *, kappa, eta2, h):
    """d u_i / dt += sum_j m_j 4 kappa_i kappa_j / (kappa_i + kappa_j) (T_i - T_j) F_ij /
    (rho_i rho_j), F_ij = x_ij . grad_i W_ij / (r^2 + eta^2 h^2), one kappa."""
    rf = np.where(np.isfinite(r), r, 0.0)
    r2 = rf ** 2
    coef = 4 * kappa * kappa / (kappa + kappa)
    F = g * r2 / (r2 + eta2 * h * h)
    dT = temp[:, None] - temp[None, :]
    return np.sum(m[None, :] * coef * dT * F / (rho[:, None] * rho[None, :]), axis=1)


def continuity(m, vdotg):
    """d rho_i / dt = sum_j m_j v_ij . grad_i W_ij."""
    return np.sum(m[None, :] * vdotg, axis=1)


def momentum(m, pij, grad):
    """d v_i / dt = -sum_j m_j (P_i + P_j + Pi_ij) grad_i W_ij."""
    return -np.sum((m[None, :] * pij)[:, :, None] * grad, axis=1)


def energy(m, pe, vdotg):
    """d u_i / dt = 1/2 sum_j m_j (P_i + P_j + Pi_ij) v_ij . grad_i W_ij (full pressure)."""
    return 0.5 * np.sum(m[None, :] * pe * vdotg, axis=1)


# multiphase (number-density) formulation, sph.formulation = "multiphase"
def multiphase_continuity(m, vdotg):
    """d rho_i / dt = m_i sum_j v_ij . grad_i W_ij (rho_i = m_i sigma_i, number density)."""
    return m * np.sum(vdotg, axis=1)


def multiphase_pressure(P, m):
    """Pair term P_i m_i / m_j + P_j m_j / m_i: `momentum` then gives d v_i / dt =
    -1/m_i sum_j (p_i V_i^2 + p_j V_j^2) grad_i W_ij (V = m / rho)."""
    return P[:, None] * (m[:, None] / m[None, :]) + P[None, :] * (m[None, :] / m[:, None])


def multiphase_energy(m, P_full, visc, vdotg):
    """d u_i / dt = P_i m_i sum_j v_ij . grad_i W_ij + 1/2 sum_j m_j Pi_ij v_ij . grad_i W_ij."""
    return P_full * multiphase_continuity(m, vdotg) + 0.5 * np.sum(m[None, :] * visc * vdotg,
                                                                   axis=1)


# ---------------------------------------------------------------- all together
def rhs_numpy(x, v, rho, p, c, m, active, *, kernel, h, p0, alpha, beta, eta2,
              background_pressure, gradient_correction=False, stress=None, multiphase=False,
              viscosity=None, conduction=None):
    """Derivatives (drho, acc, du) for the particles flagged active; the others only act as
    neighbours (ghosts). stress: (eps, n, dp) of the artificial stress, or None (off);
    viscosity: (A, B) of the physical viscosity, conduction: (kappa, T per particle), or None."""
    dx, r, g = pair_geometry(x, kernel, h)
    grad = g[:, :, None] * dx                          # grad_i W_ij (uncorrected: viscosity)
    g_plain = g
    if gradient_correction:
        grad = corrected_gradient(correction_numpy(x, rho, m, active, kernel=kernel, h=h), grad)
    dv = v[:, None, :] - v[None, :, :]
    vdotg = np.sum(dv * grad, axis=-1)
    vdotx = np.sum(dv * dx, axis=-1)
    P_mom, P_full = pressure_terms(p, rho, p0, background_pressure)
    pij = multiphase_pressure(P_mom, m) if multiphase else P_mom[:, None] + P_mom[None, :]
    pe = P_full[:, None] + P_full[None, :]
    visc = np.zeros_like(pij)
    if alpha > 0 or beta > 0:
        visc = artificial_viscosity(vdotx, r, c, rho, h=h, alpha=alpha, beta=beta, eta2=eta2)
        pij = pij + visc
        pe = pe + visc
    if stress is not None:
        eps, n_exp, dp = stress
        rs = artificial_stress(P_mom, r, kernel=kernel, h=h, dim=x.shape[1], eps=eps,
                               n=n_exp, dp=dp)
        pij = pij + rs
        pe = pe + rs
    acc = momentum(m, pij, grad)
    if multiphase:
        drho = multiphase_continuity(m, vdotg)
        du = multiphase_energy(m, P_full, visc, vdotg)
    else:
        drho = continuity(m, vdotg)
        du = energy(m, pe, vdotg)
    if viscosity is not None:
        f = physical_viscosity(dx, dv, r, g_plain, rho, visc_a=viscosity[0],
                               visc_b=viscosity[1], eta2=eta2, h=h)
        acc = acc + viscous_acceleration(m, f)
        du = du + viscous_heating(m, f, dv)
    if conduction is not None:
        du = du + heat_conduction(m, conduction[1], r, g_plain, rho, kappa=conduction[0],
                                  eta2=eta2, h=h)
    return drho[active], acc[active], du[active]
