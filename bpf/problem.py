"""The instantaneous Stokes problem in the sliding bi-periodic frame: build once, solve per shift.

The Stokes blocks, the horizontal collocation block and the gauges do not change in time and are
assembled once; the mortar block (and, with particles, the ring blocks) are rebuilt per solve.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from mpi4py import MPI

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem.petsc import assemble_matrix, assemble_vector
from petsc4py import PETSc

from .blocks import petsc_aij, row_range, space_layout, transpose
from .forms import StokesForms, stokes_forms
from .frame import Frame
from .gauge import gauge_blocks
from .mesh import create_frame_mesh
from .mortar import Mortar, SlidingMortar
from .periodic import horizontal_periodicity
from .pointeval import PointEvaluator
from .rigid import RingBlocks
from .stress import BulkStress, bulk_stress
from .system import Field, MumpsOptions, NestSystem, solve_nest


@dataclass
class Solution:
    """One solve: fields, multipliers (global arrays), rigid-body velocities and bulk stress."""

    shift: float
    u: fem.Function
    p: fem.Function
    multipliers: dict[str, np.ndarray]
    rigid: np.ndarray  # (N, 3): U, V, ω per particle
    stress: BulkStress
    mortar: Mortar


class FrameProblem:
    """Stokes flow in a sliding bi-periodic frame on a regular ``nx × ny`` Q2/P1-disc mesh."""

    def __init__(
        self,
        comm: MPI.Comm,
        frame: Frame,
        nx: int,
        ny: int,
        body_force: Callable[[ufl.SpatialCoordinate], ufl.core.expr.Expr] | None = None,
        mumps: MumpsOptions | None = None,
    ):
        self.comm, self.frame = comm, frame
        self.nx, self.ny = int(nx), int(ny)
        self.mumps = mumps or MumpsOptions()
        self.keep_matrix = False  # benchmarks: keep a copy of each assembled AIJ and right-hand side
        self.mesh, self.facet_tags = create_frame_mesh(comm, frame, nx, ny)
        self.h = min(frame.length / nx, frame.height / ny)
        force = body_force(ufl.SpatialCoordinate(self.mesh)) if body_force else None
        self.forms: StokesForms = stokes_forms(self.mesh, frame.viscosity, force)
        V, Q = self.forms.V, self.forms.Q
        self.V, self.Q = V, Q
        self.layout_u, self.layout_p = space_layout(V), space_layout(Q)

        self.A = assemble_matrix(self.forms.a_uu)
        self.Bt = assemble_matrix(self.forms.a_up)
        self.B = assemble_matrix(self.forms.a_pu)
        for M in (self.A, self.Bt, self.B):
            M.assemble()
        self.rhs_u = np.zeros(self.layout_u[0])
        if self.forms.L_u is not None:
            b = assemble_vector(self.forms.L_u)
            b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            self.rhs_u = b.array[: self.layout_u[0]].copy()
            b.destroy()

        self.evaluator = PointEvaluator(V)
        h_csr, self.periodic_y = horizontal_periodicity(V, frame, self.h)
        self.layout_h = self._layout(h_csr.shape[0])
        self.Ch = petsc_aij(h_csr, self.layout_h, self.layout_u, comm)
        self.ChT = transpose(self.Ch)

        mass = assemble_vector(self.forms.q_mass)
        self._p_mass = mass.array[: self.layout_p[0]].copy()  # ∫ q dA; DPC: no shared dofs
        mass.destroy()
        one = fem.Function(Q)
        one.interpolate(lambda x: np.ones(x.shape[1]))
        self._p_one = one.x.array.copy()  # coefficients of the constant pressure 1

        self.gauge_point = frame.center
        gu, gp = gauge_blocks(V, Q, self._p_mass, self.evaluator, self.gauge_point)
        self.layout_g = self._layout(3)
        self.Gu = petsc_aij(gu, self.layout_g, self.layout_u, comm)
        self.Gp = petsc_aij(gp, self.layout_g, self.layout_p, comm)
        self.GuT, self.GpT = transpose(self.Gu), transpose(self.Gp)

        self.sliding = SlidingMortar(V, frame, self.h)
        self.layout_v = self._layout(self.sliding.size)

    def _layout(self, n: int) -> tuple[int, int]:
        r0, r1 = row_range(n, self.comm)
        return r1 - r0, n

    @property
    def num_dofs(self) -> int:
        return self.layout_u[1] + self.layout_p[1]

    def _gather(self, local: np.ndarray) -> np.ndarray:
        return np.concatenate(self.comm.allgather(local))

    def solve(self, shift: float, rings: RingBlocks | None = None, loads: np.ndarray | None = None,
              extra_stress: np.ndarray | None = None) -> Solution:
        """Solve the instantaneous problem at sliding shift Δ (and with the given rigid rings).

        ``loads`` (N, 3): external forces/torques on the particles; ``extra_stress``: their
        contribution ∫ ⟨σ⟩ dA to the bulk stress (see bpf.contact).
        """
        comm = self.comm
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        mortar = self.sliding.assemble(shift)
        Cv = petsc_aij(mortar.matrix, self.layout_v, self.layout_u, comm)
        CvT = transpose(Cv)
        fields = [Field("u", *self.layout_u), Field("p", *self.layout_p),
                  Field("h", *self.layout_h), Field("v", *self.layout_v), Field("g", *self.layout_g)]
        system = NestSystem(comm, fields)
        for r, c, M in (("u", "u", self.A), ("u", "p", self.Bt), ("p", "u", self.B),
                        ("h", "u", self.Ch), ("u", "h", self.ChT), ("v", "u", Cv), ("u", "v", CvT),
                        ("g", "u", self.Gu), ("u", "g", self.GuT), ("g", "p", self.Gp),
                        ("p", "g", self.GpT)):
            system.set(r, c, M)
        rhs = {"u": self.rhs_u, "v": mortar.rhs[slice(*row_range(len(mortar.rhs), comm))]}
        temporary = [Cv, CvT]
        if rings is not None and rings.num_points:
            temporary += rings.install(system, self.evaluator, self.layout_u, rhs, loads)
        nest = system.nest()
        t1 = time.perf_counter()
        timings["blocks"] = t1 - t0
        try:
            x = solve_nest(nest, rhs, system.fields, self.mumps, timings, keep=self if self.keep_matrix else None)
        finally:
            nest.destroy()
            for M in temporary:
                M.destroy()

        u = fem.Function(self.V, name="velocity")
        u.x.array[: self.layout_u[0]] = x["u"]
        u.x.scatter_forward()
        p = fem.Function(self.Q, name="pressure")
        p.x.array[: self.layout_p[0]] = x["p"]
        p.x.scatter_forward()
        p_mean = self._zero_mean(p)
        multipliers = {k: self._gather(x[k]) for k in x if k not in ("u", "p")}
        lam_ring = multipliers.get("c")
        offsets = rings.offsets if rings is not None and rings.num_points else None
        stress = bulk_stress(self.frame, multipliers["h"], multipliers["v"], mortar,
                             multipliers["g"], self.gauge_point, lam_ring, offsets,
                             pressure_shift=p_mean, extra=extra_stress)
        rigid = multipliers.get("r", np.zeros(0)).reshape(-1, 3)
        timings["total"] = time.perf_counter() - t0
        self.last_timings = timings
        return Solution(mortar.shift, u, p, multipliers, rigid, stress, mortar)

    def _zero_mean(self, p: fem.Function) -> float:
        """Shift the pressure to zero frame mean (the solve fixes it on one cell only)."""
        n = self.layout_p[0]
        mean = self.comm.allreduce(float(self._p_mass @ p.x.array[:n]), op=MPI.SUM) / self.frame.area
        p.x.array[:] -= mean * self._p_one
        return mean

    def dissipation(self, u: fem.Function) -> float:
        """∫_Ω 2η D(u):D(u) dA (the energy identity's right-hand side)."""
        if not hasattr(self, "_dissipation_form"):
            from .forms import strain_rate

            self._u_work = fem.Function(self.V)
            D = strain_rate(self._u_work)
            self._dissipation_form = fem.form(2 * self.forms.viscosity * ufl.inner(D, D) * ufl.dx)
        self._u_work.x.array[:] = u.x.array
        value = fem.assemble_scalar(self._dissipation_form)
        return self.comm.allreduce(value, op=MPI.SUM)
