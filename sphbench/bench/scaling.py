"""Study kind `scaling` (paper §3.4, Fig. 9): cost per step against particle count, through the
study command (`sphbench study scaling`, registered in sphbench.study.kinds), cached and
resumable like any study; `scaling_table` measures the same sizes uncached (`sphbench bench
--scaling`).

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
process (its peak memory is that size's alone) by sphbench.bench.points: SPH time per step (one
evaluation, one kick, one drift) on a periodic side^3 lattice at h = 1.2 s, the directed
neighbour pairs per second, the process's resident memory before the particles are built and
its peak after the steps; FDTD time per step on a rigid box of side^3 nodes (the same number
of unknowns per field). A finished size is stored in <cache>/<key>/point.json, key = sha256 of
the point's inputs, the run code's version and the hash of sphbench.bench.points and what it
imports; a re-run reads it back. Timings depend on the machine's load when they were taken: to
re-measure on an idle machine, run with an empty `--cache` directory.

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
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..analyses import scaling as analysis
from ..errors import ConfigError
from ..report import write_table
from ..result import atomic_write_text, read_meta
from ..study.cache import (PACKAGE_DIR, cache_root, canonical_json, code_hash, code_version,
                           commit, new_entry)
from ..study.load import read_head
from ..study.run import report_dir
from . import points
from .fits import fit_exponent, fit_memory

KIND = "scaling"
SCALING_SIDES = (26, 51, 76, 101, 126, 151)   # the paper's Fig. 9 counts: 26^3 ... 151^3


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
# Numbers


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
    """sha256 of a size's inputs, the run code (code_version) and the benchmark code."""
    own = code_hash(PACKAGE_DIR, (points.__name__,))
    text = canonical_json({"benchmark": KIND, "side": side, "steps": steps,
                           "code": code_version(), "bench_code": own})
    return hashlib.sha256(text.encode()).hexdigest()


def _cached(final):
    meta = read_meta(final) or {}
    if meta.get("status") == "ok" and meta.get("kind") == f"benchmark-{KIND}":
        try:
            return json.loads((final / "point.json").read_text())
        except (OSError, ValueError):
            pass
    return None


def run_point(side, steps, cache_dir=None, measure=None):
    """(row, ran): one size from the cache, else measured (in a fresh process) and stored."""
    root = cache_root(cache_dir)
    key = point_key(side, steps)
    final = root / key
    hit = _cached(final)
    if hit is not None:
        return hit, False
    row = (measure or points.subprocess_point)(side, steps)
    tmp = new_entry(root, key)
    atomic_write_text(tmp / "point.json", json.dumps(row, indent=2))
    atomic_write_text(tmp / "meta.json", json.dumps(
        {"status": "ok", "kind": f"benchmark-{KIND}", "side": side, "steps": steps}, indent=2))
    commit(tmp, final)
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
    sphbench.study.run.run_study (attrs: report_dir, results_csv, ran, cached, failed, summary).
    `measure(side, steps) -> row` replaces the fresh-process measurement (tests). A size that
    failed is not cached, so it runs again anyway (retry_failed is accepted for the CLI)."""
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
    out_dir = report_dir(reports_dir, study.name, only)
    csv_path, _ = write_table(table, out_dir / "results")
    analysis.report(study, table, summ, out_dir)
    table.attrs.update(report_dir=str(out_dir), results_csv=str(csv_path), ran=ran,
                       cached=len(rows) - ran, failed=int((table.status != "ok").sum()),
                       summary=summ)
    return table


def scaling_table(sides=SCALING_SIDES, steps=3):
    """The study's measurement, uncached (each size in its own process so peak memory is that
    size's alone), printed as it goes."""
    rows = []
    for side in sides:
        row = points.subprocess_point(side, steps)
        rows.append(row)
        print(f"  {side:>4d}^3 {row['particles']:>9,d} particles: SPH "
              f"{row['sph_step_ms']:9.1f} ms/step, {row['bytes_per_particle']:6.0f} B/particle;"
              f" FDTD {row['fdtd_step_ms']:8.2f} ms/step", flush=True)
    df = pd.DataFrame(rows)
    if not df.empty:
        df.attrs["sph_step_ms_exponent"] = fit_exponent(df.particles, df.sph_step_ms, 132_651)
        df.attrs["fdtd_step_ms_exponent"] = fit_exponent(df.fdtd_nodes, df.fdtd_step_ms, 132_651)
    return df
