"""Mirror walls (Hahn & Negrut 2010, §3.3): every particle near a rigid or piston wall has an
image beyond it, remade at each pair-list build (images.py). The three variants differ in the
edges and corners, where two walls meet."""
from __future__ import annotations

from .base import WallTreatment
from .fixed_layers import FixedLayers


class Mirror(WallTreatment):
    """Images of the real particles and of the images made so far: edges and corners fill
    with images of images."""
    TERMS = ("mirror_walls",)
    SUMMARY = "images fill edges and corners"

    @property
    def images(self):
        return self.solid


class MirrorNoCorners(Mirror):
    """Images of the real particles only: edges and corners stay empty (the paper's second
    approach)."""
    SUMMARY = ""
    image_corners = False


class MirrorFixedCorners(MirrorNoCorners, FixedLayers):
    """Images of the fluid on the faces; fixed particles fill edges and corners (the paper's
    third approach)."""
    TERMS = ("mirror_walls", "fixed_layers")
    SUMMARY = "fixed particles fill them"

    def keep_lattice(self, outside):
        return outside.sum(axis=1) != 1     # the fixed rows where two or more walls meet
