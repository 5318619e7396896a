"""SPH method: its settings schema, `check`, `estimate` and `run`."""
from .settings import SETTINGS
from .size import estimate
from .solver import check, run

# the declared [physics] effects this method simulates (nonlinear: its equations are the full
# compressible ones; absorption: thermoviscous, physical viscosity and heat conduction)
SIMULATES = ("nonlinear", "absorption")


def simulates(scene):
    """SIMULATES for this scene: absorption only as the thermoviscous model (no power law)."""
    ab = scene.physics.absorption
    return SIMULATES if ab is None or ab.model == "thermoviscous" else ("nonlinear",)


__all__ = ["SETTINGS", "SIMULATES", "check", "estimate", "run", "simulates"]
