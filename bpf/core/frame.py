"""The sliding bi-periodic frame: geometry, the sliding shift and the Lees–Edwards map (eqs. 1, 6, 8)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Side tags of the frame boundary (paper, Fig. 1): Γ1 bottom, Γ2 right, Γ3 top, Γ4 left.
BOTTOM, RIGHT, TOP, LEFT = 1, 2, 3, 4


@dataclass(frozen=True)
class Frame:
    """A frame Ω = [0, L] × [0, H] of Newtonian fluid (viscosity η) under simple shear γ̇."""

    length: float
    height: float
    shear_rate: float
    viscosity: float

    def __post_init__(self) -> None:
        for name in ("length", "height", "viscosity"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"frame.{name} must be a positive number, got {value!r}")
        if not np.isfinite(self.shear_rate):
            raise ValueError(f"frame.shear_rate must be finite, got {self.shear_rate!r}")

    @property
    def area(self) -> float:
        return self.length * self.height

    @property
    def jump(self) -> np.ndarray:
        """Velocity jump f = (γ̇H, 0) across the sliding boundary Γ3/Γ1 (eq. 8)."""
        return np.array([self.shear_rate * self.height, 0.0])

    @property
    def center(self) -> np.ndarray:
        return np.array([0.5 * self.length, 0.5 * self.height])

    def shift(self, t: float) -> float:
        """Sliding shift Δ = {γ̇ H t}* reduced into [0, L) (eq. 1 and the modular map of eq. 8)."""
        shift = float(np.mod(self.shear_rate * self.height * t, self.length))
        return shift if shift < self.length else 0.0  # np.mod(−tiny, L) rounds to L

    def wrap(self, points: np.ndarray, shift: float) -> tuple[np.ndarray, np.ndarray]:
        """Map points of the periodic extension into the frame (Lees–Edwards map).

        A point above Γ3 re-enters through Γ1 displaced by −Δ in x; left/right wrap by L. Returns the
        mapped points and the integer number ``n`` of upward crossings of each point: the fluid
        velocity at the mapped point equals the velocity at the original point minus ``n·f``.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        n = np.floor(points[:, 1] / self.height).astype(np.int64)
        mapped = np.empty_like(points)
        mapped[:, 1] = points[:, 1] - n * self.height
        mapped[:, 0] = np.mod(points[:, 0] - n * shift, self.length)
        # floating-point guards: keep mapped points in [0, L) × [0, H)
        mapped[:, 0] = np.where(mapped[:, 0] >= self.length, 0.0, mapped[:, 0])
        mapped[:, 1] = np.clip(mapped[:, 1], 0.0, np.nextafter(self.height, 0.0))
        return mapped, n
