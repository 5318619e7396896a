"""Study runner: expansion, validation before any run, cache hits, resume, failures, reports."""
from __future__ import annotations

import json
import sys
import types

import numpy as np
import pandas as pd
import pytest

import fake_method as fake
from sphbench import report
from sphbench.study import cache, load, provenance
from sphbench.study.run import run_study
from sphbench.errors import ConfigError

SERIES_RANGE = """
[[series]]
label = "ranged"
method = "fake"
settings = { h = 1.0e-3, n = 8 }
sweep = { h = { start = 1.0e-3, stop = 5.0e-3, num = 41 } }
"""

SERIES_SMALL = """
[[series]]
label = "grid"
method = "fake"
settings = { h = 1.0e-3 }
sweep = { h = [1.0e-3, 2.0e-3], mode = ["a", "b"] }

[[series]]
label = "single"
method = "fake"
settings = { h = 3.0e-3, n = 5 }
"""


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    fake.install(monkeypatch)
    monkeypatch.delenv(cache.CACHE_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "studies" / "scenes").mkdir(parents=True)
    (tmp_path / "studies" / "scenes" / "tiny.toml").write_text(fake.SCENE)


def write_study(tmp_path, series, name="demo", extra=""):
    path = tmp_path / "studies" / f"{name}.toml"
    path.write_text(f'[study]\nname = "{name}"\ndescription = "test study"\n'
                    f'scene = "scenes/tiny.toml"\n{extra}\n{series}')
    return path


def run(path, tmp_path, **kw):
    return run_study(path, reports_dir=tmp_path / "reports", cache_dir=tmp_path / "cache",
                           progress=False, **kw)


# --- expansion --------------------------------------------------------------------------------

def test_expansion_count_and_exact_values(tmp_path):
    s = load.load_study(write_study(tmp_path, SERIES_RANGE + SERIES_SMALL))
    assert len(s.cases) == 41 + 4 + 1
    hs = [c.settings["h"] for c in s.cases if c.series == "ranged"]
    assert hs[0] == 0.001 and hs[5] == 0.0015 and hs[-1] == 0.005
    assert hs == [float(f"{v:.12g}") for v in np.linspace(1e-3, 5e-3, 41)]
    assert all(h == round(h, 4) for h in hs)          # no 0.0015000000000000002
    grid = [(c.swept["h"], c.swept["mode"]) for c in s.cases if c.series == "grid"]
    assert grid == [(0.001, "a"), (0.001, "b"), (0.002, "a"), (0.002, "b")]
    single = [c for c in s.cases if c.series == "single"]
    assert single[0].swept == {} and single[0].settings == {"h": 0.003, "n": 5, "mode": "a",
                                                            "dt": None}
    assert s.swept == ("h", "mode")
    assert [c.index for c in s.cases] == list(range(46))


def test_integer_and_log_ranges():
    assert load.sweep_range(2, 10, 5, integer=True) == (2, 4, 6, 8, 10)
    assert all(type(v) is int for v in load.sweep_range(2, 10, 5, integer=True))
    assert load.sweep_range(1e-4, 1e-2, 3, scale="log") == (1e-4, 1e-3, 1e-2)
    assert load.sweep_range(0.1, 0.3, 1) == (0.1,)


def test_int_range_sweep_resolves_as_int(tmp_path):
    s = load.load_study(write_study(tmp_path, """
[[series]]
label = "n"
method = "fake"
settings = { h = 1.0e-3 }
sweep = { n = { start = 4, stop = 16, num = 4 } }
"""))
    assert [c.settings["n"] for c in s.cases] == [4, 8, 12, 16]


# --- validation before any run ----------------------------------------------------------------

def test_bad_sweep_point_fails_before_any_run(tmp_path):
    path = write_study(tmp_path, """
[[series]]
label = "sph"
method = "fake"
settings = { h = 1.0e-3 }
sweep = { h = [1.0e-3, 2.0e-3, 5.0e-2, 3.0e-3] }
""")
    with pytest.raises(ConfigError) as err:
        run(path, tmp_path)
    msg = str(err.value)
    assert str(path) in msg and "fake.h" in msg and "case 3/4" in msg and "<= 0.01" in msg
    assert fake.CALLS == []
    assert not (tmp_path / "cache").exists()


