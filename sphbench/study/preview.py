"""What a study would do before it does it: each case, whether the cache holds it, and its
size estimate (sphbench.budget), for --dry-run, the size checks and `sphbench studies`."""
from __future__ import annotations

from typing import NamedTuple

from ..result import read_meta
from . import kinds
from .cache import cache_root
from .load import load_study


class PreviewedCase(NamedTuple):
    case: object
    cached: bool          # the cache holds its result (a failed one too, unless retried)
    estimate: object      # methods' Estimate, None for a method without one


def is_cached(root, key, retry_failed=False):
    status = (read_meta(root / key) or {}).get("status")
    return status == "ok" or (status in ("unstable", "failed") and not retry_failed)


def preview_cases(study, cache_dir=None, retry_failed=False):
    """PreviewedCase per case of a loaded (and selected) study."""
    from .. import budget

    root = cache_root(cache_dir)
    return [PreviewedCase(c, is_cached(root, c.key, retry_failed),
                          budget.estimate_of(c.method, c.scene, c.settings))
            for c in study.cases]


def load_case_study(path, only=None):
    """The study file loaded and restricted to `only`, or None for a study of another kind
    (a [benchmark] table), which sizes its own work."""
    from .run import select

    if kinds.benchmark_kind(path) is not None:
        return None
    return select(load_study(path), only)
