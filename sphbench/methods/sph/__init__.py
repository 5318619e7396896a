"""Weakly compressible ideal-gas SPH for acoustics: kernels assembled from the scene's effects."""
