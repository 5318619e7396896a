"""Size and cost before work: each method's `estimate` (memory, unknowns, steps), a cost
model fitted to measured wall times, and the limits `run` and `study` apply before anything
is allocated (the machine's free memory or --max-memory; an estimated hour or more asks for
--force). `python -m sphbench.budget` refits the cost model from the committed reports."""
from __future__ import annotations

import functools
import math
import os
import re
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

from . import methods
from .errors import ConfigError

COST_MODEL = Path(__file__).resolve().parent.parent / "references" / "cost-model.toml"
MAX_HOURS = 1.0          # a case estimated longer than this needs --force
MEMORY_SHARE = 0.9       # of the available memory a run may plan to use

_UNITS = {"": 1, "b": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def parse_size(text, option="--max-memory"):
    """'8G', '512M', '2.5g', '1e9' -> bytes."""
    m = re.fullmatch(r"\s*([0-9.]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?\s*", str(text))
    if m is None or float(m.group(1)) <= 0:
        raise ConfigError(option, option.lstrip("-"), text,
                          "a positive size, e.g. 8G, 512M or 2000000000 (bytes)")
    return int(float(m.group(1)) * _UNITS[m.group(2).lower()])


def human_bytes(n):
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def human_seconds(s):
    if s is None or not math.isfinite(s):
        return "?"
    if s >= 3600:
        return f"{s / 3600:.3g} h"
    if s >= 60:
        return f"{s / 60:.3g} min"
    return f"{s:.2g} s"


def available_memory():
    """Bytes the machine can give a new process now (MemAvailable), None if unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


# ------------------------------------------------------------------------------ cost model

@dataclass(frozen=True)
class CostModel:
    """Wall time of a run: steps * (a + b * unknowns) for a stepping method, a + b * unknowns
    for one without steps; (a, b) per method and dimension."""
    coefficients: dict       # (method, dim) -> (a, b)

    def seconds(self, method, dim, est):
        ab = self.coefficients.get((method, dim))
        if ab is None:
            return None
        a, b = ab
        per = a + b * work_of(est)
        return per * est.steps if est.steps else per


def work_of(est):
    return est.work or est.unknowns


@functools.lru_cache(maxsize=None)
def load_cost_model(path=COST_MODEL):
    """The stored cost model (read once per process; `refit` rewrites the file)."""
    try:
        raw = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return CostModel({})
    coeffs = {}
    for method, dims in raw.items():
        if isinstance(dims, dict):
            for dim, ab in dims.items():
                coeffs[(method, int(dim))] = (float(ab["a"]), float(ab["b"]))
    return CostModel(coeffs)


def fit_cost(samples):
    """(a, b) per (method, dim) by least squares in relative error (small and large cases
    weigh alike), from samples (method, dim, wall_time_s, steps, work per step)."""
    import numpy as np

    groups = {}
    for method, dim, wall, steps, work in samples:
        groups.setdefault((method, int(dim)), []).append(
            (wall / steps if steps else wall, float(work)))
    out = {}
    for key, rows in sorted(groups.items()):
        y, w = np.array(rows).T
        A = np.stack([np.ones(len(y)), w], axis=1) / y[:, None]
        (a, b), *_ = np.linalg.lstsq(A, np.ones(len(y)), rcond=None)
        if b <= 0 or a < 0:        # too few sizes to separate the two: one rate through 0
            a, b = 0.0, float(np.median(y / w))
        out[key] = (float(a), float(b))
    return out


def samples_from_report(study_path, results_csv):
    """(method, dim, wall, steps, work) of each finished case of a committed report, its work
    from the case's own estimate (rows are the study's cases in order; the keys change with
    the code, so a row is matched by position and its series and method checked)."""
    import pandas as pd

    from .study.load import load_study

    table = pd.read_csv(results_csv)
    cases = load_study(study_path).cases
    out = []
    for i, row in table.iterrows():
        case = cases[i] if i < len(cases) else None
        if (case is None or case.series != row["series"] or case.method != row["method"]
                or row["status"] != "ok" or not row["wall_time_s"] > 0):
            continue
        est = estimate_of(case.method, case.scene, case.settings)
        if est is not None:
            out.append((case.method, case.scene.dim, float(row["wall_time_s"]),
                        int(row["steps"]), work_of(est)))
    return out


# ------------------------------------------------------------------------------ limits

def estimate_of(method, scene, settings):
    """The method's Estimate, None for a method without `estimate` (a plug-in)."""
    module = methods.get(method)
    fn = getattr(module, "estimate", None)
    return None if fn is None else fn(scene, dict(settings))


