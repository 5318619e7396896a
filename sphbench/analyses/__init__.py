"""Analysis registry: `sphbench.analyses.<name>` turns a study's results into its report.

An analysis module may define

    case_metrics(case, result, study) -> dict
        extra columns for one finished case (called only for cases with status "ok")
    report(study, table, results, out_dir) -> None
        figures, extra tables and report.md; `table` is the results DataFrame (already
        written to out_dir/results.csv and results.md), `results` maps case.key -> Result
        for the cases with status "ok"
    check_study(study) -> None
        called when the study file is loaded, before any run: raise ConfigError for what
        this analysis cannot use (e.g. a series `family` it does not know)

Whatever a module leaves out (or a study without a module) gets the generic default:
no extra columns, and a report.md that lists the cases.
"""
from __future__ import annotations

import importlib
import pkgutil
import re
from dataclasses import dataclass

_NAME = re.compile(r"^[a-z_][a-z0-9_]*$")


def names():
    """Analysis modules present in this package."""
    found = (m.name for m in pkgutil.iter_modules(__path__))
    return tuple(sorted(n for n in found if not n.startswith("_")))


def valid_name(name):
    return bool(_NAME.match(name))


def _import(name):
    """The module, or None when it does not exist (an import error *inside* it still raises)."""
    full = f"{__name__}.{name}"
    try:
        return importlib.import_module(full)
    except ModuleNotFoundError as exc:
        if exc.name == full:
            return None
        raise


@dataclass(frozen=True)
class Analysis:
    name: str
    module: object = None     # None: the generic default

    @property
    def found(self):
        return self.module is not None

    def case_metrics(self, case, result, study):
        fn = getattr(self.module, "case_metrics", None)
        return dict(fn(case, result, study) or {}) if fn else {}

    def check_study(self, study):
        fn = getattr(self.module, "check_study", None)
        if fn:
            fn(study)

    def report(self, study, table, results, out_dir):
        fn = getattr(self.module, "report", None) or default_report
        fn(study, table, results, out_dir)


def get(name):
    """Analysis `name` (None or missing module -> the generic default)."""
    if name is None:
        return Analysis("default")
    return Analysis(name, _import(name))


def default_report(study, table, results, out_dir):
    """report.md: what was run, the results table and the failed cases."""
    import pandas as pd

    from ..report import markdown_table, write_text

    lines = [f"# {study.name}", ""]
    if study.description:
        lines += [study.description, ""]
    lines += [f"- study file: `{study.path}`",
              f"- scene: `{study.scene.name}` ({study.scene.source})",
              f"- cases: {len(table)} ({int((table['status'] == 'ok').sum())} ok)",
              "- full table: `results.csv`", "", "## Cases", ""]
    lines.append(markdown_table(table.drop(columns=["key"], errors="ignore")))
    failed = table[table["status"] != "ok"]
    if len(failed):
        lines += ["## Failed cases", ""]
        for _, row in failed.iterrows():
            point = ", ".join(f"{k}={row[k]}" for k in study.swept if pd.notna(row.get(k)))
            lines.append(f"- {row['series']} {point}: {row['status']}: {row['message']}")
        lines.append("")
    write_text(out_dir / "report.md", "\n".join(lines))
