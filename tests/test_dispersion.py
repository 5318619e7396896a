"""The discrete dispersion relation, checked against hand values, its continuum limit, the
eigenvalues of a finite-difference Jacobian of a nonlinear SPH right-hand side, and a
time-integrated piston-like step."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from sphbench import metrics as M
from sphbench.methods.sph import kernels
from sphbench.methods.sph.solver import ParticleSystem
from sphbench.methods.sph.theory import dispersion as D
from sphbench.methods.sph.theory.spectrum import rest_jacobian
from sphbench.scene import scene_from_dict
from sphbench.settings import resolve

KERNELS = ("cubic_spline", "wendland_c2", "quintic_spline")
MED = D.PAPER_MEDIUM                      # p0 = 101320 Pa, rho0 = 1, gamma = 1.4
C = MED.c                                 # 376.627 m/s


# ---------------------------------------------------------------- kernel second derivative
@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("dim", (1, 2, 3))
def test_second_derivative_matches_finite_difference_of_dWdr(name, dim):
    h = 1.3e-3
    # points away from the knots (q = 0, 1, 2, 3), where W'' is smooth
    q = np.array([0.1, 0.37, 0.8, 1.2, 1.55, 1.9, 2.3, 2.8, 3.4])
    r, dr = q * h, 1e-6 * h
    fd = (kernels.dWdr(name, r + dr, h, dim) - kernels.dWdr(name, r - dr, h, dim)) / (2 * dr)
    scale = np.max(np.abs(D.d2Wdr2(name, r, h, dim)))
    np.testing.assert_allclose(D.d2Wdr2(name, r, h, dim), fd, rtol=0, atol=1e-8 * scale)


def test_second_derivative_is_continuous_at_the_knots():
    for name in KERNELS:
        for qk in (1.0, 2.0, 3.0):
            lo, hi = D.d2f_numpy(name, qk - 1e-12, 1), D.d2f_numpy(name, qk + 1e-12, 1)
            assert abs(lo - hi) < 1e-9, (name, qk)


# ---------------------------------------------------------------- lattice moments
def test_cubic_h_equal_s_moments_by_hand():
    # h = s: only j = +-1 (q = 1) contribute (f'(2) = f''(2) = 0).
    # W'(s) = sigma/h^2 * (-0.75), W''(s) = sigma/h^3 * 1.5, sigma = 2/3, m/rho0 = s:
    # a1 = -s * 2 * s W'(s) = 1.5 sigma = 1;  a2 = s * 2 * (s^2/2) W''(s) = 1.5 sigma = 1.
    sig = 2.0 / 3.0
    assert kernels.sigma("cubic_spline", 1) == sig
    a1, a2 = D.moments("cubic_spline", 1.0)
    assert a1 == pytest.approx(-2 * sig * -0.75, abs=1e-15)
    assert a1 == pytest.approx(1.0, abs=1e-15)
    assert a2 == pytest.approx(2 * 0.5 * sig * 1.5, abs=1e-15)
    assert a2 == pytest.approx(1.0, abs=1e-15)
    assert D.long_wave_speed("cubic_spline", 1.0, "full", MED) == pytest.approx(C, rel=1e-14)


def test_moments_in_the_continuum_limit():
    # B-splines (cubic, quintic) with h/s an integer reproduce the moments exactly.
    for name in ("cubic_spline", "quintic_spline"):
        a1, a2 = D.moments(name, 4.0)
        assert abs(a1 - 1) < 1e-12 and abs(a2 - 1) < 1e-12, name
    # Otherwise convergence is algebraic, set by the jumps of W''' at the knots: h/s = 4 is
    # NOT within 1e-6 for Wendland C2 (a1 - 1 = -2.4e-4, a2 - 1 = -3.9e-2).
    a1, a2 = D.moments("wendland_c2", 4.0)
    assert 2e-4 < abs(a1 - 1) < 3e-4 and 3e-2 < abs(a2 - 1) < 4e-2
    # Orders in s/h at half-integer h/s (worst case for the B-splines):
    # cubic & Wendland: a1 - 1 ~ (s/h)^4, a2 - 1 ~ (s/h)^2; quintic: (s/h)^6, (s/h)^4.
    hs = np.array([4.5, 6.5, 8.5, 12.5])
    expected = {"cubic_spline": (4, 2), "wendland_c2": (4, 2), "quintic_spline": (6, 4)}
    for name, (o1, o2) in expected.items():
        err = np.array([D.moments(name, h) for h in hs]) - 1.0
        assert M.fit_order(1 / hs, np.abs(err[:, 0])) == pytest.approx(o1, abs=0.1), name
        assert M.fit_order(1 / hs, np.abs(err[:, 1])) == pytest.approx(o2, abs=0.1), name


def test_moments_are_the_small_k_limit_of_the_lattice_sums():
    for name in KERNELS:
        for hs in (1.0, 1.37, 2.5):
            a1, a2 = D.moments(name, hs)
            k = 1e-4
            s1, s2 = D.lattice_sums(name, hs, k)   # s = 1, m = rho0 = 1
            assert -s1 / k == pytest.approx(a1, rel=1e-7)
            assert s2 / k**2 == pytest.approx(a2, rel=1e-7)


# ---------------------------------------------------------------- phase and group speed
@pytest.mark.parametrize("form", D.FORMULATIONS)
def test_phase_speed_tends_to_c_when_moments_are_exact(form):
    # cubic spline, h = s and h = 2 s: a1 = a2 = 1, so omega/k -> c as k -> 0
    for hs in (1.0, 2.0):
        k = np.array([1e-2, 1e-3])
        err = np.abs(D.phase_speed("cubic_spline", hs, k, form, MED) / C - 1)
        assert np.all(err < 1e-4 * (k / k[0]) ** 2)                 # error O(k^2)
        assert D.phase_speed("cubic_spline", hs, 0.0, form, MED) == pytest.approx(C, rel=1e-14)


def test_background_subtracted_long_wave_speed_is_a1_c():
    for name in KERNELS:
        for hs in (1.2, 1.5, 2.7):
            a1, _ = D.moments(name, hs)
            assert D.long_wave_speed(name, hs, "background-subtracted", MED) == pytest.approx(
                a1 * C, rel=1e-14)
            # the plateau argument gives Eq. 18 = c_f / a1 = c exactly here
            assert D.eq18_speed_prediction(name, hs, "background_subtracted", MED) == \
                pytest.approx(C, rel=1e-14)


@pytest.mark.parametrize("form", D.FORMULATIONS)
def test_phase_speed_small_k_matches_long_wave_speed(form):
    for name in KERNELS:
        for hs in (1.1, 1.5, 2.3):
            cl = D.long_wave_speed(name, hs, form, MED)
            assert D.phase_speed(name, hs, 1e-4, form, MED) == pytest.approx(cl, rel=1e-7)


@pytest.mark.parametrize("form", D.FORMULATIONS)
def test_group_speed_is_derivative_of_omega(form):
    ks = np.linspace(0.2, 2.9, 12)
    dk = 1e-6
    for name, hs in (("cubic_spline", 1.3), ("quintic_spline", 1.1), ("wendland_c2", 1.8)):
        w = lambda k: D.phase_speed(name, hs, k, form, MED) * k    # omega s  [m/s]
        fd = (w(ks + dk) - w(ks - dk)) / (2 * dk)
        np.testing.assert_allclose(D.group_speed(name, hs, ks, form, MED), fd, rtol=1e-6)


def test_neutral_and_unstable_modes():
    # k s = pi on the cubic spline at h/s = 1.5: S1 = S2 = 0, omega = 0 (neutral, not nan)
    assert D.phase_speed("cubic_spline", 1.5, np.pi, "full", MED) == pytest.approx(0, abs=1e-6)
    # a fictitious gas with p0/rho0 >> c^2 makes the full formulation's A very negative:
    # omega^2 ~ 2 p0/rho0 (S2 - S1^2), and a1^2 = 0.975 > a2 = 0.790 at h/s = 1.5
    fake = SimpleNamespace(gamma=1.4, rho0=1.0, p0=1e5, c=1.0)
    assert math.isnan(D.long_wave_speed("cubic_spline", 1.5, "full", fake))
    assert math.isnan(D.phase_speed("cubic_spline", 1.5, 0.1, "full", fake))
    assert D.omega_squared("cubic_spline", 1.5, 0.1, "full", fake) < 0


def test_predicted_table():
    hs = np.round(np.arange(1.0, 5.01, 0.1), 10)
    for form in D.FORMULATIONS:
        tab = D.predicted_table("cubic_spline", hs, form, MED)
        assert list(tab.columns) == ["h_over_s", "a1", "a2", "long_wave_speed", "eq18_prediction",
                                     "long_wave_rel_error", "eq18_rel_error"]
        assert len(tab) == 41
        exact = np.isclose(hs, np.round(hs))             # integer h/s: a1 = a2 = 1
        np.testing.assert_allclose(tab.loc[exact, ["long_wave_rel_error", "eq18_rel_error"]],
                                   0.0, atol=1e-12)
        row = tab.loc[np.isclose(tab.h_over_s, 1.5)].iloc[0]
        assert row.a1 == pytest.approx(D.moments("cubic_spline", 1.5)[0], rel=1e-15)
    bg = D.predicted_table("cubic_spline", hs, "background-subtracted", MED)
    np.testing.assert_allclose(bg.eq18_rel_error, 0.0, atol=1e-12)
    full = D.predicted_table("cubic_spline", hs, "full", MED)
    # largest Eq. 18 error near h = 1.5 s, as in the paper's Fig. 5 (speed too low there)
    assert full.h_over_s[np.argmin(full.eq18_rel_error)] == pytest.approx(1.5)
    assert full.eq18_rel_error.min() == pytest.approx(-0.1464, abs=1e-4)


def test_formulation_names_are_checked():
    with pytest.raises(ValueError):
        D.phase_speed("cubic_spline", 1.0, 0.5, "summation", MED)


# ---------------------------------------------------------------- nonlinear SPH on a ring
def ring_rhs(y, n, kernel, h, s, formulation, med=MED):
    """1-D SPH right-hand side (x, v, rho, u) on a periodic ring of n particles, equal masses
    m = rho0 s; same equations as sphbench.methods.sph (symmetrized, energy with full p)."""
    x, v, rho, u = y.reshape(4, n)
    L, m = n * s, med.rho0 * s
    p = (med.gamma - 1.0) * rho * u
    p_full = p / rho**2
    p_mom = (p - med.p0) / rho**2 if formulation != "full" else p_full
    drho, acc, du = np.zeros(n), np.zeros(n), np.zeros(n)
    idx = np.arange(n)
    reach = int(math.ceil(kernels.support(kernel) * h / s)) + 1   # every pair in the support
    assert 2 * reach < n
    for d in range(1, reach + 1):
        for j in ((idx + d) % n, (idx - d) % n):
            dx = x - x[j]
            dx -= L * np.round(dx / L)                              # minimum image
            F = kernels.dWdr(kernel, np.abs(dx), h, 1) * np.sign(dx)  # dW/dx_i
            dv = v - v[j]
            drho += m * dv * F
            acc -= m * (p_mom + p_mom[j]) * F
            du += 0.5 * m * (p_full + p_full[j]) * dv * F
    return np.concatenate([v, acc, drho, du])


def rest_state(n, s, med=MED):
    return np.concatenate([(np.arange(n) + 0.5) * s, np.zeros(n), np.full(n, med.rho0),
                           np.full(n, med.u0)])


def jacobian(n, kernel, hs, formulation, s=1e-3):
    """Central finite-difference Jacobian about rest, in units x/s, v/c, rho/rho0, u/u0,
    t c / s (so that eigenvalues are omega s / c)."""
    h = hs * s
    y0 = rest_state(n, s)
    scale = np.repeat([s, C, MED.rho0, MED.u0], n)
    eps = 1e-6
    J = np.empty((4 * n, 4 * n))
    for k in range(4 * n):
        dy = np.zeros(4 * n)
        dy[k] = eps * scale[k]
        J[:, k] = (ring_rhs(y0 + dy, n, kernel, h, s, formulation)
                   - ring_rhs(y0 - dy, n, kernel, h, s, formulation)) / (2 * eps)
    return J / scale[:, None] * (s / C)


EIGEN_CASES = [("cubic_spline", 1.3, "full"), ("cubic_spline", 1.3, "background-subtracted"),
               ("cubic_spline", 2.45, "full"), ("wendland_c2", 1.7, "full"),
               ("quintic_spline", 1.2, "full"), ("quintic_spline", 1.2, "background-subtracted")]


@pytest.mark.parametrize("kernel,hs,form", EIGEN_CASES)
def test_dispersion_relation_matches_eigenvalues_of_sph_jacobian(kernel, hs, form):
    n = 64
    J = jacobian(n, kernel, hs, form)
    ks = 2 * np.pi * np.arange(n) / n
    w2 = D.omega_squared(kernel, hs, ks, form, MED) / C**2        # (omega s / c)^2, s = 1
    assert np.all(w2 > -1e-12)                                     # stable cases

    # (1) the whole spectrum, no structure assumed: 4n eigenvalues = {+-i omega(k_n)} + 2n
    # zeros (density offset and entropy modes). lambda^2 = -omega^2 for each pair.
    lam = np.linalg.eigvals(J)
    got = np.sort(-(lam**2).real)
    want = np.sort(np.concatenate([w2, w2, np.zeros(2 * n)]))
    assert np.max(np.abs((lam**2).imag)) < 1e-8
    np.testing.assert_allclose(got, want, rtol=2e-6, atol=1e-8)

    # (2) mode by mode: J is block circulant, its 4x4 Fourier block at k_n has eigenvalues
    # +-i omega(k_n), 0, 0 -- this ties each frequency to its wavenumber.
    blocks = J.reshape(4, n, 4, n)
    np.testing.assert_allclose(blocks[:, 5, :, 5], blocks[:, 0, :, 0], atol=1e-7)
    phase = np.exp(1j * np.outer(ks, np.arange(n)))                 # e^{i k d}
    for i, k in enumerate(ks):
        Jk = np.einsum("abd,d->ab", blocks[:, 0, :, :], phase[i])
        lk = np.linalg.eigvals(Jk)
        lk = lk[np.argsort(-np.abs(lk))]
        if w2[i] > 1e-10:
            omega = np.sqrt(w2[i])
            np.testing.assert_allclose(np.sort(lk[:2].imag), [-omega, omega], rtol=1e-6)
            assert np.max(np.abs(lk[:2].real)) < 1e-6 * omega
            assert np.max(np.abs(lk[2:])) < 1e-5
        else:
            assert np.max(np.abs(lk)) < 1e-5


def integrate_symmetric_step(kernel, hs, form, ramp=0.0, n=400, s=1e-3, v0=2e-3, t_end=2e-4,
                             dt=5e-7):
    """Paper §3.2 (Table 2) in the piston's frame. A mirror wall half a spacing before the
    first particle continues the lattice with mirrored velocities, so the linear problem is a
    ring whose halves collide at v0 each: velocity -v0 sign(x) about the wall at x = 0, and
    +v0 sign about x = L/2 (a rarefaction, far from the region looked at). `ramp` > 0 smooths
    the velocity jump over about that many spacings (tanh), which keeps the non-propagating
    particle-scale modes out. RK4 with the paper's time step; returns rest positions and gauge
    pressure at t_end."""
    xr = np.arange(n) + 0.5                                   # rest positions / s
    d = np.minimum(xr, n - xr)                                # distance to the wall / s
    shape = np.tanh(d / ramp) * np.tanh((n / 2 - d) / ramp) if ramp > 0 else 1.0
    y = rest_state(n, s)
    y[n:2 * n] = np.where(xr < n / 2, -v0, v0) * shape
    f = lambda y: ring_rhs(y, n, kernel, hs * s, s, form)
    for _ in range(int(round(t_end / dt))):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    rho, u = y[2 * n:3 * n], y[3 * n:]
    return xr * s, (MED.gamma - 1) * rho * u - MED.p0


# h/s = 1.5: c_f and c_eq18 differ by 1.2 % (full) and 1.2 % (background: c_eq18 = c);
# h/s = 1.2 full: 2.2 % (the ratio is 1/a1). The smooth-step plateau and the step area
# separate the two; the paper's ten-particle average on an abrupt step is too noisy to.
STEP_CASES = [("cubic_spline", 1.5, "full"), ("cubic_spline", 1.2, "full"),
              ("cubic_spline", 1.5, "background-subtracted")]


@pytest.mark.parametrize("kernel,hs,form", STEP_CASES)
def test_eq18_plateau_prediction_smooth_step(kernel, hs, form):
    # The plateau of the first ten particles gives c_eq18 = c_f / a1 (observed to 2e-4).
    n, v0, t_end = 400, 2e-3, 2e-4
    x, p = integrate_symmetric_step(kernel, hs, form, ramp=4.0, n=n, v0=v0, t_end=t_end)
    real = slice(0, n // 2)                  # the real particles: wall at x = 0
    p_high = M.plateau_mean(x[real], p[real], n=10)
    c_eq18 = M.wave_speed_eq18(p_high, MED.gamma, MED.p0, v0)
    assert c_eq18 == pytest.approx(D.eq18_speed_prediction(kernel, hs, form, MED), rel=1e-3)


@pytest.mark.parametrize("kernel,hs,form", STEP_CASES)
def test_eq18_and_front_speed_abrupt_step(kernel, hs, form):
    n, v0, t_end, s = 400, 2e-3, 2e-4, 1e-3
    x, p = integrate_symmetric_step(kernel, hs, form, n=n, v0=v0, t_end=t_end, s=s)
    real = slice(0, n // 2)
    c_f = D.long_wave_speed(kernel, hs, form, MED)
    p_pred = MED.gamma * MED.p0 * v0 / D.eq18_speed_prediction(kernel, hs, form, MED)
    # Area under the step = predicted plateau x c_f t (observed to 1e-5): plateau and long-wave
    # speed together, free of the ripples. Only the compression front lies in [0, L/4].
    quarter = slice(0, n // 4)
    x_eq = M.equivalent_front_position(x[quarter], p[quarter], p_pred, x0=0.0)
    assert x_eq / t_end == pytest.approx(c_f, rel=1e-4)
    # The paper's measurement: first ten particles. An abrupt step leaves non-propagating
    # particle-scale oscillations in the plateau (+-20 %), so ten particles carry ~1.5 % noise.
    p_high = M.plateau_mean(x[real], p[real], n=10)
    c_eq18 = M.wave_speed_eq18(p_high, MED.gamma, MED.p0, v0)
    assert c_eq18 == pytest.approx(D.eq18_speed_prediction(kernel, hs, form, MED), rel=2.5e-2)
    # Half-level crossing: lags c_f t by the dispersive spread of the front (0.5 - 2.3 %).
    c_half = M.front_speed(x[real], p[real], t_end, level=0.5 * p_pred, x0=0.0)
    assert 0.97 * c_f < c_half < c_f


# ---------------------------------------------------------------- square and cubic lattices
@pytest.mark.parametrize("form", D.FORMULATIONS)
def test_nd_relation_at_dim_1_is_the_1d_relation(form):
    ks = np.linspace(0.0, np.pi, 13)
    for name in KERNELS:
        for hs in (1.0, 4 / 3, 1.7, 2.45):
            w2 = D.omega_squared_nd(name, hs, ks[:, None], 1, form, MED, spacing=1e-3)[:, 0]
            np.testing.assert_allclose(w2, D.omega_squared(name, hs, ks, form, MED, 1e-3),
                                       rtol=1e-12, atol=1e-12 * np.abs(w2).max())
            assert D.long_wave_speed_nd(name, hs, 1, None, form, MED) == pytest.approx(
                D.long_wave_speed(name, hs, form, MED), rel=1e-13)
            k = ks[1:]
            np.testing.assert_allclose(D.phase_speed_nd(name, hs, k, 1, (1.0,), form, MED),
                                       D.phase_speed(name, hs, k, form, MED), rtol=1e-12,
                                       atol=1e-7 * C)     # k s = pi: neutral, round-off
            np.testing.assert_allclose(D.group_speed_nd(name, hs, k[:-1], 1, None, form, MED),
                                       D.group_speed(name, hs, k[:-1], form, MED), rtol=1e-10)


def test_nd_lattice_axis_differs_from_1d():
    # A plane wave along x on the square lattice is not the 1-D problem: every particle also
    # couples to its off-axis neighbours, and the 2-D kernel summed over a lattice column is
    # not the 1-D kernel, so a1 (and a2) carry other sampling errors (cubic h/s = 4/3:
    # background-subtracted long waves +1.49 % in 2-D, +1.95 % in 1-D).
    for form in D.FORMULATIONS:
        c1 = D.long_wave_speed("cubic_spline", 4 / 3, form, MED)
        c2 = D.long_wave_speed_nd("cubic_spline", 4 / 3, 2, (1, 0), form, MED)
        assert abs(c2 / c1 - 1) > 4e-3, form
    bg = D.long_wave_speed_nd("cubic_spline", 4 / 3, 2, (1, 0), "background-subtracted", MED)
    assert bg / C - 1 == pytest.approx(0.014856, abs=1e-6)


@pytest.mark.parametrize("dim", (2, 3))
def test_nd_long_waves_and_group_speed(dim):
    diag = np.ones(dim)
    for name in KERNELS:
        for hs in (1.0, 4 / 3, 2.0):
            for form in D.FORMULATIONS:
                for n in (np.eye(dim)[0], diag, np.arange(1, dim + 1)):
                    cl = D.long_wave_speed_nd(name, hs, dim, n, form, MED)
                    assert D.phase_speed_nd(name, hs, 1e-4, dim, n, form, MED) == \
                        pytest.approx(cl, rel=1e-7)
                    k, dk = np.array([0.3, 1.1, 2.0]), 1e-6
                    w = lambda k: D.phase_speed_nd(name, hs, k, dim, n, form, MED) * k
                    fd = (w(k + dk) - w(k - dk)) / (2 * dk)
                    ok = np.isfinite(fd)
                    np.testing.assert_allclose(D.group_speed_nd(name, hs, k, dim, n, form,
                                                                MED)[ok], fd[ok], rtol=1e-6)
            # background subtraction: long waves isotropic at a1 c (cubic symmetry of the
            # second moment), a1 the dim-D lattice sum
            bg = [D.long_wave_speed_nd(name, hs, dim, n, "background-subtracted", MED)
                  for n in (np.eye(dim)[0], diag)]
            assert bg[0] == pytest.approx(bg[1], rel=1e-12)
    # cubic spline at h = s: the dim-D moments are not exact as in 1-D (a different sum)
    assert D.long_wave_speed_nd("cubic_spline", 2.0, dim, None, "background-subtracted",
                                MED) != pytest.approx(C, rel=1e-6)


def test_nd_continuum_limit():
    # large h/s: the lattice sums approach the integrals, omega -> c |k| in every direction
    for form in D.FORMULATIONS:
        for n in ((1, 0), (1, 1), (2, 1)):
            cl = D.long_wave_speed_nd("quintic_spline", 6.0, 2, n, form, MED)
            assert cl == pytest.approx(C, rel=2e-3), (form, n)


def periodic_box(n_side, s, dim=2):
    walls = {f"{a}_{e}": "periodic" for a in "xyz"[:dim] for e in ("lower", "upper")}
    return scene_from_dict({
        "scene": {"name": "box", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": [n_side * s] * dim},
        "medium": {"gamma": MED.gamma, "rho0": MED.rho0, "u0": MED.u0},
        "initial": {"profile": "rest"}, "walls": walls, "time": {"end": 1e-6},
        "record": {"snapshots": [1e-6]}}, "box.toml")


def solver_dynamical_matrix(J, x, k):
    """The linearised solver's dim x dim matrix at wave vector k [1/m]: J (rates of x, v, rho,
    u about rest, `spectrum.rest_jacobian`) projected on the Fourier mode e^{i k.x_p} of each
    field, then rho and u eliminated (drho = G xi, du = H xi when they start from rest, as in
    the derivation): omega^2 xi = -(A_x + A_rho G + A_u H) xi. Also returns the residual of
    the projection (zero when J commutes with the lattice translations)."""
    n, dim = x.shape
    phase = np.exp(1j * x @ k) / np.sqrt(n)
    U = np.zeros((J.shape[0], 2 * dim + 2), complex)
    for a in range(dim):
        U[a:n * dim:dim, a] = phase
        U[n * dim + a:2 * n * dim:dim, dim + a] = phase
    U[2 * n * dim:2 * n * dim + n, 2 * dim] = phase
    U[2 * n * dim + n:, 2 * dim + 1] = phase
    Jk = U.conj().T @ J @ U
    residual = np.abs(J @ U - U @ Jk).max() / np.abs(J).max()
    acc = Jk[dim:2 * dim]
    D_k = -(acc[:, :dim] + np.outer(acc[:, 2 * dim], Jk[2 * dim, dim:2 * dim])
            + np.outer(acc[:, 2 * dim + 1], Jk[2 * dim + 1, dim:2 * dim]))
    return D_k, residual


@pytest.mark.parametrize("hs", (4 / 3, 1.2))
@pytest.mark.parametrize("form", D.FORMULATIONS)
def test_nd_relation_matches_the_linearised_solver_on_a_periodic_square(hs, form):
    """The compiled solver's rates, linearised about a periodic 8 x 8 lattice (no fitting):
    its matrix at each discrete wave vector along x, the diagonal and (1, 2) equals D(k) / s^2
    (observed to ~3e-9 of its norm), hence the same omega^2 for every branch -- including
    the full formulation's negative (unstable) transverse ones on the diagonal at h/s = 4/3."""
    n_side, s = 8, 1e-3
    sc = periodic_box(n_side, s)
    st = resolve("sph", [("t", {"spacing": s, "h": hs * s,
                                "background_pressure": form != "full"})])
    J = rest_jacobian(sc, st)
    x = ParticleSystem(sc, dict(st, dt_used=float("nan"))).parts.x
    waves = [(1, 0), (2, 0), (3, 0), (4, 0), (1, 1), (2, 2), (3, 3), (4, 4), (1, 2)]
    ks = 2 * np.pi * np.array(waves, float) / (n_side * s)
    want = D.omega_squared_nd("cubic_spline", hs, ks * s, 2, form, MED, spacing=s)
    scale = np.abs(want).max()
    for k, w2 in zip(ks, want):
        D_k, residual = solver_dynamical_matrix(J, x, k)
        assert residual < 1e-8
        want_matrix = D.dynamical_matrix("cubic_spline", hs, k * s, 2, form, MED) / s**2
        np.testing.assert_allclose(D_k, want_matrix, rtol=0, atol=1e-7 * scale)
        got = np.linalg.eigvalsh(0.5 * (D_k + D_k.conj().T))
        np.testing.assert_allclose(got, np.sort(w2), rtol=1e-6, atol=1e-7 * scale)
    if form == "full" and hs == 4 / 3:
        assert want[5, 1] < 0 and want[6, 1] < 0       # (2, 2), (3, 3): transverse unstable