def test_schema_error_in_sweep_names_file_key_and_allowed(tmp_path):
    path = write_study(tmp_path, """
[[series]]
label = "sph"
method = "fake"
settings = { h = 1.0e-3 }
sweep = { mode = ["a", "c"] }
""")
    with pytest.raises(ConfigError) as err:
        load.load_study(path)
    assert str(path) in str(err.value) and err.value.key == "fake.mode"
    assert "allowed: a, b" in str(err.value)


@pytest.mark.parametrize("body, key", [
    ('[[series]]\nlabel = "x"\nmethod = "fake"\nsettings = { h = 1e-3 }\nsweeep = {}\n',
     "series[0].sweeep"),
    ('[[series]]\nmethod = "fake"\n', "series[0].label"),
    ('[[series]]\nlabel = "x"\nmethod = "nope"\n', "series[0].method"),
    ('[[series]]\nlabel = "x"\nmethod = "fake"\nsettings = { h = 1e-3, hh = 2 }\n', "fake.hh"),
    ('[[series]]\nlabel = "x"\nmethod = "fake"\n', "fake.h"),      # required setting missing
    ('[[series]]\nlabel = "x"\nmethod = "fake"\nsettings = { h = 1e-3 }\n'
     'sweep = { h = { start = 1e-3, stop = 2e-3 } }\n', "series[0].sweep.h.num"),
    ('[[series]]\nlabel = "x"\nmethod = "fake"\nsettings = { h = 1e-3 }\n'
     'sweep = { h = [] }\n', "series[0].sweep.h"),
    ('[[series]]\nlabel = "x"\nmethod = "fake"\nsettings = { h = 1e-3 }\n'
     '[[series]]\nlabel = "x"\nmethod = "fake"\nsettings = { h = 1e-3 }\n', "series[1].label"),
    ('[[series]]\nlabel = "x"\nmethod = "fake"\nsettings = { h = 1e-3 }\n'
     'scene_set = { "time.ennd" = 1e-3 }\n', "time.ennd"),
    ('[[series]]\nlabel = "x"\nmethod = "fake"\nsettings = { h = 1e-3 }\n'
     'scene_set = { "time.end.x" = 1e-3 }\n', "series[0].scene_set.time.end.x"),
    ("", "series"),
])
def test_study_file_errors(tmp_path, body, key):
    with pytest.raises(ConfigError) as err:
        load.load_study(write_study(tmp_path, body))
    assert err.value.key == key
    assert fake.CALLS == []


def test_unknown_study_key_and_missing_scene(tmp_path):
    path = write_study(tmp_path, SERIES_SMALL, extra='colour = "red"')
    with pytest.raises(ConfigError, match="study.colour.*unknown key"):
        load.load_study(path)
    path.write_text(path.read_text().replace('colour = "red"', "").replace("tiny.toml", "no.toml"))
    with pytest.raises(ConfigError, match="no.toml does not exist") as err:
        load.load_study(path)
    assert err.value.key == "study.scene"


# --- scene overrides --------------------------------------------------------------------------

def test_scene_set_applies_dotted_keys(tmp_path):
    s = load.load_study(write_study(tmp_path, """
[[series]]
label = "long"
method = "fake"
settings = { h = 1.0e-3 }
scene_set = { "time.end" = 4.0e-3, record = { snapshots = [4.0e-3] } }

[[series]]
label = "base"
method = "fake"
settings = { h = 1.0e-3 }
"""))
    long, base = s.cases
    assert long.scene.t_end == 4e-3 and long.scene.snapshots == (4e-3,)
    assert base.scene.t_end == 1e-3 and s.scene.t_end == 1e-3
    assert long.key != base.key
    assert load.apply_scene_set({"a": [{"v": 1}]}, {"a.0.v": 2}) == {"a": [{"v": 2}]}


# --- cache ------------------------------------------------------------------------------------

