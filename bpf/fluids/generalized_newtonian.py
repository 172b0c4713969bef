"""Shear-thinning generalized-Newtonian fluids: Carreau–Yasuda and a regularised power law.

Both are finite and smooth at γ̇ = 0, where the fluid inside a rigid ring is (nearly) at rest, so
the Picard and Newton iterations of bpf.core.nonlinear are defined everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from numbers import Real
from typing import Any

from .base import Fluid, constant


def _symbolic(law: Fluid, mesh, keep: tuple[str, ...] = ()) -> Fluid:
    """``law`` with every parameter but ``keep`` a fem.Constant on ``mesh`` (Fluid.symbolic)."""
    return replace(law, **{f.name: constant(mesh, getattr(law, f.name)) for f in fields(law) if f.name not in keep})


@dataclass(frozen=True)
class CarreauYasuda(Fluid):
    """η(γ̇) = η∞ + (η0 − η∞) (1 + (λγ̇)^a)^((n−1)/a)  (a = 2: Carreau)."""

    zero_shear_viscosity: float  # η0
    infinite_shear_viscosity: float  # η∞
    time_constant: float  # λ
    power_index: float  # n
    yasuda_exponent: float = 2.0  # a
    model = "carreau"

    def viscosity(self, gamma_dot):
        eta0, eta_inf, lam = self.zero_shear_viscosity, self.infinite_shear_viscosity, self.time_constant
        n, a = self.power_index, self.yasuda_exponent
        return eta_inf + (eta0 - eta_inf) * (1 + (lam * gamma_dot) ** a) ** ((n - 1) / a)

    @property
    def regularisation(self):
        # (λγ̇)^a has an unbounded derivative at 0 for a < 1: keep γ̇_δ ≥ 1e-8/λ (changes η by < 1e-8 a)
        lam = self.time_constant
        if isinstance(lam, Real):
            return 1e-8 / lam if lam > 0 else 0.0
        return 1e-8 / lam  # the symbolic law's

    def symbolic(self, mesh) -> "CarreauYasuda":
        # λ = 0 (a constant η0) stays a number: no regularisation, and no 1e-8/0
        return _symbolic(self, mesh, keep=("time_constant",) if self.time_constant == 0 else ())

    def parameters(self) -> dict[str, Any]:
        return {"model": self.model, "zero_shear_viscosity": self.zero_shear_viscosity,
                "infinite_shear_viscosity": self.infinite_shear_viscosity, "time_constant": self.time_constant,
                "power_index": self.power_index, "yasuda_exponent": self.yasuda_exponent}


@dataclass(frozen=True)
class PowerLaw(Fluid):
    """η(γ̇) = K (γ̇² + γ̇_c²)^((n−1)/2): the power law K γ̇^(n−1) for γ̇ ≫ γ̇_c, with the
    finite zero-rate viscosity K γ̇_c^(n−1) below the cut-off rate γ̇_c."""

    consistency: float  # K
    power_index: float  # n
    cutoff_shear_rate: float  # γ̇_c
    model = "power_law"

    def viscosity(self, gamma_dot):
        return self.consistency * (gamma_dot ** 2 + self.cutoff_shear_rate ** 2) ** ((self.power_index - 1) / 2)

    def symbolic(self, mesh) -> "PowerLaw":
        return _symbolic(self, mesh)

    def parameters(self) -> dict[str, Any]:
        return {"model": self.model, "consistency": self.consistency, "power_index": self.power_index,
                "cutoff_shear_rate": self.cutoff_shear_rate}
