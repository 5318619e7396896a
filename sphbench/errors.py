"""Errors that reach the user: each names the file, the key, the value and what is allowed."""


class ConfigError(ValueError):
    """A scene, settings or study file (or a --set override) that cannot be used."""

    def __init__(self, source, key, value, allowed):
        self.source, self.key, self.value, self.allowed = source, key, value, allowed
        super().__init__(f"{source}: key '{key}' = {value!r}: {allowed}")


class UnstableRunError(RuntimeError):
    """A run stopped by a runtime guard; snapshots written before the failure are kept."""
