"""The exact mode-series solution of linear acoustics in a rigid / periodic box
(sphbench.exact.modal) against independent solutions: d'Alembert (1-D, with images for the
walls), the 2-D free field by Hankel transform (and its images), the 3-D radial d'Alembert
solution, the closed-form standing mode; plus the wall conditions, the wave equation, energy
conservation and the mode-count criterion."""
import warnings

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss
from scipy.special import j0, j1

from sphbench import exact
from sphbench.exact import modal
from sphbench.methods import exact as exact_method
from sphbench.scene import scene_from_dict

# Hand-made scenes here are formula and scheme checks (some with a slow gas or a large
# amplitude to keep numbers simple); the nonlinearity estimate rightly warns about them.
pytestmark = pytest.mark.filterwarnings("ignore::sphbench.errors.SceneWarning")

GAMMA = 1.4
PAPER_C = 376.63
PAPER_SNAPS = (0.053e-3, 0.1e-3, 0.2e-3, 0.4e-3)


def scene(dim, profile, center, width, amplitude, upper=None, walls="rigid", c=1.0, rho0=1.2,
          mode=None, t_end=1.0, probes=(), lines=()):
    upper = upper or [1.0 + 0.25 * a for a in range(dim)]
    ini = {"profile": profile}
    if profile == "standing_mode":
        ini.update(mode=list(mode), amplitude=amplitude)
    else:
        ini.update(center=list(center), width=width, amplitude=amplitude)
    if isinstance(walls, str):
        walls = {f"{a}_{e}": walls for a in "xyz"[:dim] for e in ("lower", "upper")}
    return scene_from_dict({
        "scene": {"name": "box", "dim": dim},
        "domain": {"lower": [0.0] * dim, "upper": list(upper)},
        "medium": {"gamma": GAMMA, "rho0": rho0, "u0": c ** 2 / (GAMMA * (GAMMA - 1))},
        "initial": ini, "walls": walls, "time": {"end": t_end},
        "record": {"probes": [list(p) for p in probes], "lines": list(lines)}})


def paper_pulse(profile="gaussian_velocity"):
    """The paper's 2-D pulse: 0.1875 m square, centre 0.09375 m, width 0.013 m, c = 376.63."""
    amp = [0.2, 0.2] if profile == "gaussian_velocity" else 100.0
    return scene(2, profile, [0.09375] * 2, 0.013, amp, upper=[0.1875] * 2, c=PAPER_C,
                 t_end=0.4e-3)


def cell_grid(sol, n):
    return [ax.lower + (np.arange(n) + 0.5) * ax.length / n for ax in sol.axes]


