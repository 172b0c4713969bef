"""A run: the time loop that couples the instantaneous Stokes solve with particle kinematics."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numpy as np

from .case import ORDERINGS, dumps
from .frame import Frame
from .io import CsvSeries, FieldWriter, Progress
from .particles import Ellipse, collocation_count, ellipse_gap
from .problem import FrameProblem, Solution
from .rigid import RingBlocks
from .system import MumpsOptions
from .timeint import Kinematics

BULK_HEADER = ["step", "t", "shift", "sigma_xy", "n1", "sigma_xx", "sigma_yy", "sigma_yx",
               "dissipation", "energy_residual"]
PARTICLE_HEADER = ["step", "t", "id", "x", "y", "theta", "u", "v", "omega", "crossings"]


class OverlapError(ValueError):
    """Particles (or a particle and a periodic image) overlap."""


def frame_from_case(case: dict[str, Any]) -> Frame:
    f = case["frame"]
    return Frame(f["length"], f["height"], f["shear_rate"], f["viscosity"])


@dataclass
class Particles:
    """Shapes, collocation counts and kinematic state of the suspended particles."""

    shapes: list[Ellipse]
    counts: list[int]
    state: Kinematics

    @classmethod
    def from_case(cls, case: dict[str, Any], h: float) -> "Particles":
        shapes = [Ellipse(*p["semi_axes"]) for p in case["particle"]]
        spacing = case["collocation"]["spacing"]
        counts = [collocation_count(e, h, spacing) for e in shapes]
        X = np.array([p["center"] for p in case["particle"]], dtype=float).reshape(-1, 2)
        theta = np.array([p["theta"] for p in case["particle"]], dtype=float)
        return cls(shapes, counts, Kinematics(X, theta))

    def __len__(self) -> int:
        return len(self.shapes)

    def rings(self, frame: Frame, shift: float) -> RingBlocks:
        arms = [e.boundary_offsets(th, m) for e, th, m in zip(self.shapes, self.state.theta, self.counts)]
        return RingBlocks.build(frame, shift, self.state.X, arms)

    def min_gap(self, frame: Frame, shift: float) -> tuple[float, int, int]:
        """Smallest gap over all pairs and periodic images (sliding shift included)."""
        best = (np.inf, -1, -1)
        X, th = self.state.X, self.state.theta
        images = [(a * frame.length + b * shift, b * frame.height) for b in (-1, 0, 1) for a in (-2, -1, 0, 1, 2)]
        for i in range(len(self)):
            for j in range(i, len(self)):
                reach = self.shapes[i].major + self.shapes[j].major
                for ox, oy in images:
                    if i == j and ox == 0 and oy == 0:
                        continue
                    Xj = X[j] + (ox, oy)
                    if np.hypot(*(Xj - X[i])) - reach >= best[0]:
                        continue  # the gap is at least the centre distance minus both majors
                    g = ellipse_gap(self.shapes[i], X[i], th[i], self.shapes[j], Xj, th[j])
                    if g < best[0]:
                        best = (g, i, j)
        return best


class Simulation:
    """Everything a run needs, built from a validated case."""

    def __init__(self, case: dict[str, Any], comm: MPI.Comm = MPI.COMM_WORLD):
        self.case, self.comm = case, comm
        self.frame = frame_from_case(case)
        s = case["solver"]
        mumps = MumpsOptions(ordering=ORDERINGS[s["ordering"]], symmetric=s["symmetric"])
        self.problem = FrameProblem(comm, self.frame, case["mesh"]["nx"], case["mesh"]["ny"], mumps=mumps)
        self.particles = Particles.from_case(case, self.problem.h)
        self.dt = case["time"]["dt"]
        self.steps = int(round(case["time"]["t_end"] / self.dt))

    def check_overlap(self, t: float) -> None:
        if not len(self.particles):
            return
        gap, i, j = self.particles.min_gap(self.frame, self.frame.shift(t))
        if gap <= 0:
            who = f"particles {i} and {j}" if i != j else f"particle {i} and its own periodic image"
            raise OverlapError(f"{who} overlap at t = {t:g} (gap {gap:.3g})")

    def solve(self, t: float) -> Solution:
        shift = self.frame.shift(t)
        rings = self.particles.rings(self.frame, shift) if len(self.particles) else None
        sol = self.problem.solve(shift, rings)
        sol.rings = rings  # type: ignore[attr-defined]
        return sol

    def run(self, out: Path, progress: bool = True) -> dict[str, Any]:
        """Run steps k = 0..K, writing bulk.csv (and particles.csv) row by row into ``out``."""
        comm, frame = self.comm, self.frame
        if comm.rank == 0:
            out.mkdir(parents=True, exist_ok=True)
            (out / "case.toml").write_text(dumps(self.case))
        comm.barrier()
        bulk = CsvSeries(out / "bulk.csv", BULK_HEADER, comm)
        parts = CsvSeries(out / "particles.csv", PARTICLE_HEADER, comm) if len(self.particles) else None
        every = self.case["output"]["fields_every"]
        fields = FieldWriter(out / "fields", self.problem.V, self.problem.Q) if every else None
        bar = Progress(self.steps, comm, self.case["output"]["progress_every"]) if progress else None
        state = self.particles.state
        self.check_overlap(0.0)
        wall = time.monotonic()
        try:
            for k in range(self.steps + 1):
                t = k * self.dt
                sol = self.solve(t)
                st = sol.stress
                diss = self.problem.dissipation(sol.u)
                power = st.sigma_xy * frame.shear_rate * frame.area
                residual = (power - diss) / max(abs(diss), 1e-300)
                bulk.write([[k, t, sol.shift, st.sigma_xy, st.n1, st.tensor[0, 0], st.tensor[1, 1],
                             st.sigma_yx, diss, residual]])
                if parts is not None:
                    rig = sol.rigid
                    parts.write([[k, t, i, state.X[i, 0], state.X[i, 1], state.theta[i],
                                  rig[i, 0], rig[i, 1], rig[i, 2], state.crossings[i]] for i in range(len(self.particles))])
                if fields is not None and k % every == 0:
                    fields.write(t, sol.u, sol.p)
                if bar:
                    bar.update(k, t, f"sigma_xy = {st.sigma_xy:.6g}")
                if k == self.steps:
                    break
                if len(self.particles):
                    state.advance(sol.rigid[:, :2], sol.rigid[:, 2], self.dt)
                    state.wrap(frame, frame.shift(t + self.dt))
                    self.check_overlap(t + self.dt)
        finally:
            bulk.close()
            if parts is not None:
                parts.close()
            if fields is not None:
                fields.close()
        summary = {"steps": self.steps, "wall_time_s": time.monotonic() - wall,
                   "dofs": self.problem.num_dofs, "ranks": comm.size}
        if comm.rank == 0:
            (out / "run.json").write_text(json.dumps(summary, indent=2) + "\n")
        return summary
