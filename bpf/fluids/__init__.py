"""Fluid laws as variational-form modules: one module per constitutive law behind bpf.fluids.base.Fluid.

``[fluid] model`` picks the law; ``FLUID_SCHEMA`` lists each law's keys (bpf.app.case validates them)
and ``fluid_from_case`` builds it from a validated case.
"""

from __future__ import annotations

from typing import Any

from .base import Fluid, shear_rate, strain_rate
from .generalized_newtonian import CarreauYasuda, PowerLaw
from .newtonian import Newtonian
from .viscoelastic import Giesekus, OldroydB, Viscoelastic

#: model → key → (default or None if required, description)
FLUID_SCHEMA: dict[str, dict[str, tuple[float | None, str]]] = {
    "newtonian": {"viscosity": (None, "viscosity η")},
    "carreau": {
        "zero_shear_viscosity": (None, "η0, the viscosity at γ̇ → 0"),
        "infinite_shear_viscosity": (0.0, "η∞, the viscosity at γ̇ → ∞"),
        "time_constant": (None, "λ: shear thinning sets in at γ̇ ≈ 1/λ"),
        "power_index": (None, "n, the slope of η ∝ γ̇^(n−1) between 1/λ and the η∞ plateau"),
        "yasuda_exponent": (2.0, "a, the sharpness of the transition (2: Carreau)"),
    },
    "power_law": {
        "consistency": (None, "K in η = K γ̇^(n−1)"),
        "power_index": (None, "n in η = K γ̇^(n−1)"),
        "cutoff_shear_rate": (None, "γ̇_c: below it η levels off at K γ̇_c^(n−1) (default 1e-3 |frame.shear_rate|)"),
    },
    "oldroyd_b": {
        "solvent_viscosity": (None, "η_s, the Newtonian solvent's viscosity"),
        "polymer_viscosity": (None, "η_p: τ_p = (η_p/λ)(c − I)"),
        "relaxation_time": (None, "λ, the polymer relaxation time (Wi = λ|γ̇|)"),
    },
    "giesekus": {
        "solvent_viscosity": (None, "η_s, the Newtonian solvent's viscosity"),
        "polymer_viscosity": (None, "η_p: τ_p = (η_p/λ)(c − I)"),
        "relaxation_time": (None, "λ, the polymer relaxation time (Wi = λ|γ̇|)"),
        "mobility": (None, "α in (0, 1): the anisotropic drag α (c − I)²"),
    },
}


#: the models with a conformation tensor (bpf.fluids.viscoelastic)
VISCOELASTIC_MODELS = (OldroydB.model, Giesekus.model)


def fluid_from_parameters(parameters: dict[str, Any]) -> Fluid:
    """The law of a validated ``[fluid]`` table."""
    p = dict(parameters)
    model = p.pop("model")
    if model == "newtonian":
        return Newtonian(p["viscosity"])
    if model == "carreau":
        return CarreauYasuda(**p)
    if model == "power_law":
        return PowerLaw(**p)
    if model == "oldroyd_b":
        return OldroydB(**p)
    if model == "giesekus":
        return Giesekus(**p)
    raise ValueError(f"unknown fluid model {model!r}; known: {', '.join(FLUID_SCHEMA)}")


def fluid_from_case(case: dict[str, Any]) -> Fluid:
    return fluid_from_parameters(case["fluid"])


__all__ = ["VISCOELASTIC_MODELS", "Fluid", "Newtonian", "CarreauYasuda", "PowerLaw", "OldroydB", "Giesekus", "Viscoelastic", "FLUID_SCHEMA", "fluid_from_case",
           "fluid_from_parameters", "shear_rate", "strain_rate"]
