"""Reference orbit of one ellipse at the centre of a sliding bi-periodic lattice (for verification).

A lone particle in a Lees–Edwards lattice does not translate: the lattice, the particle and the
simple shear are all symmetric under the point reflection x → −x about the particle's centre, so
its velocity relative to the shear flow there is zero. Its state is then its orientation Θ and
the shift Δ(t) = γ̇Ht mod L (eq. 1), and ω, ⟨σ_xy⟩ and N1 are smooth functions of (Θ, Δ),
periodic with π in Θ and L in Δ. This module tabulates them with the body-fitted lattice reference
(`bpf.verification.reference_lattice`, independent of the rigid ring) on an odd grid, interpolates them
trigonometrically (spectral accuracy for smooth periodic data), and integrates the orientation
equation dΘ/dt = −ω(Θ, Δ(t)) (eq. 12) to high accuracy. It gives what the single-particle demo
reports — the period of a full rotation (Fig. 7, against Jeffery's eq. 26), the averages of
⟨σ_xy⟩ and N1 over one rotation, Θ(t) and ω along the orbit — without the rigid ring's
discretisation error.

Mirror symmetry (x → −x with the shear reversed, Stokes flow being linear in γ̇) gives
ω(−Θ, −Δ) = ω(Θ, Δ), σ_xy(−Θ, −Δ) = σ_xy(Θ, Δ), N1(−Θ, −Δ) = −N1(Θ, Δ); `mirror_defect` measures it
on a table as a check of the table's wiring and of the reference's precision.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

QUANTITIES = ("omega", "sigma_xy", "n1")


@dataclass
class OrbitTable:
    """ω, ⟨σ_xy⟩, N1 at Θ_j = jπ/nΘ, Δ_k = kL/nΔ (odd n, so the interpolant is unique and real)."""

    major: float
    minor: float
    length: float
    height: float
    shear_rate: float
    viscosity: float
    h_far: float
    h_near: float
    values: dict[str, np.ndarray]  # each (n_theta, n_shift)

    @property
    def shape(self) -> tuple[int, int]:
        return self.values["omega"].shape

    @property
    def theta(self) -> np.ndarray:
        return np.arange(self.shape[0]) * np.pi / self.shape[0]

    @property
    def shift(self) -> np.ndarray:
        return np.arange(self.shape[1]) * self.length / self.shape[1]

    def to_dict(self) -> dict:
        return {"major": self.major, "minor": self.minor, "length": self.length, "height": self.height,
                "shear_rate": self.shear_rate, "viscosity": self.viscosity, "h_far": self.h_far,
                "h_near": self.h_near, "values": {k: v.tolist() for k, v in self.values.items()}}

    @classmethod
    def from_dict(cls, d: dict) -> OrbitTable:
        values = {k: np.asarray(v, dtype=float) for k, v in d["values"].items()}
        return cls(**{k: d[k] for k in ("major", "minor", "length", "height", "shear_rate", "viscosity",
                                        "h_far", "h_near")}, values=values)


def tabulate(major: float, minor: float, n_theta: int, n_shift: int, *, length: float = 1.0,
             height: float = 1.0, shear_rate: float = 1.0, viscosity: float = 1.0, h_far: float = 0.01,
             h_near: float = 0.0025, progress: bool = False) -> OrbitTable:
    """Solve the body-fitted reference at every (Θ_j, Δ_k); a disk needs only n_theta = 1. Serial."""
    from bpf.verification.reference_lattice import solve_lattice_reference

    for name, n in (("n_theta", n_theta), ("n_shift", n_shift)):
        if n < 1 or n % 2 == 0:
            raise ValueError(f"{name} must be odd and positive (got {n}): an even grid has no unique real "
                             "trigonometric interpolant")
    if major == minor and n_theta != 1:
        raise ValueError("a disk does not depend on Θ: use n_theta = 1")
    values = {q: np.empty((n_theta, n_shift)) for q in QUANTITIES}
    center = (0.5 * length, 0.5 * height)
    start = time.monotonic()
    for j in range(n_theta):
        for k in range(n_shift):
            r = solve_lattice_reference(length, height, shear_rate, viscosity, k * length / n_shift,
                                        [(major, minor, center, j * np.pi / n_theta)], h_far, h_near)
            values["omega"][j, k] = r["omega"][0]
            values["sigma_xy"][j, k] = r["sigma_xy"]
            values["n1"][j, k] = r["n1"]
        if progress:
            print(f"  reference table {major:g}/{minor:g}: row {j + 1}/{n_theta} "
                  f"({time.monotonic() - start:.0f} s)", flush=True)
    return OrbitTable(major, minor, length, height, shear_rate, viscosity, h_far, h_near, values)


def _frequencies(n: int) -> np.ndarray:
    return np.fft.fftfreq(n, d=1.0 / n)  # integers −(n−1)/2 … (n−1)/2 for odd n


class Interpolant:
    """Trigonometric interpolant of one tabulated quantity in (Θ, Δ), vectorised over points."""

    def __init__(self, table: OrbitTable, quantity: str):
        v = table.values[quantity]
        self.coefficients = np.fft.fft2(v) / v.size
        self.m = 2.0 * _frequencies(v.shape[0])  # e^{i 2mΘ}: period π
        self.n = 2.0 * np.pi * _frequencies(v.shape[1]) / table.length  # period L

    def __call__(self, theta, shift) -> np.ndarray:
        theta, shift = np.broadcast_arrays(np.asarray(theta, dtype=float), np.asarray(shift, dtype=float))
        et = np.exp(1j * np.multiply.outer(theta.ravel(), self.m))
        es = np.exp(1j * np.multiply.outer(shift.ravel(), self.n))
        return np.real(np.sum((et @ self.coefficients) * es, axis=1)).reshape(theta.shape)


def mirror_defect(table: OrbitTable) -> dict[str, float]:
    """Largest violation of the mirror symmetry on the grid (Θ_j → Θ_{−j}, Δ_k → Δ_{−k})."""
    out = {}
    for q, sign in (("omega", 1.0), ("sigma_xy", 1.0), ("n1", -1.0)):
        v = table.values[q]
        mirrored = v[(-np.arange(v.shape[0])) % v.shape[0]][:, (-np.arange(v.shape[1])) % v.shape[1]]
        out[q] = float(np.max(np.abs(v - sign * mirrored)))
    return out


@dataclass
class Orbit:
    """The reference orbit from Θ(0) = theta0 at shift 0: dense Θ(t), ω, σ_xy, N1 along it."""

    period: float  # time for Θ to advance by 2π
    mean_sigma_xy: float  # over one full rotation [0, period]
    mean_n1: float
    solution: object  # scipy OdeSolution of (Θ, ∫σ_xy, ∫N1)
    interpolants: dict[str, Interpolant]
    table: OrbitTable

    def shift(self, t) -> np.ndarray:
        tb = self.table
        return np.mod(tb.shear_rate * tb.height * np.asarray(t, dtype=float), tb.length)

    def theta(self, t) -> np.ndarray:
        return self.solution(np.asarray(t, dtype=float))[0]

    def at(self, quantity: str, theta, shift) -> np.ndarray:
        """The reference value of ``quantity`` at any state (Θ, Δ), e.g. a rigid-ring run's."""
        return self.interpolants[quantity](theta, shift)

    def mean(self, quantity: str, t0: float, t1: float) -> float:
        """Time average of σ_xy or N1 along the reference orbit over [t0, t1]."""
        col = {"sigma_xy": 1, "n1": 2}[quantity]
        y = self.solution(np.array([t0, t1]))[col]
        return float((y[1] - y[0]) / (t1 - t0))


