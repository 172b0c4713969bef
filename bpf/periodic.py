"""Horizontal periodicity Γ2 ↔ Γ4 by nodal collocation (eqs. 6, 18)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from dolfinx import fem

from .blocks import gather_side
from .frame import Frame


def horizontal_periodicity(V: fem.FunctionSpace, frame: Frame, h: float) -> tuple[sp.csr_matrix, np.ndarray]:
    """Rows u(0, y_k) − u(L, y_k) = 0 for every velocity node y_k on Γ4 and both components.

    The facing elements of Γ2 and Γ4 are conforming, so nodal collocation is exact (paper §3).
    Corner nodes are constrained once here; the sliding periodicity (mortar) never collocates nodes.
    Returns the global CSR block (rows 2k + c, columns of the blocked velocity space) and the
    node ordinates y_k. The row multipliers λʰ are nodal forces: ⟨λʰ, ·⟩ ≈ Σ_k λʰ_k · (·)(y_k).
    """
    tol = 1e-6 * h
    y_left, left = gather_side(V, 0, 0.0, tol)
    y_right, right = gather_side(V, 0, frame.length, tol)
    if len(left) != len(right) or np.max(np.abs(y_left - y_right), initial=0.0) > tol:
        raise RuntimeError("the velocity nodes of Γ2 and Γ4 do not match: the mesh is not periodic")
    n = len(left)
    rows = np.repeat(np.arange(2 * n), 2)
    comp = np.tile([0, 1], n)
    cols = np.column_stack([2 * left[np.arange(2 * n) // 2] + comp, 2 * right[np.arange(2 * n) // 2] + comp])
    vals = np.tile([1.0, -1.0], 2 * n)
    n_cols = 2 * V.dofmap.index_map.size_global
    block = sp.csr_matrix((vals, (rows, cols.ravel())), shape=(2 * n, n_cols))
    return block, y_left
