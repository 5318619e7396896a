"""sphbench: SPH acoustics beside reference solvers, every result with its error and its cost."""

__version__ = "0.1.0"
