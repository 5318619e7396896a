"""Corrected SPH (kernel-gradient correction, sph.gradient_correction): convergence where plain
SPH does not converge, conservation, and the correction matrices of mirror ghosts."""
import numpy as np
import pytest

from sphbench import metrics
from sphbench import exact
from sphbench.methods.sph import solver
from sphbench.methods.sph.pairs.pair_loop import n_moments
from sphbench.methods.sph.pairs.reference import correction_numpy
from sphbench.scene import load_scene
from sphbench.settings import resolve

from sph_helpers import box_scene, sph_settings

SCENES = __import__("pathlib").Path(__file__).resolve().parents[1] / "studies" / "scenes"


def _standing_error(n, hs, cg):
    sc = load_scene(SCENES / "standing-mode-1d.toml")
    s = sc.length[0] / n
    st = resolve("sph", [("t", {"spacing": s, "h": hs * s, "background_pressure": True,
                                "gradient_correction": cg})])
    snap = solver.run(sc, st).snapshots[-1]
    f = snap.extra["kind"] == 0
    return metrics.rel_l2(snap.p[f], exact.pressure(sc, snap.x[f], snap.t))


def test_correction_makes_fixed_h_over_s_converge_in_1d():
    """At h/s = 1.2 plain SPH keeps a 6 % error at every resolution (the lattice's wave-speed
    error, tests/test_convergence.py); corrected, the long-wave speed is exact and the error
    falls at second order. Measured: 2.36e-3, 5.95e-4, 1.67e-4 at 50, 100, 200 particles
    (orders 1.99, 1.83); plain 6.21e-2, 6.41e-2, 6.46e-2."""
    errs = [_standing_error(n, 1.2, True) for n in (50, 100, 200)]
    plain = _standing_error(200, 1.2, False)
    orders = metrics.observed_order(np.array([1 / 50, 1 / 100, 1 / 200]), np.array(errs))
    assert errs[-1] < 2.5e-4
    assert np.all(orders > 1.6)
    assert plain > 0.05


@pytest.mark.parametrize("dim", [2, 3])
def test_correction_conserves_momentum_and_energy(dim):
    """(L_i + L_j) / 2 keeps the pair gradient antisymmetric, so on any arrangement the rates
    conserve momentum (sum m a = 0) and energy (sum m (du + v . a) = 0) to round-off. Full
    pressure: with background subtraction the momentum and energy equations use different
    pressures and energy is not conserved exactly, corrected or not."""
    from sphbench.methods.sph.kernels import Smoothing
    from sphbench.methods.sph.pairs.pair_list import pair_rates
    from sphbench.methods.sph.pairs.pair_loop import make_pair_loop
    from sphbench.methods.sph.terms import Terms
    rng = np.random.default_rng(3)
    side = {2: 14, 3: 7}[dim]
    g = np.meshgrid(*[np.arange(side)] * dim, indexing="ij")
    x = np.stack([a.ravel() for a in g], axis=1) * 1e-3 + rng.uniform(-3e-4, 3e-4, (side**dim, dim))
    v = rng.normal(0, 0.5, x.shape)
    rho = 1.0 + 0.01 * rng.standard_normal(len(x))
    p = 101325.0 * (1 + 0.01 * rng.standard_normal(len(x)))
    m = 1e-3 ** dim * (1 + 0.05 * rng.random(len(x)))
    kern = "cubic_spline"
    rhs = make_pair_loop(Terms(dim, kern, gradient_correction=True))
    drho, acc, du, _ = pair_rates(rhs, x, v, rho, p, m, len(x),
                                  smoothing=Smoothing.of(kern, dim, 1.4e-3), p0=0.0, gamma=1.4,
                                  alpha=0.0, beta=0.0, eta2=0.01)
    scale = np.sum(m[:, None] * np.abs(acc))
    assert np.max(np.abs(np.sum(m[:, None] * acc, axis=0))) < 1e-13 * scale
    work = np.sum(m * du) + np.sum(m[:, None] * v * acc)
    assert abs(work) < 1e-13 * np.sum(m * np.abs(du))


def test_mirror_ghosts_carry_the_reflected_correction():
    """A ghost's L is its source's, reflected (L_ab f_a f_b): the same as computing it from the
    ghost's own full neighbourhood in a wider image set."""
    sc = box_scene(2, walls="rigid", length=0.012)
    st = dict(sph_settings(background_pressure=True, gradient_correction=True, disorder=0.2))
    st["dt_used"] = st["dt"]
    sysm = solver.ParticleSystem(sc, st)
    P = sysm.parts
    sysm.evaluate(P.x, P.v, P.rho, P.u, 0.0)
    pl = sysm.plist
    lc = pl.cols[5]
    L_list = pl.rec[:, lc:lc + n_moments(2)]
    # a wider image set: every ghost within one support of the wall has a full neighbourhood
    gx, gv, gs = sysm.wall.ghosts(P.x, P.v, 2 * sysm.radius, 0.0)
    X = np.concatenate([P.x, gx])
    idx = np.concatenate([np.arange(P.n), gs])
    full = correction_numpy(X, P.rho[idx], P.m[idx], np.ones(len(X), bool),
                            kernel=st["kernel"], h=st["h"])
    # match list entries (positions) with the wide set
    key = {tuple(np.round(p / 1e-9).astype(np.int64)): k for k, p in enumerate(X)}
    checked = 0
    for k in range(pl.total):
        if pl.active[k]:
            continue
        j = key[tuple(np.round(pl.xs[k] / 1e-9).astype(np.int64))]
        Lf = full[j]
        got = np.array([[L_list[k, 0], L_list[k, 1]], [L_list[k, 1], L_list[k, 2]]])
        dist = np.min(np.minimum(pl.xs[k] - np.asarray(sc.lower),
                                 np.asarray(sc.upper) - pl.xs[k]))
        if dist > -sysm.radius:          # the wide set gives this ghost a full support
            assert np.allclose(got, Lf, rtol=0, atol=1e-10 * np.abs(Lf).max())
            checked += 1
    assert checked > 50


def test_correction_converges_in_2d_where_plain_sph_stalls():
    """Mode (1, 1) of the rigid 2-D box at h/s = 1.2 (studies/convergence-2d.toml, coarse
    end): corrected, second order; plain, a flat error (the full study: 2.5 % at 400^2)."""
    sc = load_scene(SCENES / "standing-mode-2d.toml")

    def err(n, cg):
        s = sc.length[0] / n
        st = resolve("sph", [("t", {"spacing": s, "h": 1.2 * s, "background_pressure": True,
                                    "gradient_correction": cg})])
        snap = solver.run(sc, st).snapshots[-1]
        f = snap.extra["kind"] == 0
        return metrics.rel_l2(snap.p[f], exact.pressure(sc, snap.x[f], snap.t))
    e = [err(n, True) for n in (25, 50)]
    plain = [err(n, False) for n in (25, 50)]
    assert np.log2(e[0] / e[1]) > 1.6
    assert e[1] < 0.2 * plain[1]
    assert np.log2(plain[0] / plain[1]) < 1.0
