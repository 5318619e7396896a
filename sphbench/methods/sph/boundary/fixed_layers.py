"""Fixed layers: rows of particles on the lattice continued outside every rigid or piston wall
(corners filled), at rest (beyond a piston they move with it), their density and energy
integrated like the fluid's."""
from __future__ import annotations

import math

from ....errors import ConfigError
from ..kernels import support
from ....settings import Option
from .base import WallTreatment

LAYERS = Option("fixed_layers", "int", 3, "rows of fixed particles per wall (boundary = "
                "fixed_layers, mirror_fixed_corners, adami)", positive=True)


class FixedLayers(WallTreatment):
    TERMS = ("fixed_layers",)
    OPTIONS = (LAYERS,)

    def fixed_rows(self):
        return self.settings["fixed_layers"] if self.solid else 0

    def validate(self):
        """The rows must fill the kernel support beyond the wall."""
        st = self.settings
        s, radius = st["spacing"], support(st["kernel"]) * st["h"]
        if self.solid and st["fixed_layers"] * s < radius * (1 - 1e-9):
            need = math.ceil(radius / s - 1e-9)
            raise ConfigError(self.scene.source, "sph.fixed_layers", st["fixed_layers"],
                              f"too few layers to fill the kernel support {radius:.4g} m: "
                              f"need >= {need} at spacing {s}")
