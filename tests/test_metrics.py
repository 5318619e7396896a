"""Metrics against values worked out by hand on synthetic data."""
import math

import numpy as np
import pytest

from sphbench import metrics as M


# ---------------------------------------------------------------- field errors
def test_rel_l2_and_linf_by_hand():
    ref = np.array([3.0, 4.0, 0.0])          # ||ref||_2 = 5, max|ref| = 4
    num = np.array([3.0, 4.0, 1.0])          # difference (0, 0, 1)
    assert M.rel_l2(num, ref) == pytest.approx(1.0 / 5.0, rel=1e-15)
    assert M.rel_linf(num, ref) == pytest.approx(1.0 / 4.0, rel=1e-15)
    assert M.rel_l2(ref, ref) == 0.0


def test_rel_errors_use_gauge_values_and_reject_zero_reference():
    ref = np.array([[1.0, -1.0], [2.0, -2.0]])   # shape kept, ravelled inside
    assert M.rel_linf(2 * ref, ref) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="zero"):
        M.rel_l2(np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match="zero"):
        M.rel_linf(np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        M.rel_l2(np.ones(3), np.ones(4))


# ---------------------------------------------------------------- step metrics
def test_plateau_mean_takes_lowest_points_along_the_axis():
    x = np.array([0.5, 0.1, 0.3, 0.2, 0.4])
    p = np.array([50.0, 10.0, 30.0, 20.0, 40.0])
    assert M.plateau_mean(x, p, n=2) == pytest.approx(15.0)
    # (N, dim) points, the lower end of axis 1
    x2 = np.column_stack([np.zeros(5), x])
    assert M.plateau_mean(x2, p, n=3, axis=1) == pytest.approx(20.0)
    with pytest.raises(ValueError):
        M.plateau_mean(x, p, n=6)


def test_eq18_inverts_exact_step_height():
    gamma, p0, v0, c = 1.4, 101320.0, 2e-3, 376.627
    dp = gamma * p0 * v0 / c                 # Eq. 17 step height
    assert M.wave_speed_eq18(dp, gamma, p0, v0) == pytest.approx(c, rel=1e-14)
    assert M.wave_speed_eq18(2 * dp, gamma, p0, v0) == pytest.approx(c / 2, rel=1e-14)
    with pytest.raises(ValueError):
        M.wave_speed_eq18(0.0, gamma, p0, v0)


def test_front_of_linear_ramp_at_known_position():
    # p = 1 for x <= 0.3, linear to 0 at x = 0.5: half level at x = 0.4 exactly
    x = np.linspace(0.0, 1.0, 101)
    p = np.clip((0.5 - x) / 0.2, 0.0, 1.0)
    assert M.front_position(x, p, 0.5) == pytest.approx(0.4, abs=1e-12)
    assert M.front_position(x, p, 0.25) == pytest.approx(0.45, abs=1e-12)
    # unsorted, (N, 1) points: same answer
    perm = np.random.default_rng(0).permutation(x.size)
    assert M.front_position(x[perm, None], p[perm], 0.5) == pytest.approx(0.4, abs=1e-12)
    assert M.front_speed(x, p, t=2.0, level=0.5, x0=0.1) == pytest.approx(0.15, abs=1e-12)


def test_front_of_exact_step_between_samples():
    # samples at 0, 0.1, ..., 1; step between 0.6 (high) and 0.7 (low): linear interpolation
    # puts the half level in the middle of the interval
    x = np.linspace(0.0, 1.0, 11)
    p = np.where(x < 0.65, 8.0, 0.0)
    assert M.front_position(x, p, 4.0) == pytest.approx(0.65, abs=1e-12)
    # default level: half the mean of the ten lowest samples (all on the plateau here)
    x = np.linspace(0.0, 1.0, 101)
    p = np.where(x < 0.655, 8.0, 0.0)
    assert M.front_position(x, p) == pytest.approx(0.655, abs=1e-12)


def test_front_ignores_ripples_behind_it_and_handles_rarefaction():
    x = np.linspace(0.0, 1.0, 1001)
    front = 0.6
    p = np.clip((front + 0.01 - x) / 0.02, 0.0, 1.0)
    # Gibbs-like ripple dipping below half height well behind the front
    p = p - 0.7 * np.exp(-((x - 0.2) / 0.01) ** 2)
    assert M.front_position(x, p, 0.5) == pytest.approx(front, abs=1e-12)
    assert M.front_position(x, -p, -0.5) == pytest.approx(front, abs=1e-12)
    assert math.isnan(M.front_position(x, np.zeros_like(x), 0.5))


def test_front_of_2d_plane_wave_uses_averaged_columns():
    xs = np.linspace(0.0, 1.0, 11)
    X, Y = np.meshgrid(xs, np.linspace(0.0, 0.2, 3), indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel()])
    p = np.where(pts[:, 0] < 0.45, 2.0, 0.0)
    assert M.front_position(pts, p, 1.0) == pytest.approx(0.45, abs=1e-12)


