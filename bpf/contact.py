"""Near contacts between particles and an optional short-range repulsion (Glowinski et al. 1999).

The paper runs without a collision model (§2.2); dense suspensions over long times need one. With
``[repulsion] enabled = true`` every pair (periodic images under the sliding shift included)
closer than the range ρ pushes apart with

    |F| = k · η|γ̇|·b_max · ((ρ − g)/ρ)²,   g the ellipse–ellipse gap,

along the common normal, applied at the support points, so it also exerts torques on ellipses.
The force enters the particle balance rows (eq. 15 with a right-hand side) and the bulk stress:
a pair force between a particle and an image of another carries momentum across the frame edge
and adds s ⊗ f / (LH) (s the image shift), by the same argument as the ring wrap offsets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .frame import Frame
from .particles import Ellipse, ellipse_separation


@dataclass(frozen=True)
class Contact:
    i: int
    j: int
    gap: float
    normal: np.ndarray  # unit vector from i towards the image of j
    image: np.ndarray  # shift s of the image of j


def image_shifts(frame: Frame, shift: float) -> np.ndarray:
    """The 15 lattice vectors a(L, 0) + b(Δ, H), |a| ≤ 2, |b| ≤ 1, that can hold a neighbour."""
    return np.array([(a * frame.length + b * shift, b * frame.height) for b in (-1, 0, 1) for a in (-2, -1, 0, 1, 2)])


def near_contacts(frame: Frame, shift: float, shapes: list[Ellipse], X: np.ndarray, theta: np.ndarray,
                  reach: float) -> tuple[list[Contact], tuple[float, int, int]]:
    """Pairs (with images) whose gap is below ``reach``, and the smallest gap with its pair."""
    images = image_shifts(frame, shift)
    majors = np.array([e.major for e in shapes])
    found: list[Contact] = []
    best = (np.inf, -1, -1)
    n = len(shapes)
    for i in range(n):
        for j in range(i, n):
            d = X[j][None, :] + images - X[i][None, :]
            lower = np.hypot(d[:, 0], d[:, 1]) - majors[i] - majors[j]  # gap ≥ centre distance − b_i − b_j
            for k in np.flatnonzero(lower < max(reach, min(best[0], 1e300))):
                if i == j and not images[k].any():
                    continue
                g, normal = ellipse_separation(shapes[i], X[i], theta[i], shapes[j], X[j] + images[k], theta[j])
                if g < best[0]:
                    best = (g, i, j)
                if g < reach:
                    found.append(Contact(i, j, g, normal, images[k]))
    return found, best


def pair_gap(frame: Frame, shift: float, e1: Ellipse, X1, th1: float, e2: Ellipse, X2, th2: float,
             same: bool = False) -> float:
    """Smallest gap between particle 1 and every periodic image of particle 2 (``same``: the
    images of particle 1 itself, the identity excluded)."""
    best = np.inf
    for s in image_shifts(frame, shift):
        if same and not s.any():
            continue
        X = np.asarray(X2, dtype=float) + s
        if np.hypot(*(X - np.asarray(X1, dtype=float))) - e1.major - e2.major >= best:
            continue
        best = min(best, ellipse_separation(e1, X1, th1, e2, X, th2)[0])
    return best


@dataclass(frozen=True)
class Repulsion:
    """Short-range repulsion: stiffness k (dimensionless) and range ρ (length)."""

    stiffness: float
    range: float

    def forces(self, frame: Frame, shapes: list[Ellipse], X: np.ndarray, theta: np.ndarray,
               contacts: list[Contact]) -> tuple[np.ndarray, np.ndarray]:
        """Per-particle (F_x, F_y, T) and ∫ of the pair stress Σ s ⊗ f over the frame."""
        scale = self.stiffness * frame.viscosity * abs(frame.shear_rate) * max(e.major for e in shapes)
        load = np.zeros((len(shapes), 3))
        stress = np.zeros((2, 2))
        for c in contacts:
            if c.gap >= self.range:
                continue
            f = scale * ((self.range - min(c.gap, self.range)) / self.range) ** 2 * c.normal  # on j, from i
            for p, sign, direction, centre in ((c.i, -1.0, c.normal, X[c.i]), (c.j, 1.0, -c.normal, X[c.j] + c.image)):
                Q = shapes[p].shape_matrix(theta[p])
                arm = Q @ direction / np.sqrt(direction @ Q @ direction)  # support point − centre
                force = sign * f
                load[p, :2] += force
                load[p, 2] += arm[0] * force[1] - arm[1] * force[0]
            stress += np.outer(c.image, -f)  # s ⊗ (force on i), s the shift of j's image
        return load, stress
