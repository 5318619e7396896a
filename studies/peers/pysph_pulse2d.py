#!/usr/bin/env python
"""PySPH peer of sphbench's SPH on studies/scenes/pulse-2d.toml (paper settings), for timing.

Standalone: needs PySPH (tested with 1.0b2) and numpy, never sphbench. Run it from a separate
virtual environment (see README.md in this folder).

The case (identical to `sphbench run studies/scenes/pulse-2d.toml --method sph
--set sph.spacing=1.875e-3 --set sph.h=2.5e-3 --set sph.boundary=fixed_layers
--set sph.dt=5e-7 --set sph.mass=3.52e-6`):
  100 x 100 lattice of cell centres of [0, 0.1875]^2, s = 1.875 mm; the outer 3 rows on every
  side (corners included) are fixed particles, the inner 94 x 94 are gas.
  m = 3.52e-6 kg, rho = 1, e = u0 = 253300 J/kg, ideal gas p = (gamma - 1) rho e, gamma = 1.4;
  cubic spline, h = 2.5 mm (support 2h); dt = 5e-7 s; no artificial viscosity.
  Gas velocity u = v = 0.2 exp(-((x - x0)/0.013)^2) exp(-((y - y0)/0.013)^2), x0 = y0 = 0.09375.

Equations (PySPH's own, unchanged):
  group 1  pysph.sph.gas_dynamics.basic.IdealGasEOS           p = (gamma - 1) rho e (and cs)
  group 2  pysph.sph.basic_equations.ContinuityEquation         d rho/dt = sum m_j v_ij . grad W
           pysph.sph.gas_dynamics.basic.Monaghan92Accelerations, alpha = beta = 0:
               dv/dt = -sum m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W
               de/dt = 1/2 sum m_j (p_i/rho_i^2 + p_j/rho_j^2) v_ij . grad W
  Both arrays ("fluid" and "solid") take all of them from sources [fluid, solid], as sphbench
  does (its fixed particles get density and energy rates from every neighbour; their
  acceleration is computed and discarded).

Integrator: pysph.sph.integrator.LeapFrogIntegrator (stage1, one RHS evaluation, stage2) with
the steppers below, which reproduce sphbench's kick-drift-kick leapfrog exactly:
  stage1: q_half = q + dt/2 F_n (q = u, v, rho, e);  x += dt u_half;
          the RHS sees the prediction q_half + dt/2 F_n
  RHS:    F_{n+1}
  stage2: q = q_half + dt/2 F_{n+1}
Fixed particles ("solid") evolve rho and e the same way and never move.
`--integrator pysph-leapfrog` uses PySPH's LeapFrogStep (drift-kick-drift) for the gas instead;
it also has one RHS evaluation per step.

Prints time per step and per RHS evaluation (the two are the same here), particles, neighbours
per particle, threads. `--save FILE.npz` writes the final state for a comparison with sphbench.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

from compyle.config import get_config
from pysph.base.kernels import CubicSpline
from pysph.base.utils import get_particle_array
from pysph.sph.acceleration_eval import AccelerationEval
from pysph.sph.basic_equations import ContinuityEquation
from pysph.sph.equation import Group
from pysph.sph.gas_dynamics.basic import IdealGasEOS, Monaghan92Accelerations
from pysph.sph.integrator import LeapFrogIntegrator
from pysph.sph.integrator_step import IntegratorStep, LeapFrogStep
from pysph.sph.sph_compiler import SPHCompiler

# ---------------------------------------------------------------- the case (paper §3.1)
S = 1.875e-3          # spacing [m]
N_SIDE = 100          # lattice points per side, [0, 0.1875]
LAYERS = 3            # fixed rows on every side
MASS = 3.52e-6        # [kg]
RHO0 = 1.0            # [kg/m^3]
E0 = 253300.0         # specific internal energy [J/kg]
GAMMA = 1.4
H = 2.5e-3            # smoothing length [m]
DT = 5e-7             # [s]
AMP, X0, WIDTH = 0.2, 0.09375, 0.013


class KDKGasStep(IntegratorStep):
    """sphbench's leapfrog: half kick, drift, RHS at the predicted state, half kick."""

    def stage1(self, d_idx, d_x, d_y, d_u, d_v, d_rho, d_e, d_au, d_av, d_arho, d_ae,
               d_u0, d_v0, d_rho0, d_e0, dt):
        dtb2 = 0.5 * dt
        d_u0[d_idx] = d_u[d_idx] + dtb2 * d_au[d_idx]
        d_v0[d_idx] = d_v[d_idx] + dtb2 * d_av[d_idx]
        d_rho0[d_idx] = d_rho[d_idx] + dtb2 * d_arho[d_idx]
        d_e0[d_idx] = d_e[d_idx] + dtb2 * d_ae[d_idx]
        d_x[d_idx] += dt * d_u0[d_idx]
        d_y[d_idx] += dt * d_v0[d_idx]
        # the state the RHS sees: half-step values pushed on with the old rates
        d_u[d_idx] = d_u0[d_idx] + dtb2 * d_au[d_idx]
        d_v[d_idx] = d_v0[d_idx] + dtb2 * d_av[d_idx]
        d_rho[d_idx] = d_rho0[d_idx] + dtb2 * d_arho[d_idx]
        d_e[d_idx] = d_e0[d_idx] + dtb2 * d_ae[d_idx]

    def stage2(self, d_idx, d_u, d_v, d_rho, d_e, d_au, d_av, d_arho, d_ae,
               d_u0, d_v0, d_rho0, d_e0, dt):
        dtb2 = 0.5 * dt
        d_u[d_idx] = d_u0[d_idx] + dtb2 * d_au[d_idx]
        d_v[d_idx] = d_v0[d_idx] + dtb2 * d_av[d_idx]
        d_rho[d_idx] = d_rho0[d_idx] + dtb2 * d_arho[d_idx]
        d_e[d_idx] = d_e0[d_idx] + dtb2 * d_ae[d_idx]


