"""The second-order-fluid limit of the polymer stress: an asymptotic reference as Wi → 0.

For λ → 0 the constitutive equation λ c^∇ + (c − I) + α(c − I)² = 0 (README, Viscoelastic
fluids) is solved order by order, c = I + λA₁ + λ²A₂ + O(λ³):

    A₁ = 2D,   A₂ = −2D^∇ − 4αD·D,   D^∇ = ∂D/∂t + u·∇D − ∇u·D − D·∇uᵀ,

so τ_p = (η_p/λ)(c − I) = 2η_p D − 2η_pλ(D^∇ + 2αD·D) + O(λ²): the second-order fluid with
Ψ₁ = 2η_pλ (and, for Giesekus, Ψ₂ = −αη_pλ).  Averaged over the frame the material derivative
drops out: ∫(∂D/∂t + u·∇D) dA = d/dt ∫D dA (u is divergence-free; the frame's edges are periodic
and shift-periodic, and on a particle's surface the fluid moves with the surface), and ∫D dA is
the imposed mean strain rate (the particles' rigid motion has D = 0), so

    ⟨τ_p⟩ = 2η_p⟨D⟩ + 2η_pλ M + O(λ²),   M = ⟨∇u·D + D·∇uᵀ − 2αD·D⟩,

with ∇u·D meaning (∇u)_ik D_kj, (∇u)_ik = ∂u_i/∂x_k.  M needs only the Newtonian velocity of the
same configuration (the O(λ) velocity change does not enter at this order), so it checks the
conformation solver, its upwind transport, the sliding-edge coupling and the polymer average
against a quantity computed without any of them.  In simple shear M_xx − M_yy = γ̇², which gives
N1 = 2η_pλγ̇²; particles change it, and ``bpf.verification.reference_lattice`` gives the same
average of a body-fitted solution (``convected_strain_rate``), independent of the rigid ring.
"""

from __future__ import annotations

import numpy as np
import ufl
from dolfinx import fem
import bpf.core.jit  # noqa: F401  (a form another process compiles is waited for)
from mpi4py import MPI

__all__ = ["ConvectedStrainRate", "sample_time", "particle_shares"]


class ConvectedStrainRate:
    """M = (1/|Ω|) ∫_Ω (∇u·D + D·∇uᵀ − 2αD·D) dA over the whole mesh (2×2, all ranks), for velocities
    of the space ``V``: the three forms are compiled once, on a copy of the velocity."""

    def __init__(self, V: fem.FunctionSpace, area: float, mobility: float = 0.0):
        self._u = fem.Function(V)
        L = ufl.grad(self._u)
        D = ufl.sym(L)
        M = L * D + D * L.T - 2.0 * mobility * D * D
        dx = ufl.dx(metadata={"quadrature_degree": 6})
        self._forms = [fem.form(M[i, j] * dx) for i, j in ((0, 0), (0, 1), (1, 1))]
        self._comm, self._area = V.mesh.comm, float(area)

    def __call__(self, u: fem.Function) -> np.ndarray:
        self._u.x.array[:] = u.x.array
        m = [self._comm.allreduce(fem.assemble_scalar(f), op=MPI.SUM) / self._area for f in self._forms]
        return np.array([[m[0], m[1]], [m[1], m[2]]])


def sample_time(delta: float, warmup: float, frame) -> float:
    """The first t ≥ ``warmup`` at which the sliding shift γ̇Ht mod L is Δ (γ̇H > 0)."""
    rate = frame.shear_rate * frame.height
    if rate <= 0:
        raise ValueError("sampling by shift needs γ̇H > 0")
    periods = np.ceil(max(rate * warmup - delta, 0.0) / frame.length)
    return float((delta + periods * frame.length) / rate)


def particle_shares(case: dict, shifts, warmup: float, out, comm: MPI.Comm = MPI.COMM_WORLD) -> dict[str, np.ndarray]:
    """Run a viscoelastic ``case`` (a validated case dict) and return, at each shift Δ, the
    particles' shares of the polymer stress in units of 2η_pλγ̇²,

        p_bpf = N1_p(t + λ)/(2η_pλγ̇²) − 1,   q_bpf = (⟨τ_p,xy⟩(t + λ) − η_pγ̇)/(2η_pλγ̇²),

    and their second-order-fluid limits from the run's own velocity at t, p_velocity = M_N1/γ̇² − 1,
    q_velocity = M_xy/γ̇² (t = ``sample_time(Δ, warmup)``; the lag λ is the next order's
    −λ dM/dt), and the particles' orientations ``theta`` at t (one row per shift), the
    configuration M belongs to. ``case["time"]["t_end"]`` must reach the last sample; the step
    must divide the sample times and λ."""
    from bpf.app.simulation import Simulation

    rows: dict[int, tuple[np.ndarray, np.ndarray | None, np.ndarray]] = {}  # step → ⟨τ_p⟩, M, Θ
    wanted: dict[int, bool] = {}  # the steps sampled → whether M is needed there (not at t + λ alone)

    class Recorded(Simulation):
        def solve(self, t: float, estimate: bool = True):
            step = super().solve(t, estimate)
            k = int(round(t / self.dt))
            if k in wanted:
                rows[k] = (step.polymer, rate(step.u) if wanted[k] else None, np.array(self.particles.state.theta, dtype=float))
            return step

    sim = Recorded(case, comm)
    fluid, frame, dt = sim.fluid, sim.frame, sim.dt
    rate = ConvectedStrainRate(sim.problem.V, frame.area, fluid.alpha)
    for delta in shifts:
        t = sample_time(float(delta), warmup, frame)
        wanted[int(round(t / dt))] = True
        wanted.setdefault(int(round((t + fluid.lam) / dt)), False)
    sim.run(out, progress=False)
    gdot, lam = frame.shear_rate, fluid.lam
    scale = 2 * fluid.eta_p * lam * gdot**2

    def at(t: float, which: int) -> np.ndarray:
        k = int(round(t / dt))
        if abs(k * dt - t) > 1e-9 * max(t, 1.0) or k not in rows:
            raise ValueError(f"no step at t = {t:g} (Δt = {dt:g}, t_end = {case['time']['t_end']:g})")
        return rows[k][which]

    out_ = {key: [] for key in ("p_bpf", "p_velocity", "q_bpf", "q_velocity", "theta")}
    for delta in shifts:
        t = sample_time(float(delta), warmup, frame)
        tau, M = at(t + lam, 0), at(t, 1)
        out_["theta"].append(at(t, 2))
        out_["p_bpf"].append((tau[0, 0] - tau[1, 1]) / scale - 1)
        out_["q_bpf"].append((tau[0, 1] - fluid.eta_p * gdot) / scale)
        out_["p_velocity"].append((M[0, 0] - M[1, 1]) / gdot**2 - 1)
        out_["q_velocity"].append(M[0, 1] / gdot**2)
    return {key: np.array(v) for key, v in out_.items()}
