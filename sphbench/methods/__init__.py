"""Method registry: name -> module with `check(scene, settings)` and
`run(scene, settings, out_dir=None, progress=False) -> Result`."""
from __future__ import annotations

import importlib

_MODULES = {"sph": "sphbench.methods.sph.solver", "fdtd": "sphbench.methods.fdtd",
            "exact": "sphbench.methods.exact", "kwave": "sphbench.methods.kwave",
            "pypde": "sphbench.methods.pypde"}


def names():
    return tuple(_MODULES)


def get(name):
    from ..errors import ConfigError
    if name not in _MODULES:
        raise ConfigError("<method>", "method", name, f"allowed: {', '.join(_MODULES)}")
    return importlib.import_module(_MODULES[name])
