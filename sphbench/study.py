"""Study runner: one scene, several methods, a sweep; every case cached, then one report.

A study file (TOML, usually studies/<name>.toml):

    [study]
    name = "smoothing-length"          # optional, default: the file name; names reports/<name>/
    description = "..."                # optional
    scene = "scenes/piston-1d.toml"    # relative to the study file
    analysis = "smoothing_length"      # optional: module sphbench.analyses.<analysis>

    [[series]]                         # one or more
    label = "sph-full-pressure"        # unique within the study
    method = "sph"                     # sph | fdtd | exact
    settings = { spacing = 1.0e-3, h = 1.0e-3 }          # optional, method settings
    sweep = { h = { start = 1.0e-3, stop = 5.0e-3, num = 41 } }   # optional
    scene_set = { "time.end" = 4.0e-3 }                  # optional, scene overrides
    scene = "scenes/other.toml"        # optional: this series' scene instead of the study's

A sweep entry is a list of values (`h = [1e-3, 2e-3]`) or a range `{ start, stop, num }` with
optional `scale = "linear" | "log"`; range values are rounded to 12 significant digits, so
1.5e-3 is exactly 0.0015 (and a range of integers stays integer). Several keys give the
Cartesian product (the last key varies fastest). `scene_set` keys are dotted paths into the
scene table (`"time.end"`, `"sources.0.v0"`: a number indexes an array of tables); a value
replaces what is there, and the changed scene is validated like a scene file.

Cache: each case is stored in <cache>/<key>/ (a run directory, see sphbench.result), where
key = sha256(canonical JSON of scene table, method, resolved settings, code version). A run
goes into <cache>/.tmp-*/ and is renamed into place only once finished, so an interrupted
study loses nothing it finished and a re-run skips it. A run stopped by UnstableRunError is
stored too, with status "unstable" and its partial snapshots: it is deterministic, so a re-run
reports it as failed without running it again (unless retry_failed=True); a code change
changes the key and so retries it anyway.
"""
from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import sys
import tempfile
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import analyses, methods
from .config import Table
from .errors import ConfigError, UnstableRunError
from .report import write_table
from .result import RunWriter, atomic_write_text, load_result, versions, write_scene
from .scene import Scene, scene_from_dict
from .settings import resolve

CACHE_ENV = "SPHBENCH_CACHE"
COST_COLUMNS = ("wall_time_s", "compile_time_s", "steps", "dof")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


# ---------------------------------------------------------------------------------------------
# Data


@dataclass(frozen=True, eq=False)
class Series:
    label: str
    method: str
    settings: dict          # the series' settings table, as written
    sweep: dict             # setting -> tuple of values (ranges already expanded)
    scene_set: dict         # dotted scene key -> value
    scene: Scene            # the study scene with scene_set applied


@dataclass(frozen=True, eq=False)
class Case:
    series: str
    method: str
    settings: dict          # resolved: every setting of the method
    scene: Scene
    key: str                # cache key (sha256 hex)
    swept: dict = field(default_factory=dict)   # the swept settings of this sweep point
    index: int = 0          # position in the study (0-based)

    @property
    def label(self):
        return " ".join([self.series] + [f"{k}={_short(v)}" for k, v in self.swept.items()])


@dataclass(frozen=True, eq=False)
class Study:
    name: str
    description: str
    path: Path
    scene_path: Path
    scene: Scene            # the scene as in its file (series may override parts)
    analysis: str | None
    series: tuple
    cases: tuple

    @property
    def swept(self):
        """Every swept setting name, in order of first appearance."""
        return tuple(dict.fromkeys(k for s in self.series for k in s.sweep))

    def series_by_label(self, label):
        return next(s for s in self.series if s.label == label)


@dataclass
class Outcome:
    status: str             # "ok" | "unstable"
    message: str = ""
    result: object = None   # Result for "ok"
    cost: dict = field(default_factory=dict)
    ran: bool = False       # False: taken from the cache


def _short(v):
    return f"{v:g}" if isinstance(v, float) else str(v)


# ---------------------------------------------------------------------------------------------
# Loading and validation


def _read_toml(path, what):
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "<file>", str(path), f"{what} does not exist")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"not valid TOML: {exc}") from None


