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
    """Under mpirun, skip the tests marked ``serial_only`` (they start mpirun themselves) and those
    marked ``one_rank``, whose two-rank code paths cheaper tests run (the marker's reason names them)."""
    if COMM.size == 1:
        return
    for item in items:
        if "serial_only" in item.keywords:
            item.add_marker(pytest.mark.skip(reason="serial-only test"))
        elif (marker := item.get_closest_marker("one_rank")) is not None:
            if not marker.kwargs.get("reason"):
                raise pytest.UsageError(f"{item.nodeid}: one_rank needs a reason (which tests cover its two-rank paths)")
            item.add_marker(pytest.mark.skip(reason=marker.kwargs["reason"]))
