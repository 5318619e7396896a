"""FDTD's own dispersion relation (von Neumann analysis of the alternating MacCormack step)
against the compiled scheme run on a periodic grid, and against Lax-Wendroff in 1-D."""
import numpy as np
import pytest

from sphbench.methods import fdtd
from sphbench.methods import fdtd_dispersion as F

C, RHO0, DX = 376.627, 1.0, 1e-3


def test_one_dimensional_cycle_is_two_lax_wendroff_steps():
    courant = 0.5
    theta = np.linspace(0.1, 3.0, 9)
    g = 1 - 1j * courant * np.sin(theta) - courant**2 * (1 - np.cos(theta))  # LW, +x wave
    want = -np.angle(g**2) / (2 * courant * theta)
    np.testing.assert_allclose(F.phase_speed(theta, (1.0,), 1.0, courant, 1.0), want,
                               rtol=1e-13)
    np.testing.assert_allclose(F.amplification_per_step(theta, (1.0,), 1.0, courant, 1.0),
                               np.abs(g), rtol=1e-13)


def test_long_waves_travel_at_c_and_errors_are_second_order():
    dt = F.default_dt(2, DX, C)
    for n in ((1, 0), (1, 1)):
        assert F.phase_speed(0.0, n, DX, dt, C) == C
        k = np.array([0.02, 0.01]) / DX
        err = F.phase_speed(k, n, DX, dt, C) / C - 1
        assert err[0] / err[1] == pytest.approx(4.0, rel=1e-3)


def run_periodic_mode(m, steps=24, n_nodes=16, courant=0.25):
    """Start the compiled FDTD on a periodic n x n grid with the scheme's own forward acoustic
    mode of wave vector 2 pi m / L; return the mode's complex amplitude (projection of p on
    e^{i k.x}) after every two steps, the prediction lambda^j, k and dt."""
    dt = courant * DX / C
    k = 2 * np.pi * np.asarray(m, float) / (n_nodes * DX)
    lam, e = F.acoustic_mode(k * DX, courant)
    grid, _ = fdtd.make_grid((0.0, 0.0), (n_nodes * DX,) * 2, DX,
                             {s: "periodic" for s in ("x_lower", "x_upper", "y_lower",
                                                      "y_upper")})
    phase = np.exp(1j * grid.points() @ k)
    p0 = np.real(RHO0 * C * e[0] * phase)
    v0 = np.real(e[None, 1:] * phase[:, None])
    times = 2 * dt * np.arange(1, steps // 2 + 1)
    amp = []
    sol = fdtd.solve((0.0, 0.0), (n_nodes * DX,) * 2, DX, dt, C, RHO0,
                     {s: "periodic" for s in ("x_lower", "x_upper", "y_lower", "y_upper")},
                     v_init=v0, p_init=p0, times=times,
                     on_output=lambda t, p, v: amp.append(np.sum(p * phase.conj())))
    assert sol.steps == steps
    a0 = np.sum(p0 * phase.conj())
    return np.array(amp) / a0, lam ** np.arange(1, steps // 2 + 1), np.linalg.norm(k), dt


@pytest.mark.parametrize("m", [(1, 0), (3, 0), (1, 1), (3, 3)])
def test_phase_after_n_steps_matches_the_dispersion_relation(m):
    got, want, k, dt = run_periodic_mode(m)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)        # amplitude and phase
    # the phase speed from the accumulated phase of the run
    phase = np.unwrap(np.angle(got))
    measured = -phase[-1] / (2 * dt * len(got) * k)
    assert measured == pytest.approx(F.phase_speed(k, m, DX, dt, C), rel=1e-6)
    assert measured < C                                                 # lagging waves


def test_grid_axis_waves_in_2d_and_3d_are_the_1d_result():
    theta = np.linspace(0.05, 2.5, 7)
    one = F.phase_speed(theta, (1.0,), 1.0, 0.25, 1.0)
    np.testing.assert_allclose(F.phase_speed(theta, (1.0, 0.0), 1.0, 0.25, 1.0), one,
                               rtol=1e-13)
    np.testing.assert_allclose(F.phase_speed(theta, (0.0, 0.0, 1.0), 1.0, 0.25, 1.0), one,
                               rtol=1e-13)
    # the diagonal lags less
    assert np.all(F.phase_speed(theta, (1.0, 1.0), 1.0, 0.25, 1.0) > one)