def test_equivalent_front_of_ramp_and_rippled_step():
    x = np.linspace(0.0, 1.0, 101)
    p = np.clip((0.5 - x) / 0.2, 0.0, 1.0)          # ramp 0.3 .. 0.5: area 0.4
    assert M.equivalent_front_position(x, p, 1.0) == pytest.approx(0.4, abs=1e-12)
    # samples from 0.05, wall at 0: the first value is held down to the wall
    assert M.equivalent_front_position(x[5:], p[5:], 1.0, x0=0.0) == pytest.approx(0.4, abs=1e-12)
    # a zero-area ripple (an odd wiggle about 0.2) does not move it
    ripple = 0.3 * np.sin(2 * np.pi * (x - 0.2) / 0.1) * (np.abs(x - 0.2) <= 0.1)
    assert M.equivalent_front_position(x, 2 * (p + ripple), 2.0) == pytest.approx(0.4, abs=1e-12)
    with pytest.raises(ValueError):
        M.equivalent_front_position(x, p, 1.0, x0=0.5)


# ---------------------------------------------------------------- convergence
def test_orders_of_a_second_order_error():
    h = np.array([0.1, 0.05, 0.025, 0.0125])
    e = 3.7 * h**2
    np.testing.assert_allclose(M.observed_order(h, e), 2.0, rtol=0, atol=1e-12)
    assert M.fit_order(h, e) == pytest.approx(2.0, abs=1e-12)
    # non-uniform refinement, order 1.5
    h2 = np.array([1.0, 0.7, 0.2])
    assert M.fit_order(h2, 0.3 * h2**1.5) == pytest.approx(1.5, abs=1e-12)
    with pytest.raises(ValueError):
        M.observed_order([0.1], [1.0])
    with pytest.raises(ValueError):
        M.fit_order([0.1, 0.05], [1.0, 0.0])


# ---------------------------------------------------------------- common points
def test_sample_1d_is_exact_on_linear_data_and_nan_outside():
    xs = np.array([0.3, 0.0, 0.1, 0.2])       # unsorted on purpose
    f = 2.0 * xs + 1.0
    xd = np.array([0.05, 0.15, 0.3, -0.1, 0.4])
    out = M.sample_1d(xs, f, xd)
    np.testing.assert_allclose(out[:3], 2.0 * xd[:3] + 1.0, rtol=1e-14)
    assert np.isnan(out[3:]).all()
    held = M.sample_1d(xs, f, xd, extrapolate=True)
    np.testing.assert_allclose(held[3:], [1.0, 1.6])


def test_nearest_interp_1d_picks_nearest_sample():
    xs = np.array([0.0, 1.0, 2.0])
    f = np.array([10.0, 20.0, 30.0])
    out = M.nearest_interp_1d(xs[:, None], f, np.array([0.2, 0.6, 1.9, 0.5, 3.0]))
    np.testing.assert_array_equal(out[:4], [10.0, 20.0, 30.0, 10.0])
    assert np.isnan(out[4])
    assert M.nearest_interp_1d(xs, f, [3.0], extrapolate=True)[0] == 30.0


def test_plane_wave_noise_is_zero_for_the_exact_wave_and_measures_what_it_says():
    from sphbench.metrics import growth_rate, plane_wave_noise
    rng = np.random.default_rng(3)
    x = np.stack([rng.uniform(0, 1, 4000), rng.uniform(-0.05, 0.05, 4000),
                  rng.uniform(-0.05, 0.05, 4000)], axis=1)
    exact = np.where(x[:, 0] < 0.5, 2.0, 0.0)
    v = np.zeros_like(x)
    clean = plane_wave_noise(x, exact, v, exact, plateau=2.0, v0=1.0, slab=0.05, margin=0.02,
                             fronts=(0.5,))
    assert all(abs(val) < 1e-14 for val in clean.values())
    # noise that varies across the tube only: the slab spread sees it, its mean is zero
    wobble = 0.1 * np.sign(x[:, 1])
    noisy = plane_wave_noise(x, exact + wobble, v, exact, plateau=2.0, v0=1.0, slab=0.05)
    assert noisy["plateau_rms"] == pytest.approx(0.05, rel=1e-12)
    assert noisy["cross_p_rms"] == pytest.approx(0.05, rel=0.02)
    v[:, 1] = 0.3
    assert plane_wave_noise(x, exact, v, exact, 2.0, 1.0)["transverse_rms"] == \
        pytest.approx(0.3, rel=1e-12)
    # a uniform 5 % over-estimate is a level error, not a spread
    lvl = plane_wave_noise(x, exact * 1.05, np.zeros_like(x), exact, 2.0, 1.0, slab=0.05)
    assert lvl["plateau_error"] == pytest.approx(0.05, rel=1e-12)
    assert lvl["cross_p_rms"] < 1e-12
    assert growth_rate([0, 1, 2], [1.0, 3.0, 5.0]) == pytest.approx(2.0)
