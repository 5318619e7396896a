"""Physical viscosity and heat conduction of the SPH solver, from the scene's declared
thermoviscous absorption ([physics] absorption, sphbench/physics.py): the pair-loop
coefficients, the time-step limits and the checks. The terms themselves are in
pairs/pair_loop.py (`physical_viscosity`, `viscous_heating`, `heat_conduction`); their
derivation, the coefficients A and B included: docs/sph-equations.md."""
from __future__ import annotations

from ...errors import ConfigError

MORRIS_DT = 0.125     # dt <= 0.125 h^2 / nu (Morris et al. 1997), nu the largest diffusivity


def thermoviscous(scene):
    """The scene's thermoviscous absorption, or None (lossless)."""
    ab = scene.physics.absorption
    return ab if ab is not None and ab.model == "thermoviscous" else None


def has_viscosity(scene):
    ab = thermoviscous(scene)
    return ab is not None and ab.shear_viscosity + ab.bulk_viscosity > 0


def has_conduction(scene):
    ab = thermoviscous(scene)
    return ab is not None and ab.thermal_conductivity > 0


def viscosity_coefficients(ab, dim):
    """(A, B) of the pair force F_ij / (rho_i rho_j) (A v_ij + B (v_ij . e_ij) e_ij): its
    continuum limit is (mu lap v + (mu / 3 + mu_B) grad div v) / rho, the divergence of the
    Newtonian stress of a flow that does not vary along the axes beyond dim."""
    mu, mu_b = ab.shear_viscosity, ab.bulk_viscosity
    return 5.0 / 3.0 * mu - mu_b, (dim + 2) * (mu / 3.0 + mu_b)


def heat_capacity_cv(ab, medium):
    """c_v = c_p / gamma [J/(kg K)]: T = u / c_v."""
    return ab.heat_capacity_cp / medium.gamma


def pair_coefficients(scene, settings):
    """(A, B, 2 kappa, eta^2) for the pair loop (zeros where a term is off); eta^2 =
    sph.physical_eta2, the regularisation r^2 + eta^2 h^2 of both terms."""
    ab = thermoviscous(scene)
    eta2 = float(settings.get("physical_eta2", 0.01))
    if ab is None:
        return (0.0, 0.0, 0.0, eta2)
    a, b = viscosity_coefficients(ab, scene.dim)
    return (a, b, 2.0 * ab.thermal_conductivity, eta2)


def dt_limit(scene, h):
    """min(0.125 h^2 rho0 / (4/3 mu + mu_B), 0.125 h^2 rho0 c_v / kappa): the longitudinal
    viscosity (the largest of the viscous term's diffusivities, mu for shear) and the
    diffusivity of u; inf without them."""
    ab = thermoviscous(scene)
    rho0 = min(m.rho0 for m in scene.all_media)
    limit = float("inf")
    if ab is None:
        return limit
    nu = 4.0 / 3.0 * ab.shear_viscosity + ab.bulk_viscosity
    if nu > 0:
        limit = MORRIS_DT * h * h * rho0 / nu
    if ab.thermal_conductivity > 0:
        limit = min(limit, MORRIS_DT * h * h * rho0 * heat_capacity_cv(ab, scene.medium)
                    / ab.thermal_conductivity)
    return limit


def check(scene, settings):
    """Refuse what the terms do not model: power-law absorption, [[media]], the multiphase
    sums, and a bulk viscosity above 5/3 mu in 2-D and 3-D (A < 0: a pair's transverse
    relative motion would gain energy)."""
    ab = scene.physics.absorption
    src = scene.source
    if ab is None:
        return
    if ab.model != "thermoviscous":
        raise ConfigError(src, "physics.absorption.model", ab.model,
                          "SPH simulates thermoviscous absorption only (physical viscosity and "
                          "heat conduction), not a power law")
    if scene.media:
        raise ConfigError(src, "physics.absorption", ab.model, "SPH's physical viscosity is "
                          "implemented for one medium: remove [[media]]")
    if settings.get("formulation", "standard") != "standard":
        raise ConfigError(src, "sph.formulation", settings["formulation"],
                          "must be standard with a thermoviscous [physics] absorption (the "
                          "viscous and conduction terms are written for its pair sums)")
    if scene.dim >= 2 and viscosity_coefficients(ab, scene.dim)[0] < 0:
        raise ConfigError(src, "physics.absorption.bulk_viscosity", ab.bulk_viscosity,
                          f"must be <= 5/3 shear_viscosity ({5 / 3 * ab.shear_viscosity:.4g}) "
                          "in 2-D and 3-D: SPH's viscous pair force A v_ij + B (v_ij . e) e "
                          "has A = 5/3 mu - mu_B, and with A < 0 it is not dissipative")