class KDKFixedStep(IntegratorStep):
    """Fixed particles: density and energy as for the gas, no motion."""

    def stage1(self, d_idx, d_rho, d_e, d_arho, d_ae, d_rho0, d_e0, dt):
        dtb2 = 0.5 * dt
        d_rho0[d_idx] = d_rho[d_idx] + dtb2 * d_arho[d_idx]
        d_e0[d_idx] = d_e[d_idx] + dtb2 * d_ae[d_idx]
        d_rho[d_idx] = d_rho0[d_idx] + dtb2 * d_arho[d_idx]
        d_e[d_idx] = d_e0[d_idx] + dtb2 * d_ae[d_idx]

    def stage2(self, d_idx, d_rho, d_e, d_arho, d_ae, d_rho0, d_e0, dt):
        dtb2 = 0.5 * dt
        d_rho[d_idx] = d_rho0[d_idx] + dtb2 * d_arho[d_idx]
        d_e[d_idx] = d_e0[d_idx] + dtb2 * d_ae[d_idx]


class FixedLeapFrogStep(IntegratorStep):
    """Fixed particles beside PySPH's LeapFrogStep: rho, e += dt * rate in stage 2."""

    def stage1(self, d_idx):
        pass

    def stage2(self, d_idx, d_rho, d_e, d_arho, d_ae, dt):
        d_rho[d_idx] += dt * d_arho[d_idx]
        d_e[d_idx] += dt * d_ae[d_idx]


def make_particles():
    c = (np.arange(N_SIDE) + 0.5) * S
    x, y = np.meshgrid(c, c, indexing="ij")
    x, y = x.ravel(), y.ravel()
    i, j = np.meshgrid(np.arange(N_SIDE), np.arange(N_SIDE), indexing="ij")
    i, j = i.ravel(), j.ravel()
    fixed = (np.minimum(i, j) < LAYERS) | (np.maximum(i, j) >= N_SIDE - LAYERS)
    props = ["e", "cs", "arho", "ae", "u0", "v0", "rho0", "e0", "ax", "ay", "az"]
    arrays = []
    for name, sel in (("fluid", ~fixed), ("solid", fixed)):
        xs, ys = x[sel], y[sel]
        if name == "fluid":
            g = np.exp(-((xs - X0) / WIDTH) ** 2) * np.exp(-((ys - X0) / WIDTH) ** 2)
            u = v = AMP * g
        else:
            u = v = np.zeros_like(xs)
        n = xs.size
        pa = get_particle_array(name=name, x=xs, y=ys, u=u, v=v, m=np.full(n, MASS),
                                h=np.full(n, H), rho=np.full(n, RHO0), e=np.full(n, E0),
                                additional_props=props)
        arrays.append(pa)
    return arrays


def make_equations():
    both = ["fluid", "solid"]
    return [
        Group(equations=[IdealGasEOS(dest=d, sources=None, gamma=GAMMA) for d in both]),
        Group(equations=[eq for d in both for eq in (
            ContinuityEquation(dest=d, sources=both),
            Monaghan92Accelerations(dest=d, sources=both, alpha=0.0, beta=0.0))]),
    ]


def make_nnps(kind, arrays, radius_scale):
    from pysph.base import nnps
    cache = kind.endswith("-cache")
    base = kind[:-6] if cache else kind
    cls = {"ll": nnps.LinkedListNNPS, "box": nnps.BoxSortNNPS, "sh": nnps.SpatialHashNNPS,
           "sfc": nnps.StratifiedSFCNNPS, "zorder": nnps.ZOrderNNPS}[base]
    kw = dict(dim=2, particles=arrays, radius_scale=radius_scale, cache=cache)
    if base == "ll":
        kw["fixed_h"] = True
    return cls(**kw)


