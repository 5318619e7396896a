"""Kernels, neighbour search, EOS and the compiled right-hand side against numpy."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from sphbench import kernels as K
from sphbench.methods.sph.neighbours import brute_force_counts, neighbour_counts
from sphbench.methods.sph.rates import pair_rates
from sphbench.methods.sph.reference import rhs_numpy
from sphbench.methods.sph.rhs import make_rhs

SHELL = {1: 2.0, 2: 2 * math.pi, 3: 4 * math.pi}


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("name", list(K.KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_normalised(name, dim):
    h = 0.7
    R = K.support(name) * h
    breaks = [h, 2 * h, 3 * h][: int(K.support(name))]
    val = quad(lambda r: SHELL[dim] * r ** (dim - 1) * K.W(name, r, h, dim), 0, R,
               points=breaks, epsabs=1e-15, epsrel=1e-14, limit=200)[0]
    assert abs(val - 1.0) < 1e-10


@pytest.mark.parametrize("name", list(K.KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_compact_support_and_derivative(name, dim):
    h = 1.3
    R = K.support(name) * h
    r = np.linspace(R, 3 * R, 50)
    assert np.all(K.W(name, r, h, dim) == 0) and np.all(K.dWdr(name, r, h, dim) == 0)
    rr = np.linspace(0.05, R - 0.05, 200)
    eps = 1e-6
    fd = (K.W(name, rr + eps, h, dim) - K.W(name, rr - eps, h, dim)) / (2 * eps)
    assert np.max(np.abs(fd - K.dWdr(name, rr, h, dim))) < 1e-7 * np.max(np.abs(fd))
    # numba scalar forms agree with the numpy forms
    q = np.linspace(0, K.support(name) + 0.5, 97)
    kid = K.kernel_id(name)
    f = np.array([K.shape_f(kid, qi, dim) for qi in q])
    df = np.array([K.shape_df(kid, qi, dim) for qi in q])
    assert np.max(np.abs(f - K.f_numpy(name, q, dim))) <= 1e-14 * np.max(np.abs(f))
    assert np.max(np.abs(df - K.df_numpy(name, q, dim))) <= 1e-14 * np.max(np.abs(df))


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_cell_list_matches_brute_force(dim):
    rng = np.random.default_rng(dim)
    n = {1: 300, 2: 600, 3: 800}[dim]
    x = rng.random((n, dim)) * np.array([1.0, 0.7, 0.5][:dim])
    radius = 0.09
    assert np.array_equal(neighbour_counts(x, radius), brute_force_counts(x, radius))


def test_ideal_gas_eos_gives_standard_atmosphere():
    from sphbench.scene import Medium
    med = Medium(gamma=1.4, rho0=1.0, u0=253300.0)
    assert med.p0 == pytest.approx(0.4 * 253300.0, rel=1e-15)
    assert med.c == pytest.approx(math.sqrt(1.4 * med.p0 / 1.0), rel=1e-15)
    assert med.c == pytest.approx(376.627, abs=1e-3)
    assert med.impedance == pytest.approx(1.4 * med.p0 / med.c, rel=1e-14)


def _random_set(dim, n, seed):
    """Jittered lattice (so densities of neighbours are realistic) with random fields."""
    rng = np.random.default_rng(seed)
    side = int(round(n ** (1 / dim)))
    g = np.meshgrid(*[np.arange(side)] * dim, indexing="ij")
    x = np.stack([a.ravel() for a in g], axis=1) * 1e-3
    x = x + rng.uniform(-0.3e-3, 0.3e-3, x.shape)
    v = rng.normal(0, 0.5, x.shape)
    rho = 1.0 + 0.01 * rng.standard_normal(len(x))
    p = 101325.0 * (1 + 0.01 * rng.standard_normal(len(x)))
    m = 1e-3 ** dim * (1 + 0.05 * rng.random(len(x)))
    return x, v, rho, p, m


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("kernel", list(K.KERNELS))
@pytest.mark.parametrize("av,bg", [(False, False), (True, False), (False, True), (True, True)])
def test_compiled_rhs_matches_numpy(dim, kernel, av, bg):
    n = {1: 60, 2: 144, 3: 343}[dim]
    x, v, rho, p, m = _random_set(dim, n, seed=dim + 7)
    h = 1.4e-3
    gamma, p0 = 1.4, 101320.0
    c = np.sqrt(gamma * p / rho)
    n_active = n - n // 5          # the last fifth act as ghosts: neighbours only
    active = np.arange(n) < n_active
    alpha, beta = (1.0, 2.0) if av else (0.0, 0.0)
    rhs = make_rhs(dim, K.kernel_id(kernel), av, bg)
    got = pair_rates(rhs.serial, x, v, rho, p, m, n_active, h=h, kappa=K.support(kernel),
                     sig=K.sigma(kernel, dim), p0=p0, gamma=gamma, alpha=alpha, beta=beta,
                     eta2=0.01)[:3]
    # the threaded variant is a second compilation of the same code: checked where every
    # term is on or every optional term is off (compiling all 36 costs minutes on a cold cache)
    got_par = pair_rates(rhs.parallel, x, v, rho, p, m, n_active, h=h,
                         kappa=K.support(kernel), sig=K.sigma(kernel, dim), p0=p0, gamma=gamma,
                         alpha=alpha, beta=beta, eta2=0.01)[:3] \
        if av == bg else got
    ref = rhs_numpy(x, v, rho, p, c, m, active, kernel=kernel, h=h, p0=p0, alpha=alpha,
                    beta=beta, eta2=0.01, background_pressure=bg)
    for g, gp, r in zip(got, got_par, ref):
        scale = np.max(np.abs(r))
        assert scale > 0
        assert np.max(np.abs(g - r)) <= 1e-12 * scale
        assert np.max(np.abs(gp - r)) <= 1e-12 * scale


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_corrected_rhs_matches_numpy(dim):
    """Corrected SPH (kernel-gradient correction) against the dense numpy form, on a jittered
    lattice with ghosts; and its moment matrices make the gradient of a linear field exact."""
    from sphbench.methods.sph.reference import correction_numpy, pair_geometry
    kernel = "cubic_spline"
    n = {1: 60, 2: 144, 3: 343}[dim]
    x, v, rho, p, m = _random_set(dim, n, seed=dim + 17)
    h, gamma, p0 = 1.4e-3, 1.4, 101320.0
    c = np.sqrt(gamma * p / rho)
    n_active = n - n // 5
    active = np.arange(n) < n_active
    rhs = make_rhs(dim, K.kernel_id(kernel), False, True, True)
    got = pair_rates(rhs.serial, x, v, rho, p, m, n_active, h=h, kappa=K.support(kernel),
                     sig=K.sigma(kernel, dim), p0=p0, gamma=gamma, alpha=0.0, beta=0.0,
                     eta2=0.01)[:3]
    ref = rhs_numpy(x, v, rho, p, c, m, active, kernel=kernel, h=h, p0=p0, alpha=0.0,
                    beta=0.0, eta2=0.01, background_pressure=True, gradient_correction=True)
    plain = rhs_numpy(x, v, rho, p, c, m, active, kernel=kernel, h=h, p0=p0, alpha=0.0,
                      beta=0.0, eta2=0.01, background_pressure=True)
    for g, r, q in zip(got, ref, plain):
        scale = np.max(np.abs(r))
        assert np.max(np.abs(g - r)) <= 1e-11 * scale
        assert np.max(np.abs(q - r)) > 1e-3 * scale      # the correction does change the rates
    # sum_j V_j (f_j - f_i) L_i grad_i W_ij = grad f for linear f, at every active particle
    L = correction_numpy(x, rho, m, active, kernel=kernel, h=h)
    dx, _, gr = pair_geometry(x, kernel, h)
    grad = np.einsum("iab,ijb->ija", L, gr[:, :, None] * dx)
    a = np.arange(1, dim + 1) * 1e3
    f = x @ a
    est = np.einsum("j,ij,ija->ia", m / rho, f[None, :] - f[:, None], grad)
    assert np.max(np.abs(est[active] - a)) <= 1e-9 * np.max(np.abs(a))
