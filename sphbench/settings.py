"""Method settings: how a scene is discretised. Kept apart from scenes, overridable.

Each method declares a schema (name, kind, default, allowed values). Settings come from the
schema defaults, then settings tables (a settings file or a study's series), then command-line
overrides of the form ``method.key=value`` (the value is read as TOML, e.g. ``sph.h=1.5e-3``).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass

from . import methods as registry
from .toml_tables import Table, read_toml
from .errors import ConfigError

REQUIRED = object()


@dataclass(frozen=True)
class Option:
    name: str
    kind: str            # "number", "int", "bool", "string"
    default: object = REQUIRED
    doc: str = ""
    choices: tuple = ()
    positive: bool = False
    nonneg: bool = False
    optional: bool = False   # None allowed (value derived by the method)
    refused: tuple = ()      # (value, why) pairs: names a user may try that are not choices


def schema_of(method):
    """The options of a registered method, declared beside its `check` and `run` (an unknown
    method is a ConfigError naming the registered ones)."""
    return registry.get(method).SETTINGS




def _check(opt, value, source, key):
    if value is None and opt.optional:
        return None
    t = Table({opt.name: value}, source, key[: -len(opt.name)])
    if opt.kind == "number":
        return t.number(opt.name, positive=opt.positive, nonneg=opt.nonneg)
    if opt.kind == "int":
        return t.number(opt.name, integer=True, positive=opt.positive, nonneg=opt.nonneg)
    if opt.kind == "bool":
        return t.boolean(opt.name)
    for name, why in opt.refused:
        if value == name:
            raise ConfigError(source, key, value, f"refused: {why}; allowed: "
                              f"{', '.join(opt.choices)}")
    return t.string(opt.name, choices=opt.choices or None)


def parse_override(text):
    """'sph.h=1.5e-3' -> ('sph', 'h', 0.0015). The value is read as TOML, else as a string."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError("--set", text, text, "overrides look like method.key=value, "
                                              "e.g. sph.h=1.5e-3")
    lhs, rhs = text.split("=", 1)
    method, key = lhs.strip().split(".", 1)
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return method, key, value


def resolve(method, layers=(), overrides=()):
    """Merge defaults <- layers [(source, dict)] <- overrides ['sph.h=...'] into a checked dict."""
    schema = {o.name: o for o in schema_of(method)}
    values, origin = {}, {}
    entries = list(layers)
    for text in overrides:
        m, key, value = parse_override(text)
        if m != method:
            continue
        entries.append(("--set", {key: value}))
    for source, table in entries:
        for key, value in table.items():
            if key not in schema:
                raise ConfigError(source, f"{method}.{key}", value,
                                  f"unknown setting; allowed: {', '.join(schema)}")
            values[key] = _check(schema[key], value, source, f"{method}.{key}")
            origin[key] = source
    for name, opt in schema.items():
        if name not in values:
            if opt.default is REQUIRED:
                src = entries[-1][0] if entries else "<settings>"
                raise ConfigError(src, f"{method}.{name}", "<missing>",
                                  f"required setting ({opt.doc})")
            values[name] = opt.default
    return values


def load_settings_file(path):
    """A settings file holds one table per method: [sph], [fdtd] ...; returns {method: (src, dict)}."""
    data = read_toml(path, "settings file")
    out = {}
    for method, table in data.items():
        if method not in registry.names() or not isinstance(table, dict):
            raise ConfigError(str(path), method, table, "settings files hold one table per "
                              f"method: {', '.join(registry.names())}")
        out[method] = (str(path), table)
    return out