def read_head(path):
    """The study file's tables and the [study] keys every kind of study has: (root, head,
    name, description); the caller reads its own keys from head and finishes it."""
    path = Path(path)
    root = Table(_read_toml(path, "study file"), str(path))
    head = root.table("study")
    name = head.string("name", path.stem)
    if not _NAME.match(name):
        head.fail("name", name, "letters, digits, '.', '_' and '-' only (it names a directory)")
    return root, head, name, head.string("description", "")


def load_study(path):
    """Read a study file and validate every case (scene, settings, method check) before any run."""
    path = Path(path)
    src = str(path)
    root, head, name, description = read_head(path)
    scene_rel = head.string("scene")
    analysis = head.string("analysis", None)
    if analysis is not None and not analyses.valid_name(analysis):
        head.fail("analysis", analysis, "a module name: lower case letters, digits and '_'")
    head.finish()
    raw_series = root.raw("series")
    if not isinstance(raw_series, list) or not raw_series:
        root.fail("series", raw_series, "must be a non-empty array of tables ([[series]])")
    root.finish()

    scene_path = path.parent / scene_rel
    if not scene_path.is_file():
        raise ConfigError(src, "study.scene", scene_rel, f"scene file {scene_path} does not exist")
    scene_data = _read_toml(scene_path, "scene file")
    scene = scene_from_dict(copy.deepcopy(scene_data), str(scene_path))

    series = []
    for i, item in enumerate(raw_series):
        s = _parse_series(i, item, src, scene, scene_data, scene_path)
        if any(o.label == s.label for o in series):
            raise ConfigError(src, f"series[{i}].label", s.label, "labels must be unique")
        series.append(s)
    cases = _expand(series, src)
    return Study(name, description, path, scene_path, scene, analysis, tuple(series), cases)


def _parse_series(i, item, src, scene, scene_data, scene_path):
    t = Table(item, src, f"series[{i}].")
    label = t.string("label")
    method = t.string("method", choices=methods.names())
    own_scene = t.string("scene", None)
    if own_scene is not None:
        # A per-series scene (one study over several scenes, e.g. convergence in 1-D, 2-D, 3-D).
        scene_path = Path(src).parent / own_scene
        if not scene_path.is_file():
            t.fail("scene", own_scene, f"scene file {scene_path} does not exist")
        scene_data = _read_toml(scene_path, "scene file")
        scene = scene_from_dict(copy.deepcopy(scene_data), str(scene_path))
    settings = t.raw("settings", {})
    if not isinstance(settings, dict):
        t.fail("settings", settings, "must be a table of method settings, e.g. { h = 1.0e-3 }")
    raw_sweep = t.raw("sweep", {})
    if not isinstance(raw_sweep, dict):
        t.fail("sweep", raw_sweep, "must be a table: setting = [values] or {start, stop, num}")
    raw_set = t.raw("scene_set", {})
    if not isinstance(raw_set, dict):
        t.fail("scene_set", raw_set, "must be a table of dotted scene keys, e.g. "
                                     "{ \"time.end\" = 4.0e-3 }")
    t.finish()
    prefix = f"series[{i}]."
    sweep = {k: _sweep_values(v, src, f"{prefix}sweep.{k}") for k, v in raw_sweep.items()}
    scene_set = dict(_flatten(raw_set))
    if scene_set:
        data = apply_scene_set(scene_data, scene_set, src, f"{prefix}scene_set.")
        scene = scene_from_dict(data, f"{src} [series '{label}' scene_set, on {scene_path}]")
    return Series(label, method, dict(settings), sweep, scene_set, scene)


def _sweep_values(spec, src, key):
    """A sweep entry -> tuple of values."""
    if isinstance(spec, list):
        if not spec or any(isinstance(v, (list, dict)) for v in spec):
            raise ConfigError(src, key, spec, "must be a non-empty list of setting values")
        return tuple(spec)
    if not isinstance(spec, dict):
        raise ConfigError(src, key, spec, "must be a list of values or { start, stop, num }")
    t = Table(spec, src, f"{key}.")
    start, stop = t.number("start"), t.number("stop")
    num = t.number("num", integer=True, lo=1)
    scale = t.string("scale", "linear", choices=("linear", "log"))
    t.finish()
    if scale == "log" and (start <= 0 or stop <= 0):
        t.fail("scale", scale, "a log range needs start > 0 and stop > 0")
    integer = all(isinstance(spec[k], int) for k in ("start", "stop"))
    return sweep_range(start, stop, num, scale, integer)


