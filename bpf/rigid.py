"""Rigid rings: point collocation of the rigid-body motion (eqs. 5, 17, 20) coupled with the
rigid-body unknowns (U_i, ω_i) so that every particle is force- and torque-free (eqs. 13–15).

Row k of particle i (both components) reads  u(x̂_k) − (U_i + ω_i k × r_k) = −n_k f,  where
r_k = x_k − X_i is the arm of the physical collocation point x_k, x̂_k its image in the frame
under the Lees–Edwards map and n_k the number of upward crossings of Γ3 (the image sees the
velocity of the neighbouring frame row, shifted by −n_k f, eq. 8). The transposed rows give
−Σ_k λ_k = 0 and −Σ_k r_k × λ_k = 0: the particle is force- and torque-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from petsc4py import PETSc

from .blocks import petsc_aij, row_range, transpose
from .frame import Frame
from .pointeval import PointEvaluator
from .system import Field, NestSystem


def both_components(point: np.ndarray, nodes: np.ndarray, values: np.ndarray, n_points: int,
                    n_u: int) -> sp.csr_matrix:
    """(2·n_points × n_u) rows Σ_j values[q, j] u_c(nodes[q, j]) for c = x, y, in row 2·point[q] + c.

    The velocity is blocked (dof 2·node + c); repeated (row, column) pairs are summed.
    """
    r = np.repeat(point, nodes.shape[1])
    cols, vals = nodes.ravel(), values.ravel()
    return sp.csr_matrix((np.concatenate([vals, vals]), (np.concatenate([2 * r, 2 * r + 1]),
                                                         np.concatenate([2 * cols, 2 * cols + 1]))),
                         shape=(2 * n_points, n_u))


@dataclass(frozen=True)
class RingBlocks:
    """Collocation points of N rigid rings at one instant, already mapped into the frame."""

    frame: Frame
    arms: np.ndarray  # (M, 2) r_k = x_k − X_i
    particle: np.ndarray  # (M,) particle index i of each point
    mapped: np.ndarray  # (M, 2) x̂_k in the frame
    crossings: np.ndarray  # (M,) n_k
    offsets: np.ndarray  # (M, 2) x_k − x̂_k
    num_particles: int

    @classmethod
    def build(cls, frame: Frame, shift: float, centers: np.ndarray, arms: list[np.ndarray]) -> "RingBlocks":
        """Rings of particles with ``centers`` (N, 2) and per-particle collocation arms."""
        centers = np.asarray(centers, dtype=float).reshape(-1, 2)
        particle = np.concatenate([np.full(len(a), i) for i, a in enumerate(arms)]).astype(np.int64)
        r = np.concatenate(arms) if arms else np.zeros((0, 2))
        physical = centers[particle] + r
        mapped, n = frame.wrap(physical, shift)
        return cls(frame, r, particle, mapped, n, physical - mapped, len(centers))

    @property
    def num_points(self) -> int:
        return len(self.arms)

    def rigid_matrix(self) -> sp.csr_matrix:
        """R: (2M × 3N), the rigid-body velocity U + ω k × r at every collocation point."""
        M, i = self.num_points, self.particle
        rows = np.concatenate([2 * np.arange(M), 2 * np.arange(M) + 1, 2 * np.arange(M), 2 * np.arange(M) + 1])
        cols = np.concatenate([3 * i, 3 * i + 1, 3 * i + 2, 3 * i + 2])
        vals = np.concatenate([np.ones(M), np.ones(M), -self.arms[:, 1], self.arms[:, 0]])
        return sp.csr_matrix((vals, (rows, cols)), shape=(2 * M, 3 * self.num_particles))

    def collocation_matrix(self, evaluator: PointEvaluator, n_u: int) -> sp.csr_matrix:
        """Cᵖ: (2M × n_u), u(x̂_k) for both components (eq. 20)."""
        rows_ = evaluator.rows(self.mapped)
        return both_components(np.arange(self.num_points), rows_.nodes, rows_.values, self.num_points, n_u)

    def rhs(self) -> np.ndarray:
        """−n_k f for every collocation row (interleaved x, y)."""
        return (-self.crossings[:, None] * self.frame.jump[None, :]).ravel()

    def fields(self, comm) -> list[Field]:
        """The ring multipliers 'c' (2 per point) and rigid-body unknowns 'r' (3 per particle)."""
        nc, nr = 2 * self.num_points, 3 * self.num_particles
        c_range, r_range = row_range(nc, comm), row_range(nr, comm)
        return [Field("c", c_range[1] - c_range[0], nc), Field("r", r_range[1] - r_range[0], nr)]

    def blocks(self, evaluator: PointEvaluator, n_u: int) -> dict[tuple[str, str], sp.csr_matrix]:
        """The time-dependent blocks (global CSR): Cᵖ (rows 'c', columns 'u') and −R ('c', 'r')."""
        return {("c", "u"): self.collocation_matrix(evaluator, n_u), ("c", "r"): -self.rigid_matrix()}

    def rhs_entries(self, comm, loads: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Owned right-hand side entries: −n_k f on 'c'; the external loads (F, T) on 'r'.

        ``loads`` (N, 3) are external forces and torques on the particles (e.g. a contact
        repulsion): the balance rows become −Σ_k λ_k = F, −Σ_k r_k × λ_k = T.
        """
        out = {"c": self.rhs()[slice(*row_range(2 * self.num_points, comm))]}
        if loads is not None:
            out["r"] = np.asarray(loads, dtype=float).ravel()[slice(*row_range(3 * self.num_particles, comm))]
        return out

    def install(
        self, system: NestSystem, evaluator: PointEvaluator, layout_u: tuple[int, int], rhs: dict,
        loads: np.ndarray | None = None,
    ) -> list[PETSc.Mat]:
        """Add the ring fields 'c' and 'r' and their blocks to ``system``; returns the new Mats."""
        comm = system.comm
        fc, fr = self.fields(comm)
        system.fields += [fc, fr]
        layout_c, layout_r = (fc.local, fc.size), (fr.local, fr.size)
        blocks = self.blocks(evaluator, layout_u[1])
        Cc = petsc_aij(blocks[("c", "u")], layout_c, layout_u, comm)
        R = petsc_aij(blocks[("c", "r")], layout_c, layout_r, comm)
        CcT, RT = transpose(Cc), transpose(R)
        for key, M in ((("c", "u"), Cc), (("u", "c"), CcT), (("c", "r"), R), (("r", "c"), RT)):
            system.set(*key, M)
        rhs.update(self.rhs_entries(comm, loads))
        return [Cc, CcT, R, RT]
