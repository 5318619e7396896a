"""Errors that reach the user: each names the file, the key, the value and what is allowed."""


# Ctrl-C before a command started (entry.py while importing, cli.main while building the parser)
STARTING_INTERRUPTED = "sphbench: interrupted while starting; nothing was run"


class ConfigError(ValueError):
    """A scene, settings or study file (or a --set override) that cannot be used."""

    def __init__(self, source, key, value, allowed):
        self.source, self.key, self.value, self.allowed = source, key, value, allowed
        super().__init__(f"{source}: key '{key}' = {value!r}: {allowed}")


class UnstableRunError(RuntimeError):
    """A run stopped by a runtime guard; snapshots written before the failure are kept."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an exception so a run stopped by it is recorded like Ctrl-C."""


class SceneWarning(UserWarning):
    """A scene that can run but is suspicious: outside the validity of a method, or huge."""
