"""`sphbench bench`: SPH right-hand-side throughput and the cost of each physics effect.

Throughput runs a periodic cubic (square, line) lattice at h = 1.2 s with a small random
velocity field, and times whole right-hand-side evaluations as the solver makes them: periodic
images, cell sort, per-particle terms, the compiled pair sums. Pairs are directed neighbour
pairs (i, j), j != i, within the kernel support: each unordered pair counts twice, because each
particle gathers its own sums. Compile (or cache-load) time is measured apart, by the first call.

The effects table times one leapfrog step of the same lattice with one effect switched on at a
time (artificial viscosity, background-pressure subtraction, mirror walls, a moving piston wall).
"""
from __future__ import annotations

import time

import numpy as np
import pandas as pd

from .methods.sph.solver import ParticleSystem, warmup
from .scene import scene_from_dict
from .settings import resolve

SIZES = {1: (1_000, 10_000, 100_000, 1_000_000),
         2: (10_000, 100_000, 1_000_000),
         3: (10_000, 100_000, 1_000_000)}
SPACING = 1e-3


def _box(dim, side, walls="periodic", piston=False):
    L = side * SPACING
    d = {"scene": {"name": f"bench-{dim}d", "dim": dim},
         "domain": {"lower": [0.0] * dim, "upper": [L] * dim},
         "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 253300.0},
         "initial": {"profile": "gaussian_pressure", "amplitude": 10.0,
                     "center": [0.5 * L] * dim, "width": 0.2 * L},
         "walls": {f"{a}_{e}": walls for a in "xyz"[:dim] for e in ("lower", "upper")},
         "time": {"end": 1e-6}}
    if piston:
        d["walls"]["x_lower"] = "piston"
        d["sources"] = [{"type": "piston", "wall": "x_lower", "history": "step", "v0": 1e-3}]
    return scene_from_dict(d, "<bench>")


def _settings(**kw):
    base = {"spacing": SPACING, "h": 1.2 * SPACING, "dt": 1e-7}
    base.update(kw)
    return resolve("sph", [("<bench>", base)])


def _system(scene, settings, seed=0):
    sysm = ParticleSystem(scene, settings)
    P = sysm.parts
    rng = np.random.default_rng(seed)
    P.v[:] += 1e-3 * rng.standard_normal(P.v.shape) * (P.kind == 0)[:, None]
    return sysm


