"""Study kinds besides the case study: a study file with a [benchmark] table names its `kind`,
and that kind's module runs it (`run_study(path, reports_dir, cache_dir, progress, only,
retry_failed)`, returning the results table like sphbench.study.run.run_study).

Modules are named here and imported on use, so the study runner depends on no benchmark code.
A new kind is one module plus one line here (or a `register` call).
"""
from __future__ import annotations

import importlib
import tomllib
from pathlib import Path

from ..errors import ConfigError

_KINDS = {
    "scaling": "sphbench.bench.scaling",
}


def register(kind, module):
    """Add a study kind by the dotted name of its module."""
    _KINDS[kind] = module


def names():
    return tuple(_KINDS)


def benchmark_kind(path):
    """The module running the study file's [benchmark] kind, or None for a case study (and for
    an unreadable file, which the case-study loader reports)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    if "benchmark" not in data:
        return None
    table = data["benchmark"]
    if not isinstance(table, dict):
        raise ConfigError(str(path), "benchmark", table, "must be a table with kind = "
                                                        f"one of {', '.join(_KINDS)}")
    kind = table.get("kind", "<missing>")
    if kind not in _KINDS:
        raise ConfigError(str(path), "benchmark.kind", kind, f"allowed: {', '.join(_KINDS)}")
    return importlib.import_module(_KINDS[kind])