def check_fits(est, method, scene, *, max_memory=None, force=False, model=None, where=None):
    """Raise ConfigError, naming the key that sets the size, when the run would need more
    memory than allowed or (without force) longer than MAX_HOURS. Returns the estimated
    seconds (None: no cost model for this method)."""
    if est is None:
        return None
    where = where or scene.source
    limit, limit_name = _memory_limit(max_memory)
    size = (f"{est.unknowns:,} {est.what}" + (f" x {est.steps:,} steps" if est.steps else ""))
    if limit is not None and est.bytes > limit:
        if est.history_bytes > est.bytes / 2:    # the probe histories: the steps drive it
            key, value, fix = "time.end", scene.t_end, "shorten time.end"
            size += f", {human_bytes(est.history_bytes)} of them probe histories"
        else:
            key, value, fix = est.key, est.value, f"coarsen {est.key}"
        raise ConfigError(where, key, value,
                          f"this {method} run needs about {human_bytes(est.bytes)} ({size}), "
                          f"more than {limit_name} ({human_bytes(limit)}); {fix} "
                          "(or pass --max-memory if the estimate is too cautious)")
    seconds = (model or load_cost_model()).seconds(method, scene.dim, est)
    if not force and seconds is not None and seconds > MAX_HOURS * 3600:
        raise ConfigError(where, est.key, est.value,
                          f"this {method} run is estimated at {human_seconds(seconds)} ({size} "
                          f"to time.end = {scene.t_end:g} s) on this project's reference "
                          f"machine, over {MAX_HOURS:g} h; pass --force to run it anyway, or "
                          f"coarsen {est.key} / shorten time.end")
    return seconds


def _memory_limit(max_memory):
    if max_memory is not None:
        return parse_size(max_memory), "--max-memory"
    free = available_memory()
    if free is None:
        return None, ""
    return int(free * MEMORY_SHARE), f"{MEMORY_SHARE:.0%} of the memory available now"


def describe(method, scene, est, *, max_memory=None, force=False):
    """One line for --dry-run: the estimate, and why a real run would be refused."""
    if est is None:
        return f"{method} on {scene.name}: no size estimate (the method has no `estimate`)"
    steps = f"{est.steps:,} steps" if est.steps else "no time steps"
    seconds = load_cost_model().seconds(method, scene.dim, est)
    line = (f"{method} on {scene.name}: {est.unknowns:,} {est.what}, {steps}, "
            f"about {human_bytes(est.bytes)}, estimated {human_seconds(seconds)} (compilation apart)")
    try:
        check_fits(est, method, scene, max_memory=max_memory, force=force)
    except ConfigError as exc:
        line += f"\n  would be refused: {exc.allowed}"
    return line


# ------------------------------------------------------------------------------ refit

def _write_model(path, coeffs, sources):
    lines = ["# Wall time per step t = a + b * work [s] (exact: per run) for each method and",
             "# dimension; work = particles x neighbours for SPH, grid or sample points",
             "# otherwise. Fitted by `python -m sphbench.budget` to the wall_time_s of the",
             "# committed reports of the studies below (this project's 2-core machine); used",
             "# for the estimated time of --dry-run, `sphbench studies` and the --force limit.",
             "sources = [" + ", ".join(f'"{s}"' for s in sources) + "]", ""]
    for (m, dim), (a, b) in sorted(coeffs.items()):
        lines += [f'[{m}."{dim}"]', f"a = {a:.4e}", f"b = {b:.4e}", ""]
    from .result import atomic_write_text
    atomic_write_text(Path(path), "\n".join(lines))


def refit(path=COST_MODEL):
    """Fit the cost model to the committed reports its file names, and rewrite it. Returns
    the coefficients and, per source study, the ratios measured / estimated."""
    root = Path(path).resolve().parent.parent
    sources = tomllib.loads(Path(path).read_text())["sources"]
    samples = {name: samples_from_report(root / "studies" / f"{name}.toml",
                                         root / "reports" / name / "results.csv")
               for name in sources}
    coeffs = fit_cost([s for rows in samples.values() for s in rows])
    _write_model(path, coeffs, sources)
    load_cost_model.cache_clear()
    model = CostModel(coeffs)
    ratios = {name: [wall / ((a + b * work) * (steps or 1))
                     for method, dim, wall, steps, work in rows
                     for a, b in [model.coefficients[(method, dim)]]]
              for name, rows in samples.items()}
    return coeffs, ratios


if __name__ == "__main__":
    import statistics

    coeffs, ratios = refit()
    for (m, d), (a, b) in sorted(coeffs.items()):
        print(f"{m} {d}-D: {a:.3e} s + {b:.3e} s per unit of work, per step")
    for name, r in ratios.items():
        within = sum(0.25 <= x <= 4.0 for x in r)
        print(f"{name}: {len(r)} cases, measured / estimated median {statistics.median(r):.2f}, "
              f"{within} within 4x")
    sys.exit(0)
