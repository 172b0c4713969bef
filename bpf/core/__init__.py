"""The finite-element core: the frame and its sliding map, the mesh, the UFL Stokes forms, the
hand-assembled blocks and point evaluation, the nest system and its MUMPS solve, the superset
sparsity pattern, the instantaneous problem, the fluid iteration and the bulk stress."""
