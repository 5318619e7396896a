"""Linear dispersion relation of the discrete 1-D SPH operator on a regular lattice.

omega^2 = m^2 S1^2 A + 2 m P0 S2 (lattice sums S1, S2 of the kernel's first and second
derivatives), its long-wave speed and the Eq. 18 wave speed it predicts for a piston-driven
step, for the full and the background-subtracted momentum equation, from the SPH equations
alone (no solver run); and the same on square and cubic lattices (`*_nd`): a dim x dim
eigenproblem omega^2 xi = D(k) xi per wave vector, acoustic and transverse branches.
Derivation, assumptions and verification: docs/sph-dispersion.md.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .. import kernels
from ....scene import Medium

FORMULATIONS = ("full", "background-subtracted")

# The paper's gas (Table 2): p0 = 101320 Pa, rho0 = 1 kg/m^3, c = 376.627 m/s.
PAPER_MEDIUM = Medium(gamma=1.4, rho0=1.0, u0=253300.0)


# ---------------------------------------------------------------- kernel second derivative
def d2f_numpy(name, q, dim=1):
    """Second derivative of the kernel shape f(q) (analytic, piecewise polynomial)."""
    q = np.asarray(q, dtype=float)
    if name == "cubic_spline":
        return np.where(q < 1, -3 + 4.5 * q, np.where(q < 2, 1.5 * np.clip(2 - q, 0, None), 0.0))
    if name == "wendland_c2":
        t = np.clip(1 - 0.5 * q, 0, None)
        # f' = -3 q t^2 (1-D) or -5 q t^3; differentiate with dt/dq = -1/2
        return -3 * t * (1 - 1.5 * q) if dim == 1 else -5 * t**2 * (1 - 2 * q)
    if name == "quintic_spline":
        return (20 * np.clip(3 - q, 0, None) ** 3 - 120 * np.clip(2 - q, 0, None) ** 3
                + 300 * np.clip(1 - q, 0, None) ** 3)
    raise KeyError(name)


def d2Wdr2(name, r, h, dim=1):
    """Second radial derivative d^2W/dr^2."""
    return kernels.sigma(name, dim) / h ** (dim + 2) * d2f_numpy(name, np.asarray(r) / h, dim)


# ---------------------------------------------------------------- lattice sums
def _formulation(formulation):
    key = str(formulation).replace("_", "-").lower()
    if key not in FORMULATIONS:
        raise ValueError(f"formulation {formulation!r}: allowed {FORMULATIONS}")
    return key


def _neighbours(kernel, h_over_s):
    """Positive lattice distances r_j = j (s = 1) inside the support, with W'(r_j), W''(r_j)."""
    if not h_over_s > 0:
        raise ValueError(f"h_over_s must be > 0, got {h_over_s}")
    jmax = int(math.floor(kernels.support(kernel) * h_over_s)) + 1   # one beyond: W = 0 there
    r = np.arange(1, jmax + 1, dtype=float)
    return r, kernels.dWdr(kernel, r, h_over_s, 1), d2Wdr2(kernel, r, h_over_s, 1)


def lattice_sums(kernel, h_over_s, k_s):
    """S1(k), S2(k) for s = 1, h = h_over_s (sums over j != 0; the +-j pairs are folded).

    In physical units S1 -> S1 / s^2 and S2 -> S2 / s^3 at k = k_s / s."""
    r, w1, w2 = _neighbours(kernel, h_over_s)
    kr = np.multiply.outer(np.asarray(k_s, dtype=float), r)
    s1 = 2.0 * np.sum(np.sin(kr) * w1, axis=-1)
    s2 = 2.0 * np.sum((1.0 - np.cos(kr)) * w2, axis=-1)
    return s1, s2


