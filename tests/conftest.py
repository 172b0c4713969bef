"""Shared helpers. Every physics test here also runs on two ranks (tests/test_mpi.py)."""

from __future__ import annotations

from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest
import ufl
from dolfinx import fem

COMM = MPI.COMM_WORLD


def l2_norm(expr, mesh, degree: int = 10) -> float:
    """‖expr‖_L2(Ω), summed over ranks."""
    dx = ufl.dx(domain=mesh, metadata={"quadrature_degree": degree})
    local = fem.assemble_scalar(fem.form(ufl.inner(expr, expr) * dx))
    return float(np.sqrt(COMM.allreduce(local, op=MPI.SUM)))


@pytest.fixture
def shared(tmp_path) -> Path:
    """Rank 0's temporary folder on every rank (a run's files are rank 0's; a restart reads them)."""
    return Path(COMM.bcast(str(tmp_path)))


def pytest_configure(config):
    """Under mpirun every rank gets its own temporary base folder."""
    if COMM.size > 1 and not config.option.basetemp:
        import tempfile

        config.option.basetemp = tempfile.mkdtemp(prefix=f"bpf-rank{COMM.rank}-")


def pytest_collection_modifyitems(config, items):
    """Tests marked ``serial_only`` are skipped when pytest itself runs under mpirun."""
    if COMM.size > 1:
        skip = pytest.mark.skip(reason="serial-only test")
        for item in items:
            if "serial_only" in item.keywords:
                item.add_marker(skip)
