"""The bench's limit reference (issue 14): the plain periodic Stokes matrix of a frame mesh
(bench/plain_periodic.py). Every step/plain ratio the README quotes divides by a fresh
factorisation of this matrix, so it must be the Stokes operator of the mesh periodic across both
edge pairs, of the size the bench reports, and solvable with each reference ordering."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import ufl

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from plain_periodic import PLAIN_REFERENCES, plain_periodic_factorisation, plain_periodic_system  # noqa: E402

from bpf.core.frame import Frame  # noqa: E402

pytestmark = pytest.mark.serial_only  # the reference is assembled on one process (the bench runs it so)

ETA, L, H = 0.7, 1.5, 1.0


def shear_waves(x):
    """f = (sin 2πy/H, sin 2πx/L): periodic across both edge pairs, divergence-free, so that
    −η∇²u + ∇p = f has u = (H² sin(2πy/H), L² sin(2πx/L)) / (4π²η), p = 0."""
    return ufl.as_vector((ufl.sin(2 * ufl.pi * x[1] / H), ufl.sin(2 * ufl.pi * x[0] / L)))


def velocity_error(n: int) -> tuple[float, int]:
    """Largest nodal velocity error of the plain matrix's solution for ``shear_waves`` on n × n
    (relative to the largest velocity), and the matrix's size."""
    frame = Frame(L, H, 1.0, ETA)
    K, b, to_velocity, x = plain_periodic_system(frame, n, n, shear_waves)
    assert abs(K - K.T).max() < 1e-14 * abs(K).max()  # symmetric (to assembly round-off): LDLᵀ applies
    u = (to_velocity @ spla.spsolve(sp.csc_matrix(K), b)).reshape(-1, 2)
    exact = np.column_stack([H ** 2 * np.sin(2 * np.pi * x[:, 1] / H), L ** 2 * np.sin(2 * np.pi * x[:, 0] / L)]) / (4 * np.pi ** 2 * ETA)
    return float(np.abs(u - exact).max() / np.abs(exact).max()), K.shape[0]


def test_plain_periodic_matrix_is_the_doubly_periodic_stokes_operator():
    """Its solution for a body force periodic in x and y is the exact one, converging faster than h³
    at the nodes (6.2e-4, 3.8e-5 and 2.4e-6 on 6², 12², 24²: h⁴, Q2's nodal superconvergence on a
    uniform mesh); an identification across one edge pair only, or a missing gauge,
    would give another flow or a singular matrix. Its size is the periodic mesh's: 2·(2n)² − 2
    velocity unknowns (the gauge node removed) and 3n² − 1 pressure dofs."""
    errors = {}
    for n in (6, 12):
        errors[n], size = velocity_error(n)
        assert size == 2 * (2 * n) ** 2 - 2 + 3 * n * n - 1
    assert errors[12] < 1e-4, errors
    assert errors[6] / errors[12] > 8.0, errors  # order > 3


@pytest.mark.parametrize("reference", sorted(PLAIN_REFERENCES))
def test_each_plain_reference_factorises_the_matrix(reference):
    """The fresh factorisation the bench times, with each reference ordering, solves the plain
    matrix (residual at round-off): a ratio to a failed or partial solve would mean nothing."""
    out = plain_periodic_factorisation(Frame(1.0, 1.0, 1.0, 1.0), 8, 8, PLAIN_REFERENCES[reference])
    assert out["plain_periodic_unknowns"] == 2 * 16 ** 2 - 2 + 3 * 64 - 1
    assert out["plain_periodic_factor_entries"] > 0
    assert out["plain_periodic_residual"] < 1e-10


def test_demo_times_digest_and_quoted_results(tmp_path):
    """bench/demo_times.py's record of a demo run: the series digest is equal for equal output
    trees and changes with one byte or one file's name (so equal digests in bench/results_demos.csv
    mean byte-identical results), and the quoted η_r are read from the runs' summaries."""
    import json
    import shutil

    from demo_times import quoted, series_digest

    a = tmp_path / "a" / "ten_particles"
    for shape, eta in (("ellipses", 2.31614), ("disks", 2.31939)):
        (a / shape).mkdir(parents=True)
        (a / shape / "bulk.csv").write_text("step,t,sigma_xy\n0,0.0,2.5\n1,0.02,2.25\n")
        (a / shape / "summary.json").write_text(json.dumps({"relative_viscosity": eta, "relative_viscosity_error": 0.05}))
    b = tmp_path / "b" / "ten_particles"
    shutil.copytree(a, b)
    assert series_digest(a) == series_digest(b)
    (b / "disks" / "bulk.csv").write_text("step,t,sigma_xy\n0,0.0,2.5\n1,0.02,2.26\n")
    assert series_digest(a) != series_digest(b)
    shutil.rmtree(b)
    shutil.copytree(a, b)
    (b / "disks" / "bulk.csv").rename(b / "disks" / "other.csv")
    assert series_digest(a) != series_digest(b)
    assert quoted("ten_particles", a) == "ellipses eta_r 2.3161 +- 0.0500; disks eta_r 2.3194 +- 0.0500"