def neighbour_stats(nnps, arrays):
    """Neighbours within the support, per particle, over both arrays (self excluded)."""
    from cyarray.carray import UIntArray
    nbrs = UIntArray()
    counts = []
    for d, pa in enumerate(arrays):
        c = np.zeros(pa.get_number_of_particles(), dtype=np.int64)
        for s in range(len(arrays)):
            for i in range(c.size):
                nnps.get_nearest_particles(s, d, i, nbrs)
                c[i] += nbrs.length - (1 if s == d else 0)
        counts.append(c)
    allc = np.concatenate(counts)
    return {"mean": float(allc.mean()), "min": int(allc.min()), "max": int(allc.max()),
            "fluid_mean": float(counts[0].mean()), "solid_mean": float(counts[1].mean()),
            "directed_pairs": int(allc.sum())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=200, help="timed steps (default 200)")
    ap.add_argument("--warmup", type=int, default=20, help="untimed steps first (default 20)")
    ap.add_argument("--openmp", dest="openmp", action="store_true", default=True,
                    help="compile the generated code with OpenMP (default); threads from "
                         "OMP_NUM_THREADS")
    ap.add_argument("--no-openmp", dest="openmp", action="store_false")
    ap.add_argument("--nnps", default="ll",
                    choices=["ll", "ll-cache", "box", "box-cache", "sh", "sh-cache",
                             "sfc", "sfc-cache", "zorder", "zorder-cache"],
                    help="PySPH neighbour search (default ll = LinkedListNNPS, PySPH's "
                         "default; '-cache' keeps neighbour lists per update)")
    ap.add_argument("--integrator", default="kdk", choices=["kdk", "pysph-leapfrog"],
                    help="kdk: sphbench's scheme (default); pysph-leapfrog: LeapFrogStep")
    ap.add_argument("--repeat", type=int, default=1,
                    help="time the --steps block this many times, report the best")
    ap.add_argument("--save", help="write the final state (after warmup + steps * repeat "
                                   "steps) to this .npz")
    ap.add_argument("--compare", metavar="SNAPSHOT.npz",
                    help="compare the final state with a sphbench snapshot of the same time "
                         "(e.g. --warmup 0 --steps 106 against snapshot_000.npz, t = 5.3e-5 s)")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON line too")
    args = ap.parse_args(argv)

    cfg = get_config()
    cfg.use_openmp = args.openmp
    threads = 1
    if args.openmp:
        from pysph.base.omp_threads import get_number_of_threads
        threads = get_number_of_threads()

    arrays = make_particles()
    fluid, solid = arrays
    kernel = CubicSpline(dim=2)
    if args.integrator == "kdk":
        integrator = LeapFrogIntegrator(fluid=KDKGasStep(), solid=KDKFixedStep())
    else:
        integrator = LeapFrogIntegrator(fluid=LeapFrogStep(), solid=FixedLeapFrogStep())

    t0 = time.perf_counter()
    a_eval = AccelerationEval(arrays, make_equations(), kernel)
    SPHCompiler(a_eval, integrator).compile()
    nnps = make_nnps(args.nnps, arrays, kernel.radius_scale)
    a_eval.set_nnps(nnps)
    integrator.set_nnps(nnps)
    integrator.set_fixed_h(True)
    t_compile = time.perf_counter() - t0

    # count RHS evaluations as they happen (a wrapper around the one compute() entry point)
    calls = [0]
    in_rhs = [0.0]
    compute = a_eval.compute

    def counted(t, dt):
        calls[0] += 1
        t0 = time.perf_counter()
        r = compute(t, dt)
        in_rhs[0] += time.perf_counter() - t0
        return r
    a_eval.compute = counted

    t = 0.0
    nnps.update()
    integrator.initial_acceleration(t, DT)
    nb = neighbour_stats(nnps, arrays)

    for _ in range(args.warmup):
        integrator.step(t, DT)
        t += DT
    best = None
    for _ in range(max(1, args.repeat)):
        c0, r0 = calls[0], in_rhs[0]
        t1 = time.perf_counter()
        for _ in range(args.steps):
            integrator.step(t, DT)
            t += DT
        el = time.perf_counter() - t1
        n_rhs = calls[0] - c0
        if best is None or el < best[0]:
            best = (el, n_rhs, in_rhs[0] - r0)
    el, n_rhs, el_rhs = best
    n = sum(pa.get_number_of_particles() for pa in arrays)

    ok = all(np.all(np.isfinite(pa.get(p))) for pa in arrays for p in ("x", "y", "rho", "e"))
    res = {
        "code": "pysph", "version": __import__("pysph").__version__,
        "openmp": bool(args.openmp), "threads": threads,
        "omp_num_threads_env": os.environ.get("OMP_NUM_THREADS"),
        "nnps": args.nnps, "integrator": args.integrator,
        "particles": n, "fluid": fluid.get_number_of_particles(),
        "fixed": solid.get_number_of_particles(),
        "neighbours_per_particle": nb["mean"], "neighbours_min": nb["min"],
        "neighbours_max": nb["max"], "neighbours_fluid_mean": nb["fluid_mean"],
        "directed_pairs_per_rhs": nb["directed_pairs"],
        "warmup_steps": args.warmup, "steps": args.steps, "repeat": args.repeat,
        "rhs_per_step": n_rhs / args.steps,
        "ms_per_step": 1e3 * el / args.steps, "ms_per_rhs": 1e3 * el / max(n_rhs, 1),
        # AccelerationEval.compute alone: equations and neighbour queries, without the
        # stepper stages and nnps.update (binning), which the step time includes
        "ms_in_acceleration_eval_per_step": 1e3 * el_rhs / args.steps,
        "compile_s": t_compile, "t_end": t, "finite": bool(ok),
        "max_speed": float(np.sqrt(np.max(fluid.u ** 2 + fluid.v ** 2))),
    }
    print(f"PySPH {res['version']}  openmp={res['openmp']}  threads={threads}  "
          f"nnps={args.nnps}  integrator={args.integrator}")
    print(f"particles {n} ({res['fluid']} gas + {res['fixed']} fixed)   neighbours per "
          f"particle {nb['mean']:.3f} (gas {nb['fluid_mean']:.3f}, min {nb['min']}, "
          f"max {nb['max']}; self excluded)")
    print(f"{args.steps} steps after {args.warmup} warm-up (best of {args.repeat}): "
          f"{res['ms_per_step']:.3f} ms/step, {res['rhs_per_step']:.0f} RHS/step, "
          f"{res['ms_per_rhs']:.3f} ms/RHS, of which "
          f"{res['ms_in_acceleration_eval_per_step']:.3f} ms in AccelerationEval.compute   "
          f"(compile/load {t_compile:.1f} s, "
          f"t = {t:.3g} s, max speed {res['max_speed']:.4g} m/s, finite {ok})")
    if args.json:
        print(json.dumps(res))
    if args.save:
        np.savez(args.save, t=t,
                 x=np.concatenate([fluid.x, solid.x]), y=np.concatenate([fluid.y, solid.y]),
                 u=np.concatenate([fluid.u, solid.u]), v=np.concatenate([fluid.v, solid.v]),
                 rho=np.concatenate([fluid.rho, solid.rho]),
                 e=np.concatenate([fluid.e, solid.e]),
                 p=np.concatenate([fluid.p, solid.p]),
                 fixed=np.r_[np.zeros(fluid.get_number_of_particles(), bool),
                             np.ones(solid.get_number_of_particles(), bool)])
    if args.compare:
        ok = compare(args.compare, arrays, t) and ok
    return 0 if ok else 1