def test_cache_key_changes_with_settings_and_scene(tmp_path):
    path = write_study(tmp_path, SERIES_SMALL)
    a, b = load.load_study(path), load.load_study(path)
    assert [c.key for c in a.cases] == [c.key for c in b.cases]          # deterministic
    assert len({c.key for c in a.cases}) == len(a.cases)                 # settings matter
    path.write_text(path.read_text().replace("n = 5", "n = 6"))
    assert load.load_study(path).cases[-1].key != a.cases[-1].key
    scene = tmp_path / "studies" / "scenes" / "tiny.toml"
    scene.write_text(fake.SCENE.replace("rho0 = 1.0", "rho0 = 1.2"))
    assert {c.key for c in load.load_study(path).cases}.isdisjoint(c.key for c in a.cases)
    raw = a.cases[0].scene.raw
    k = cache.cache_key(raw, "fake", a.cases[0].settings)
    assert k == a.cases[0].key and len(k) == 64
    assert len(cache.code_version()) == 64


def test_code_version_covers_every_module_a_run_imports(tmp_path):
    """Editing any module a method or the run plumbing imports (statically, at any depth)
    changes the code hash, and so every key; editing an analysis, the report or the CLI does
    not."""
    import shutil
    pkg = tmp_path / "copy" / "sphbench"
    shutil.copytree(cache.PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    roots, outside = cache.run_roots()
    assert cache.code_version() == cache.code_hash(cache.PACKAGE_DIR, roots, outside)
    base = cache.code_hash(pkg, roots)
    reached = cache.reachable_modules(pkg, roots)
    exact_reaches = cache.reachable_modules(pkg, ["sphbench.methods.exact"])
    # the exact method's theory (e.g. the two-media solution) sits outside methods/
    assert "sphbench.exact.two_media" in exact_reaches and "sphbench.exact.modal" in exact_reaches
    for name, f in reached.items():
        text = f.read_text()
        f.write_text(text + "\n# edited\n")
        assert cache.code_hash(pkg, roots) != base, name
        f.write_text(text)
    assert cache.code_hash(pkg, roots) == base
    readers = [f for f in pkg.rglob("*.py")
               if f.relative_to(pkg).parts[0] in ("analyses", "report.py", "cli.py")]
    assert readers and not any(m.startswith("sphbench.analyses") for m in reached)
    for f in readers:
        f.write_text(f.read_text() + "\n# edited\n")
    assert cache.code_hash(pkg, roots) == base


# --- defaults and families --------------------------------------------------------------------

def test_defaults_table_gives_the_same_cases_as_repeated_settings(tmp_path):
    repeated = load.load_study(write_study(tmp_path, """
[[series]]
label = "a"
method = "fake"
settings = { h = 1.0e-3, n = 5, mode = "b" }

[[series]]
label = "b"
method = "fake"
settings = { h = 2.0e-3, n = 5, mode = "b" }
sweep = { n = [6, 7] }
"""))
    shared = load.load_study(write_study(tmp_path, """
[[series]]
label = "a"
method = "fake"
settings = { h = 1.0e-3 }

[[series]]
label = "b"
method = "fake"
settings = { h = 2.0e-3 }
sweep = { n = [6, 7] }
""", extra='[defaults.fake]\nn = 5\nmode = "b"\n'))
    assert [c.key for c in shared.cases] == [c.key for c in repeated.cases]
    assert [c.settings["n"] for c in shared.cases] == [5, 6, 7]      # series and sweep win


def test_family_defaults_to_the_label(tmp_path):
    s = load.load_study(write_study(tmp_path, """
[[series]]
label = "a@25"
family = "a"
method = "fake"
settings = { h = 1.0e-3 }

[[series]]
label = "b"
method = "fake"
settings = { h = 1.0e-3 }
"""))
    assert [c.family for c in s.cases] == ["a", "b"]
    assert [x.family for x in s.series] == ["a", "b"]


@pytest.mark.parametrize("extra,series,key,allowed", [
    ("[defaults.nosuch]\nh = 1.0e-3\n", "", "defaults.nosuch", "registered method"),
    ("[defaults]\nfake = 3\n", "", "defaults.fake", "table of that method's settings"),
    ("defaults = 3\n", "", "defaults", "table of [defaults.<method>]"),
    ("[defaults.fake]\ncolour = 1\n", "", "fake.colour", "unknown setting"),
    ("[defaults.fake]\nn = -1\n", "", "fake.n", "> 0"),
    ("[defaults.exact]\nspacing = 1.0e-3\n", "", "defaults.exact", "no series uses"),
    ("", "family = 3\n", "series[0].family", "non-empty string"),
    ("", 'family = ""\n', "series[0].family", "non-empty string"),
])
def test_bad_defaults_or_family_is_one_clear_error(tmp_path, extra, series, key, allowed):
    body = f'[[series]]\nlabel = "a"\n{series}method = "fake"\nsettings = {{ h = 1.0e-3 }}\n'
    # TOML: root keys (defaults = 3) come before the first table, so put [study] last
    path = tmp_path / "studies" / "demo.toml"
    path.write_text(f'{extra if not extra.startswith("[") else ""}'
                    '[study]\nname = "demo"\nscene = "scenes/tiny.toml"\n'
                    f'{extra if extra.startswith("[") else ""}\n{body}')
    with pytest.raises(ConfigError) as err:
        load.load_study(path)
    assert err.value.key == key and allowed in err.value.allowed
    assert str(path) in str(err.value)
    assert fake.CALLS == []


def test_rerun_is_a_cache_hit(tmp_path):
    path = write_study(tmp_path, SERIES_SMALL)
    first = run(path, tmp_path)
    assert len(fake.CALLS) == 5 and first.attrs["ran"] == 5
    assert (first["status"] == "ok").all()
    fake.CALLS.clear()
    second = run(path, tmp_path)
    assert fake.CALLS == [] and second.attrs["cached"] == 5
    pd.testing.assert_frame_equal(first, second)
    entries = [d for d in (tmp_path / "cache").iterdir() if not d.name.startswith(".")]
    assert sorted(d.name for d in entries) == sorted(first["key"])
    meta = json.loads((entries[0] / "meta.json").read_text())
    assert meta["status"] == "ok"
    assert json.loads((entries[0] / "cache_key.json").read_text())["key"] == entries[0].name


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "envcache"))
    run_study(write_study(tmp_path, SERIES_SMALL), reports_dir=tmp_path / "r",
                    progress=False)
    assert len(list((tmp_path / "envcache").iterdir())) == 5
    monkeypatch.delenv(cache.CACHE_ENV)
    assert cache.cache_root() == tmp_path / ".sphbench_cache"


