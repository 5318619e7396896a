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


# ------------------------------------------------------------------ declared effects
# A method module may say which of the effects a scene declares in [physics]
# (sphbench.physics: Physics.effects) it simulates: `SIMULATES = ("nonlinear", ...)`, or, where
# that depends on the scene (exact: on its kind), `simulates(scene) -> tuple`. A module with
# neither simulates none. `check` refuses a declared effect the method leaves out, before the
# method's own check, for every run, study case and dry run (docs/effects.md).

EFFECT_KEYS = {"nonlinear": "physics.nonlinear", "absorption": "physics.absorption.model"}


def simulated_effects(name, scene):
    """The declared-effect names method `name` simulates for `scene` (may raise the method's
    ConfigError, e.g. exact's for a scene without an exact solution)."""
    module = get(name)
    fn = getattr(module, "simulates", None)
    return tuple(fn(scene)) if fn is not None else tuple(getattr(module, "SIMULATES", ()))


def _able(effect, scene):
    """Registered methods that simulate `effect` for this scene."""
    out = []
    for m in names():
        try:
            if effect in simulated_effects(m, scene):
                out.append(m)
        except (ConfigError, ImportError):       # no solution for this scene / not installed
            pass
    return out


def refuse_unsimulated(name, scene):
    """ConfigError naming the scene file, the key and the methods that can, for the first
    declared effect method `name` does not simulate."""
    if not scene.physics.effects:
        return
    have = simulated_effects(name, scene)
    for effect in scene.physics.effects:
        if effect in have:
            continue
        key = EFFECT_KEYS[effect]
        value = True if effect == "nonlinear" else scene.physics.absorption.model
        why = getattr(get(name), "why_not", None)
        reason = f" ({why(scene, effect)})" if why is not None else ""
        able = _able(effect, scene)
        off = ('{ "physics.nonlinear" = false }' if effect == "nonlinear"
               else '{ "physics.absorption" = {} }')
        raise ConfigError(scene.source, key, value,
                          f"the scene declares {effect}, which method {name!r} does not "
                          f"simulate{reason}; methods that can: {', '.join(able) or 'none'}. "
                          f"A study that compares {name!r} on purpose switches it off for that "
                          f"series with scene_set = {off} (recorded in the run's meta.json; "
                          "docs/effects.md)")


def check(name, scene, settings):
    """Every check of a run before any work: the declared effects (`refuse_unsimulated`),
    then the method's own `check(scene, settings)` where it has one."""
    refuse_unsimulated(name, scene)
    fn = getattr(get(name), "check", None)
    if fn is not None:
        fn(scene, dict(settings))


def effects_record(name, scene):
    """What meta.json records of the effects of a run of method `name` on `scene`."""
    from .. import effects
    return {"declared": list(scene.physics.effects),
            "simulated": list(simulated_effects(name, scene)),
            "switched_off": list(scene.effects_off),
            "estimates": effects.record(scene)}
