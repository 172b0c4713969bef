"""Particle kinematics: second-order Adams–Bashforth for X and Θ (eqs. 11, 12).

    X^{k+1} = X^k + Δt (3/2 U^k − 1/2 U^{k−1}),   Θ^{k+1} = Θ^k − Δt (3/2 ω^k − 1/2 ω^{k−1}).

The first step has no history and is a forward-Euler step; its O(Δt²) local error keeps the
scheme globally second order. When a centre leaves the frame it is wrapped by the Lees–Edwards
map and the stored velocity is shifted by the frame-row velocity difference −n f, so the history
and the next solve refer to the same image of the particle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bpf.core.frame import Frame


@dataclass
class Kinematics:
    """Centres (N, 2), orientations (N,), and the previous velocities (None before step 1)."""

    X: np.ndarray
    theta: np.ndarray
    U_prev: np.ndarray | None = None
    omega_prev: np.ndarray | None = None
    crossings: np.ndarray | None = None  # net upward crossings of Γ3 by each centre

    def __post_init__(self) -> None:
        if self.crossings is None:
            self.crossings = np.zeros(len(self.theta), dtype=np.int64)

    def to_arrays(self) -> dict[str, np.ndarray]:
        n = len(self.theta)
        has = self.U_prev is not None
        return {"X": self.X, "theta": self.theta, "crossings": self.crossings,
                "U_prev": self.U_prev if has else np.zeros((n, 2)),
                "omega_prev": self.omega_prev if has else np.zeros(n), "has_history": np.array(has)}

    @classmethod
    def from_arrays(cls, a) -> "Kinematics":
        has = bool(a["has_history"])
        return cls(np.array(a["X"]), np.array(a["theta"]), np.array(a["U_prev"]) if has else None,
                   np.array(a["omega_prev"]) if has else None, np.array(a["crossings"]))

    def advance(self, U: np.ndarray, omega: np.ndarray, dt: float) -> None:
        """One AB2 step (Euler if no history) with the velocities solved at the current state."""
        if self.U_prev is None:
            dX, dtheta = dt * U, -dt * omega
        else:
            dX = dt * (1.5 * U - 0.5 * self.U_prev)
            dtheta = -dt * (1.5 * omega - 0.5 * self.omega_prev)
        self.X = self.X + dX
        self.theta = self.theta + dtheta
        self.U_prev, self.omega_prev = np.array(U, dtype=float), np.array(omega, dtype=float)

    def wrap(self, frame: Frame, shift: float) -> np.ndarray:
        """Map centres into the frame at sliding shift Δ; returns the upward crossings n."""
        self.X, n = frame.wrap(self.X, shift)
        self.crossings = self.crossings + n
        if self.U_prev is not None:
            self.U_prev = self.U_prev - n[:, None] * frame.jump[None, :]
        return n