def test_interrupted_study_resumes(tmp_path):
    path = write_study(tmp_path, SERIES_SMALL)
    fake.CONTROL["interrupt_on"] = 3
    with pytest.raises(KeyboardInterrupt):
        run(path, tmp_path)
    cache = tmp_path / "cache"
    assert len(list(cache.iterdir())) == 2                   # two finished, no temporary left
    fake.CONTROL["interrupt_on"] = None
    fake.CALLS.clear()
    table = run(path, tmp_path)
    assert len(fake.CALLS) == 3 and table.attrs["cached"] == 2
    assert (table["status"] == "ok").all()


def test_unstable_case_recorded_and_kept(tmp_path):
    path = write_study(tmp_path, SERIES_SMALL)
    fake.CONTROL["unstable_h"] = (0.002,)
    table = run(path, tmp_path)
    bad = table[table["status"] == "unstable"]
    assert list(bad["h"]) == [0.002, 0.002]
    assert bad["message"].str.contains("blew up").all()
    assert (table[table["h"] != 0.002]["status"] == "ok").all()
    d = tmp_path / "cache" / bad["key"].iloc[0]
    meta = json.loads((d / "meta.json").read_text())
    assert meta["status"] == "unstable" and meta["snapshots"][0]["file"] == "snapshot_000.npz"
    assert np.load(d / "snapshot_000.npz")["t"] == 5e-4
    report_md = (tmp_path / "reports" / "demo" / "report.md").read_text()
    assert "Failed cases" in report_md and "blew up" in report_md
    # Deterministic failure: not re-run, unless asked to.
    fake.CALLS.clear()
    again = run(path, tmp_path)
    assert fake.CALLS == [] and list(again["status"]) == list(table["status"])
    fake.CONTROL["unstable_h"] = ()
    retried = run(path, tmp_path, retry_failed=True)
    assert len(fake.CALLS) == 2 and (retried["status"] == "ok").all()


