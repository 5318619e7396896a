"""Running a study: each case from the cache or run and committed, then the results table and
the analysis' report.

A run stopped by UnstableRunError is stored too, with status "unstable" and its partial
snapshots: it is deterministic, so a re-run reports it as failed without running it again
(unless retry_failed=True); a code change changes the key and so retries it anyway.

A study file with a [benchmark] table is another kind of study (sphbench.study.kinds): it goes
to the module registered for its kind, which this runner does not import by name.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from .. import analyses
from ..errors import ConfigError, UnstableRunError
from ..report import write_table
from ..result import ensure_saved, load_result, mark_unstable, read_meta, write_scene
from . import kinds
from .cache import cache_root, commit, discard, key_inputs, load_entry, new_entry
from .load import load_study, method_module

COST_COLUMNS = ("wall_time_s", "compile_time_s", "steps", "dof")


@dataclass
class Outcome:
    status: str             # "ok" | "unstable"
    message: str = ""
    result: object = None   # Result for "ok"
    cost: dict = field(default_factory=dict)
    ran: bool = False       # False: taken from the cache


def _key_record(case):
    return {"key": case.key, **key_inputs(case.scene.raw, case.method, case.settings)}


def _cached(final, retry_failed):
    meta = read_meta(final)
    if meta is None and final.exists():
        warnings.warn(f"damaged cache entry {final}: meta.json missing or unreadable; "
                      "running that case again", stacklevel=2)
    status = (meta or {}).get("status")
    if status == "ok":
        result = load_entry(final)
        if result is None:
            return None        # damaged entry (reported): run again, commit replaces it
        return Outcome("ok", "", result, dict(result.cost))
    if status == "unstable" and not retry_failed:
        return Outcome("unstable", meta.get("message", ""), None, dict(meta.get("cost") or {}))
    return None


def run_case(case, cache_dir=None, retry_failed=False):
    """Result of one case: from the cache, else run into a temporary directory and commit it."""
    root = cache_root(cache_dir)
    final = root / case.key
    hit = _cached(final, retry_failed)
    if hit is not None:
        return hit
    module = method_module(case.method)
    tmp = new_entry(root, case.key)
    try:
        result = module.run(case.scene, dict(case.settings), out_dir=tmp)
    except UnstableRunError as exc:
        mark_unstable(tmp, case.method, case.scene, case.settings, str(exc))
        commit(tmp, final, _key_record(case))
        meta = read_meta(final) or {}
        return Outcome("unstable", str(exc), None, dict(meta.get("cost") or {}), ran=True)
    except BaseException:
        discard(tmp)
        raise
    ensure_saved(tmp, result)
    write_scene(tmp, case.scene)
    commit(tmp, final, _key_record(case))
    # Reload from disk so a fresh run and a cached one look the same to the analysis.
    result = load_result(final)
    return Outcome("ok", "", result, dict(result.cost), ran=True)


def select(study, only=None):
    """The study restricted to the series labelled in `only` (None: all)."""
    if not only:
        return study
    labels = [s.label for s in study.series]
    for label in only:
        if label not in labels:
            raise ConfigError("--only", "series", label, f"allowed: {', '.join(labels)}")
    series = tuple(s for s in study.series if s.label in only)
    cases = tuple(c for c in study.cases if c.series in only)
    return dataclasses.replace(study, series=series, cases=cases)


def report_dir(reports_dir, name, only=None):
    """reports/<name>/ for the whole study; reports/<name>/only-<label>+<label>/ for a run
    restricted by `only`, so a partial run never overwrites the full report."""
    base = Path(reports_dir) / name
    if not only:
        return base
    labels = "+".join(re.sub(r"[^A-Za-z0-9._-]", "_", label) for label in sorted(set(only)))
    if len(labels) > 80:      # many labels: a short stable name instead of a huge path
        labels = hashlib.sha256(labels.encode()).hexdigest()[:12]
    return base / f"only-{labels}"


def _progress_enabled(progress):
    return bool(progress) and sys.stderr.isatty()


def run_cases(cases, cache_dir=None, progress=True, retry_failed=False):
    """Outcomes of `cases`, in order, with a progress bar over cases."""
    from tqdm import tqdm
    outcomes = []
    with tqdm(total=len(cases), unit="case", disable=not _progress_enabled(progress),
              dynamic_ncols=True) as bar:
        for case in cases:
            bar.set_description_str(case.label)
            outcomes.append(run_case(case, cache_dir, retry_failed))
            bar.update(1)
    return outcomes


def build_table(study, cases, outcomes, analysis):
    """One row per case: series, method, swept settings, status, cost, then analysis metrics."""
    base = ["series", "method", *study.swept, "status", "message", *COST_COLUMNS]
    rows, metric_cols = [], []
    for case, out in zip(cases, outcomes):
        row = {"series": case.series, "method": case.method, **case.swept,
               "status": out.status, "message": out.message}
        row.update({k: out.cost.get(k, math.nan) for k in COST_COLUMNS})
        if out.status == "ok":
            metrics = analysis.case_metrics(case, out.result, study)
            clash = set(metrics) & (set(base) | {"key"})
            if clash:
                raise ValueError(f"analysis {analysis.name}: case_metrics returns reserved "
                                 f"column(s) {sorted(clash)}")
            metric_cols += [k for k in metrics if k not in metric_cols]
            row.update(metrics)
        row["key"] = case.key
        rows.append(row)
    return pd.DataFrame(rows, columns=base + metric_cols + ["key"])


def _analysis_for(study):
    analysis = analyses.get(study.analysis)
    if study.analysis is not None and not analysis.found:
        warnings.warn(f"{study.path}: no module sphbench.analyses.{study.analysis}; "
                      "writing the generic report", stacklevel=3)
    return analysis


def run_study(path, reports_dir="reports", cache_dir=None, progress=True, only=None,
              retry_failed=False):
    """Run (or load from the cache) every case, write reports/<name>/, return the results table.

    The table's `attrs` hold report_dir, results_csv and the counts ran / cached / failed.
    With `only`, the table and report cover just those series and go to
    reports/<name>/only-<labels>/ (`report_dir`), leaving the full report as it was.
    A study file with a [benchmark] table goes to its kind's module (sphbench.study.kinds).
    """
    kind = kinds.benchmark_kind(path)
    if kind is not None:
        return kind.run_study(path, reports_dir, cache_dir, progress, only, retry_failed)
    study = select(load_study(path), only)
    analysis = _analysis_for(study)
    outcomes = run_cases(study.cases, cache_dir, progress, retry_failed)
    table = build_table(study, study.cases, outcomes, analysis)
    results = {c.key: o.result for c, o in zip(study.cases, outcomes) if o.status == "ok"}
    out_dir = report_dir(reports_dir, study.name, only)
    csv_path, _ = write_table(table, out_dir / "results", markdown_drop=("key",))
    analysis.report(study, table, results, out_dir)
    table.attrs.update(report_dir=str(out_dir), results_csv=str(csv_path),
                       ran=sum(o.ran for o in outcomes),
                       cached=sum(not o.ran for o in outcomes),
                       failed=sum(o.status != "ok" for o in outcomes))
    return table