def orbit(table: OrbitTable, theta0: float = 0.0, t_end: float | None = None, rtol: float = 1e-11) -> Orbit:
    """Integrate dΘ/dt = −ω(Θ, Δ(t)) with the averages; at least one full rotation, or to t_end."""
    from scipy.integrate import solve_ivp

    f = {q: Interpolant(table, q) for q in QUANTITIES}
    gdot, H, L = table.shear_rate, table.height, table.length
    if gdot == 0:
        raise ValueError("no orbit without shear")

    def rhs(t, y):
        d = np.mod(gdot * H * t, L)
        return [-float(f["omega"](y[0], d)), float(f["sigma_xy"](y[0], d)), float(f["n1"](y[0], d))]

    def full_turn(t, y):
        return y[0] - theta0 - 2 * np.pi * np.sign(gdot)

    full_turn.terminal = t_end is None
    slowest = float(np.min(np.abs(table.values["omega"])))
    if slowest <= 0:
        raise ValueError("the tabulated ω vanishes: the particle does not rotate through a full turn")
    horizon = t_end if t_end is not None else 4 * np.pi / slowest
    # max_step below the frame period, so the integrator resolves the shift's oscillation
    sol = solve_ivp(rhs, (0.0, horizon), [theta0, 0.0, 0.0], method="DOP853", rtol=rtol, atol=1e-12,
                    dense_output=True, events=full_turn, max_step=0.05 * L / abs(gdot * H))
    if not sol.success:
        raise RuntimeError(f"reference orbit integration failed: {sol.message}")
    events = sol.t_events[0]
    period = float(events[0]) if len(events) else float("nan")
    if np.isfinite(period):
        y = sol.sol(period)
        mean_s, mean_n = float(y[1] / period), float(y[2] / period)
    else:
        mean_s = mean_n = float("nan")
    return Orbit(period, mean_s, mean_n, sol.sol, f, table)
