"""Random non-overlapping initial configurations (for the many-particle demos)."""

from __future__ import annotations

import numpy as np

from bpf.core.frame import Frame
from bpf.particles.contact import pair_gap
from bpf.particles.shapes import Ellipse


def random_configuration(frame: Frame, shapes: list[Ellipse], seed: int, min_gap: float,
                         max_tries: int = 200000) -> tuple[np.ndarray, np.ndarray]:
    """Centres and orientations drawn uniformly (fixed ``seed``), accepted one particle at a time
    when every gap to the particles already placed and to all periodic images (at shift 0)
    is at least ``min_gap``."""
    rng = np.random.default_rng(seed)
    X, theta = [], []
    tries = 0
    for e in shapes:
        while True:
            tries += 1
            if tries > max_tries:
                raise RuntimeError(f"could not place {len(shapes)} particles with gap {min_gap} "
                                   f"in {max_tries} tries")
            x = rng.uniform((0, 0), (frame.length, frame.height))
            th = rng.uniform(0, np.pi)
            if pair_gap(frame, 0.0, e, x, th, e, x, th, same=True) < min_gap:
                continue
            if all(pair_gap(frame, 0.0, e, x, th, f, Y, tf) >= min_gap for f, Y, tf in zip(shapes, X, theta)):
                X.append(x)
                theta.append(th)
                break
    return np.array(X), np.array(theta)