def _lattice_sum_slopes(kernel, h_over_s, k_s):
    """dS1/dk, dS2/dk (s = 1), for the group speed."""
    r, w1, w2 = _neighbours(kernel, h_over_s)
    kr = np.multiply.outer(np.asarray(k_s, dtype=float), r)
    return 2.0 * np.sum(r * np.cos(kr) * w1, axis=-1), 2.0 * np.sum(r * np.sin(kr) * w2, axis=-1)


def moments(kernel, h_over_s):
    """(a1, a2): long-wave factors of m S1 / (-rho0 k) and m S2 / (rho0 k^2); both 1 in the
    continuum."""
    r, w1, w2 = _neighbours(kernel, h_over_s)
    a1 = -2.0 * np.sum(r * w1)           # -(m/rho0) sum_j r_j F(r_j), m/rho0 = s = 1
    a2 = 2.0 * np.sum(0.5 * r**2 * w2)   # (m/rho0) sum_j r_j^2/2 W''(r_j)
    return float(a1), float(a2)


def _coefficients(formulation, medium):
    """(B, C) [m^2/s^2] with (omega s)^2 = B S1^2 + C S2 (s = 1 lattice sums):
    B = rho0^2 A, C = 2 rho0 P0."""
    medium = PAPER_MEDIUM if medium is None else medium
    c2 = medium.c**2
    if _formulation(formulation) == "full":
        return c2 - 2.0 * medium.p0 / medium.rho0, 2.0 * medium.p0 / medium.rho0
    return c2, 0.0


# ---------------------------------------------------------------- dispersion relation
def omega_squared(kernel, h_over_s, k_s, formulation="full", medium=None, spacing=1.0):
    """omega^2 [1/s^2] at k = k_s / spacing [m]; negative values mark unstable lattice modes
    (raw value: neutral modes may show round-off of either sign)."""
    b, c = _coefficients(formulation, medium)
    s1, s2 = lattice_sums(kernel, h_over_s, k_s)
    return (b * s1**2 + c * s2) / spacing**2


def _omega2_clean(kernel, h_over_s, k_s, formulation, medium):
    """(omega s)^2 with round-off negatives set to 0: modes with omega = 0 exactly are neutral,
    not unstable (k s = pi has S1 = 0, and S2(pi) = 0 for the cubic spline for h/s in
    [1.5, 2.5] and [3.5, 4.5]: the zigzag mode has no restoring force there)."""
    b, c = _coefficients(formulation, medium)
    s1, s2 = lattice_sums(kernel, h_over_s, k_s)
    _, w1, w2 = _neighbours(kernel, h_over_s)
    out = b * s1**2 + c * s2
    # round-off scale of the sums: their terms' magnitudes
    noise = 1e-12 * (abs(b) * (2.0 * np.sum(np.abs(w1)))**2 + abs(c) * 4.0 * np.sum(np.abs(w2)))
    return np.where((out < 0) & (out >= -noise), 0.0, out), b, c, s1


