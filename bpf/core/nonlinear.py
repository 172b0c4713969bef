"""The fluid iteration of a generalized-Newtonian law: Picard or Newton on the same nest system.

Only the velocity block depends on the velocity, so each iterate is one solve of the whole
constrained saddle-point system (rings, periodicity, mortar, gauges unchanged) with that block
re-assembled at the iterate w — its sparsity never changes, so the kept pattern and the
numeric-only refactorisation of bpf.core.pattern still apply:

    Picard:  A(w) u_new + (constraints) = b,
    Newton:  J(w) u_new + (constraints) = b + (J(w) − A(w)) w,     J(w) = d/dw [A(w) w],

Newton's being the linearisation of A(u)u at w (the constraints are linear, so their rows are
unchanged). With e_k = max |u_new − w| / U (U the larger of |γ̇| H and max |u_new|) the iteration
stops when e_k ≤ rtol, or — Newton converging quadratically, e_{k+1} ≈ e_k²·(e_k / e_{k−1}²) —
when that predicted next change is ≤ rtol and e_k ≤ e_{k−1}/10; it fails with FluidIterationError
after ``max_iterations``. Each solve starts from the linear extrapolation in time of the last two
solutions (the particles move smoothly), the first from the frame's homogeneous shear.
"""

from __future__ import annotations

from dataclasses import dataclass

from bpf.app.case import FLUID_ITERATIONS as METHODS
from bpf.core.system import SolverError


class FluidIterationError(SolverError):
    """The fluid iteration of a generalized-Newtonian law did not converge."""


@dataclass(frozen=True)
class FluidIteration:
    """Settings of the fluid iteration (``[solver] fluid_iteration``, ``fluid_tolerance``,
    ``fluid_max_iterations``). Newton's first iterate from a fresh start (no previous solve to
    start from: the homogeneous shear) is a Picard one, which is robust far from the solution."""

    method: str = "newton"
    rtol: float = 1e-9
    max_iterations: int = 50

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"solver.fluid_iteration must be one of {', '.join(METHODS)}, got {self.method!r}")

    def converged(self, change: float, previous: float | None, newton: bool) -> bool:
        """Whether the iterate whose change was ``change`` (after ``previous``) is accepted."""
        if change <= self.rtol:
            return True
        if not newton or previous is None or not change <= 0.1 * previous:
            return False
        return change ** 3 / previous ** 2 <= self.rtol

    def uses_newton(self, iteration: int, fresh: bool) -> bool:
        """Whether iterate ``iteration`` (1, 2, ...) is a Newton step."""
        return self.method == "newton" and not (fresh and iteration == 1)

    def failure(self, model: str, iterations: int, change: float) -> FluidIterationError:
        return FluidIterationError(
            f"the {self.method} iteration for the {model} fluid did not converge in {iterations} iterations "
            f"(last relative velocity change {change:.3g} > solver.fluid_tolerance = {self.rtol:g}); raise "
            "solver.fluid_max_iterations, try solver.fluid_iteration = "
            f"\"{'picard' if self.method == 'newton' else 'newton'}\", or refine the mesh")
