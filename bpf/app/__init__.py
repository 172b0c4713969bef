"""The application: case files, the run loop, outputs, the command line, batches of runs, figures
and the BLAS check."""
