"""The sphbench program: run, study, bench, settings; help and exit codes."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fake_method as fake
from sphbench import cli

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    fake.cli_workspace(monkeypatch, tmp_path)


def sphbench(*argv):
    return cli.main([str(a) for a in argv])


@pytest.mark.parametrize("argv", [[], ["run"], ["study"], ["bench"], ["scenes"], ["settings"]])
def test_help_exits_zero(argv, capsys):
    assert sphbench(*argv, "--help") == 0
    assert "usage: sphbench" in capsys.readouterr().out


def test_python_dash_m_help():
    done = subprocess.run([sys.executable, "-m", "sphbench", "study", "--help"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "--only" in done.stdout


def test_run_writes_a_readable_run_directory(tmp_path, capsys):
    out = tmp_path / "out"
    rc = sphbench("run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.h=2e-3",
                  "--set", "fake.n=16", "--out", out, "--no-progress")
    assert rc == 0
    meta = json.load(open(out / "meta.json"))
    assert {"method", "settings", "cost", "versions"} <= set(meta)
    assert meta["method"] == "fake" and meta["settings"]["h"] == 0.002
    assert meta["settings"]["n"] == 16 and meta["status"] == "ok"
    with np.load(out / meta["snapshots"][-1]["file"]) as z:
        assert z["p"].shape == (16,) and float(z["t"]) == 1e-3
    stdout = capsys.readouterr().out
    assert "10 steps" in stdout and "16 dof" in stdout and str(out) in stdout


def test_run_settings_file_then_overrides(tmp_path):
    (tmp_path / "s.toml").write_text('[fake]\nh = 1.0e-3\nmode = "b"\n[sph]\nspacing = 1.0\n')
    out = tmp_path / "out"
    assert sphbench("run", "scenes/tiny.toml", "--method", "fake", "--settings", "s.toml",
                    "--set", "fake.h=4e-3", "--out", out) == 0
    s = fake.CALLS[-1]
    assert s["h"] == 0.004 and s["mode"] == "b"
    # A second run into the same directory needs --force.
    assert sphbench("run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.h=1e-3",
                    "--out", out) == 2
    assert sphbench("run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.h=1e-3",
                    "--out", out, "--force") == 0


@pytest.mark.parametrize("argv, text", [
    (["run", "scenes/missing.toml", "--method", "fake", "--set", "fake.h=1e-3"],
     "scene file does not exist"),
    (["run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.h=-1"], "must be > 0"),
    (["run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.hh=1"], "unknown setting"),
    (["run", "scenes/tiny.toml", "--method", "fake", "--set", "sph.h=1"], "this run uses"),
    (["run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.h=0.5"], "<= 0.01"),
    (["run", "scenes/tiny.toml", "--method", "fake"], "required setting"),
    (["study", "no-such-study"], "no such study file"),
])
def test_config_error_exit_2_and_message(argv, text, tmp_path, capsys):
    if argv[0] == "run":
        argv = argv + ["--out", tmp_path / "o"]
    assert sphbench(*argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("sphbench: error: ") and text in err
    assert fake.CALLS == []


def test_unstable_run_exit_3(tmp_path, capsys):
    fake.CONTROL["unstable_h"] = (0.002,)
    rc = sphbench("run", "scenes/tiny.toml", "--method", "fake", "--set", "fake.h=2e-3",
                  "--out", tmp_path / "o")
    assert rc == 3 and "blew up" in capsys.readouterr().err
    assert (tmp_path / "o" / "snapshot_000.npz").is_file()        # partial output kept
    meta = json.load(open(tmp_path / "o" / "meta.json"))
    assert meta["status"] == "unstable" and len(meta["snapshots"]) == 1


def test_study_by_name_and_path(tmp_path, capsys):
    (tmp_path / "studies").mkdir()
    path = tmp_path / "studies" / "mini.toml"
    path.write_text('[study]\nname = "mini"\nscene = "../scenes/tiny.toml"\n'
                    '[[series]]\nlabel = "a"\nmethod = "fake"\nsettings = { h = 1e-3 }\n'
                    'sweep = { n = [4, 8] }\n'
                    '[[series]]\nlabel = "b"\nmethod = "fake"\nsettings = { h = 2e-3 }\n')
    assert sphbench("study", "mini", "--cache", "c", "--no-progress") == 0
    out = capsys.readouterr().out
    assert "3 cases, 3 run" in out and "reports/mini/results.csv" in out
    assert (tmp_path / "reports" / "mini" / "results.md").is_file()
    assert sphbench("study", path, "--cache", "c", "--reports", "r2", "--only", "b") == 0
    assert "1 cases, 0 run, 1 from the cache" in capsys.readouterr().out
    # a partial run's report goes beside the full one, never over it
    assert (tmp_path / "r2" / "mini" / "only-b" / "results.csv").is_file()
    assert not (tmp_path / "r2" / "mini" / "results.csv").exists()


def test_bench_passes_parsed_options(monkeypatch):
    import types
    got = {}
    mod = types.ModuleType(cli.BENCH_COMMAND)

    def main(args):
        got["args"] = args
        return 0
    mod.main = main
    monkeypatch.setitem(sys.modules, cli.BENCH_COMMAND, mod)
    monkeypatch.setattr(cli.importlib.util, "find_spec", lambda name: True)
    assert sphbench("bench", "--dims", "1", "3", "--effects", "--out", "b.csv") == 0
    a = got["args"]
    assert a.dims == [1, 3] and a.max_particles == 1_000_000 and a.effects and a.out == "b.csv"


def test_settings_prints_schema(capsys):
    assert sphbench("settings", "--method", "sph") == 0
    out = capsys.readouterr().out
    for word in ("spacing", "(required)", "cubic_spline", "smoothing length"):
        assert word in out


def test_usage_error_exit_2(capsys):
    assert sphbench("run", "scenes/tiny.toml") == 2           # --method and --out missing
    assert "required" in capsys.readouterr().err


def test_real_run_directory_is_self_describing(tmp_path):
    """`sphbench run` with a real method: meta.json, scene.json and snapshots readable with
    json/numpy alone, and the plateau is the exact one."""
    import json
    import tomllib

    import numpy as np

    from sphbench.cli import main
    root = Path(__file__).resolve().parents[1]
    scene_file = root / "studies" / "scenes" / "piston-1d.toml"
    out = tmp_path / "run"
    assert main(["run", str(scene_file), "--method", "fdtd", "--set", "fdtd.dx=1e-3",
                 "--out", str(out), "--no-progress"]) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["method"] == "fdtd" and meta["status"] == "ok" and meta["cost"]["steps"] > 0
    scene = json.loads((out / "scene.json").read_text())
    assert scene["table"] == json.loads(json.dumps(tomllib.loads(scene_file.read_text())))
    with np.load(out / meta["snapshots"][-1]["file"]) as z:
        x, p = z["x"][:, 0], z["p"]
    z_v0 = 1.4 * 101320.0 * 2e-3 / np.sqrt(1.4 * 0.4 * 253300.0)
    assert abs(np.mean(p[x < 0.05]) / z_v0 - 1) < 0.01
