"""Strict reading of TOML files and their nested tables: typed keys, required keys, no unknown
keys; every problem is one ConfigError naming the file and the key."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

from .errors import ConfigError

_MISSING = object()


def read_toml(path, what):
    """The table of a TOML file (`what` names the kind of file in the error); a missing or
    malformed file is one ConfigError."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "<file>", str(path), f"{what} does not exist")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ConfigError(str(path), "<file>", str(path),
                          f"{what} cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        # TOML is UTF-8 text; a binary file (or another encoding) is not a scene or study
        raise ConfigError(str(path), "<file>", str(path), f"not a {what} (TOML is UTF-8 text; "
                          f"byte {exc.start} is 0x{exc.object[exc.start]:02x})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"not valid TOML: {exc}") from None


class Table:
    """View on one TOML table; `finish()` rejects every key that was not read."""

    def __init__(self, data, source, prefix=""):
        if not isinstance(data, dict):
            raise ConfigError(source, prefix.rstrip(".") or "<root>", data, "must be a table")
        self.data, self.source, self.prefix = data, source, prefix
        self._seen = set()

    def key(self, name):
        return f"{self.prefix}{name}"

    def has(self, name):
        return name in self.data

    def fail(self, name, value, allowed):
        raise ConfigError(self.source, self.key(name), value, allowed)

    def raw(self, name, default=_MISSING):
        self._seen.add(name)
        if name not in self.data:
            if default is _MISSING:
                raise ConfigError(self.source, self.key(name), "<missing>", "required key is missing")
            return default
        return self.data[name]

    def table(self, name, default=_MISSING):
        value = self.raw(name, {} if default is _MISSING else default)
        if value is None:
            return None
        if default is _MISSING and name not in self.data:
            raise ConfigError(self.source, self.key(name), "<missing>", "required table is missing")
        return Table(value, self.source, f"{self.key(name)}.")

    def number(self, name, default=_MISSING, *, positive=False, nonneg=False,
               lo=None, hi=None, integer=False):
        value = self.raw(name, default)
        if value is None:
            return None
        ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not ok_type or not math.isfinite(value):
            self.fail(name, value, "must be an integer" if integer else "must be a finite number")
        if positive and value <= 0:
            self.fail(name, value, "must be > 0")
        if nonneg and value < 0:
            self.fail(name, value, "must be >= 0")
        if lo is not None and value < lo:
            self.fail(name, value, f"must be >= {lo}")
        if hi is not None and value > hi:
            self.fail(name, value, f"must be <= {hi}")
        return int(value) if integer else float(value)

    def boolean(self, name, default=_MISSING):
        value = self.raw(name, default)
        if not isinstance(value, bool):
            self.fail(name, value, "must be true or false")
        return value

    def string(self, name, default=_MISSING, *, choices=None):
        value = self.raw(name, default)
        if value is None:
            return None
        if not isinstance(value, str):
            self.fail(name, value, "must be a string")
        if choices is not None and value not in choices:
            self.fail(name, value, f"allowed: {', '.join(sorted(choices))}")
        return value

    def vector(self, name, length, default=_MISSING, *, positive=False):
        value = self.raw(name, default)
        if value is None:
            return None
        if (not isinstance(value, list) or len(value) != length
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                           and math.isfinite(v) for v in value)):
            self.fail(name, value, f"must be a list of {length} finite numbers")
        if positive and any(v <= 0 for v in value):
            self.fail(name, value, "every entry must be > 0")
        return tuple(float(v) for v in value)

    def finish(self):
        unknown = sorted(set(self.data) - self._seen)
        if unknown:
            allowed = ", ".join(sorted(self._seen)) or "none"
            raise ConfigError(self.source, self.key(unknown[0]), self.data[unknown[0]],
                              f"unknown key; allowed here: {allowed}")
