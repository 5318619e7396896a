"""Study `scaling` (paper §3.4, Fig. 9): cost per step against particle count, through the study
command (`sphbench study scaling`), cached and resumable like any study.

A benchmark study file has a [benchmark] table instead of [[series]]:

    [study]
    name = "scaling"
    description = "..."
    [benchmark]
    kind = "scaling"
    sides = [26, 51, 76, 101, 126, 151]   # side^3 lattices: 17,576 ... 3,442,951 particles
    steps = 3                             # timed steps per size (after one untimed step)
    fit_from = 132651                     # fit the exponent over N >= this
    memory_budget_gib = 24.0              # the largest size must fit in this

Each size is one case, labelled `<side>^3` (so `--only 26^3 51^3` caps N), measured in a fresh
process (its peak memory is that size's alone) by `measure_point`: SPH time per leapfrog step
on a periodic side^3 lattice at h = 1.2 s (sphbench.bench's lattice and step), the directed
neighbour pairs per second, the process's resident memory before the particles are built and
its peak after the steps; FDTD time per step on a rigid box of side^3 nodes (the same number
of unknowns per field). A finished size is stored in <cache>/<key>/point.json, key = sha256 of
the point's inputs and the code that computes it; a re-run reads it back. Timings depend on
the machine's load when they were taken: to re-measure on an idle machine, run with an empty
`--cache` directory.

Memory per particle is reported two ways: (peak - base) / N at each size, and the slope of
peak memory against N over the fitted sizes (the marginal cost of one more particle, free of
the fixed cost of the interpreter and compiled kernels), which gives the projected peak at the
largest size against the budget.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import ConfigError
from .report import write_table
from .result import atomic_write_text

KIND = "scaling"
H_OVER_S = 1.2


def is_benchmark_study(path):
    """True when the study file has a [benchmark] table (read here, not by sphbench.study)."""
    import tomllib
    try:
        return "benchmark" in tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return False       # sphbench.study reports the unreadable file


@dataclass(frozen=True)
class ScalingStudy:
    name: str
    description: str
    path: Path
    sides: tuple
    steps: int
    fit_from: int
    memory_budget_gib: float
    largest: int            # particles of the study's largest size, kept when --only caps it

    @property
    def labels(self):
        return tuple(f"{s}^3" for s in self.sides)


def load(path):
    """Read and validate a scaling study file (one ConfigError naming the key before any work)."""
    from .study import read_head
    path = Path(path)
    root, head, name, description = read_head(path)
    analysis = head.string("analysis", KIND)
    if analysis != KIND:
        head.fail("analysis", analysis, f"a benchmark study has analysis {KIND!r}")
    head.finish()
    b = root.table("benchmark")
    b.string("kind", choices=(KIND,))
    sides = b.raw("sides")
    if (not isinstance(sides, list) or not sides
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 4 for s in sides)
            or len(set(sides)) != len(sides)):
        b.fail("sides", sides, "a non-empty list of distinct integers >= 4 (side^3 lattices)")
    steps = b.number("steps", 3, integer=True, lo=1)
    fit_from = b.number("fit_from", 132_651, integer=True, lo=1)
    budget = b.number("memory_budget_gib", 24.0, positive=True)
    b.finish()
    root.finish()
    return ScalingStudy(name, description, path, tuple(sorted(sides)), int(steps),
                        int(fit_from), float(budget), max(sides) ** 3)


# ---------------------------------------------------------------------------------------------
# One size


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
    from . import methods
    from .scene import scene_from_dict
    from .settings import resolve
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
    from .bench import _box, _settings, _step_time
    from .methods.sph.solver import warmup
    scene, st = _box(3, side), _settings()
    compile_s = warmup(scene, st, side**3)
    base = _rss_bytes()                       # interpreter, libraries and compiled kernels
    t0 = time.perf_counter()
    t_step, sysm = _step_time(scene, st, steps)
    total_s = time.perf_counter() - t0
    peak = max(_peak_bytes(), base)
    n = sysm.parts.n
    pairs_per_step = sysm.pairs / (steps + 1)   # _step_time evaluates once untimed first
    nodes, fdtd_ms = _fdtd_step_ms(side)
    return {"side": side, "particles": n, "steps": steps,
            "sph_step_ms": 1e3 * t_step, "sph_pairs_per_step": pairs_per_step,
            "sph_pairs_per_s": pairs_per_step / t_step,
            "neighbours_per_particle": pairs_per_step / n,
            "base_rss_mb": base / 2**20, "peak_rss_mb": peak / 2**20,
            "bytes_per_particle": bytes_per_particle(base, peak, n),
            "sph_total_s": total_s, "compile_or_load_s": compile_s,
            "fdtd_nodes": nodes, "fdtd_step_ms": fdtd_ms}


def _subprocess_point(side, steps):
    code = ("import json; from sphbench.scaling import measure_point; "
            f"print(json.dumps(measure_point({side}, {steps})))")
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"scaling point {side}^3 failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------------------------------
# Numbers


def bytes_per_particle(base_bytes, peak_bytes, n):
    """Memory the particles added, per particle: (peak - base) / N."""
    return (peak_bytes - base_bytes) / n


def fit_exponent(n, t, n_min=0):
    """Least-squares slope of log t against log n over n >= n_min (NaN with < 2 points)."""
    n, t = np.asarray(n, float), np.asarray(t, float)
    keep = (n >= n_min) & (t > 0)
    if keep.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(n[keep]), np.log(t[keep]), 1)[0])


def fit_memory(n, peak_bytes, n_min=0):
    """(slope [bytes / particle], intercept [bytes]) of peak memory against n over n >= n_min."""
    n, m = np.asarray(n, float), np.asarray(peak_bytes, float)
    keep = n >= n_min
    if keep.sum() < 2:
        return math.nan, math.nan
    slope, icpt = np.polyfit(n[keep], m[keep], 1)
    return float(slope), float(icpt)


def summarise(table, study):
    """Fitted exponents and the memory projection, from the table of sizes."""
    ok = table[table.status == "ok"]
    out = {"sph_exponent": fit_exponent(ok.particles, ok.sph_step_ms, study.fit_from),
           "fdtd_exponent": fit_exponent(ok.fdtd_nodes, ok.fdtd_step_ms, study.fit_from),
           "fit_from": study.fit_from, "fitted_sizes": int((ok.particles >= study.fit_from).sum())}
    slope, icpt = fit_memory(ok.particles, ok.peak_rss_mb * 2**20, study.fit_from)
    n_max = study.largest
    out.update(marginal_bytes_per_particle=slope, projected_peak_gib=(icpt + slope * n_max) / 2**30,
               projected_for_particles=n_max, memory_budget_gib=study.memory_budget_gib)
    if (ok.particles == n_max).any():
        out["measured_peak_gib"] = float(ok[ok.particles == n_max].peak_rss_mb.iloc[0]) / 1024
    return out


# ---------------------------------------------------------------------------------------------
# Cache and run


def point_key(side, steps):
    from .study import canonical_json, code_version
    here = Path(__file__).resolve().parent
    own = hashlib.sha256((here / "bench.py").read_bytes() + b"\0"
                         + Path(__file__).read_bytes()).hexdigest()
    text = canonical_json({"benchmark": KIND, "side": side, "steps": steps,
                           "code": code_version(), "bench_code": own})
    return hashlib.sha256(text.encode()).hexdigest()


def _cached(final):
    try:
        meta = json.loads((final / "meta.json").read_text())
        if meta.get("status") == "ok" and meta.get("kind") == f"benchmark-{KIND}":
            return json.loads((final / "point.json").read_text())
    except (OSError, ValueError):
        pass
    return None


def run_point(side, steps, cache_dir=None, measure=None):
    """(row, ran): one size from the cache, else measured (in a fresh process) and stored."""
    from .study import cache_root
    root = cache_root(cache_dir)
    key = point_key(side, steps)
    final = root / key
    hit = _cached(final)
    if hit is not None:
        return hit, False
    row = (measure or _subprocess_point)(side, steps)
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=f".tmp-{key[:16]}-"))
    tmp.chmod(0o755)
    atomic_write_text(tmp / "point.json", json.dumps(row, indent=2))
    atomic_write_text(tmp / "meta.json", json.dumps(
        {"status": "ok", "kind": f"benchmark-{KIND}", "side": side, "steps": steps}, indent=2))
    if final.exists():
        shutil.rmtree(final, ignore_errors=True)
    try:
        os.replace(tmp, final)
    except OSError:        # another process stored the same size first: keep its copy
        shutil.rmtree(tmp, ignore_errors=True)
    return row, True


def select(study, only):
    if not only:
        return study
    for label in only:
        if label not in study.labels:
            raise ConfigError("--only", "series", label, f"allowed: {', '.join(study.labels)}")
    sides = tuple(s for s, lab in zip(study.sides, study.labels) if lab in only)
    return dataclasses.replace(study, sides=sides)


def run_study(path, reports_dir="reports", cache_dir=None, progress=True, only=None,
              retry_failed=False, measure=None):
    """Every size (cached ones read back), then reports/<name>/; returns the table like
    sphbench.study.run_study (attrs: report_dir, results_csv, ran, cached, failed, summary).
    `measure(side, steps) -> row` replaces the fresh-process measurement (tests). A size that
    failed is not cached, so it runs again anyway (retry_failed is accepted for the CLI)."""
    from .analyses import scaling as analysis
    study = select(load(path), only)
    rows, ran = [], 0
    for side, label in zip(study.sides, study.labels):
        t0 = time.perf_counter()
        try:
            row, fresh = run_point(side, study.steps, cache_dir, measure)
            status, message = "ok", ""
        except RuntimeError as exc:      # a size that cannot run (e.g. out of memory)
            row, fresh, status, message = {"side": side}, True, "failed", str(exc)[-300:]
        ran += fresh
        rows.append({"series": label, "status": status, "message": message, **row})
        if progress:
            print(f"  {label}: {'measured' if fresh else 'cached'} "
                  f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
    table = pd.DataFrame(rows)
    for col in ("particles", "sph_step_ms", "fdtd_nodes", "fdtd_step_ms", "peak_rss_mb"):
        if col not in table:
            table[col] = math.nan
    summ = summarise(table, study)
    out_dir = Path(reports_dir) / study.name
    csv_path, _ = write_table(table, out_dir / "results")
    analysis.report(study, table, summ, out_dir)
    table.attrs.update(report_dir=str(out_dir), results_csv=str(csv_path), ran=ran,
                       cached=len(rows) - ran, failed=int((table.status != "ok").sum()),
                       summary=summ)
    return table
