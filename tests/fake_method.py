"""A tiny fake method for the study and CLI tests: instant, counts its runs, can fail on cue.

`install(monkeypatch)` registers it as method "fake": one entry in the method registry.
"""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sphbench import methods
from sphbench.errors import ConfigError, UnstableRunError
from sphbench.result import Result, RunWriter, Snapshot
from sphbench.settings import Option

H_MAX = 0.01     # check() rejects larger h: a method-level rule the schema cannot express

SETTINGS = (
    Option("h", "number", doc="length [m]", positive=True),
    Option("n", "int", 8, "sample points", positive=True),
    Option("mode", "string", "a", "a switch", choices=("a", "b")),
    Option("dt", "number", None, "time step [s]", positive=True, optional=True),
)

CALLS = []                                   # settings of every run() call, in order
CONTROL = {"interrupt_on": None,             # raise KeyboardInterrupt on this call number (1-based)
           "unstable_h": ()}                 # h values whose run stops with UnstableRunError

SCENE = """
[scene]
name = "tiny"
dim = 1
[domain]
lower = [0.0]
upper = [1.0]
[medium]
gamma = 1.4
rho0 = 1.0
u0 = 253300.0
[initial]
profile = "rest"
[walls]
x_lower = "rigid"
x_upper = "rigid"
[time]
end = 1.0e-3
[record]
snapshots = [5.0e-4, 1.0e-3]
probes = [[0.5]]
"""


def install(monkeypatch):
    monkeypatch.setitem(methods._MODULES, "fake", __name__)
    CALLS.clear()
    CONTROL.update(interrupt_on=None, unstable_h=())


def cli_workspace(monkeypatch, tmp_path):
    """The fake method registered, no cache from the environment, and tmp_path as the working
    directory with scenes/tiny.toml (SCENE) in it: where the CLI tests run the program."""
    from sphbench.study import cache
    install(monkeypatch)
    monkeypatch.delenv(cache.CACHE_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "tiny.toml").write_text(SCENE)


def check(scene, s):
    if s["h"] > H_MAX:
        raise ConfigError("<settings>", "fake.h", s["h"], f"must be <= {H_MAX} for this method")


def _snapshot(scene, s, t):
    x = np.linspace(scene.lower[0], scene.upper[0], s["n"])[:, None]
    return Snapshot(t, x, np.sin(x[:, 0] / s["h"]) * t, np.zeros_like(x))


# Cues that reach other processes (study drivers, Dask workers): a directory named by this
# variable, read at each run. runs.log gets "start|end h pid" lines; a file kill-<h> makes every
# run of h kill its own process (SIGKILL), kill-once-<h> the first one only; sleep-s holds the
# seconds each run sleeps.
CUES_ENV = "SPHBENCH_FAKE_CUES"


def _cued(s, when):
    cues = os.environ.get(CUES_ENV)
    if not cues:
        return
    cues = Path(cues)
    with open(cues / "runs.log", "a") as f:
        f.write(f"{when} {s['h']!r} {os.getpid()}\n")
    if when != "start":
        return
    once = cues / f"kill-once-{s['h']!r}"
    if (cues / f"kill-{s['h']!r}").exists() or _take(once):
        os.kill(os.getpid(), signal.SIGKILL)
    if (cues / "sleep-s").exists():
        time.sleep(float((cues / "sleep-s").read_text()))


def _take(path):
    try:
        path.unlink()
        return True
    except FileNotFoundError:
        return False


def run(scene, s, out_dir=None, progress=False):
    CALLS.append(dict(s))
    _cued(s, "start")
    if CONTROL["interrupt_on"] == len(CALLS):
        raise KeyboardInterrupt
    writer = RunWriter(out_dir)
    snaps = []
    for t in scene.snapshots:
        snaps.append(_snapshot(scene, s, t))
        writer.snapshot(snaps[-1])
        if s["h"] in CONTROL["unstable_h"]:
            raise UnstableRunError(f"fake guard: pressure blew up at t = {t}")
    probes = pd.DataFrame({"t": list(scene.snapshots), "p_probe0": [0.0] * len(snaps)})
    cost = {"wall_time_s": 0.01, "compile_time_s": 0.0, "steps": 10, "dof": s["n"]}
    result = Result("fake", scene.name, dict(s), snaps, probes, None, cost)
    writer.finish(result)
    _cued(s, "end")
    return result