def sweep_range(start, stop, num, scale="linear", integer=False):
    """Evenly spaced values rounded to 12 significant digits (0.0015, not 0.0015000000000000002)."""
    space = np.geomspace if scale == "log" else np.linspace
    raw = [start] if num == 1 else space(start, stop, num)
    values = [float(f"{v:.12g}") for v in raw]
    if integer and all(v.is_integer() for v in values):
        values = [int(v) for v in values]
    return tuple(values)


def _flatten(table, prefix=""):
    """{ time = { end = 1 } } and { "time.end" = 1 } both -> ("time.end", 1)."""
    for k, v in table.items():
        if isinstance(v, dict) and v:
            yield from _flatten(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def apply_scene_set(data, overrides, src="<scene_set>", prefix=""):
    """A deep copy of the scene table with dotted-key overrides applied."""
    data = copy.deepcopy(data)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = data
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            where = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                if not (part.isdigit() and int(part) < len(node)):
                    raise ConfigError(src, prefix + dotted, value,
                                      f"'{where}': index into an array of {len(node)} entries")
                part = int(part)
            elif not isinstance(node, dict):
                raise ConfigError(src, prefix + dotted, value,
                                  f"'{'.'.join(parts[:depth])}' is a value, not a table")
            if last:
                node[part] = copy.deepcopy(value)
            else:
                if isinstance(node, dict) and part not in node:
                    node[part] = {}
                node = node[part]
    return data


def _method_module(name):
    try:
        return methods.get(name)
    except ModuleNotFoundError as exc:
        raise ConfigError("<method>", "method", name,
                          f"method is registered but cannot be imported: {exc}") from None


def _expand(series, src):
    """Every series x sweep point -> a resolved, checked Case."""
    points = [(s, dict(zip(s.sweep, combo)))
              for s in series for combo in itertools.product(*s.sweep.values())]
    modules = {s.method: _method_module(s.method) for s in series}
    cases = []
    for n, (s, point) in enumerate(points):
        where = f"{src} [series '{s.label}', case {n + 1}/{len(points)}"
        where += (": " + ", ".join(f"{k}={v!r}" for k, v in point.items()) + "]") if point else "]"
        layers = [(f"{src} [series '{s.label}' settings]", s.settings)]
        if point:
            layers.append((where, point))
        settings = resolve(s.method, layers)
        _check(modules[s.method], s.scene, settings, where)
        key = cache_key(s.scene.raw, s.method, settings)
        cases.append(Case(s.label, s.method, settings, s.scene, key, point, n))
    return tuple(cases)


def _check(module, scene, settings, where):
    check = getattr(module, "check", None)
    if check is None:
        return
    try:
        check(scene, dict(settings))
    except ConfigError as exc:
        # Re-label with the study file and the case, keep the method's key and allowed values.
        via = f" (reported by {exc.source})" if exc.source not in ("", "<settings>") else ""
        raise ConfigError(where, exc.key, exc.value, f"{exc.allowed}{via}") from None


# ---------------------------------------------------------------------------------------------
# Cache


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (tuple, set, np.ndarray)):
        return list(obj)
    return str(obj)        # TOML dates and anything else exotic: stable text


def canonical_json(obj):
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)


# Code that decides what a run computes; analyses, reports and the CLI only read results, so
# changing them keeps the cache.
RUN_CODE = ("methods", "kernels.py", "scene.py", "settings.py", "config.py", "result.py",
            "errors.py")


