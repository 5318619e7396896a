"""The physical effects a scene declares in its optional `[physics]` table.

    [physics]
    nonlinear = false            # default: the scene is meant as linear acoustics
    absorption = { model = "thermoviscous", shear_viscosity = 1.8e-5 }

`absorption.model` is "none" (default), "thermoviscous" (keys `shear_viscosity` [Pa s],
`bulk_viscosity` [Pa s, default 0], `thermal_conductivity` [W/(m K), default 0] and, when that
is > 0, `heat_capacity_cp` [J/(kg K)]), or "power_law" as k-Wave takes it: alpha = alpha0 f^y
with `alpha0` [dB/(MHz^y cm)] and `y` (0 < y <= 3). Where the table is absent the scene is
linear and lossless, which is what every method assumed before effects were declared.

The classical absorption coefficient of a thermoviscous gas (docs/exact-solutions.md):
alpha(omega) = omega^2 / (2 rho0 c^3) (4/3 mu + mu_B + kappa (gamma - 1) / c_p)  [Np/m].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .toml_tables import Table

ABSORPTION_MODELS = ("none", "thermoviscous", "power_law")
NP_PER_DB = math.log(10.0) / 20.0       # 1 dB of amplitude = 0.1151 Np


@dataclass(frozen=True)
class Absorption:
    model: str                          # "thermoviscous" or "power_law"
    shear_viscosity: float = 0.0        # mu [Pa s]
    bulk_viscosity: float = 0.0         # mu_B [Pa s]
    thermal_conductivity: float = 0.0   # kappa [W/(m K)]
    heat_capacity_cp: float = 0.0       # c_p [J/(kg K)]; used only with kappa > 0
    alpha0: float = 0.0                 # power law [dB/(MHz^y cm)]
    y: float = 0.0                      # power law exponent

    def diffusivity(self, medium):
        """Sound diffusivity delta [m^2/s] with alpha = omega^2 delta / (2 c^3) (thermoviscous):
        (4/3 mu + mu_B + kappa (gamma - 1) / c_p) / rho0."""
        if self.model != "thermoviscous":
            raise ValueError("the sound diffusivity is defined for the thermoviscous model")
        heat = (self.thermal_conductivity * (medium.gamma - 1.0) / self.heat_capacity_cp
                if self.thermal_conductivity > 0 else 0.0)
        return (4.0 / 3.0 * self.shear_viscosity + self.bulk_viscosity + heat) / medium.rho0

    def alpha(self, omega, medium):
        """Amplitude absorption coefficient [Np/m] at angular frequency omega [rad/s]."""
        if self.model == "thermoviscous":
            return omega ** 2 * self.diffusivity(medium) / (2.0 * medium.c ** 3)
        f_mhz = omega / (2.0 * math.pi) / 1e6
        return self.alpha0 * f_mhz ** self.y * NP_PER_DB * 100.0   # dB/cm -> Np/m


@dataclass(frozen=True)
class Physics:
    nonlinear: bool = False
    absorption: Absorption | None = None     # None: lossless

    @property
    def effects(self):
        """Names of the declared effects ('nonlinear', 'absorption'), in that order."""
        return tuple(name for name, on in (("nonlinear", self.nonlinear),
                                           ("absorption", self.absorption is not None)) if on)


def read_physics(root: Table) -> Physics:
    """The scene's [physics] table (absent: linear and lossless); ConfigError naming the key."""
    tab = root.table("physics", {})
    nonlinear = tab.boolean("nonlinear", False)
    ab = tab.table("absorption", {})
    model = ab.string("model", "none", choices=ABSORPTION_MODELS)
    absorption = None
    if model == "thermoviscous":
        mu = ab.number("shear_viscosity", 0.0, nonneg=True)
        mu_b = ab.number("bulk_viscosity", 0.0, nonneg=True)
        kappa = ab.number("thermal_conductivity", 0.0, nonneg=True)
        cp = ab.number("heat_capacity_cp", None, positive=True)
        if kappa > 0 and cp is None:
            ab.fail("heat_capacity_cp", "<missing>", "required when thermal_conductivity > 0: "
                                                     "the heat term is kappa (gamma - 1) / c_p")
        cp = cp or 0.0
        if mu + mu_b + kappa == 0:
            ab.fail("shear_viscosity", mu, "a thermoviscous medium needs shear_viscosity, "
                                           "bulk_viscosity or thermal_conductivity > 0 "
                                           "(or model = \"none\")")
        absorption = Absorption(model, shear_viscosity=mu, bulk_viscosity=mu_b,
                                thermal_conductivity=kappa, heat_capacity_cp=cp)
    elif model == "power_law":
        absorption = Absorption(model, alpha0=ab.number("alpha0", positive=True),
                                y=ab.number("y", positive=True, hi=3.0))
    ab.finish()
    tab.finish()
    return Physics(nonlinear=nonlinear, absorption=absorption)
