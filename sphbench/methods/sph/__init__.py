"""SPH method: its settings schema, `check` and `run`."""
from .settings import SETTINGS
from .solver import check, run

__all__ = ["SETTINGS", "check", "run"]