# --- table, reports, analyses -----------------------------------------------------------------

def test_table_columns_and_report_files(tmp_path):
    table = run(write_study(tmp_path, SERIES_SMALL), tmp_path)
    assert list(table.columns) == ["series", "method", "h", "mode", "status", "message",
                                   "wall_time_s", "compile_time_s", "steps", "dof", "key"]
    assert table["mode"].isna().sum() == 1 and pd.isna(table["h"].iloc[-1])
    out = tmp_path / "reports" / "demo"
    csv = pd.read_csv(out / "results.csv")
    assert len(csv) == 5 and list(csv["dof"]) == [8, 8, 8, 8, 5]
    md = (out / "results.md").read_text()
    assert "| series" in md and "key" not in md.splitlines()[0]
    assert "# demo" in (out / "report.md").read_text()


def test_only_filters_series(tmp_path):
    path = write_study(tmp_path, SERIES_SMALL)
    table = run(path, tmp_path, only=["single"])
    assert list(table["series"]) == ["single"] and len(fake.CALLS) == 1
    with pytest.raises(ConfigError, match="allowed: grid, single"):
        run(path, tmp_path, only=["nope"])


def test_analysis_module_metrics_and_report(tmp_path, monkeypatch):
    seen = {}

    def case_metrics(case, result, st):
        p_max = float(np.max(np.abs(result.snapshots[-1].p)))
        return {"p_max": p_max, "n_snap": len(result.snapshots)}

    def report_fn(st, table, results, out_dir):
        seen.update(study=st, table=table, results=results, out_dir=out_dir)
        report.write_text(out_dir / "report.md", "custom\n")

    mod = types.ModuleType("sphbench.analyses.fake_analysis")
    mod.case_metrics, mod.report = case_metrics, report_fn
    monkeypatch.setitem(sys.modules, "sphbench.analyses.fake_analysis", mod)
    path = write_study(tmp_path, SERIES_SMALL, extra='analysis = "fake_analysis"')
    table = run(path, tmp_path)
    assert list(table.columns[-3:]) == ["p_max", "n_snap", "key"]
    assert (table["n_snap"] == 2).all()
    assert set(seen["results"]) == set(table["key"]) and seen["study"].name == "demo"
    assert (seen["out_dir"] / "results.csv").is_file()        # written before report()
    text = (tmp_path / "reports" / "demo" / "report.md").read_text()
    # the analysis' text under the runner's provenance header (an HTML comment), then the
    # runner's effects section (docs/effects.md)
    body = provenance.strip_report_header(text)
    assert body.startswith("custom\n\n## Effects\n") and "| single " in body
    assert text.startswith(provenance.HEADER_START) and '"executor": "serial"' in text


def test_missing_analysis_module_uses_default(tmp_path):
    path = write_study(tmp_path, SERIES_SMALL, extra='analysis = "not_written_yet"')
    with pytest.warns(UserWarning, match="generic report"):
        run(path, tmp_path)
    assert (tmp_path / "reports" / "demo" / "report.md").is_file()


def test_report_helpers(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = pd.DataFrame({"a": ["x", "y"], "e": [1.234567891e-5, np.nan], "n": [3, 4]})
    csv, md = report.write_table(df, tmp_path / "sub" / "t")
    assert pd.read_csv(csv)["e"].iloc[0] == 1.234567891e-5          # CSV keeps full precision
    text = md.read_text()
    assert "1.23457e-05" in text and "nan" not in text
    assert report.markdown_table(df).startswith("| a")
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    png = report.save_figure(fig, tmp_path / "figs" / "f.png")
    assert png.read_bytes()[:4] == b"\x89PNG" and not plt.get_fignums()
    assert not list((tmp_path / "figs").glob(".*"))                  # no temporary left
