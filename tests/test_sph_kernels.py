"""Kernels, neighbour search, EOS and the compiled right-hand side against numpy."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from sphbench.methods.sph import kernels as K
from sphbench.methods.sph.pairs.cells import brute_force_counts, neighbour_counts
from sphbench.methods.sph.pairs.pair_list import pair_rates
from sphbench.methods.sph.pairs.pair_loop import make_pair_loop
from sphbench.methods.sph.pairs.reference import rhs_numpy
from sphbench.methods.sph.terms import Terms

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


# Each term is a separate inline function and the kernel another, so a covering set checks
# every path: each (viscosity, subtraction) combination with the cubic spline, every other
# kernel with both terms on, in each dimension; every case compiles its own variant (numba
# compile time is most of a cold run), so the full product is not repeated.
TERM_CASES = [(dim, kernel, av, bg)
              for dim in (1, 2, 3)
              for kernel in K.KERNELS
              for av, bg in ([(False, False), (True, False), (False, True), (True, True)]
                             if kernel == "cubic_spline" else [(True, True)])]


@pytest.mark.parametrize("dim,kernel,av,bg", TERM_CASES)
def test_compiled_rhs_matches_numpy(dim, kernel, av, bg):
    n = {1: 60, 2: 144, 3: 343}[dim]
    x, v, rho, p, m = _random_set(dim, n, seed=dim + 7)
    h = 1.4e-3
    gamma, p0 = 1.4, 101320.0
    c = np.sqrt(gamma * p / rho)
    n_active = n - n // 5          # the last fifth act as ghosts: neighbours only
    active = np.arange(n) < n_active
    alpha, beta = (1.0, 2.0) if av else (0.0, 0.0)
    rhs = make_pair_loop(Terms(dim, kernel, artificial_viscosity=av, background_pressure=bg))
    sm = K.Smoothing.of(kernel, dim, h)
    got = pair_rates(rhs.serial, x, v, rho, p, m, n_active, smoothing=sm, p0=p0, gamma=gamma,
                     alpha=alpha, beta=beta, eta2=0.01)[:3]
    # the threaded variant is a second compilation of the same code: checked once per
    # dimension, every term on
    got_par = pair_rates(rhs.parallel, x, v, rho, p, m, n_active, smoothing=sm, p0=p0,
                         gamma=gamma, alpha=alpha, beta=beta, eta2=0.01)[:3] \
        if av and bg and kernel == "cubic_spline" else got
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
    from sphbench.methods.sph.pairs.reference import correction_numpy, pair_geometry
    kernel = "cubic_spline"
    n = {1: 60, 2: 144, 3: 343}[dim]
    x, v, rho, p, m = _random_set(dim, n, seed=dim + 17)
    h, gamma, p0 = 1.4e-3, 1.4, 101320.0
    c = np.sqrt(gamma * p / rho)
    n_active = n - n // 5
    active = np.arange(n) < n_active
    rhs = make_pair_loop(Terms(dim, kernel, background_pressure=True, gradient_correction=True))
    got = pair_rates(rhs.serial, x, v, rho, p, m, n_active,
                     smoothing=K.Smoothing.of(kernel, dim, h), p0=p0, gamma=gamma, alpha=0.0,
                     beta=0.0, eta2=0.01)[:3]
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


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_each_term_matches_its_reference(dim):
    """Every compiled physics term of the pair loop, called on its own pair by pair, against
    the numpy reference function of the same name."""
    from sphbench.methods.sph.pairs import pair_loop as C
    from sphbench.methods.sph.pairs import reference as R
    n, kernel, h, p0, gamma = {1: 12, 2: 25, 3: 27}[dim], "cubic_spline", 1.4e-3, 101320.0, 1.4
    alpha, beta, eta2 = 1.0, 2.0, 0.01
    x, v, rho, p, m = _random_set(dim, n, seed=dim + 27)
    dx, r, g = R.pair_geometry(x, kernel, h)
    grad = g[:, :, None] * dx
    dv = v[:, None, :] - v[None, :, :]
    vdotx = np.sum(dv * dx, axis=-1)
    vdotg = np.sum(dv * grad, axis=-1)
    c = R.sound_speed(gamma, p, rho)
    L = R.correction_numpy(x, rho, m, np.ones(n, bool), kernel=kernel, h=h)
    # the compiled L storage: symmetric entries (00), (00 01 11), (00 01 02 11 12 22)
    ent = [(a, b) for a in range(dim) for b in range(a, dim)]
    rec = np.array([[Li[a, b] for a, b in ent] for Li in L])
    li_order = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]  # corrected_gradient reads li so

    P_mom, P_full = R.pressure_terms(p, rho, p0, True)
    for i in range(n):
        assert C.pressure_term(p[i], rho[i]) == pytest.approx(P_full[i], rel=1e-15)
        assert C.background_subtracted_pressure_term(p[i], p0, rho[i]) \
            == pytest.approx(P_mom[i], rel=1e-12, abs=1e-12 * abs(P_full[i]))
        assert C.sound_speed(gamma, p[i], rho[i]) == pytest.approx(c[i], rel=1e-15)

    visc_ref = R.artificial_viscosity(vdotx, r, c, rho, h=h, alpha=alpha, beta=beta, eta2=eta2)
    cgrad_ref = R.corrected_gradient(L, grad)
    pe = P_full[:, None] + P_full[None, :] + visc_ref
    pij = P_mom[:, None] + P_mom[None, :] + visc_ref
    sums = {k: np.zeros(n) for k in ("drho", "du")}
    acc = np.zeros((n, dim))
    pad = lambda a: list(a) + [0.0] * (3 - len(a))          # noqa: E731 (x, y, z, zero beyond)
    gfac = K.sigma(kernel, dim) / h ** (dim + 1)
    for i in range(n):
        li = tuple(L[i][a, b] if max(a, b) < dim else 0.0 for a, b in li_order)
        for j in range(n):
            if j == i:
                continue
            d0, d1, d2 = pad(dx[i, j])
            _, _, _, r2 = C.separation(x, j, *pad(x[i]), dim)
            assert r2 == pytest.approx(r[i, j] ** 2, rel=1e-14)
            gij = C.kernel_gradient(K.kernel_id(kernel), dim, gfac, 1.0 / h, r[i, j])
            assert gij == pytest.approx(g[i, j], rel=1e-12, abs=1e-12 * np.abs(g).max())
            visc = C.artificial_viscosity(vdotx[i, j], r[i, j] ** 2, h, eta2 * h * h, alpha, beta,
                                          c[i], c[j], rho[i], rho[j])
            assert visc == pytest.approx(visc_ref[i, j], rel=1e-12, abs=1e-300)
            e = C.corrected_gradient(gij, d0, d1, d2, li, rec, j, 0, dim)
            np.testing.assert_allclose(e[:dim], cgrad_ref[i, j], rtol=1e-12,
                                       atol=1e-12 * np.abs(cgrad_ref[i, j]).max())
            to_i, to_j = C.continuity(vdotg[i, j], m[i], m[j])
            assert to_j == pytest.approx(m[i] * vdotg[j, i], rel=1e-12)
            sums["drho"][i] += to_i
            to_i, to_j = C.energy(pe[i, j], vdotg[i, j], m[i], m[j])
            assert to_j == pytest.approx(0.5 * m[i] * pe[j, i] * vdotg[j, i], rel=1e-12)
            sums["du"][i] += to_i
            f = C.momentum(pij[i, j], gij, d0, d1, d2)[:dim]
            fc = C.momentum_corrected(pij[i, j], *pad(grad[i, j]))[:dim]
            np.testing.assert_allclose(f, fc, rtol=1e-12, atol=1e-300)
            acc[i] -= m[j] * np.asarray(f)
    np.testing.assert_allclose(sums["drho"], R.continuity(m, vdotg), rtol=1e-12,
                               atol=1e-12 * np.abs(R.continuity(m, vdotg)).max())
    np.testing.assert_allclose(sums["du"], R.energy(m, pe, vdotg), rtol=1e-12,
                               atol=1e-12 * np.abs(R.energy(m, pe, vdotg)).max())
    ref_acc = R.momentum(m, pij, grad)
    np.testing.assert_allclose(acc, ref_acc, rtol=1e-12, atol=1e-12 * np.abs(ref_acc).max())


def test_artificial_stress_matches_numpy():
    """Monaghan's artificial stress (2-D, cubic spline, with subtraction: the variant the
    suction runs use) against the dense numpy form, on a set with about half its particles in
    tension (p < p0); its pair functions one by one against the reference; and the term does
    change the rates."""
    from sphbench.methods.sph.pairs import pair_loop as C
    from sphbench.methods.sph.pairs import reference as R
    dim, kernel, n = 2, "cubic_spline", 144
    x, v, rho, p, m = _random_set(dim, n, seed=37)
    h, gamma, p0, dp = 1.0e-3, 1.4, 101325.0, 1e-3
    assert 0.2 < np.mean(p < p0) < 0.8
    c = np.sqrt(gamma * p / rho)
    n_active = n - n // 5
    active = np.arange(n) < n_active
    stress = (0.3, 4.0, dp)
    rhs = make_pair_loop(Terms(dim, kernel, background_pressure=True, artificial_stress=True))
    sm = K.Smoothing.of(kernel, dim, h)
    got = pair_rates(rhs.serial, x, v, rho, p, m, n_active, smoothing=sm, p0=p0, gamma=gamma,
                     alpha=0.0, beta=0.0, eta2=0.01, stress=stress)[:3]
    kw = dict(kernel=kernel, h=h, p0=p0, alpha=0.0, beta=0.0, eta2=0.01,
              background_pressure=True)
    ref = rhs_numpy(x, v, rho, p, c, m, active, stress=stress, **kw)
    plain = rhs_numpy(x, v, rho, p, c, m, active, **kw)
    for g, r, q in zip(got, ref, plain):
        scale = np.max(np.abs(r))
        assert np.max(np.abs(g - r)) <= 1e-12 * scale
    assert np.max(np.abs(got[1] - plain[1])) > 1e-3 * np.max(np.abs(plain[1]))
    # pair by pair
    P_mom, _ = R.pressure_terms(p, rho, p0, True)
    _, r, _ = R.pair_geometry(x, kernel, h)
    rs_ref = R.artificial_stress(P_mom, r, kernel=kernel, h=h, dim=dim, eps=0.3, n=4.0, dp=dp)
    inv_fdp = 1.0 / K.shape_f(K.kernel_id(kernel), dp / h, dim)
    for i in range(0, n, 7):
        ri = C.stress_coefficient(0.3, P_mom[i])
        assert ri == pytest.approx(0.3 * max(-P_mom[i], 0.0), rel=1e-15, abs=1e-300)
        for j in range(n):
            if j != i and r[i, j] < 2 * h:
                got_ij = C.artificial_stress(ri, C.stress_coefficient(0.3, P_mom[j]),
                                             K.kernel_id(kernel), r[i, j] / h, dim, inv_fdp, 4.0)
                assert got_ij == pytest.approx(rs_ref[i, j], rel=1e-12, abs=1e-300)
