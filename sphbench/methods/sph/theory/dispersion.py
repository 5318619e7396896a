"""Linear dispersion relation of the discrete 1-D SPH operator on a regular lattice.

Why: the paper's Fig. 5 (Hahn & Negrut 2010, §3.2) shows a wave-speed error that depends on
h/s, vanishes at integer h/s and peaks near h = 1.5 s. This module predicts that dependence
from the SPH equations alone, without running the solver.

Equations (those of `sphbench.methods.sph.rhs`, 1-D, no artificial viscosity). With
F(r) = dW/dx (odd; F(r) = W'(|r|) sign r) and x_ij = x_i - x_j:
  d rho_i/dt = sum_j m (v_i - v_j) F(x_ij)
  d v_i/dt   = -sum_j m (P_i + P_j) F(x_ij),   P = p/rho^2 ("full")
                                              or (p - p0)/rho^2 ("background-subtracted")
  d u_i/dt   = 1/2 sum_j m (p_i/rho_i^2 + p_j/rho_j^2) (v_i - v_j) F(x_ij)   (always full p)
  p = (gamma - 1) rho u.

Derivation. Rest state: x_j = j s, v = 0, rho = rho0, u = u0, m = rho0 s; it is an equilibrium
because sum_j F(x_ij) = 0 on the symmetric lattice. Perturb x_j = j s + xi_j, with
xi_j, v_j, drho_j, du_j ~ exp(i k x_j - i omega t); write r_j = j s (j != 0).
 * Continuity, first order:  d(drho)/dt = m sum_j (v_i - v_j) F(r_ij)
   = m v sum_r (1 - e^{-ikr}) F(r) = i m S1 v,   S1(k) = sum_j sin(k r_j) F(r_j)
   (the cosine part of an odd F sums to zero). With v = d xi/dt and both zero at rest,
   drho = i m S1 xi at all times (a discrete, exact-at-first-order statement).
 * Energy, first order: du_i/dt = (p0/rho0^2) d rho_i/dt (the same lattice sum), so
   du = (p0/rho0^2) drho and dp = (gamma-1)(u0 drho + rho0 du) = c^2 drho, c^2 = gamma p0/rho0:
   the SPH energy equation makes the perturbation isentropic.
 * Momentum, first order (two parts: pressure perturbation, and displaced particles under the
   background P0):
     dv_i/dt = -m sum_j (dP_i + dP_j) F(r_ij) - 2 m P0 sum_j F'(r_ij) (xi_i - xi_j)
   sum_j dP_j F(x_i - x_j) = dP sum_r e^{-ikr} F(r) = -i S1 dP, so the first part is i m S1 dP;
   F' = W''(|r|) is even, so the second is -2 m P0 S2 xi with S2(k) = sum_j (1 - cos k r_j) W''.
   dP = A drho with A = d(p/rho^2)/d rho = (c^2 - 2 p0/rho0)/rho0^2, P0 = p0/rho0^2 (full), or
   A = c^2/rho0^2, P0 = 0 (background-subtracted: p0 drops out of the momentum equation).
 * Hence  -omega^2 xi = i m S1 A (i m S1 xi) - 2 m P0 S2 xi, i.e.
       omega^2 = m^2 S1^2 A + 2 m P0 S2.
   This confirms the relation given in the brief; no correction was needed.
   Continuum check: m S1 -> -rho0 k W_hat(k), m S2 -> rho0 k^2 W_hat(k) (W_hat the Fourier
   transform of W, -> 1 as k -> 0), so omega -> c k for both formulations: the -2 p0/rho0 in A
   is cancelled by the position term in the continuum, but not on the lattice.
   Note A < 0 for gamma < 2 in the full formulation, so omega^2 > 0 needs the S2 term; where it
   is negative the lattice is unstable (tensile instability); `omega_squared` reports it.

Long waves. sin(kr) ~ kr, 1 - cos(kr) ~ (kr)^2/2 give m S1 ~ -rho0 a1 k, m S2 ~ rho0 a2 k^2 with
   a1 = -(m/rho0) sum_j r_j F(r_j)            (continuum value int W dr = 1)
   a2 =  (m/rho0) sum_j (r_j^2 / 2) W''(r_j)  (continuum value 1)
so c_num^2 = a1^2 rho0^2 A + 2 rho0 P0 a2 = a1^2 (c^2 - 2 p0/rho0) + 2 a2 p0/rho0 (full) or
a1^2 c^2 (background-subtracted). Since p0/rho0 = c^2/gamma, a 1 % error in a2 moves c_num by
~0.7 % in the full formulation: the position term dominates the h/s dependence there.
The j = 0 terms vanish (sin 0 = 1 - cos 0 = 0), so a1 - 1 and a2 - 1 are pure sampling
(Poisson-summation) errors of r W'(r) and r^2 W''(r)/2. They are zero at integer h/s for the
B-splines (cubic, quintic) and otherwise algebraic in s/h, set by the jumps of W''' at the
knots: a1 - 1 ~ (s/h)^4, a2 - 1 ~ (s/h)^2 for cubic and Wendland C2, (s/h)^6 and (s/h)^4 for
the quintic (e.g. cubic h/s = 4.5: -1.5e-4 and -2.5e-2; Wendland h/s = 4: -2.4e-4, -3.9e-2).

Eq. 18 prediction (piston-driven step). In the plateau behind a front that travels at c_f every
particle moves at v0 and started when the front passed, so xi = v0 (t - x/c_f) and
d xi/dx = -v0/c_f. The continuity relation drho = i m S1 xi becomes, for long waves,
drho = -a1 rho0 d xi/dx = a1 rho0 v0 / c_f: the SPH density sees the true compression scaled by
a1 (particle spacing changes by v0/c_f, density by a1 times that). The same follows from the
k -> 0 eigenvector (drho/v = -m S1/omega -> a1 rho0/c_f) and holds for the step response at late
times, whose plateau is set by the k -> 0 limit. With dp = c^2 drho (isentropic, above):
   p_high - p0 = c^2 a1 rho0 v0 / c_f,   c_eq18 = gamma p0 v0/(p_high - p0) = c_f / a1,
with c_f = c_num. This confirms the brief's reasoning. Consequence: with background subtraction
c_f = a1 c and Eq. 18 returns c exactly for every h/s (while the front itself moves at a1 c);
only the full formulation gives an Eq. 18 error, (c_num/a1 - c)/c.
Assumptions: linear regime, interior particles (a mirror wall half a spacing from the first
particle continues the lattice and the linear displacement field, so the first ten particles
see the interior plateau), late enough that the plateau has formed; dim = 1 kernel constants.
Verification (`tests/test_dispersion.py`): omega(k) equals the eigenvalues of a finite-difference
Jacobian of a nonlinear SPH right-hand side (x, v, rho, u on a 64-particle ring) to ~1e-9
relative, both as a whole spectrum and per Fourier block; a time-integrated smooth step gives
the predicted Eq. 18 plateau to 2e-4, and the area under an abrupt step grows at c_f to 1e-5.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from . import kernels
from .scene import Medium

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
