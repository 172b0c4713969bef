"""bpf — rigid particles in a sliding bi-periodic frame (Lees–Edwards periodicity for FEM).

Reference implementation of Hwang, Hulsen & Meijer, J. Comput. Phys. 194 (2004) 742 and
Chung, Kang & Hwang, Korea-Australia Rheol. J. 17 (2005): inertialess Stokes flow of a Newtonian
fluid in simple shear, Q2/P1-disc elements on a regular quadrilateral mesh, horizontal periodicity
by nodal collocation, vertical sliding periodicity by a mortar method, rigid particles as rings
imposed by point collocation, bulk stress from the Lagrange multipliers.

Equation numbers in docstrings refer to Chung, Kang & Hwang (2005).
"""

import os as _os

__version__ = "0.1.0"


def _one_blas_thread_per_rank() -> None:
    """Under mpirun, one BLAS thread per rank unless the user chose otherwise.

    Each rank's multithreaded BLAS would otherwise start a thread per core: two ranks on two
    cores ran the 128² ten-particle step in 3.31–3.69 s with two threads each, 3.05 s with one
    (bench/speedup.sh). Must run before numpy or PETSc load the BLAS, hence here.
    """
    size = _os.environ.get("OMPI_COMM_WORLD_SIZE") or _os.environ.get("PMI_SIZE") or "1"
    if size.isdigit() and int(size) > 1:
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
            _os.environ.setdefault(var, "1")


_one_blas_thread_per_rank()
