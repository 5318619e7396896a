"""Benchmarks: what a run costs, behind `sphbench bench` and the scaling study kind.

    lattice.py      the benchmark lattice and its timed step
    throughput.py   right-hand-side throughput, cost of each effect, grid methods' speed
    fits.py         exponent and memory fits, bytes per particle
    scaling.py      the `scaling` study kind (cached points, one fresh process per size)
    command.py      `sphbench bench`
"""
