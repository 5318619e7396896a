"""Generic report helpers: tables (CSV + Markdown) and figures, every file written atomically.

Analyses (`sphbench.analyses.*`) build their reports from these so that a report directory
never holds a half-written file, even when a study is interrupted while reporting.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from .result import atomic_write, atomic_write_text

DIGITS = 6   # significant digits of floats in Markdown tables (CSV keeps full precision)


def _atomic(path, writer):
    """Atomic write that also creates the parent directory."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, writer)
    return path


def write_text(path, text):
    """Atomic text write that also creates the parent directory."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)
    return path


def markdown_table(df, digits=DIGITS):
    """A pipe table; floats to `digits` significant digits, missing values left blank."""
    if df.empty and len(df.columns) == 0:
        return "(no rows)\n"
    # NaN -> None, because tabulate prints NaN as "nan" but leaves None blank.
    clean = df.astype(object).where(df.notna(), None)
    return clean.to_markdown(index=False, floatfmt=f".{digits}g", missingval="") + "\n"


def write_table(df, path_stem, digits=DIGITS, markdown_drop=()):
    """Write `<stem>.csv` (full precision) and `<stem>.md`; returns (csv_path, md_path).

    `markdown_drop` names columns kept in the CSV but too wide for the Markdown view.
    """
    stem = Path(path_stem)
    csv_path = stem.with_name(stem.name + ".csv")
    md_path = stem.with_name(stem.name + ".md")
    _atomic(csv_path, lambda tmp: df.to_csv(tmp, index=False))
    shown = df.drop(columns=[c for c in markdown_drop if c in df.columns])
    write_text(md_path, markdown_table(shown, digits))
    return csv_path, md_path


def save_figure(fig, path, dpi=150):
    """Save a matplotlib figure as PNG (atomically) and close it to free its memory."""
    import matplotlib.pyplot as plt
    try:
        _atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight"))
    finally:
        plt.close(fig)
    return Path(path)


def read_table(path):
    """Read back a results CSV written by `write_table`."""
    return pd.read_csv(path)


def failed_cases_lines(table):
    """Markdown lines listing the cases that did not finish (empty when all did)."""
    failed = table[table.status != "ok"]
    if failed.empty:
        return []
    return ["## Failed cases", "", markdown_table(failed[["series", "status", "message"]]), ""]
