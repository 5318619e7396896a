"""SPH method: its settings schema, `check`, `estimate` and `run`."""
from .settings import SETTINGS
from .size import estimate
from .solver import check, run

# the declared [physics] effects this method simulates (nonlinear: its equations are the full
# compressible ones; absorption: thermoviscous, physical viscosity and heat conduction)
SIMULATES = ("nonlinear", "absorption")

__all__ = ["SETTINGS", "SIMULATES", "check", "estimate", "run"]