def time_rhs(dim, n, repeats=None):
    side = max(4, int(round(n ** (1.0 / dim))))
    scene, st = _box(dim, side), _settings()
    sysm = _system(scene, st)
    compile_s = warmup(scene, st, sysm.parts.n)
    P = sysm.parts
    sysm.evaluate(P.x, P.v, P.rho, P.u, 0.0)          # first call: buffers, page faults
    sysm.pairs = 0
    repeats = repeats or max(3, int(2e6 // P.n))
    t0 = time.perf_counter()
    for _ in range(repeats):
        sysm.evaluate(P.x, P.v, P.rho, P.u, 0.0)
    dt = (time.perf_counter() - t0) / repeats
    pairs = sysm.pairs / repeats
    return {"dim": dim, "particles": P.n, "neighbours_per_particle": pairs / P.n,
            "rhs_time_ms": 1e3 * dt, "particle_steps_per_s": P.n / dt,
            "pairs_per_s": pairs / dt, "compile_or_load_s": compile_s}


def _step_time(scene, st, repeats):
    """Mean time of one full step (two half kicks, drift, walls, one evaluation)."""
    sysm = _system(scene, st)
    P = sysm.parts
    x, v, rho, u = P.x.copy(), P.v.copy(), P.rho.copy(), P.u.copy()
    dt = st["dt"]

    def step(t):
        drho, acc, du = sysm.evaluate(x, v, rho, u, t)
        v[:] += dt * acc
        rho[:] += dt * drho
        u[:] += dt * du
        x[~sysm.fixed] += dt * v[~sysm.fixed]
        sysm.impose_walls(x, v, t)
    step(0.0)
    t0 = time.perf_counter()
    for k in range(repeats):
        step((k + 1) * dt)
    return (time.perf_counter() - t0) / repeats, sysm


EFFECTS = (
    ("baseline (periodic, no viscosity, full pressure)", {}, "periodic", False),
    ("+ artificial viscosity (alpha = 1, beta = 2)", {"alpha": 1.0, "beta": 2.0}, "periodic",
     False),
    ("+ background-pressure subtraction", {"background_pressure": True}, "periodic", False),
    ("rigid mirror walls instead of periodic", {}, "rigid", False),
    ("mirror walls + moving piston wall", {}, "rigid", True),
)


def effects_table(dim=2, n=40_000, repeats=20):
    side = int(round(n ** (1.0 / dim)))
    rows = []
    for label, kw, walls, piston in EFFECTS:
        scene, st = _box(dim, side, walls, piston), _settings(**kw)
        warmup(scene, st, side**dim)
        t, sysm = _step_time(scene, st, repeats)
        rows.append({"configuration": label, "terms": "+".join(sysm.terms.names()),
                     "particles": sysm.parts.n, "step_time_ms": 1e3 * t})
    df = pd.DataFrame(rows)
    df["relative_to_baseline"] = df.step_time_ms / df.step_time_ms.iloc[0]
    return df


def _grid_box(n, steps, dt):
    L = 0.2
    d = {"scene": {"name": f"grid-bench-{n}", "dim": 2},
         "domain": {"lower": [0.0, 0.0], "upper": [L, L]},
         "medium": {"gamma": 1.4, "rho0": 1.0, "u0": 253300.0},
         "initial": {"profile": "gaussian_pressure", "amplitude": 10.0,
                     "center": [0.5 * L, 0.5 * L], "width": 0.02},
         "walls": {f"{a}_{e}": "rigid" for a in "xy" for e in ("lower", "upper")},
         "time": {"end": steps * dt}, "record": {"snapshots": [steps * dt]}}
    return scene_from_dict(d, "<bench>"), L / n


def grid_methods_table(sizes=(128, 256), steps=200):
    """Steps per second and cell updates per second of the grid methods at equal grid size
    (2-D rigid box, n x n cells or nodes, the same dt for all: 0.25 dx / c)."""
    from . import methods
    rows = []
    for n in sizes:
        for name in ("fdtd", "kwave", "pypde"):
            c = 376.627
            dt = 0.25 * (0.2 / n) / c
            scene, dx = _grid_box(n, steps, dt)
            st = resolve(name, [("<bench>", {"dx": dx, "dt": dt})])
            mod = methods.get(name)
            mod.check(scene, st)
            res = mod.run(scene, st)
            cost = res.cost
            rate = cost["steps"] / cost["wall_time_s"]
            rows.append({"method": name, "grid": f"{n}x{n}", "dof": cost["dof"],
                         "steps": cost["steps"], "wall_time_s": cost["wall_time_s"],
                         "compile_time_s": cost["compile_time_s"], "steps_per_s": rate,
                         "cell_updates_per_s": rate * cost["dof"]})
            print(f"  {name:6s} {n}x{n}: {rate:9.1f} steps/s, "
                  f"{rate * cost['dof'] / 1e6:8.2f} M cell updates/s", flush=True)
    return pd.DataFrame(rows)


SCALING_SIDES = (26, 51, 76, 101, 126, 151)   # the paper's Fig. 9 counts: 26^3 ... 151^3


def scaling_table(sides=SCALING_SIDES, steps=3):
    """The scaling study's measurement (`sphbench.scaling`, each size in its own process so
    peak memory is that size's alone), uncached, printed as it goes."""
    from . import scaling
    rows = []
    for side in sides:
        row = scaling._subprocess_point(side, steps)
        rows.append(row)
        print(f"  {side:>4d}^3 {row['particles']:>9,d} particles: SPH "
              f"{row['sph_step_ms']:9.1f} ms/step, {row['bytes_per_particle']:6.0f} B/particle;"
              f" FDTD {row['fdtd_step_ms']:8.2f} ms/step", flush=True)
    df = pd.DataFrame(rows)
    if not df.empty:
        df.attrs["sph_step_ms_exponent"] = scaling.fit_exponent(
            df.particles, df.sph_step_ms, 132_651)
        df.attrs["fdtd_step_ms_exponent"] = scaling.fit_exponent(
            df.fdtd_nodes, df.fdtd_step_ms, 132_651)
    return df


def main(args):
    from .report import markdown_table
    dims = getattr(args, "dims", None)
    dims = [1, 2, 3] if dims is None else dims
    nmax = getattr(args, "max_particles", None) or 1_000_000
    rows = []
    for dim in dims:
        for n in SIZES[dim]:
            if n <= nmax:
                row = time_rhs(dim, n)
                rows.append(row)
                print(f"  {dim}-D {row['particles']:>9,d} particles: "
                      f"{row['rhs_time_ms']:9.2f} ms/eval, "
                      f"{row['particle_steps_per_s'] / 1e6:7.2f} M particle-steps/s, "
                      f"{row['pairs_per_s'] / 1e6:8.1f} M pairs/s", flush=True)
    df = pd.DataFrame(rows)
    text = []
    if not df.empty:
        text += ["## SPH right-hand-side throughput (h = 1.2 s, periodic lattice)", "",
                 markdown_table(df), ""]
    if getattr(args, "effects", False):
        eff = effects_table()
        text += ["## Cost per step with each effect on (2-D, 40,000 particles)", "",
                 markdown_table(eff), ""]
    if getattr(args, "scaling", False):
        sc = scaling_table()
        text += ["## Cost per step against particle count (3-D, h = 1.2 s; paper Fig. 9 sizes)",
                 "", markdown_table(sc), "",
                 f"Fitted exponent of time per step against N from 132,651 up: SPH "
                 f"{sc.attrs.get('sph_step_ms_exponent', float('nan')):.3f}, FDTD "
                 f"{sc.attrs.get('fdtd_step_ms_exponent', float('nan')):.3f}.", ""]
    if getattr(args, "grids", False):
        grid = grid_methods_table()
        text += ["## Grid methods at equal grid size (2-D rigid box, dt = 0.25 dx / c)", "",
                 markdown_table(grid), ""]
    out = "\n".join(text)
    print(out)
    if getattr(args, "out", None):
        from .report import write_text
        write_text(args.out, out)
    return 0
