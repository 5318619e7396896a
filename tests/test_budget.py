"""Size and cost before work (sphbench.budget, each method's `estimate`): the counts are the
ones a run then has, the memory is within a stated factor of what a run allocates, the cost
model reproduces the committed wall times, and `run` / `study` refuse before allocating."""
from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import fake_method as fake
from sphbench import budget, cli, methods, settings
from sphbench.errors import ConfigError
from sphbench.methods.common import BASE_BYTES
from sphbench.scene import load_scene

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "studies" / "scenes"
# What a run allocates (tracemalloc peak, second run, kernels loaded) against the estimate:
# the estimate must cover it and not exceed it by more than this factor (plus the fixed
# allowance every estimate carries for a run's own tables and objects).
MEMORY_FACTOR = 4.0


def resolved(method, **values):
    return dict(settings.resolve(method, [("<test>", values)]))


@pytest.mark.parametrize("text, size", [("8G", 8 * 2**30), ("512M", 512 * 2**20),
                                        ("2.5g", int(2.5 * 2**30)), ("1e9", 10**9),
                                        ("64KiB", 64 * 2**10)])
def test_sizes_parse(text, size):
    assert budget.parse_size(text) == size


@pytest.mark.parametrize("text", ["-5G", "lots", "0", ""])
def test_bad_sizes_name_the_option(text):
    with pytest.raises(ConfigError, match="max-memory"):
        budget.parse_size(text)


CASES = [  # (scene, method, settings): cheap runs whose kernels the suite compiles anyway
    ("piston-1d.toml", "sph", dict(spacing=0.001, h=0.0013)),
    ("pulse-2d.toml", "sph", dict(spacing=0.00375, h=0.005, dt=1e-6, mass=1.408e-05,
                                  boundary="fixed_layers", background_pressure=True)),
    ("piston-1d.toml", "fdtd", dict(dx=0.001)),
    ("pulse-2d.toml", "kwave", dict(dx=0.00375)),
    ("pulse-2d.toml", "fdtd", dict(dx=0.00375)),
    ("piston-1d.toml", "exact", dict()),
    ("piston-1d.toml", "fdtd-staggered", dict(dx=0.001)),
    ("pulse-2d.toml", "fdtd-staggered", dict(dx=0.00375)),
]


@pytest.mark.parametrize("scene_file, method, values", CASES)
def test_estimate_counts_what_the_run_has_and_covers_its_memory(scene_file, method, values):
    scene = load_scene(SCENES / scene_file)
    s = resolved(method, **values)
    module = methods.get(method)
    module.check(scene, s)
    est = module.estimate(scene, s)
    module.run(scene, dict(s))            # kernels loaded: the next run allocates only data
    tracemalloc.start()
    try:
        result = module.run(scene, dict(s))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert est.unknowns == result.cost["dof"]
    assert est.steps == result.cost["steps"]
    assert peak <= est.bytes <= MEMORY_FACTOR * peak + BASE_BYTES, (est.bytes, peak)


def test_cost_model_reproduces_the_committed_wall_times():
    """The stored model against reports it was fitted to: most cases within 4x, the median
    within 1.6x (the committed times are this project's 2-core machine's)."""
    model = budget.load_cost_model()
    ratios = []
    for study in ("convergence-2d", "convergence-3d", "pulse-2d", "smoothing-length"):
        samples = budget.samples_from_report(ROOT / "studies" / f"{study}.toml",
                                             ROOT / "reports" / study / "results.csv")
        assert len(samples) >= 10, study
        for method, dim, wall, steps, work in samples:
            a, b = model.coefficients[(method, dim)]
            ratios.append(wall / ((a + b * work) * (steps or 1)))
    ratios = np.array(ratios)
    assert np.mean(np.abs(np.log(ratios)) <= np.log(4.0)) >= 0.8
    assert 1 / 1.6 <= np.median(ratios) <= 1.6


def sphbench(*argv):
    return cli.main([str(a) for a in argv])


@pytest.fixture
def workspace(monkeypatch, tmp_path):
    fake.cli_workspace(monkeypatch, tmp_path)
    return tmp_path


def test_a_run_too_large_is_refused_before_allocating(workspace, capsys):
    # 10^6 particles per axis in 3-D: about 10^18 particles, refused in milliseconds
    rc = sphbench("run", SCENES / "standing-mode-3d.toml", "--method", "sph",
                  "--set", "sph.spacing=1e-6", "--set", "sph.h=1.3e-6", "--out", "o")
    err = capsys.readouterr().err
    assert rc == 2 and "sph.spacing" in err and "more than" in err
    assert err.count("\n") == 1 and not (workspace / "o").exists()


def test_max_memory_and_dry_run(workspace, capsys):
    args = ["run", "piston-1d", "--method", "fdtd", "--set", "fdtd.dx=0.001"]
    assert sphbench(*args, "--out", "o", "--max-memory", "1K") == 2
    assert "--max-memory (1 KiB)" in capsys.readouterr().err
    assert sphbench(*args, "--dry-run", "--max-memory", "1K") == 0
    out = capsys.readouterr().out
    assert "fdtd on piston-1d: 101 grid points, 152 steps" in out
    assert "would be refused" in out and not (workspace / "o").exists()


def test_a_run_estimated_over_an_hour_asks_for_force(workspace, capsys):
    text = (SCENES / "pulse-2d.toml").read_text()
    head, tail = text.split("[time]", 1)
    end_line = next(line for line in tail.splitlines() if line.startswith("end"))
    Path("long.toml").write_text(head + "[time]" + tail.replace(end_line, "end = 1000.0", 1))
    args = ["run", "long.toml", "--method", "fdtd", "--set", "fdtd.dx=0.00375",
            "--max-memory", "1T"]           # the time limit, whatever this machine's memory
    assert sphbench(*args, "--out", "o") == 2
    err = capsys.readouterr().err
    assert "--force" in err and "over 1 h" in err and not Path("o").exists()


def test_study_dry_run_lists_cases_and_runs_nothing(workspace, capsys):
    (workspace / "studies").mkdir()
    (workspace / "studies" / "mini.toml").write_text(
        '[study]\nname = "mini"\nscene = "../scenes/tiny.toml"\n'
        '[[series]]\nlabel = "a"\nmethod = "fake"\nsettings = { h = 1e-3 }\n'
        'sweep = { n = [4, 8] }\n')
    assert sphbench("study", "mini", "--dry-run") == 0
    out = capsys.readouterr().out
    assert "2 cases, 0 cached, 2 to run" in out and fake.CALLS == []
    assert sphbench("studies", "studies") == 0
    assert "mini: 2 cases, 0 cached, 2 to run" in capsys.readouterr().out


def test_settings_lists_only_accepted_choices(capsys):
    assert sphbench("settings", "--method", "pypde") == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "pypde.stepper:" in x)
    assert line.split(":")[1].split(";")[0].strip() == "runge-kutta"
    with pytest.raises(ConfigError, match="refused: unstable for the undamped wave equation: explicit Euler"):
        resolved("pypde", dx=0.1, stepper="euler")