@pytest.mark.parametrize("form", D.FORMULATIONS)
def test_nd_relation_matches_the_linearised_solver_on_a_periodic_cube(form):
    """As the square, on a periodic 6 x 6 x 6 lattice (cubic spline, h/s = 1.2), along the
    axis and the face and body diagonals."""
    n_side, s, hs = 6, 1e-3, 1.2
    sc = periodic_box(n_side, s, dim=3)
    st = resolve("sph", [("t", {"spacing": s, "h": hs * s,
                                "background_pressure": form != "full"})])
    J = rest_jacobian(sc, st)
    x = ParticleSystem(sc, dict(st, dt_used=float("nan"))).parts.x
    waves = [(1, 0, 0), (3, 0, 0), (1, 1, 0), (2, 2, 0), (1, 1, 1), (2, 2, 2), (1, 2, 0)]
    ks = 2 * np.pi * np.array(waves, float) / (n_side * s)
    want = D.omega_squared_nd("cubic_spline", hs, ks * s, 3, form, MED, spacing=s)
    scale = np.abs(want).max()
    for k, w2 in zip(ks, want):
        D_k, residual = solver_dynamical_matrix(J, x, k)
        assert residual < 1e-8
        got = np.linalg.eigvalsh(0.5 * (D_k + D_k.conj().T))
        np.testing.assert_allclose(got, np.sort(w2), rtol=1e-6, atol=1e-7 * scale)
