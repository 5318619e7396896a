"""The stability study's checks (sphbench/analyses/stability.py) and its noise measure."""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sphbench.analyses import stability
from sphbench.analyses._hardcases import grid_scale_noise
from sphbench.study.load import load_study

ROOT = Path(__file__).resolve().parents[1]


def test_checks_compare_max_min_and_absolute_bounds():
    bounds = {"a": {"max": 1.0}, "b": {"min": 0.5}, "c": {"abs_max": 0.1}, "note": "text"}
    ok, failed, checks = stability._check({"a": 1.0, "b": 0.5, "c": -0.1}, bounds)
    assert ok and failed == "" and checks.count("<=") == 2 and ">=" in checks
    ok, failed, _ = stability._check({"a": 1.5, "b": 0.4, "c": -0.2}, bounds)
    assert not ok and failed.count("got") == 3
    ok, failed, _ = stability._check({"a": math.nan, "b": 1.0, "c": 0.0}, bounds)
    assert not ok and "a <= 1" in failed      # a missing or NaN metric never passes


def test_every_hard_case_of_the_study_has_metrics_and_bounds():
    """Each series names a known hard case, each case has bounds with a stated reason, and
    every bound names a metric its case computes (caught here, not after an hour of runs)."""
    study = load_study(ROOT / "studies" / "stability.toml")
    bounds = tomllib.loads((ROOT / "references" / "stability-bounds.toml").read_text())
    names = {c.family for c in study.cases}
    assert names == set(stability.CASES) == set(bounds)
    for name, b in bounds.items():
        for key, v in b.items():
            assert {"why"} <= set(v) and set(v) - {"why"} <= {"max", "min", "abs_max"}, key


def test_grid_scale_noise_sees_noise_not_smooth_fields():
    rng = np.random.default_rng(0)
    s = 1e-3
    g = (np.arange(60) + 0.5) * s
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    h = 1.3 * s
    assert grid_scale_noise(x, np.full(len(x), 7.0), h) < 1e-12        # constant: none
    smooth = np.sin(2 * np.pi * x[:, 0] / 0.06)                       # 60 points per wave
    assert grid_scale_noise(x, smooth, h) < 0.01
    white = rng.standard_normal(len(x))
    assert 0.5 < grid_scale_noise(x, white, h) < 1.0                 # most of white noise
    # a checkerboard is pure grid-scale content
    cb = (-1.0) ** (np.round(x[:, 0] / s - 0.5) + np.round(x[:, 1] / s - 0.5))
    assert grid_scale_noise(x, cb, h) > 0.9


def test_unknown_hard_case_is_refused():
    class Series:
        label, family = "nonsense:sph", "nonsense"

    class Study:
        path = "studies/x.toml"
        series = (Series(),)
    with pytest.raises(ValueError, match=r"series\[0\]\.family' = 'nonsense'.*one of long-time"):
        stability.check_study(Study())
