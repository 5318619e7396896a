"""The size of an SPH run before it is built: particles (fluid, fixed layers or ghosts within
the support of each wall), neighbours per particle, steps, and the memory they take."""
from __future__ import annotations

import math

from ..common import BASE_BYTES, FLOAT, Estimate, snapshot_bytes, steps_to
from .boundary import treatment
from .kernels import support
from .particles import lattice_counts
from .solver import stability_limit

# float64 per particle the solver keeps: state (x, v, rho, u), the rates, the predicted state,
# the pair list's sorted copies and records; measured against tracemalloc (tests/test_budget.py)
PER_PARTICLE_FLOATS = {1: 60, 2: 140, 3: 170}
CORRECTION_FLOATS = {1: 4, 2: 12, 3: 24}    # moment matrix and its inverse, gradient_correction
NEIGHBOUR_BYTES = 4                           # one uint32 index per neighbour


def neighbours(dim, radius, spacing):
    """Lattice points within `radius` of a particle (the ball's volume over s^dim)."""
    r = radius / spacing
    return {1: 2 * r, 2: math.pi * r * r, 3: 4 / 3 * math.pi * r ** 3}[dim] + 1


def estimate(scene, settings):
    s, h = settings["spacing"], settings["h"]
    radius = support(settings["kernel"]) * h
    wall = treatment(scene, settings)
    reach = math.ceil(radius * (1 + settings["skin"]) / s)
    counts = lattice_counts(scene, s)
    stored, padded = 1, 1
    for a, n in enumerate(counts):
        periodic = scene.wall(a, "lower") == "periodic"
        stored *= n + (0 if periodic else 2 * wall.fixed_rows())
        padded *= n + 2 * max(reach, 0 if periodic else wall.fixed_rows())
    fluid = math.prod(counts)
    dt = settings["dt"] or 0.5 * min(stability_limit(scene, settings), wall.dt_limit())
    per = PER_PARTICLE_FLOATS[scene.dim] + (CORRECTION_FLOATS[scene.dim]
                                            if settings["gradient_correction"] else 0)
    nb = neighbours(scene.dim, radius * (1 + settings["skin"]), s)
    # ghosts and periodic images within the support are copied into the pair list too
    size = padded * (per * FLOAT + nb * NEIGHBOUR_BYTES)
    size += snapshot_bytes(scene, fluid, 2 * scene.dim + 4)
    steps = steps_to(scene, dt, rel_tol=0.0, abs_tol=1e-9)     # the solver's plan
    # one probe row per step, kept as Python lists until the end (about 4x the floats)
    history = 4 * steps * (len(scene.probes) + 1) * FLOAT if scene.probes else 0
    # the cost of a step follows the pairs: particles (ghosts too) times neighbours
    return Estimate(int(stored), steps, int(BASE_BYTES + size + history), "sph.spacing", s, "particles",
                    int(history), work=padded * nb)