def flat(coords):
    mesh = np.meshgrid(*coords, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


# --------------------------------------------------------------------------- 1-D d'Alembert

def dalembert(x, t, c, rho0, P, V):
    """1-D solution from the (extended) initial data P(x), V(x): Riemann invariants."""
    a, b = x - c * t, x + c * t
    p = 0.5 * (P(a) + P(b)) + 0.5 * rho0 * c * (V(a) - V(b))
    v = 0.5 * (V(a) + V(b)) + 0.5 * (P(a) - P(b)) / (rho0 * c)
    return p, v


def images_1d(x0, w, L, walls, amp_p, amp_v, n=12):
    """Initial data extended over the line: rigid walls mirror p evenly and v oddly
    (period 2L), periodic walls repeat with period L."""
    g = lambda x, c0: np.exp(-((x - c0) / w) ** 2)

    def P(x):
        if walls == "periodic":
            return amp_p * sum(g(x, x0 + m * L) for m in range(-n, n + 1))
        return amp_p * sum(g(x, x0 + 2 * m * L) + g(x, -x0 + 2 * m * L) for m in range(-n, n + 1))

    def V(x):
        if walls == "periodic":
            return amp_v * sum(g(x, x0 + m * L) for m in range(-n, n + 1))
        return amp_v * sum(g(x, x0 + 2 * m * L) - g(x, -x0 + 2 * m * L) for m in range(-n, n + 1))
    return P, V


@pytest.mark.parametrize("profile", ["gaussian_pressure", "gaussian_velocity"])
def test_1d_free_field_before_the_walls_is_dalembert(profile):
    amp = 3.0 if profile == "gaussian_pressure" else [0.7]
    sc = scene(1, profile, [0.4], 0.03, amp)
    sol = modal.from_scene(sc)
    c, rho0 = sc.medium.c, sc.medium.rho0
    ap, av = (3.0, 0.0) if profile == "gaussian_pressure" else (0.0, 0.7)
    g = lambda x: np.exp(-((x - 0.4) / 0.03) ** 2)
    x = np.linspace(0.0, 1.0, 2001)
    for t in (0.0, 0.05, 0.13):
        p, v = dalembert(x, t, c, rho0, lambda s: ap * g(s), lambda s: av * g(s))
        scale = np.abs(p).max() + rho0 * c * np.abs(v).max()
        assert np.abs(sol.pressure(x, t) - p).max() < 1e-12 * scale
        assert np.abs(sol.velocity(x, t)[:, 0] - v).max() < 1e-12 * scale / (rho0 * c)
        # the dispatcher in sphbench.exact gives the same numbers
        assert exact.kind(sc) == "box_modal"
        np.testing.assert_allclose(exact.pressure(sc, x, t), sol.pressure(x, t), rtol=0,
                                   atol=1e-15 * scale)


@pytest.mark.parametrize("walls", ["rigid", "periodic"])
def test_1d_reflections_are_the_method_of_images(walls):
    """Many transits later: rigid walls = even/odd mirror images, periodic = repetitions."""
    L, x0, w = 1.0, 0.3, 0.04
    sc = scene(1, "gaussian_velocity", [x0], w, [0.5], upper=[L], walls=walls)
    sol = modal.from_scene(sc)
    c, rho0 = sc.medium.c, sc.medium.rho0
    P, V = images_1d(x0, w, L, walls, 0.0, 0.5)
    x = np.linspace(0.0, L, 1501)
    for t in (0.45, 1.37, 3.71):
        p, v = dalembert(x, t, c, rho0, P, V)
        scale = rho0 * c * 0.5
        assert np.abs(sol.pressure(x, t) - p).max() < 1e-12 * scale
        assert np.abs(sol.velocity(x, t)[:, 0] - v).max() < 1e-12 * 0.5
    # the same with a pressure pulse
    sc = scene(1, "gaussian_pressure", [x0], w, 2.0, upper=[L], walls=walls)
    sol = modal.from_scene(sc)
    P, V = images_1d(x0, w, L, walls, 2.0, 0.0)
    p, v = dalembert(x, 2.9, c, rho0, P, V)
    assert np.abs(sol.pressure(x, 2.9) - p).max() < 1e-12 * 2.0


# --------------------------------------------------------------------------- 2-D free field

_KQ, _WQ = leggauss(1000)          # converged: 600 and 3000 nodes agree to 1e-13


def hankel(kind, r, t, c, w, amp, rho0=1.0):
    """Free-field 2-D solutions for a Gaussian, by Hankel transform (G = w^2/2 e^{-k^2w^2/4}).

    'p_of_p'  p for p0 = amp exp(-r^2/w^2), v0 = 0:   amp int k G J0(kr) cos(ckt) dk
    'v_of_p'  radial v for the same:                  amp/(rho0 c) int k G J1(kr) sin(ckt) dk
    'p_of_v'  p for v0 = a exp(-r^2/w^2), per unit (a . r_hat):
                                                      rho0 c int k G J1(kr) sin(ckt) dk
    """
    K = 14.0 / w                                   # exp(-K^2 w^2 / 4) = e^-49
    k, wq = 0.5 * K * (_KQ + 1.0), 0.5 * K * _WQ
    G = 0.5 * w ** 2 * np.exp(-0.25 * (k * w) ** 2)
    kr = np.outer(np.asarray(r, float), k)
    if kind == "p_of_p":
        return amp * (j0(kr) * (k * G * np.cos(c * k * t))) @ wq
    if kind == "v_of_p":
        return amp / (rho0 * c) * (j1(kr) * (k * G * np.sin(c * k * t))) @ wq
    return rho0 * c * (j1(kr) * (k * G * np.sin(c * k * t))) @ wq


def test_2d_pressure_pulse_is_the_free_field_hankel_solution_before_the_walls():
    center, w = np.array([0.5, 0.6]), 0.05
    sc = scene(2, "gaussian_pressure", center, w, 4.0)
    sol = modal.from_scene(sc)
    c, rho0 = sc.medium.c, sc.medium.rho0
    rng = np.random.default_rng(0)
    x = center + rng.uniform(-0.45, 0.45, (3000, 2))
    d = x - center
    r = np.hypot(d[:, 0], d[:, 1])
    for t in (0.0, 0.1, 0.2):
        p_ref = hankel("p_of_p", r, t, c, w, 4.0)
        assert np.abs(sol.pressure(x, t) - p_ref).max() < 1e-8 * np.abs(p_ref).max()
        vr = hankel("v_of_p", r, t, c, w, 4.0, rho0)
        v_ref = vr[:, None] * d / np.maximum(r, 1e-300)[:, None]
        assert np.abs(sol.velocity(x, t) - v_ref).max() < 1e-8 * max(np.abs(vr).max(), 1e-300) \
            or t == 0.0 and np.abs(sol.velocity(x, t)).max() < 1e-14


def test_paper_pulse_is_the_free_field_solution_until_the_front_reaches_a_wall():
    sc = paper_pulse()
    sol = exact.modal_solution(sc)
    t = PAPER_SNAPS[0]
    # the whole box on a 60 x 60 grid, and 2000 random points
    x = np.concatenate([flat(cell_grid(sol, 60)),
                        np.random.default_rng(8).uniform(0.0, 0.1875, (2000, 2))])
    d = x - 0.09375
    r = np.hypot(d[:, 0], d[:, 1])
    a_dot_rhat = (d @ np.array([0.2, 0.2])) / np.maximum(r, 1e-300)
    p_ref = a_dot_rhat * hankel("p_of_v", r, t, PAPER_C, 0.013, None, sc.medium.rho0)
    p = sol.pressure(x, t)
    assert np.abs(p - p_ref).max() < 1e-8 * np.abs(p_ref).max()
    # the dispatcher and the tensor-grid evaluation give the same numbers
    coords = cell_grid(sol, 60)
    np.testing.assert_allclose(exact.pressure(sc, x[:3600], t),
                               sol.pressure_grid(coords, t).ravel(), rtol=0,
                               atol=1e-13 * np.abs(p).max())


def test_paper_pulse_at_every_snapshot_is_the_sum_of_its_free_field_images():
    """Rigid walls mirror the pulse: images at (+-x0 + 2 m L, +-y0 + 2 n L), the velocity's
    normal component flipped at each mirror; each image is a Hankel free-field solution."""
    sc = paper_pulse()
    sol = exact.modal_solution(sc)
    L, x0, w, a = 0.1875, 0.09375, 0.013, np.array([0.2, 0.2])
    x = np.concatenate([flat(cell_grid(sol, 40)), np.random.default_rng(9).uniform(0, L, (800, 2))])
    for t in PAPER_SNAPS:
        reach = PAPER_C * t + 10 * w
        ref = np.zeros(len(x))
        for m in range(-2, 3):
            for n in range(-2, 3):
                for sx in (1, -1):
                    for sy in (1, -1):
                        d = x - np.array([sx * x0 + 2 * m * L, sy * x0 + 2 * n * L])
                        r = np.hypot(d[:, 0], d[:, 1])
                        near = r < reach
                        if near.any():
                            ref[near] += (d[near] @ (a * [sx, sy])) / r[near] * hankel(
                                "p_of_v", r[near], t, PAPER_C, w, None, sc.medium.rho0)
        assert np.abs(sol.pressure(x, t) - ref).max() < 1e-10 * np.abs(ref).max()


def test_2d_reflections_and_periodic_axis_are_sums_of_free_field_images():
    """x periodic, y rigid: p = sum over images (x + m Lx, +-y0 + 2 n Ly) of the free field."""
    Lx, Ly, x0, y0, w = 1.0, 0.8, 0.55, 0.3, 0.05
    walls = {"x_lower": "periodic", "x_upper": "periodic", "y_lower": "rigid", "y_upper": "rigid"}
    sc = scene(2, "gaussian_pressure", [x0, y0], w, 1.0, upper=[Lx, Ly], walls=walls)
    sol = modal.from_scene(sc)
    assert sol.axes[0].periodic and not sol.axes[1].periodic and sol.modes[0] % 2 == 1
    rng = np.random.default_rng(1)
    x = rng.uniform(0.0, 1.0, (800, 2)) * [Lx, Ly]
    t = 0.9
    reach = sc.medium.c * t + 10 * w
    ref = np.zeros(len(x))
    for m in range(-3, 4):
        for n in range(-3, 4):
            for yc in (y0 + 2 * n * Ly, -y0 + 2 * n * Ly):
                r = np.hypot(x[:, 0] - (x0 + m * Lx), x[:, 1] - yc)
                near = r < reach
                if near.any():
                    ref[near] += hankel("p_of_p", r[near], t, sc.medium.c, w, 1.0)
    assert np.abs(sol.pressure(x, t) - ref).max() < 1e-8 * np.abs(ref).max()


def test_3d_pressure_pulse_is_the_radial_dalembert_solution():
    """r p = ((r - ct) g(r - ct) + (r + ct) g(r + ct)) / 2 for p0 = A g(r), v0 = 0."""
    center, w, amp = np.array([0.5, 0.5, 0.55]), 0.08, 2.0
    sc = scene(3, "gaussian_pressure", center, w, amp, upper=[1.0, 1.0, 1.1])
    sol = modal.from_scene(sc)
    rng = np.random.default_rng(2)
    d = rng.uniform(-1.0, 1.0, (1500, 3))
    d = d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(0.01, 0.35, (1500, 1))
    r = np.linalg.norm(d, axis=1)
    for t in (0.07, 0.15):
        ct = sc.medium.c * t
        ref = amp / (2 * r) * ((r - ct) * np.exp(-((r - ct) / w) ** 2)
                               + (r + ct) * np.exp(-((r + ct) / w) ** 2))
        assert np.abs(sol.pressure(center + d, t) - ref).max() < 1e-9 * np.abs(ref).max()


# --------------------------------------------------------------------------- walls, PDE

def one_sided_derivative(f, x0, e, h):
    """4th-order one-sided first derivative of f at x0 along e (pointing into the domain)."""
    c = np.array([-25.0, 48.0, -36.0, 16.0, -3.0]) / (12 * h)
    return sum(ci * f(x0 + i * h * e) for i, ci in enumerate(c))


def test_rigid_walls_see_zero_normal_derivative_and_zero_normal_velocity():
    sc = scene(2, "gaussian_velocity", [0.35, 0.8], 0.06, [0.3, -0.2])
    sol = modal.from_scene(sc)
    t = 0.55                                              # the pulse is on the walls
    s = np.linspace(0.01, 0.99, 200)
    grad_scale = np.abs(sol.pressure_gradient(flat(cell_grid(sol, 200)), t)).max()
    h = 1e-5
    for axis, L in ((0, 1.0), (1, 1.25)):
        for end, inward in ((0.0, 1.0), (L, -1.0)):
            wall = np.zeros((200, 2))
            wall[:, axis] = end
            wall[:, 1 - axis] = s * (1.25 if axis == 0 else 1.0)
            e = np.zeros(2)
            e[axis] = inward
            fd = one_sided_derivative(lambda xx: sol.pressure(xx, t), wall, e, h)
            assert np.abs(fd).max() < 1e-8 * grad_scale
            assert np.abs(sol.pressure_gradient(wall, t)[:, axis]).max() < 1e-12 * grad_scale
            assert np.abs(sol.velocity(wall, t)[:, axis]).max() < 1e-12 * 0.3


@pytest.mark.parametrize("dim,walls", [(2, "mixed"), (3, "rigid")])
def test_wave_equation_euler_and_continuity_hold(dim, walls):
    if walls == "mixed":
        walls = {"x_lower": "periodic", "x_upper": "periodic", "y_lower": "rigid",
                 "y_upper": "rigid"}
    # width 0.07: the pulse is negligible (< e^-40) on the walls, so the data are compatible
    sc = scene(dim, "gaussian_velocity", [0.45, 0.6, 0.5][:dim], 0.07, [0.4, -0.3, 0.2][:dim],
               walls=walls)
    sol = modal.from_scene(sc)
    c, rho0 = sc.medium.c, sc.medium.rho0
    rng = np.random.default_rng(3)
    x = rng.uniform(0.1, 0.9, (60, dim))
    t, h = 0.41, 2e-3
    w5 = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0              # 4th-order first derivative
    w2 = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0          # 4th-order second derivative
    off = np.arange(-2, 3)
    p = lambda xx, tt: sol.pressure(xx, tt)
    p_t = sum(wi * p(x, t + o * h) for wi, o in zip(w5, off)) / h
    p_tt = sum(wi * p(x, t + o * h) for wi, o in zip(w2, off)) / h ** 2
    lap = sum(sum(wi * p(x + o * h * e, t) for wi, o in zip(w2, off)) / h ** 2 for e in np.eye(dim))
    grad = np.stack([sum(wi * p(x + o * h * e, t) for wi, o in zip(w5, off)) / h
                     for e in np.eye(dim)], 1)
    v_t = sum(wi * sol.velocity(x, t + o * h) for wi, o in zip(w5, off)) / h
    div = sum(sum(wi * sol.velocity(x + o * h * e, t)[:, a] for wi, o in zip(w5, off)) / h
              for a, e in enumerate(np.eye(dim)))
    assert np.abs(p_tt - c ** 2 * lap).max() < 1e-6 * c ** 2 * np.abs(lap).max()
    assert np.abs(rho0 * v_t + grad).max() < 1e-6 * np.abs(grad).max()
    assert np.abs(p_t + rho0 * c ** 2 * div).max() < 1e-6 * np.abs(p_t).max()
    # the initial state is the scene's
    v0, p0 = sc.initial.fields(x, sc)
    np.testing.assert_allclose(sol.velocity(x, 0.0), v0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(sol.pressure(x, 0.0), p0, rtol=0, atol=1e-14)


def test_vortical_part_of_the_initial_velocity_stays_and_is_divergence_free():
    sc = scene(2, "gaussian_velocity", [0.5, 0.6], 0.08, [0.3, 0.1])
    sol = modal.from_scene(sc)
    rng = np.random.default_rng(5)
    x = rng.uniform(0.2, 0.8, (40, 2))
    vort = sol.velocity(x, 0.0, part="vortical")
    np.testing.assert_allclose(sol.velocity(x, 0.77, part="vortical"), vort, atol=1e-16)
    np.testing.assert_allclose(sol.velocity(x, 0.77, part="potential")
                               + vort, sol.velocity(x, 0.77), atol=1e-14)
    h = 1e-4
    div = sum((sol.velocity(x + h * e, 0.0, part="vortical")[:, a]
               - sol.velocity(x - h * e, 0.0, part="vortical")[:, a]) / (2 * h)
              for a, e in enumerate(np.eye(2)))
    grad_scale = 0.3 / 0.08
    assert np.abs(div).max() < 1e-6 * grad_scale and np.abs(vort).max() > 0.01
    # in 2-D free space half of a Gaussian velocity's energy is vortical; the split is not
    # local (the free-space parts fall off like dipole fields), so a box of size L changes
    # the fraction by O((w / L)^2): halving w quarters the deviation
    dev = []
    for width in (0.08, 0.04):
        s2 = modal.from_scene(scene(2, "gaussian_velocity", [0.5, 0.6], width, [0.3, 0.1]))
        dev.append(s2.energy_parts(0.0)["kinetic_vortical"] / s2.energy(0.0) - 0.5)
    assert abs(dev[0]) < 0.02 and dev[0] / dev[1] == pytest.approx(4.0, rel=0.02)


# --------------------------------------------------------------------------- energy

def sampled_energy(sol, t, n):
    coords = cell_grid(sol, n)
    p = sol.pressure_grid(coords, t)
    v = sol.velocity_grid(coords, t)
    cell = np.prod([ax.length / n for ax in sol.axes])
    return cell * float(np.sum(p ** 2 / (2 * sol.rho0 * sol.c ** 2)
                               + 0.5 * sol.rho0 * np.sum(v ** 2, axis=-1)))


@pytest.mark.parametrize("which", ["paper", "mixed"])
def test_energy_is_conserved(which):
    if which == "paper":
        sc = paper_pulse()
        times = (0.0,) + PAPER_SNAPS
    else:
        walls = {"x_lower": "periodic", "x_upper": "periodic", "y_lower": "rigid",
                 "y_upper": "rigid"}
        sc = scene(2, "gaussian_pressure", [0.5, 0.45], 0.06, 5.0, walls=walls)
        times = (0.0, 0.3, 1.1, 2.7)
    sol = modal.from_scene(sc)
    e_modal = np.array([sol.energy(t) for t in times])
    e_grid = np.array([sampled_energy(sol, t, 256) for t in times])
    e0 = e_modal[0]
    assert np.abs(e_modal - e0).max() < 1e-12 * e0
    assert np.abs(e_grid - e0).max() < 1e-12 * e0
    assert exact.energy(sc, times[-1]) == pytest.approx(e0, rel=1e-13)
    # and it is the initial energy of the scene's fields, by direct quadrature
    x = flat(cell_grid(sol, 256))
    v0, p0 = sc.initial.fields(x, sc)
    cell = np.prod([ax.length / 256 for ax in sol.axes])
    e_init = cell * np.sum(p0 ** 2 / (2 * sol.rho0 * sol.c ** 2)
                           + 0.5 * sol.rho0 * np.sum(v0 ** 2, axis=1))
    assert e0 == pytest.approx(e_init, rel=1e-12)


# --------------------------------------------------------------------------- mode counts

def test_mode_count_is_chosen_from_the_spectral_decay_and_is_converged():
    sol = modal.from_scene(paper_pulse())
    assert sol.converged and sol.tail < 1e-14
    assert sol.modes == (52, 52)                       # k w = 52 pi / 0.1875 * 0.013 = 11.3
    # doubling every count changes nothing beyond rounding, at every snapshot ...
    conv = modal.convergence(sol, PAPER_SNAPS, n=96)
    assert conv["modes_ref"] == (104, 104)
    assert conv["p"] < 1e-12 and conv["v"] < 1e-12
    # ... while fewer modes do change the field: the count is not needlessly large
    assert modal.convergence(sol.with_modes(44), PAPER_SNAPS[1:2], n=96)["p"] > 1e-11
    assert modal.convergence(sol.with_modes(26), PAPER_SNAPS[1:2], n=96)["p"] > 1e-4
    # the count scales like 1 / width (a wider pulse is still negligible on the walls)
    wide = modal.from_scene(scene(2, "gaussian_pressure", [0.5, 0.6], 0.08, 1.0))
    narrow = modal.from_scene(scene(2, "gaussian_pressure", [0.5, 0.6], 0.02, 1.0))
    assert wide.converged and narrow.converged
    assert 3.5 < narrow.modes[0] / wide.modes[0] < 4.5
    assert modal.convergence(narrow, 0.3, n=80)["p"] < 1e-12


def test_data_not_smooth_at_a_wall_are_reported_as_not_converged():
    # a Gaussian cut by the wall: its even extension has a kink, coefficients fall like 1/n^2
    sc = scene(1, "gaussian_pressure", [0.1], 0.05, 1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sol = modal.from_scene(sc, max_modes=512)
    assert not sol.converged and sol.modes[0] == 512
    assert any("not converged" in str(w.message) for w in caught)


def test_quadrature_of_arbitrary_data_agrees_with_the_closed_form_coefficients():
    center, w, a = np.array([0.4, 0.7]), 0.07, np.array([0.25, -0.15])
    sc = scene(2, "gaussian_velocity", center, w, list(a))
    closed = modal.from_scene(sc)
    g = lambda x: np.exp(-np.sum(((x - center) / w) ** 2, axis=1))
    quad = modal.from_functions([0, 0], [1.0, 1.25], sc.medium.c, sc.medium.rho0,
                                v0=lambda x: g(x)[:, None] * a, modes=closed.modes)
    scale = np.abs(closed.B).max()
    assert np.abs(quad.B - closed.B).max() < 1e-12 * scale
    auto = modal.from_functions([0, 0], [1.0, 1.25], sc.medium.c, sc.medium.rho0,
                                v0=lambda x: g(x)[:, None] * a)
    assert auto.converged and abs(auto.modes[0] - closed.modes[0]) <= 4
    x = np.random.default_rng(6).uniform(0, 1, (300, 2))
    np.testing.assert_allclose(auto.pressure(x, 0.6), closed.pressure(x, 0.6), rtol=0,
                               atol=1e-12 * np.abs(closed.pressure(x, 0.6)).max())


def test_uniform_mode_grows_linearly_when_p_t_has_a_mean():
    L, c, rho0 = 2.0, 1.5, 1.1
    k = 2 * np.pi / L
    sol = modal.from_functions([0.0], [L], c, rho0, p0=lambda x: np.zeros(len(x)),
                               pt0=lambda x: 0.3 + np.cos(k * x[:, 0]))
    x = np.linspace(0.0, L, 101)
    for t in (0.0, 0.4, 3.3):
        expected = 0.3 * t + np.cos(k * x) * np.sin(c * k * t) / (c * k)
        np.testing.assert_allclose(sol.pressure(x, t), expected, rtol=0, atol=1e-13)
        # the velocity is the potential one: v_t = -p_x / rho0, and v(0) is consistent with
        # p_t(0) = -rho0 c^2 v_x: v = -sin(kx) cos(ckt) / (rho0 c^2 k)
        v = -np.sin(k * x) * np.cos(c * k * t) / (rho0 * c ** 2 * k)
        np.testing.assert_allclose(sol.velocity(x, t)[:, 0], v, rtol=0, atol=1e-13)


# --------------------------------------------------------------------------- standing mode

@pytest.mark.parametrize("dim,mode,walls", [(1, (3,), "rigid"), (2, (2, 1), "rigid"),
                                            (3, (1, 2, 1), "rigid"), (2, (2, 4), "periodic")])
def test_standing_mode_closed_form_equals_the_mode_series(dim, mode, walls):
    sc = scene(dim, "standing_mode", None, None, 1.5, mode=mode, walls=walls)
    sol = modal.from_scene(sc)                     # quadrature of the scene's own fields
    assert sol.converged
    rng = np.random.default_rng(7)
    x = rng.uniform(0.0, 1.0, (200, dim)) * np.array(sc.length)
    for t in (0.0, 0.37, 2.9):
        np.testing.assert_allclose(sol.pressure(x, t), exact.standing_mode_pressure(x, t, sc),
                                   rtol=0, atol=1e-12 * 1.5)
        np.testing.assert_allclose(sol.velocity(x, t), exact.standing_mode_velocity(x, t, sc),
                                   rtol=0, atol=1e-12 * 1.5 / sc.medium.impedance)
    assert sol.energy(1.3) == pytest.approx(exact.energy(sc, 0.0), rel=1e-12)


# --------------------------------------------------------------------------- run / probes

def test_run_samples_snapshots_lines_and_probes(tmp_path):
    probes = ((0.3, 0.4), (0.5, 0.6), (0.0, 1.25))
    lines = ({"start": [0.0, 0.6], "end": [1.0, 0.6], "n": 51},)
    sc = scene(2, "gaussian_velocity", [0.5, 0.6], 0.08, [0.3, 0.1], probes=probes, lines=lines,
               t_end=2.0)
    sc = scene_from_dict({**sc.raw, "record": {**sc.raw["record"], "snapshots": [0.0, 0.5, 2.0]}})
    result = exact_method.run(sc, {"spacing": 1.0 / 40}, out_dir=tmp_path)
    assert result.meta["modal"]["converged"] and result.cost["dof"] == 40 * 50
    for snap in result.snapshots:
        np.testing.assert_allclose(snap.p, exact.pressure(sc, snap.x, snap.t), rtol=0,
                                   atol=1e-13)
        np.testing.assert_allclose(snap.v, exact.velocity(sc, snap.x, snap.t), rtol=0,
                                   atol=1e-14)
        np.testing.assert_allclose(snap.extra["line0_p"],
                                   exact.pressure(sc, snap.extra["line0_x"], snap.t), atol=1e-14)
    table = result.probes
    assert len(table) >= 1000
    for k, pt in enumerate(probes):
        for j in (0, 417, len(table) - 1):
            assert table[f"p_probe{k}"].iloc[j] == pytest.approx(
                exact.pressure(sc, np.array([pt]), table["t"].iloc[j])[0], abs=1e-13)
        np.testing.assert_allclose(exact.pressure_history(sc, pt, table["t"]), table[f"p_probe{k}"],
                                   atol=1e-14)