def compare(path, arrays, t):
    """Largest differences from a sphbench snapshot (x, v, rho, p gauge), matched by lattice
    site (particles move far less than a spacing here)."""
    ref = np.load(path)
    if abs(float(ref["t"]) - t) > 1e-3 * DT:
        print(f"compare: snapshot is at t = {float(ref['t']):.6g} s, this run at {t:.6g} s")
        return False
    x = np.concatenate([np.c_[pa.x, pa.y] for pa in arrays])
    v = np.concatenate([np.c_[pa.u, pa.v] for pa in arrays])
    rho = np.concatenate([pa.rho for pa in arrays])
    p = (GAMMA - 1.0) * rho * np.concatenate([pa.e for pa in arrays]) - (GAMMA - 1.0) * RHO0 * E0

    def site(xy):
        k = np.round(xy / S - 0.5).astype(np.int64)
        return np.argsort(k[:, 0] * 100000 + k[:, 1])
    a, b = site(x), site(ref["x"])
    d = {"x": np.abs(x[a] - ref["x"][b]).max(), "v": np.abs(v[a] - ref["v"][b]).max(),
         "rho": np.abs(rho[a] - ref["rho"][b]).max(), "p": np.abs(p[a] - ref["p"][b]).max()}
    print(f"compare with {path} at t = {t:.6g} s: max |dx| {d['x']:.3g} m, max |dv| "
          f"{d['v']:.3g} m/s (max |v| {np.abs(ref['v']).max():.3g}), max |drho| {d['rho']:.3g}, "
          f"max |dp| {d['p']:.3g} Pa (max |p| {np.abs(ref['p']).max():.3g} Pa)")
    return bool(d["p"] < 1e-5 * np.abs(ref["p"]).max() + 1e-6)


if __name__ == "__main__":
    sys.exit(main())
