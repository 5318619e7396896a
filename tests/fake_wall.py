"""A throw-away wall treatment for the plug-in test: mirror walls under another name, counting
the hook calls it gets and adding nothing.

`install(monkeypatch)` registers it as sph.boundary = "fake_mirror": one entry in the wall
treatment registry.
"""
from __future__ import annotations

from sphbench.methods.sph import boundary
from sphbench.methods.sph.boundary.mirror import Mirror

CALLS = {"attach": 0, "before_rates": 0, "after_rates": 0}


class FakeMirror(Mirror):
    SUMMARY = "mirror walls that count their hook calls"

    def attach(self, parts):
        CALLS["attach"] += 1
        super().attach(parts)

    def before_rates(self, x, v, rho, p, m, t):
        CALLS["before_rates"] += 1
        return super().before_rates(x, v, rho, p, m, t)

    def after_rates(self, x, drho, acc, du, t, part):
        CALLS["after_rates"] += 1
        super().after_rates(x, drho, acc, du, t, part)


def install(monkeypatch):
    monkeypatch.setitem(boundary.TREATMENTS, "fake_mirror", FakeMirror)
    for k in CALLS:
        CALLS[k] = 0