@functools.lru_cache(maxsize=None)
def code_version():
    """sha256 of the code that computes runs (paths and contents): changing it invalidates the
    cache."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root)
        if "__pycache__" in f.parts or rel.parts[0] not in RUN_CODE:
            continue
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()


def key_inputs(scene_raw, method, settings):
    return {"scene": scene_raw, "method": method, "settings": settings, "code": code_version()}


def cache_key(scene_raw, method, settings):
    text = canonical_json(key_inputs(scene_raw, method, settings))
    return hashlib.sha256(text.encode()).hexdigest()


def cache_root(cache_dir=None):
    """Argument, else $SPHBENCH_CACHE, else ./.sphbench_cache."""
    return Path(cache_dir or os.environ.get(CACHE_ENV) or Path.cwd() / ".sphbench_cache")


def read_meta(directory):
    """meta.json of a run directory, or None when absent or unreadable."""
    try:
        return json.loads((Path(directory) / "meta.json").read_text())
    except (OSError, ValueError):
        return None


def ensure_saved(out_dir, result):
    """Make `out_dir` a complete run directory, for methods that did not call RunWriter.finish."""
    meta = read_meta(out_dir)
    if meta and meta.get("status") == "ok":
        return
    writer = RunWriter(out_dir)
    if not any(Path(out_dir).glob("snapshot_*.npz")):
        for snap in result.snapshots:
            writer.snapshot(snap)
    writer.finish(result)


def mark_unstable(directory, method, scene, settings, message):
    """Record a guard-stopped run: status "unstable", the snapshots it had written, the message.

    Whatever meta.json the method wrote is kept; status, message and the snapshot list
    (what is really on disk) are set here.
    """
    directory = Path(directory)
    meta = read_meta(directory) or {}
    snaps = []
    for f in sorted(directory.glob("snapshot_*.npz")):
        with np.load(f) as z:
            snaps.append({"t": float(z["t"]), "file": f.name})
    meta = {"method": method, "scene": scene.name, "settings": settings,
            "cost": {}, "versions": versions(), **meta,
            "status": "unstable", "message": message, "snapshots": snaps}
    atomic_write_text(directory / "meta.json", json.dumps(meta, indent=2, default=_json_default))


def _commit(tmp, final, case):
    """Move a finished run directory into place (replacing a stale or failed entry)."""
    inputs = key_inputs(case.scene.raw, case.method, case.settings)
    atomic_write_text(tmp / "cache_key.json",
                      json.dumps({"key": case.key, **inputs}, indent=2, default=_json_default))
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".old-{case.key[:16]}-"))
        os.replace(final, old / "run")
    try:
        os.replace(tmp, final)
    except OSError:
        # Another process finished the same case first: keep its copy.
        if (read_meta(final) or {}).get("status") != "ok":
            raise
        shutil.rmtree(tmp, ignore_errors=True)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _cached(final, retry_failed):
    meta = read_meta(final)
    status = (meta or {}).get("status")
    if status == "ok":
        try:
            result = load_result(final)
        except (OSError, KeyError, ValueError):
            return None        # damaged entry: run again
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
    module = _method_module(case.method)
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=f".tmp-{case.key[:16]}-"))
    tmp.chmod(0o755)       # mkdtemp makes it private; cache entries are plain readable dirs
    try:
        result = module.run(case.scene, dict(case.settings), out_dir=tmp)
    except UnstableRunError as exc:
        mark_unstable(tmp, case.method, case.scene, case.settings, str(exc))
        _commit(tmp, final, case)
        meta = read_meta(final) or {}
        return Outcome("unstable", str(exc), None, dict(meta.get("cost") or {}), ran=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    ensure_saved(tmp, result)
    write_scene(tmp, case.scene)
    _commit(tmp, final, case)
    # Reload from disk so a fresh run and a cached one look the same to the analysis.
    result = load_result(final)
    return Outcome("ok", "", result, dict(result.cost), ran=True)


# ---------------------------------------------------------------------------------------------
# Running a study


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
    With `only`, the table and report cover just those series (and overwrite the full report).
    A study file with a [benchmark] table (studies/scaling.toml) goes to sphbench.scaling.
    """
    from . import scaling
    if scaling.is_benchmark_study(path):
        return scaling.run_study(path, reports_dir, cache_dir, progress, only, retry_failed)
    study = select(load_study(path), only)
    analysis = _analysis_for(study)
    outcomes = run_cases(study.cases, cache_dir, progress, retry_failed)
    table = build_table(study, study.cases, outcomes, analysis)
    results = {c.key: o.result for c, o in zip(study.cases, outcomes) if o.status == "ok"}
    out_dir = Path(reports_dir) / study.name
    csv_path, _ = write_table(table, out_dir / "results", markdown_drop=("key",))
    analysis.report(study, table, results, out_dir)
    table.attrs.update(report_dir=str(out_dir), results_csv=str(csv_path),
                       ran=sum(o.ran for o in outcomes),
                       cached=sum(not o.ran for o in outcomes),
                       failed=sum(o.status != "ok" for o in outcomes))
    return table
