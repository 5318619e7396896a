"""The [physics] table: what a scene declares, its defaults, its refusals and the classical
absorption coefficient it implies."""
import math
import tomllib

import pytest

from sphbench.errors import ConfigError
from sphbench.physics import NP_PER_DB, Physics
from sphbench.scene import load_scene, scene_from_dict

SCENE = "studies/scenes/standing-mode-1d.toml"


def _scene(physics):
    with open(SCENE, "rb") as fh:
        data = tomllib.load(fh)
    data["physics"] = physics
    return scene_from_dict(data, "s.toml")


def test_absent_table_is_linear_and_lossless():
    sc = load_scene(SCENE)
    assert sc.physics == Physics()
    assert "nonlinear" not in sc.effects and "absorption" not in sc.effects


def test_thermoviscous_alpha_is_the_classical_coefficient():
    mu, mu_b, kappa, cp = 1.8e-5, 1.1e-5, 0.026, 1005.0
    sc = _scene({"nonlinear": True, "absorption": {
        "model": "thermoviscous", "shear_viscosity": mu, "bulk_viscosity": mu_b,
        "thermal_conductivity": kappa, "heat_capacity_cp": cp}})
    m, omega = sc.medium, 2 * math.pi * 1234.0
    expect = omega ** 2 / (2 * m.rho0 * m.c ** 3) * (4 / 3 * mu + mu_b + kappa * (m.gamma - 1) / cp)
    assert sc.physics.absorption.alpha(omega, m) == pytest.approx(expect, rel=1e-14)
    assert sc.effects[-2:] == ("nonlinear", "absorption")


def test_power_law_alpha_in_neper_per_metre():
    sc = _scene({"absorption": {"model": "power_law", "alpha0": 0.75, "y": 1.5}})
    # 0.75 dB/(MHz^1.5 cm) at 2 MHz: 0.75 * 2^1.5 dB/cm = 100 x that in dB/m
    assert sc.physics.absorption.alpha(2 * math.pi * 2e6, sc.medium) == pytest.approx(
        0.75 * 2 ** 1.5 * 100 * NP_PER_DB, rel=1e-14)
    assert NP_PER_DB == pytest.approx(1 / 8.685889638, rel=1e-9)


@pytest.mark.parametrize("physics, key", [
    ({"nonlinear": 1}, "physics.nonlinear"),
    ({"viscous": True}, "physics.viscous"),
    ({"absorption": {"model": "stokes"}}, "physics.absorption.model"),
    ({"absorption": {"model": "thermoviscous"}}, "physics.absorption.shear_viscosity"),
    ({"absorption": {"model": "thermoviscous", "shear_viscosity": -1.0}},
     "physics.absorption.shear_viscosity"),
    ({"absorption": {"model": "thermoviscous", "thermal_conductivity": 0.02}},
     "physics.absorption.heat_capacity_cp"),
    ({"absorption": {"model": "power_law", "alpha0": 0.5, "y": 3.5}}, "physics.absorption.y"),
    ({"absorption": {"model": "power_law", "y": 1.5}}, "physics.absorption.alpha0"),
    ({"absorption": {"model": "none", "alpha0": 1.0}}, "physics.absorption.alpha0"),
])
def test_bad_physics_names_the_key(physics, key):
    with pytest.raises(ConfigError) as err:
        _scene(physics)
    assert err.value.key == key and err.value.source == "s.toml"
