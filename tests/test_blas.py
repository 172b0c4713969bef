"""Which BLAS is loaded (bpf.app.blas): the environment must give an optimised one."""

from bpf.app.blas import describe, loaded_blas, reference_blas_warning

REFERENCE = "7f0-7f1 r-xp 0 08:01 1 /usr/lib/x86_64-linux-gnu/blas/libblas.so.3.12.0\n"
OPENBLAS = "7f0-7f1 r-xp 0 08:01 1 /usr/lib/x86_64-linux-gnu/openblas-pthread/libblas.so.3\n"


def test_describe_from_maps():
    assert describe(loaded_blas(REFERENCE)) == "reference"
    assert describe(loaded_blas(OPENBLAS)) == "openblas-pthread"
    assert describe(loaded_blas("7f0-7f1 r-xp 0 08:01 1 /usr/lib/libc.so.6\n")) == "none found"
    assert "reference BLAS" in reference_blas_warning(loaded_blas(REFERENCE))
    assert reference_blas_warning(loaded_blas(OPENBLAS)) is None


def test_the_environment_loads_an_optimised_blas():
    """docker/packages.txt installs OpenBLAS; the reference BLAS here would be ~20x slower dgemm."""
    import numpy  # noqa: F401
    import petsc4py.PETSc  # noqa: F401  (MUMPS)

    paths = loaded_blas()
    assert describe(paths) not in ("reference", "none found"), paths
    assert reference_blas_warning() is None
