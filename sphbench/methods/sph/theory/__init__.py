"""Linear theory of the SPH lattice: the dispersion relation of the discrete 1-D operator
(`dispersion`) and the eigenvalues of the linearised rest state (`spectrum`)."""
