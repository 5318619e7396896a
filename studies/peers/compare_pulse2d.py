#!/usr/bin/env python
"""Time PySPH (pysph_pulse2d.py, in its own venv) and sphbench's SPH on the paper's 2-D pulse,
with 1 and 2 threads, a few rounds each, interleaved; print best and all times with the load.

Run with the Python that has sphbench installed; PySPH is only ever run as a subprocess of
--pysph-python, never imported here:

    python studies/peers/compare_pulse2d.py --pysph-python /tmp/pysph-venv/bin/python
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
SCENE = REPO / "studies" / "scenes" / "pulse-2d.toml"
SPH_SETTINGS = ["sph.spacing=1.875e-3", "sph.h=2.5e-3", "sph.boundary=fixed_layers",
                "sph.dt=5e-7", "sph.mass=3.52e-6", "sph.integrator=leapfrog"]


def load():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def env_threads(n):
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = str(n)
    env["NUMBA_NUM_THREADS"] = str(n)
    return env


def run_pysph(py, threads, steps, warmup, nnps):
    cmd = [py, str(HERE / "pysph_pulse2d.py"), "--steps", str(steps), "--warmup", str(warmup),
           "--nnps", nnps, "--json"]
    before = load()
    out = subprocess.run(cmd, env=env_threads(threads), capture_output=True, text=True,
                         check=True, cwd=tempfile.gettempdir()).stdout
    res = json.loads(out.strip().splitlines()[-1])
    return {"ms_per_step": res["ms_per_step"], "ms_per_rhs": res["ms_per_rhs"],
            "neighbours": res["neighbours_per_particle"], "load_before": before,
            "load_after": load(), "threads": res["threads"]}


def run_sphbench(threads, out_dir):
    cmd = [sys.executable, "-m", "sphbench", "run", str(SCENE), "--method", "sph"]
    for s in SPH_SETTINGS:
        cmd += ["--set", s]
    cmd += ["--out", str(out_dir), "--force", "--no-progress"]
    before = load()
    subprocess.run(cmd, env=env_threads(threads), capture_output=True, text=True, check=True,
                   cwd=REPO)
    meta = json.loads((Path(out_dir) / "meta.json").read_text())
    c = meta["cost"]
    evals = c["steps"] + 1          # one RHS per step plus the initial one
    return {"ms_per_step": 1e3 * c["wall_time_s"] / c["steps"],
            "neighbours": c["pair_interactions"] / evals / c["particles"],
            "load_before": before, "load_after": load(), "threads": threads}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pysph-python", required=True, help="python of the PySPH venv")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=200, help="PySPH timed steps")
    ap.add_argument("--warmup", type=int, default=20, help="PySPH warm-up steps")
    ap.add_argument("--nnps", default="ll", help="PySPH neighbour search (see pysph_pulse2d.py)")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--out", default=os.path.join(tempfile.gettempdir(), "pulse-peer"))
    args = ap.parse_args(argv)
    threads = [int(t) for t in args.threads.split(",")]

    rows = {}
    for r in range(args.rounds):
        for n in threads:
            for code in ("pysph", "sphbench"):
                if code == "pysph":
                    res = run_pysph(args.pysph_python, n, args.steps, args.warmup, args.nnps)
                else:
                    res = run_sphbench(n, f"{args.out}-{n}t")
                rows.setdefault((code, n), []).append(res)
                print(f"round {r + 1} {code:8s} {n}t  {res['ms_per_step']:8.3f} ms/step  "
                      f"nbrs {res['neighbours']:.3f}  load {res['load_before']} -> "
                      f"{res['load_after']}", flush=True)
    print()
    print("| code | threads | best ms/step | all ms/step | neighbours/particle | load (1,5,15 min) at best |")
    print("|---|---|---|---|---|---|")
    best = {}
    for (code, n), rs in rows.items():
        b = min(rs, key=lambda x: x["ms_per_step"])
        best[(code, n)] = b["ms_per_step"]
        print(f"| {code} | {n} | {b['ms_per_step']:.2f} | "
              f"{', '.join('%.2f' % x['ms_per_step'] for x in rs)} | {b['neighbours']:.3f} | "
              f"{b['load_before']} |")
    print()
    for n in threads:
        if ("pysph", n) in best and ("sphbench", n) in best:
            q = best[("sphbench", n)] / best[("pysph", n)]
            print(f"{n} thread(s): sphbench / PySPH = {q:.3f}  (goal <= 1/3: "
                  f"{'met' if q <= 1 / 3 else 'not met'})")


if __name__ == "__main__":
    main()
