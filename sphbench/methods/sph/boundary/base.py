"""What a wall treatment is: the hooks the SPH solver calls, with defaults for a treatment
that adds nothing (no ghosts but periodic images, no fixed particles, no forces).

A treatment is made per run from the scene and the resolved settings (`boundary.treatment`),
and only acts on rigid and piston walls (`solid`); periodic images are made for every
treatment. The solver calls, in this order:

  validate()                    in `check`: reject settings this treatment cannot run
  dt_limit()                    the largest stable time step the treatment allows
  fixed_rows(), keep_lattice()  building the lattice: rows of fixed particles continued
                                outside every solid wall, and which lattice points to keep
  attach(parts)                 once the run's particles exist
  has_ghosts, ghosts(), ghost_codes()
                                image particles made at each pair-list build
  before_rates(...)             the particle state the pair sums see (Adami's wall state)
  after_rates(...)              rates changed in place after the pair sums (added forces,
                                rates of particles whose state is not integrated)
  sample_mass(m)                the masses probes and lines interpolate with
  guard_text()                  what a failed run's diagnosis says about the walls
  relaxation()                  the treatment particle shifting uses instead of this one
  warmup()                      compile this treatment's own kernels
  term_names()                  its names in the run's term list (result metadata)
"""
from __future__ import annotations

import math

from .images import ghost_codes, make_ghosts


class WallTreatment:
    TERMS = ()      # names in the term list while the scene has a rigid or piston wall
    OPTIONS = ()    # settings (sphbench.settings.Option) only this treatment reads
    SUMMARY = ""    # a few words for the `boundary` option's documentation

    def __init__(self, scene, settings):
        self.scene, self.settings = scene, settings
        self.name = settings["boundary"]
        walls = set(scene.walls.values())
        self.solid = bool(walls & {"rigid", "piston"})
        self.periodic = "periodic" in walls

    # ------------------------------------------------------------------ before the run
    def validate(self):
        """Raise ConfigError (naming the setting) for settings this treatment cannot run."""

    def dt_limit(self):
        """Largest stable time step [s] this treatment allows (inf: no limit of its own)."""
        return math.inf

    def fixed_rows(self):
        """Rows of fixed particles continuing the lattice outside each non-periodic wall."""
        return 0

    def keep_lattice(self, outside):
        """Which points of the padded lattice to keep (bool per point), given `outside` (N,
        dim): on which axes each lies outside the domain; None keeps all."""
        return None

    def attach(self, parts):
        """Called once with the run's particles (`particles.Particles`) before any rates."""

    # ------------------------------------------------------------------ ghosts
    @property
    def images(self):
        """Mirror images about the solid walls (besides periodic images)."""
        return False

    image_corners = True   # images of images fill edges and corners

    @property
    def has_ghosts(self):
        """Does a run need ghost particles at all: the one rule solver, relaxation and
        sampling share."""
        return self.images or self.periodic

    def ghosts(self, x, v, radius, t, fixed=None):
        """(positions, velocities, source index) of the ghosts within radius of the walls."""
        return make_ghosts(x, v, self.scene, radius, t, fixed, mirror=self.images,
                           corners=self.image_corners)

    def ghost_codes(self, x, gx, gsrc):
        """Per-axis transform making each ghost from its source (images.ghost_codes)."""
        return ghost_codes(x, gx, gsrc, self.scene, mirror=self.images)

    # ------------------------------------------------------------------ each evaluation
    def before_rates(self, x, v, rho, p, m, t):
        """(rho, p, m, v) the pair sums use for the real particles at time t."""
        return rho, p, m, v

    def after_rates(self, x, drho, acc, du, t, part):
        """Change the rates in place after the pair sums (part 1: drho and du only were
        computed, part 2: acc only, 0: all three)."""

    # ------------------------------------------------------------------ elsewhere
    def sample_mass(self, m):
        """Masses the Shepard interpolation of probes and lines uses."""
        return m

    def guard_text(self):
        """Appended to a failed run's list of likely causes."""
        return f", wall treatment '{self.name}'" if self.solid else ""

    def relaxation(self):
        """The treatment particle shifting (relax.py) uses: the same walls, unless this one
        models them without particles (the kernel deficit would pull particles onto them)."""
        return self

    def warmup(self):
        """Compile (or load from numba's cache) the kernels only this treatment runs."""

    def term_names(self):
        return tuple(self.TERMS) if self.solid else ()
