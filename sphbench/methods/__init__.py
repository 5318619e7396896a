"""Method registry: name -> module holding `SETTINGS` (its options), `check(scene, settings)`
and `run(scene, settings, out_dir=None, progress=False) -> Result`. A new method is one module
plus one line here (or a `register` call from outside the package)."""
from __future__ import annotations

import importlib

from ..errors import ConfigError

_MODULES = {
    "sph": "sphbench.methods.sph",
    "fdtd": "sphbench.methods.fdtd",
    "exact": "sphbench.methods.exact",
    "kwave": "sphbench.methods.kwave",
    "pypde": "sphbench.methods.pypde",
    "fdtd-staggered": "sphbench.methods.fdtd_staggered",
}


def register(name, module):
    """Add a method by the dotted name of its module (a plug-in, or a test's throw-away one)."""
    _MODULES[name] = module


def names():
    return tuple(_MODULES)


def get(name):
    if name not in _MODULES:
        raise ConfigError("<method>", "method", name, f"allowed: {', '.join(_MODULES)}")
    return importlib.import_module(_MODULES[name])
