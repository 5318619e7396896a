"""The exact solutions (`sphbench.exact`) as a method: sampled on a cell-centred grid at every
snapshot time, on the scene's lines and at its probes, and written like any method's run.
Which scenes have one, and the formulas: docs/exact-solutions.md."""
from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd

from .. import exact
from ..errors import ConfigError
from ..exact.standing_mode import mode_parameters
from ..result import Result, RunWriter, Snapshot
from ..settings import Option
from .common import grid_estimate

# how a scene is discretised with this method: `sphbench settings --method exact`
SETTINGS = (
    Option("spacing", "number", None, "sampling spacing [m]; default: 400 points per axis "
           "in 1-D and 2-D, 100 in 3-D", positive=True, optional=True),
    Option("c", "number", None, "wave speed override [m/s]; default from the medium",
           positive=True, optional=True),
)


DEFAULT_POINTS = {1: 400, 2: 400, 3: 100}   # 400^3 samples would be ~3.6 GB per snapshot
MIN_PROBE_SAMPLES = 1000


def check(scene, settings):
    """Raise the ConfigError of `exact.kind` before any work if the scene has no exact
    solution, or if it has [[media]] and a wave-speed override."""
    if exact.kind(scene) == "interface" and settings.get("c") is not None:
        raise ConfigError(scene.source, "exact.c", settings["c"], "a wave-speed override is "
                          "not allowed with [[media]]: each medium has its own speed")


def grid_counts(scene, spacing=None):
    """Sample points along each axis."""
    counts = []
    for length in scene.length:
        n = DEFAULT_POINTS[scene.dim] if spacing is None else math.ceil(length / spacing - 1e-9)
        counts.append(max(int(n), 1))
    return counts


def grid_axes(scene, spacing=None):
    """Cell-centred sample coordinates along each axis (list of arrays)."""
    return [lo + (np.arange(n) + 0.5) * length / n
            for lo, length, n in zip(scene.lower, scene.length, grid_counts(scene, spacing))]


def sample_grid(scene, spacing=None):
    """Cell-centred sample points (N, dim), 'ij' order, and the number per axis."""
    axes = grid_axes(scene, spacing)
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1), [len(a) for a in axes]


def probe_times(scene, c=None):
    """At least 1000 samples, at least 100 per shortest transit time or wave period and 10 per
    pulse width over c; at most 1,000,000."""
    c = exact.wave_speed(scene, c)
    scales = [min(scene.length) / c]
    scales += [1.0 / p.frequency for p in scene.pistons if p.history == "sine"]
    if scene.initial.profile == "standing_mode":
        omega = mode_parameters(scene, c)[2]
        if omega > 0:
            scales.append(2 * np.pi / omega)
    if scene.initial.profile == "travelling_wave":
        scales.append(exact.travelling_wave.period(scene, c))
    if scene.initial.profile in ("gaussian_velocity", "gaussian_pressure"):
        scales.append(10.0 * scene.initial.params["width"] / c)   # >= 10 samples per w / c
    n = max(MIN_PROBE_SAMPLES, math.ceil(100 * scene.t_end / min(scales)) + 1)
    return np.linspace(0.0, scene.t_end, min(n, 1_000_000))


def _probe_table(scene, c):
    t = probe_times(scene, c)
    cols = {"t": t}
    if scene.probes and exact.kind(scene) == "box_modal":     # all probes in one product
        hist = exact.modal_solution(scene, c).pressure_history(np.asarray(scene.probes), t)
        cols.update({f"p{k}": hist[:, k] for k in range(len(scene.probes))})
        return pd.DataFrame(cols)
    for k, pt in enumerate(scene.probes):
        cols[f"p{k}"] = exact.pressure_history(scene, pt, t, c)
    return pd.DataFrame(cols)


def run(scene, settings, out_dir=None, progress=False):
    """Sample the exact solution at every snapshot time; writes the run like any method."""
    check(scene, settings)
    start = time.perf_counter()
    c = settings.get("c")
    axes = grid_axes(scene, settings.get("spacing"))
    x, counts = sample_grid(scene, settings.get("spacing"))
    writer = RunWriter(out_dir)
    meta = {"grid": counts, "c": exact.wave_speed(scene, c)}
    sol = None
    if exact.kind(scene) == "box_modal":
        sol = exact.modal_solution(scene, c)
        meta["modal"] = sol.describe()
    result = Result(method="exact", scene=scene.name, settings=dict(settings), meta=meta)
    for t in scene.snapshots:
        extra = {}
        for k, line in enumerate(scene.lines):
            pts = line.points()
            extra[f"line{k}_x"] = pts
            extra[f"line{k}_p"] = exact.pressure(scene, pts, t, c)
        if sol is not None:           # tensor-grid evaluation: one matrix product per axis
            p_t = sol.pressure_grid(axes, t).reshape(-1)
            v_t = sol.velocity_grid(axes, t).reshape(-1, scene.dim)
        else:
            p_t, v_t = exact.pressure(scene, x, t, c), exact.velocity(scene, x, t, c)
        snap = Snapshot(t, x, p_t, v_t, extra)
        result.snapshots.append(snap)
        writer.snapshot(snap)
        if progress:
            print(f"exact: snapshot t = {t:.6g} s")
    result.probes = _probe_table(scene, c)
    result.cost = {"wall_time_s": time.perf_counter() - start, "compile_time_s": 0.0,
                   "steps": 0, "dof": int(len(x))}
    writer.finish(result)
    return result


def estimate(scene, settings):
    """Sample points of the snapshots (no time stepping: steps = 0) and the probe table."""
    spacing = settings.get("spacing")
    rows = len(probe_times(scene, settings.get("c")))
    est = grid_estimate(scene, grid_counts(scene, spacing), scene.dim + 2, None,
                        "exact.spacing", spacing, probe_rows=rows)
    return est._replace(what="sample points")
