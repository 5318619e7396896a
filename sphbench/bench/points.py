"""One size of the scaling study, measured: SPH time per step on a periodic side^3 lattice
(sphbench.bench.lattice), its neighbour pairs and memory, and FDTD time per step on a rigid box
of side^3 nodes. Meant to run in a fresh process (`subprocess_point`), so the peak memory is
that size's alone. The scaling study's cache key hashes this module and what it imports.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from .. import methods
from ..methods.sph.solver import warmup
from ..scene import scene_from_dict
from ..settings import resolve
from .fits import bytes_per_particle
from .lattice import lattice_scene, lattice_settings, step_time

PACKAGE_ROOT = Path(__file__).resolve().parents[2]   # the directory holding sphbench/


def _rss_bytes():
    """Current resident memory of this process [bytes] (Linux /proc; else the peak so far)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return _peak_bytes()


def _peak_bytes():
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024   # KiB on Linux


def _fdtd_step_ms(side):
    """FDTD time per step on a rigid 0.1 m box of side^3 nodes ((side - 1)^3 cells)."""
    L, steps = 0.1, 20
    dx = L / (side - 1)
    c = math.sqrt(1.4 * 0.4 * 253300.0)
    dt = 0.2 * dx / c
    d = {"scene": {"name": "scaling-fdtd", "dim": 3},
         "domain": {"lower": [0.0] * 3, "upper": [L] * 3},
         "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 253300.0},
         "initial": {"profile": "gaussian_pressure", "amplitude": 1.0,
                     "center": [0.5 * L] * 3, "width": 0.1 * L},
         "walls": {f"{a}_{e}": "rigid" for a in "xyz" for e in ("lower", "upper")},
         "time": {"end": steps * dt}, "record": {"snapshots": [steps * dt]}}
    scene = scene_from_dict(d, "<scaling>")
    st = resolve("fdtd", [("<scaling>", {"dx": dx, "dt": dt})])
    res = methods.get("fdtd").run(scene, st)
    return res.cost["dof"], 1e3 * res.cost["wall_time_s"] / res.cost["steps"]


def measure_point(side, steps=3):
    """One size, meant for a fresh process (see the module doc). Returns a JSON-able dict."""
    scene, st = lattice_scene(3, side), lattice_settings()
    compile_s = warmup(scene, st, side**3)
    base = _rss_bytes()                       # interpreter, libraries and compiled kernels
    t0 = time.perf_counter()
    t_step, sysm = step_time(scene, st, steps)
    total_s = time.perf_counter() - t0
    peak = max(_peak_bytes(), base)
    n = sysm.parts.n
    pairs_per_step = sysm.pairs / (steps + 1)   # step_time evaluates once untimed first
    nodes, fdtd_ms = _fdtd_step_ms(side)
    return {"side": side, "particles": n, "steps": steps,
            "sph_step_ms": 1e3 * t_step, "sph_pairs_per_step": pairs_per_step,
            "sph_pairs_per_s": pairs_per_step / t_step,
            "neighbours_per_particle": pairs_per_step / n,
            "base_rss_mb": base / 2**20, "peak_rss_mb": peak / 2**20,
            "bytes_per_particle": bytes_per_particle(base, peak, n),
            "sph_total_s": total_s, "compile_or_load_s": compile_s,
            "fdtd_nodes": nodes, "fdtd_step_ms": fdtd_ms}


def subprocess_point(side, steps):
    """`measure_point` in a fresh Python process (this checkout's sphbench first on its path)."""
    code = ("import json; from sphbench.bench.points import measure_point; "
            f"print(json.dumps(measure_point({side}, {steps})))")
    env = dict(os.environ)
    root = str(PACKAGE_ROOT)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"scaling point {side}^3 failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])
