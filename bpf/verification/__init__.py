"""Independent references for verification: a manufactured solution with sliding periodicity and
the body-fitted finite-element solvers (one particle, many particles in a sliding lattice, the
reference orbit)."""
