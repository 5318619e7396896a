"""Looking at a run directory: `rundir` opens one, `vtkhdf` writes it for ParaView (one
VTKHDF file), `plot_run` draws its fields beside the exact solution, its probes and its
diagnostics."""
