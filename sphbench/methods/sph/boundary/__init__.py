"""SPH wall treatments (`sph.boundary`): one class per treatment, implementing the hooks of
base.WallTreatment; this registry maps each setting value to its class. A new treatment is
one module plus one line here (or a `register` call from outside the package)."""
from __future__ import annotations

from .adami import Adami
from .fixed_layers import FixedLayers
from .mirror import Mirror, MirrorFixedCorners, MirrorNoCorners
from .repulsive import Repulsive

TREATMENTS = {
    "mirror": Mirror,
    "mirror_no_corners": MirrorNoCorners,
    "mirror_fixed_corners": MirrorFixedCorners,
    "fixed_layers": FixedLayers,
    "repulsive": Repulsive,
    "adami": Adami,
}


def register(name, cls):
    """Add a treatment (a base.WallTreatment subclass) as `sph.boundary = name`."""
    TREATMENTS[name] = cls


def treatment(scene, settings):
    """The wall treatment of a run: the class `settings["boundary"]` names."""
    return TREATMENTS[settings["boundary"]](scene, settings)


def options():
    """The settings the treatments declare, each once, in registry order."""
    out = {}
    for cls in TREATMENTS.values():
        for opt in cls.OPTIONS:
            out.setdefault(opt.name, opt)
    return tuple(out.values())


def summary():
    """The `boundary` option's list of choices, with each treatment's few words."""
    return ", ".join(f"{name} ({cls.SUMMARY})" if cls.SUMMARY else name
                     for name, cls in TREATMENTS.items())
