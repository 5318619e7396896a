"""Which physics terms a scene and its settings call for.

The SPH right-hand side (`pairs/pair_loop.py`, one function per term) and the boundary work
are compiled from this selection: a term that is off is absent from the compiled code (numba
freezes closure values as compile-time constants), so it costs nothing at run time.
"""
from __future__ import annotations

from dataclasses import dataclass

from .kernels import kernel_id


# always on: d rho / dt from the velocity divergence, the symmetrized pressure gradient, d u / dt
# from p / rho^2 and the divergence
ALWAYS = ("continuity", "momentum", "energy")


@dataclass(frozen=True)
class Terms:
    dim: int
    kernel: str
    artificial_viscosity: bool = False  # Monaghan Pi_ij (alpha or beta > 0)
    background_pressure: bool = False   # p - p0 in the momentum equation
    mirror_walls: bool = False          # mirror particles made each step
    mirror_corners: bool = True         # ... including images of images in edges and corners
    fixed_layers: bool = False          # fixed boundary particles
    fixed_corners_only: bool = False    # ... only where two or more walls meet
    repulsive_walls: bool = False       # Monaghan repulsive wall forces (wall_models.py)
    adami_walls: bool = False           # fixed layers hold Adami's extrapolated wall state
    periodic: bool = False              # periodic image particles
    moving_wall: bool = False           # wall position / velocity follow a piston history
    gradient_correction: bool = False   # corrected kernel gradients (L_i + L_j) / 2 grad W

    @property
    def kernel_id(self):
        return kernel_id(self.kernel)

    def names(self):
        """The active terms, in a fixed order (what the test and the metadata show)."""
        flags = ("artificial_viscosity", "background_pressure", "gradient_correction",
                 "mirror_walls", "fixed_layers", "repulsive_walls", "adami_walls", "periodic",
                 "moving_wall")
        return ALWAYS + tuple(f for f in flags if getattr(self, f))


def select_terms(scene, settings):
    walls = set(scene.walls.values())
    solid = bool(walls & {"rigid", "piston"})
    b = settings["boundary"]
    return Terms(
        dim=scene.dim,
        kernel=settings["kernel"],
        artificial_viscosity=settings["alpha"] > 0 or settings["beta"] > 0,
        background_pressure=settings["background_pressure"],
        gradient_correction=settings["gradient_correction"],
        mirror_walls=solid and b.startswith("mirror"),
        mirror_corners=b == "mirror",
        fixed_layers=solid and b in ("fixed_layers", "mirror_fixed_corners", "adami"),
        fixed_corners_only=b == "mirror_fixed_corners",
        repulsive_walls=solid and b == "repulsive",
        adami_walls=solid and b == "adami",
        periodic="periodic" in walls,
        moving_wall=bool(scene.pistons),
    )