def phase_speed(kernel, h_over_s, k_s, formulation="full", medium=None):
    """omega/k [m/s] for k_s = k s in (0, pi]; k_s = 0 gives the long-wave limit, unstable
    modes (omega^2 < 0) give nan. Independent of s."""
    k_s = np.asarray(k_s, dtype=float)
    w2 = _omega2_clean(kernel, h_over_s, k_s, formulation, medium)[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(w2 >= 0, np.sqrt(np.abs(w2)) / k_s, np.nan)
    out = np.where(k_s == 0, long_wave_speed(kernel, h_over_s, formulation, medium), out)
    return out if out.ndim else float(out)


def group_speed(kernel, h_over_s, k_s, formulation="full", medium=None):
    """d omega/dk [m/s] (analytic: 2 omega omega' = 2 B S1 S1' + C S2'); nan where omega^2 <= 0,
    the long-wave speed at k_s = 0."""
    k_s = np.asarray(k_s, dtype=float)
    w2, b, c, s1 = _omega2_clean(kernel, h_over_s, k_s, formulation, medium)
    d1, d2 = _lattice_sum_slopes(kernel, h_over_s, k_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(w2 > 0, (b * s1 * d1 + 0.5 * c * d2) / np.sqrt(np.abs(w2)), np.nan)
    out = np.where(k_s == 0, long_wave_speed(kernel, h_over_s, formulation, medium), out)
    return out if out.ndim else float(out)


def long_wave_speed(kernel, h_over_s, formulation="full", medium=None):
    """lim_{k->0} omega/k [m/s] = sqrt(B a1^2 + C a2); nan if the long waves are unstable."""
    b, c = _coefficients(formulation, medium)
    a1, a2 = moments(kernel, h_over_s)
    c2 = b * a1**2 + c * a2
    return math.sqrt(c2) if c2 >= 0 else math.nan


def eq18_speed_prediction(kernel, h_over_s, formulation="full", medium=None):
    """What Eq. 18 measures from the plateau of a piston-driven step: c_f / a1 [m/s]
    (see the module docstring; equals c exactly with background subtraction)."""
    a1, _ = moments(kernel, h_over_s)
    return long_wave_speed(kernel, h_over_s, formulation, medium) / a1


def predicted_table(kernel, h_over_s_values, formulation="full", medium=None):
    """One row per h/s: a1, a2, long-wave speed, Eq. 18 prediction and their relative errors
    against the medium's c."""
    medium = PAPER_MEDIUM if medium is None else medium
    rows = []
    for hs in np.asarray(h_over_s_values, dtype=float).ravel():
        a1, a2 = moments(kernel, hs)
        cl = long_wave_speed(kernel, hs, formulation, medium)
        ce = eq18_speed_prediction(kernel, hs, formulation, medium)
        rows.append({"h_over_s": hs, "a1": a1, "a2": a2, "long_wave_speed": cl,
                     "eq18_prediction": ce, "long_wave_rel_error": cl / medium.c - 1.0,
                     "eq18_rel_error": ce / medium.c - 1.0})
    return pd.DataFrame(rows)


# ================================================================ square and cubic lattices
# The same linearisation with a displacement vector per particle (docs/sph-dispersion.md,
# "2-D and 3-D lattices"): (omega s)^2 xi = D(k) xi with the dim x dim matrix
#   D(k) = B S1 S1^T + C S2,   S1 = sum_r sin(k.r) grad W(r),   S2 = sum_r (1 - cos k.r) Hess W(r)
# over the lattice offsets r != 0 (s = 1, h = h_over_s, the dim-D kernel), B and C as in 1-D.

def _direction(direction, dim):
    """Unit vector along `direction` (default: the first lattice axis)."""
    n = np.zeros(dim) if direction is None else np.asarray(direction, dtype=float).ravel()
    if direction is None:
        n[0] = 1.0
    if n.shape != (dim,) or not np.linalg.norm(n) > 0:
        raise ValueError(f"direction {direction!r}: a nonzero vector of {dim} components")
    return n / np.linalg.norm(n)


def lattice_offsets(kernel, h_over_s, dim):
    """Offsets r (M, dim) of the lattice points (s = 1) inside the kernel support, r != 0, with
    W'(|r|), W''(|r|) of the dim-D kernel (h = h_over_s)."""
    if not h_over_s > 0:
        raise ValueError(f"h_over_s must be > 0, got {h_over_s}")
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim}")
    reach = kernels.support(kernel) * h_over_s
    jmax = int(math.floor(reach)) + 1
    axis = np.arange(-jmax, jmax + 1, dtype=float)
    r = np.stack(np.meshgrid(*[axis] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    dist = np.sqrt(np.sum(r * r, axis=1))
    keep = (dist > 0) & (dist < reach)
    r, dist = r[keep], dist[keep]
    return r, dist, kernels.dWdr(kernel, dist, h_over_s, dim), d2Wdr2(kernel, dist, h_over_s, dim)


def _gradients_and_hessians(kernel, h_over_s, dim):
    """grad W(r) = W' r/|r| (M, dim) and Hess W(r) = W'' rr/r^2 + W'/r (I - rr/r^2) (M, dim, dim)
    at the lattice offsets r (M, dim)."""
    r, dist, w1, w2 = lattice_offsets(kernel, h_over_s, dim)
    e = r / dist[:, None]
    ee = e[:, :, None] * e[:, None, :]
    grad = w1[:, None] * e
    hess = w2[:, None, None] * ee + (w1 / dist)[:, None, None] * (np.eye(dim) - ee)
    return r, grad, hess


def lattice_sums_nd(kernel, h_over_s, k_vec_s, dim):
    """S1(k) (..., dim) and S2(k) (..., dim, dim) for s = 1 at wave vectors k_vec_s (..., dim)
    [1/s]. In physical units S1 -> S1 / s^(dim+1), S2 -> S2 / s^(dim+2)."""
    r, grad, hess = _gradients_and_hessians(kernel, h_over_s, dim)
    kr = np.asarray(k_vec_s, dtype=float) @ r.T                     # (..., M)
    s1 = np.sin(kr) @ grad
    s2 = np.tensordot(1.0 - np.cos(kr), hess, axes=(-1, 0))
    return s1, s2


def dynamical_matrix(kernel, h_over_s, k_vec_s, dim, formulation="full", medium=None):
    """D(k) [m^2/s^2] (..., dim, dim) with (omega s)^2 xi = D xi (s = 1 lattice sums)."""
    b, c = _coefficients(formulation, medium)
    s1, s2 = lattice_sums_nd(kernel, h_over_s, k_vec_s, dim)
    return b * s1[..., :, None] * s1[..., None, :] + c * s2


def branches_nd(kernel, h_over_s, k_vec_s, dim, formulation="full", medium=None,
                spacing=1.0):
    """All dim branches at wave vectors k_vec_s (..., dim) [1/s]: omega^2 [1/s^2] (..., dim)
    and unit polarisations (..., dim, dim) (column b belongs to branch b), the acoustic branch
    (polarised most along k) first. Raw values: negative omega^2 marks an unstable mode
    (transverse ones of the full formulation), neutral ones may show round-off of either sign."""
    k = np.asarray(k_vec_s, dtype=float)
    w2, modes = np.linalg.eigh(dynamical_matrix(kernel, h_over_s, k, dim, formulation, medium))
    norm = np.linalg.norm(k, axis=-1, keepdims=True)
    n = np.where(norm > 0, k / np.where(norm > 0, norm, 1.0), np.eye(dim)[0])
    overlap = np.abs(np.einsum("...ab,...a->...b", modes, n))
    first = np.argmax(overlap, axis=-1)
    rank = np.where(np.arange(dim) == first[..., None], -np.inf, w2)
    order = np.argsort(rank, axis=-1, kind="stable")
    return (np.take_along_axis(w2, order, axis=-1) / spacing**2,
            np.take_along_axis(modes, order[..., None, :], axis=-1))


def omega_squared_nd(kernel, h_over_s, k_vec_s, dim, formulation="full", medium=None,
                     spacing=1.0):
    """omega^2 [1/s^2] of the dim branches (..., dim), acoustic first (see `branches_nd`)."""
    return branches_nd(kernel, h_over_s, k_vec_s, dim, formulation, medium, spacing)[0]


def _acoustic_nd(kernel, h_over_s, k_s, dim, direction, formulation, medium):
    """(omega s)^2 of the acoustic branch along n with round-off negatives set to 0 (as
    `_omega2_clean`), its polarisation, and |k| s."""
    n = _direction(direction, dim)
    k_s = np.asarray(k_s, dtype=float)
    w2, modes = branches_nd(kernel, h_over_s, k_s[..., None] * n, dim, formulation, medium)
    b, c = _coefficients(formulation, medium)
    _, grad, hess = _gradients_and_hessians(kernel, h_over_s, dim)
    noise = 1e-12 * (abs(b) * np.sum(np.abs(grad))**2 + abs(c) * 2.0 * np.sum(np.abs(hess)))
    w = w2[..., 0]
    return np.where((w < 0) & (w >= -noise), 0.0, w), modes[..., 0], k_s, n


def phase_speed_nd(kernel, h_over_s, k_s, dim, direction=None, formulation="full",
                   medium=None):
    """omega/|k| [m/s] of the acoustic branch for k = k_s n / s (k_s = |k| s, n = direction,
    default the first lattice axis); k_s = 0 gives the long-wave limit, unstable modes nan."""
    w2, _, k_s, n = _acoustic_nd(kernel, h_over_s, k_s, dim, direction, formulation, medium)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(w2 >= 0, np.sqrt(np.abs(w2)) / k_s, np.nan)
    out = np.where(k_s == 0, long_wave_speed_nd(kernel, h_over_s, dim, n, formulation, medium),
                   out)
    return out if out.ndim else float(out)


def group_speed_nd(kernel, h_over_s, k_s, dim, direction=None, formulation="full",
                   medium=None):
    """d omega / d|k| along n [m/s] of the acoustic branch (analytic: d omega^2/dk = e^T dD/dk e
    for its unit polarisation e); nan where omega^2 <= 0, the long-wave speed at k_s = 0."""
    w2, e, k_s, n = _acoustic_nd(kernel, h_over_s, k_s, dim, direction, formulation, medium)
    b, c = _coefficients(formulation, medium)
    r, grad, hess = _gradients_and_hessians(kernel, h_over_s, dim)
    kr = np.multiply.outer(k_s, r @ n)                             # (..., M)
    nr = r @ n
    s1 = np.sin(kr) @ grad
    d1 = (np.cos(kr) * nr) @ grad                                  # d S1 / d|k|
    d2 = np.tensordot(np.sin(kr) * nr, hess, axes=(-1, 0))          # d S2 / d|k|
    e_s1 = np.sum(e * s1, axis=-1)
    dw2 = 2.0 * b * e_s1 * np.sum(e * d1, axis=-1) + c * np.einsum("...a,...ab,...b->...", e, d2,
                                                                    e)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(w2 > 0, 0.5 * dw2 / np.sqrt(np.abs(w2)), np.nan)
    out = np.where(k_s == 0, long_wave_speed_nd(kernel, h_over_s, dim, n, formulation, medium),
                   out)
    return out if out.ndim else float(out)


def long_wave_matrix(kernel, h_over_s, dim, direction=None, formulation="full", medium=None):
    """lim_{k->0} D(k n)/k^2 [m^2/s^2] = B (T n)(T n)^T + C M2(n), T n = sum_r (n.r) grad W(r)
    (-> -a1 n on the cubic lattices), M2(n) = sum_r (n.r)^2/2 Hess W(r)."""
    n = _direction(direction, dim)
    b, c = _coefficients(formulation, medium)
    r, grad, hess = _gradients_and_hessians(kernel, h_over_s, dim)
    nr = r @ n
    t = nr @ grad
    m2 = np.tensordot(0.5 * nr**2, hess, axes=(0, 0))
    return b * np.outer(t, t) + c * m2


def long_wave_speed_nd(kernel, h_over_s, dim, direction=None, formulation="full", medium=None):
    """lim_{k->0} omega/|k| [m/s] of the acoustic branch along n; nan if unstable."""
    n = _direction(direction, dim)
    w2, modes = np.linalg.eigh(long_wave_matrix(kernel, h_over_s, dim, n, formulation, medium))
    c2 = w2[np.argmax(np.abs(n @ modes))]
    return math.sqrt(c2) if c2 >= 0 else math.nan
