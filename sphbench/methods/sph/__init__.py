"""SPH method: its settings schema, `check`, `estimate` and `run`."""
from .settings import SETTINGS
from .size import estimate
from .solver import check, run

__all__ = ["SETTINGS", "check", "estimate", "run"]
