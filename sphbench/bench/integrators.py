"""CPU time per step of each SPH integrator, side by side in one process (docs/sph-integrators.md).

    NUMBA_NUM_THREADS=1 python -m sphbench.bench.integrators [pulse47 pulse94 cube20] [--reps 20]

Each case is set up once, moved 5 verlet steps from its initial state, then each round times
10 steps of every integrator from the same state, in turn (process CPU time, so other load on
the machine counts less than in wall time). Prints min and median ms per step and the ratio to
the leapfrog's.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from ..methods.sph import solver
from ..scene import load_scene
from ..settings import resolve

SCENES = Path(__file__).resolve().parents[2] / "studies" / "scenes"
PULSE = {"boundary": "fixed_layers", "background_pressure": True}
CASES = {   # the 2-D pulse at 47 x 47 and the paper's 94 x 94, a rigid 20^3 cube
    "pulse47": ("pulse-2d.toml", {"spacing": 0.00375, "h": 0.005, "mass": 1.408e-05, **PULSE}),
    "pulse94": ("pulse-2d.toml", {"spacing": 0.001875, "h": 0.0025, "mass": 3.52e-06, **PULSE}),
    "cube20": ("standing-mode-3d.toml", {"spacing": 0.005, "h": 0.006,
                                         "background_pressure": True}),
}


def step_costs(case, reps=20, steps=10):
    """{integrator: (min, median) ms per step} for one case."""
    scene_file, kw = CASES[case]
    sc = load_scene(SCENES / scene_file)
    st = resolve("sph", [("<bench>", kw)])
    dt = 0.5 * solver.stability_limit(sc, st)
    sc = dataclasses.replace(sc, probes=(), lines=())
    st = {**st, "dt": dt, "dt_used": dt}
    for name in solver.STEPS:      # compile every integrator's passes
        solver.warmup(sc, {**st, "integrator": name}, 0)
    sysm = solver.ParticleSystem(sc, st)
    P = sysm.parts
    x, v, rho, u = P.x.copy(), P.v.copy(), P.rho.copy(), P.u.copy()
    movable, buf = ~sysm.fixed, solver._StepBuffers(v, rho, u)
    rates = sysm.evaluate(x, v, rho, u, 0.0)
    for k in range(5):
        rates = solver._verlet_step(sysm, x, v, rho, u, rates, dt, (k + 1) * dt, movable, buf)
    times = {name: [] for name in solver.STEPS}
    for _ in range(reps):
        for name, step in solver.STEPS.items():
            xs, vs, rs, us, rr = x.copy(), v.copy(), rho.copy(), u.copy(), rates
            t0 = time.process_time()
            for k in range(steps):
                rr = step(sysm, xs, vs, rs, us, rr, dt, (6 + k) * dt, movable, buf)
            times[name].append((time.process_time() - t0) / steps)
    return {name: (1e3 * min(a), 1e3 * float(np.median(a))) for name, a in times.items()}, P.n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", help=f"of {', '.join(CASES)} (default: all)")
    ap.add_argument("--reps", type=int, default=20)
    args = ap.parse_args(argv)
    bad = [c for c in args.cases if c not in CASES]
    if bad:
        ap.error(f"unknown case {bad[0]!r}: one of {', '.join(CASES)}")
    args.cases = args.cases or list(CASES)
    print("| case | particles | integrator | ms/step min | median | / leapfrog (min, median) |")
    print("|---|---:|---|---:|---:|---:|")
    for case in args.cases:
        cost, n = step_costs(case, args.reps)
        lf = cost["leapfrog"]
        for name, (lo, med) in cost.items():
            print(f"| {case} | {n} | {name} | {lo:.3f} | {med:.3f} | "
                  f"{lo / lf[0]:.2f}, {med / lf[1]:.2f} |", flush=True)


if __name__ == "__main__":
    main()
