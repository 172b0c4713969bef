"""The Stokes weak form in UFL with Q2 velocity and discontinuous P1 pressure (eqs. 15, 16)."""

from __future__ import annotations

from dataclasses import dataclass

import basix.ufl
import ufl
from dolfinx import fem
from dolfinx.mesh import Mesh


def velocity_element(mesh: Mesh) -> basix.ufl._ElementBase:
    """Continuous biquadratic Q2 vector element (paper §3)."""
    return basix.ufl.element("Lagrange", mesh.basix_cell(), 2, shape=(mesh.geometry.dim,))


def pressure_element(mesh: Mesh) -> basix.ufl._ElementBase:
    """Discontinuous *linear* pressure on quadrilaterals: basix "DPC" degree 1, 3 dofs per cell.

    Not "DG"/"DQ", which on quadrilaterals is discontinuous bilinear (Q1-disc, 4 dofs per cell) and
    is not the paper's (inf-sup stable) Q2/P1-disc pair.
    """
    return basix.ufl.element("DPC", mesh.basix_cell(), 1)


def strain_rate(u: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
    """Rate-of-deformation tensor D(u) = (∇u + ∇uᵀ)/2."""
    return ufl.sym(ufl.grad(u))


@dataclass
class StokesForms:
    """Function spaces and the compiled Stokes blocks.

    a_uu = ∫ 2η D(u):D(v) dA,  a_up = −∫ p ∇·v dA,  a_pu = −∫ q ∇·u dA  (eqs. 15–16; the sign of
    eq. 16 is flipped so the saddle-point matrix is symmetric), and optionally L_u = ∫ b·v dA.
    """

    V: fem.FunctionSpace
    Q: fem.FunctionSpace
    viscosity: fem.Constant
    a_uu: fem.Form
    a_up: fem.Form
    a_pu: fem.Form
    L_u: fem.Form | None
    q_mass: fem.Form


def stokes_forms(
    mesh: Mesh, viscosity: float, body_force: ufl.core.expr.Expr | None = None
) -> StokesForms:
    """Build the spaces and forms of the Stokes problem on ``mesh``."""
    V = fem.functionspace(mesh, velocity_element(mesh))
    Q = fem.functionspace(mesh, pressure_element(mesh))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    p, q = ufl.TrialFunction(Q), ufl.TestFunction(Q)
    eta = fem.Constant(mesh, float(viscosity))
    dx = ufl.dx(mesh)
    a_uu = fem.form(2 * eta * ufl.inner(strain_rate(u), strain_rate(v)) * dx)
    a_up = fem.form(-p * ufl.div(v) * dx)
    a_pu = fem.form(-q * ufl.div(u) * dx)
    L_u = None
    if body_force is not None:
        L_u = fem.form(ufl.inner(body_force, v) * ufl.dx(mesh, metadata={"quadrature_degree": 8}))
    q_mass = fem.form(q * dx)
    return StokesForms(V, Q, eta, a_uu, a_up, a_pu, L_u, q_mass)
