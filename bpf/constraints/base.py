"""The one interface of every constraint block of the saddle-point system (bpf.core.system).

Horizontal periodicity (bpf.constraints.periodic), the sliding mortar (bpf.constraints.mortar), the gauges (bpf.constraints.gauge)
and the rigid rings (bpf.constraints.rigid) each own some fields — their Lagrange multipliers, and for the
rings the rigid-body velocities — and the blocks that couple those fields' rows to the velocity,
the pressure or to each other, at an ``Instant`` (the sliding shift, the rings, the loads on the
particles). A static constraint's blocks never change and are assembled once; a time-dependent
one also gives its blocks at predicted coming instants, whose union is the superset sparsity
pattern (bpf.core.pattern). FrameProblem assembles a list of them; the system is symmetric, so each
block (r, c) also stands for its transpose (c, r).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, Sequence

import numpy as np
import scipy.sparse as sp

from bpf.core.system import Field

if TYPE_CHECKING:
    from mpi4py import MPI

    from bpf.constraints.rigid import RingBlocks

Block = tuple[str, str]  # (row field, column field)


@dataclass(frozen=True)
class Instant:
    """What the time-dependent blocks depend on: the sliding shift Δ, the particles' rings (None:
    no particles) and the external loads (N, 3) on them (e.g. a contact repulsion)."""

    shift: float
    rings: "RingBlocks | None" = None
    loads: np.ndarray | None = None


class Constraint(Protocol):
    """A constraint block of the system."""

    #: whether the blocks are independent of the instant (assembled once)
    static: bool

    def fields(self, instant: Instant, comm: "MPI.Comm") -> list[Field]:
        """The fields this constraint adds (rows owned by contiguous ranges, bpf.core.blocks.row_range)."""

    def blocks(self, instant: Instant) -> dict[Block, sp.csr_matrix]:
        """Its blocks as global CSR matrices, rows in one of its own fields."""

    def rhs(self, instant: Instant, comm: "MPI.Comm") -> dict[str, np.ndarray]:
        """The owned right-hand-side entries of its fields (absent: zero)."""

    def blocks_ahead(self, ahead: Sequence[Instant]) -> dict[Block, list[sp.csr_matrix]]:
        """Its blocks (or patterns covering them) at predicted instants, for the superset pattern."""


def layout(field: Field) -> tuple[int, int]:
    return field.local, field.size


__all__ = ["Block", "Constraint", "Instant", "layout"]
