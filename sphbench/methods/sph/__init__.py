"""SPH method: its settings schema, `check`, `estimate` and `run`."""
from .settings import SETTINGS
from .size import estimate
from .solver import check, run

# Declared effects ([physics], sphbench.physics) this method simulates (docs/effects.md): SPH
# solves the compressible Euler equations with the full EOS, so finite amplitude is in it.
SIMULATES = ("nonlinear",)

__all__ = ["SETTINGS", "SIMULATES", "check", "estimate", "run"]
