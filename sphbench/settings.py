"""Method settings: how a scene is discretised. Kept apart from scenes, overridable.

Each method declares a schema (name, kind, default, allowed values). Settings come from the
schema defaults, then settings tables (a settings file or a study's series), then command-line
overrides of the form ``method.key=value`` (the value is read as TOML, e.g. ``sph.h=1.5e-3``).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from .config import Table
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


SCHEMAS = {
    "sph": (
        Option("spacing", "number", doc="initial particle spacing s [m]", positive=True),
        Option("h", "number", doc="smoothing length [m]", positive=True),
        Option("kernel", "string", "cubic_spline", "smoothing kernel",
               choices=("cubic_spline", "wendland_c2", "quintic_spline")),
        Option("boundary", "string", "mirror", "wall treatment for rigid and piston walls: "
               "mirror (images fill edges and corners), mirror_no_corners, "
               "mirror_fixed_corners (fixed particles fill them), fixed_layers, repulsive "
               "(Monaghan 1994 wall forces), adami (Adami, Hu & Adams 2012 extrapolated wall "
               "particles on the fixed layers); see methods/sph/wall_models.py",
               choices=("mirror", "mirror_no_corners", "mirror_fixed_corners", "fixed_layers",
                        "repulsive", "adami")),
        Option("fixed_layers", "int", 3, "rows of fixed particles per wall (boundary = "
               "fixed_layers, mirror_fixed_corners, adami)", positive=True),
        Option("repulsive_D", "number", None, "strength D [m^2/s^2] of the repulsive wall force "
               "(boundary = repulsive); default c^2 of the medium", positive=True, optional=True),
        Option("repulsive_r0", "number", 0.5, "range r0 of the repulsive wall force, in "
               "spacings (boundary = repulsive); 0.5: the lattice's first row, at s/2 from the "
               "wall, starts force-free", positive=True),
        Option("dt", "number", None, "time step [s]; default: half the stability limit",
               positive=True, optional=True),
        Option("integrator", "string", "leapfrog", "time integration: leapfrog (kick-drift-"
               "kick, one evaluation per step, the rates at the end predicted from the old ones; "
               "acoustic modes grow by about (omega dt)^4 / 8 per step) or verlet (density and "
               "energy advanced with the half-step velocity, then the momentum rates: two split "
               "passes per step, acoustic modes neutral for omega dt < 2)",
               choices=("leapfrog", "verlet")),
        Option("alpha", "number", 0.0, "Monaghan artificial viscosity alpha", nonneg=True),
        Option("beta", "number", 0.0, "Monaghan artificial viscosity beta", nonneg=True),
        Option("eta2", "number", 0.01, "eta^2 / h^2 in the viscosity denominator", positive=True),
        Option("background_pressure", "bool", False,
               "subtract p0 in the momentum equation (p - p0)"),
        Option("mass", "number", None, "particle mass [kg]; default rho0 * spacing^dim",
               positive=True, optional=True),
        Option("guard_interval", "int", 100, "steps between runtime health checks", positive=True),
        Option("gradient_correction", "bool", False, "corrected SPH: kernel gradients "
               "(L_i + L_j) / 2 grad W with L_i the inverse moment matrix, exact for linear "
               "fields on any arrangement and at cut supports"),
        Option("skin", "number", 0.05, "neighbour-list skin, a fraction of the kernel support: "
               "the list is reused until particles have moved half of it", nonneg=True),
        Option("disorder", "number", 0.0, "random displacement of the fluid particles from the "
               "lattice, as a fraction of the spacing (uniform in +-disorder per axis; < 0.5)",
               nonneg=True),
        Option("disorder_seed", "int", 0, "seed of that displacement (runs are reproducible)",
               nonneg=True),
        Option("relax_steps", "int", 0, "particle-shifting iterations towards uniform volume "
               "before the run (methods/sph/relax.py), acoustic field off; 0: none", nonneg=True),
        Option("relax_coefficient", "number", 0.25, "shift dr = -A h^2 grad C per iteration: "
               "A in (0, 0.5] (larger steps amplify the shortest lattice modes)",
               positive=True),
    ),
    "fdtd": (
        Option("dx", "number", doc="grid spacing [m]", positive=True),
        Option("dt", "number", None, "time step [s]; default: half the CFL limit",
               positive=True, optional=True),
        Option("c", "number", None, "wave speed override [m/s]; default from the medium",
               positive=True, optional=True),
        Option("guard_interval", "int", 100, "steps between runtime health checks", positive=True),
    ),
    "kwave": (
        Option("dx", "number", doc="grid spacing [m] (cell-centred grid)", positive=True),
        Option("dt", "number", None, "largest time step [s]; default cfl * dx / c; shrunk so "
               "that every snapshot is a whole step", positive=True, optional=True),
        Option("cfl", "number", 0.3, "c dt / dx when dt is not given (limit 2 / (pi sqrt(dim)))",
               positive=True),
        Option("c", "number", None, "wave speed override [m/s]; default from the medium",
               positive=True, optional=True),
        Option("interpolation", "string", "spectral", "line and probe sampling: trigonometric "
               "(band-limited) or multilinear", choices=("spectral", "linear")),
        Option("guard_interval", "int", 100, "steps between runtime health checks", positive=True),
    ),
    "pypde": (
        Option("dx", "number", doc="cell size [m] (cell-centred py-pde CartesianGrid)",
               positive=True),
        Option("dt", "number", None, "largest time step [s]; default: half the stability "
               "limit; shrunk so that every snapshot is a whole step", positive=True,
               optional=True),
        Option("stepper", "string", "runge-kutta", "py-pde fixed-step solver (euler and "
               "adams-bashforth are refused: unstable for the wave equation)",
               choices=("runge-kutta", "euler", "adams-bashforth")),
        Option("backend", "string", "numba", "py-pde backend", choices=("numba", "numpy")),
        Option("c", "number", None, "wave speed override [m/s]; default from the medium",
               positive=True, optional=True),
        Option("probe_interval", "int", 1, "steps between probe samples", positive=True),
        Option("guard_interval", "int", 100, "steps between runtime health checks", positive=True),
    ),
    "exact": (
        Option("spacing", "number", None, "sampling spacing [m]; default: 400 points per axis "
               "in 1-D and 2-D, 100 in 3-D", positive=True, optional=True),
        Option("c", "number", None, "wave speed override [m/s]; default from the medium",
               positive=True, optional=True),
    ),
}


def methods():
    return tuple(SCHEMAS)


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
    if method not in SCHEMAS:
        raise ConfigError("<method>", "method", method, f"allowed: {', '.join(SCHEMAS)}")
    schema = {o.name: o for o in SCHEMAS[method]}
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
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "<file>", str(path), "settings file does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"not valid TOML: {exc}") from None
    out = {}
    for method, table in data.items():
        if method not in SCHEMAS or not isinstance(table, dict):
            raise ConfigError(str(path), method, table,
                              f"settings files hold one table per method: {', '.join(SCHEMAS)}")
        out[method] = (str(path), table)
    return out
