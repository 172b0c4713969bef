"""Body-fitted finite-element reference solution of the instantaneous rigid-particle problem.

An *independent* check on the rigid-ring (fictitious-domain) solver: the same physical problem
(Chung, Kang & Hwang 2005, eqs. 2-9 with Delta = 0) is solved on a mesh that is fitted to the
particle, so the rigid-body condition, the force/torque balance and the bulk stress carry no
fictitious-domain or collocation error.  Nothing here is imported from, or shared with, the
other ``bpf`` modules.

Problem.  Frame [0, L] x [0, H] with viscosity eta and shear rate gdot; one rigid ellipse with
semi-axes ``major`` (b) >= ``minor`` (a), centre X strictly inside the frame and not touching its
edges, orientation Theta measured clockwise from +y (major-axis unit vector (sin T, cos T)).
Inertialess Stokes flow in the fluid region Omega \\ P, sliding shift Delta = 0:

    u(0, y) = u(L, y),   u(x, H) = u(x, 0) + (gdot H, 0),   tractions anti-periodic (natural),
    u = U + omega k x (x - X) on dP,   particle force- and torque-free.

Gauge: the particle velocity is fixed, U = 0, and one pressure dof is set to zero.  Only
gauge-invariant quantities (omega, bulk stresses, dissipation) should be compared with other
codes.

Method.  gmsh (OCC) mesh of the frame minus the ellipse, second-order (curved, isoparametric)
triangles, size field h_near on the particle boundary growing to h_far; ``setPeriodic`` makes the
periodic boundary nodes coincide.  Taylor-Hood P2/P1.  The full Stokes matrix K (no boundary
conditions) is assembled with dolfinx and converted to scipy; all constraints are nodal and are
imposed by elimination, x = T z + g, where z = [free velocity dofs, periodic master dofs, omega,
pressure dofs but one] and g carries the jump (gdot H, 0) on the top nodes (top corners
included).  The reduced system T^T K T z = -T^T K g is solved by MUMPS (petsc4py) with one step
of iterative refinement.  The rigid-body columns of T are exactly the rigid test functions, so
the particle comes out force- and torque-free (virtual work); U = 0 is the removed redundant
translation mode.

Bulk stress.  The full residual r = K x vanishes at free dofs; on the frame boundary it is the
consistent nodal traction (reaction).  With n = +e_y on top and +e_x on the right (top set
includes both top corners, right set both right corners):

    <sigma_yx> = sum_top r_x / L,   <sigma_xy> = sum_right r_y / H   (equal: rigid-rotation
    test field),  N1 = <sigma_xx> - <sigma_yy> = sum_right r_x / H - sum_top r_y / L.

Energy identity: x^T K x = g^T r, i.e.  gdot <sigma_yx> L H = int 2 eta D(u):D(u) dA, which is
reported separately (``sigma_xy_dissipation``) from a dolfinx functional of the velocity.

``mirror=True`` builds a mesh that is exactly symmetric under reflection in the diagonal y = x
(square frame, particle at its centre, disk or ellipse with Theta = pi/4 or 3pi/4): the lower
triangle is meshed and reflected.  Then omega = -gdot/2 and N1 = 0 hold to rounding error.

SERIAL ONLY: everything runs on MPI.COMM_SELF with scipy sparse matrices.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

__all__ = ["solve_reference"]

_PERM_TRI6 = [0, 1, 2, 4, 5, 3]  # gmsh 6-node triangle -> dolfinx P2 triangle node order


# --------------------------------------------------------------------------------------------
# mesh
# --------------------------------------------------------------------------------------------
def _classify_curves(gmsh, L, H, tol, mirror):
    left, right, bottom, top, diag, part = [], [], [], [], [], []
    for _, c in gmsh.model.getEntities(1):
        x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(1, c)
        if abs(x0) < tol and abs(x1) < tol:
            left.append(c)
        elif abs(x0 - L) < tol and abs(x1 - L) < tol:
            right.append(c)
        elif abs(y0) < tol and abs(y1) < tol:
            bottom.append(c)
        elif abs(y0 - H) < tol and abs(y1 - H) < tol:
            top.append(c)
        else:
            if mirror:
                lo, hi = gmsh.model.getParametrizationBounds(1, c)
                ts = [lo[0] + f * (hi[0] - lo[0]) for f in (0.0, 0.37, 0.5, 1.0)]
                xy = np.reshape(gmsh.model.getValue(1, c, ts), (-1, 3))
                if np.all(np.abs(xy[:, 0] - xy[:, 1]) < tol):
                    diag.append(c)
                    continue
            part.append(c)
    return left, right, bottom, top, diag, part


def _perimeter(major, minor):
    """Ramanujan's approximation of an ellipse's perimeter (for the size field's sampling)."""
    return math.pi * (3 * (major + minor) - math.sqrt((3 * major + minor) * (major + 3 * minor)))


def _boundary_size_field(gmsh, curves, perimeter, h_far, h_near):
    """Element size h_near on ``curves`` growing with slope 0.3 to h_far (h_far everywhere if none)."""
    if not curves:
        gmsh.option.setNumber("Mesh.MeshSizeMax", h_far)
        gmsh.option.setNumber("Mesh.MeshSizeMin", h_far)
        return
    fd = gmsh.model.mesh.field.add("Distance")
    gmsh.model.mesh.field.setNumbers(fd, "CurvesList", curves)
    gmsh.model.mesh.field.setNumber(fd, "Sampling", int(8 * perimeter / h_near) + 50)
    ft = gmsh.model.mesh.field.add("Threshold")
    gmsh.model.mesh.field.setNumber(ft, "InField", fd)
    gmsh.model.mesh.field.setNumber(ft, "SizeMin", h_near)
    gmsh.model.mesh.field.setNumber(ft, "SizeMax", h_far)
    gmsh.model.mesh.field.setNumber(ft, "DistMin", 0.0)
    gmsh.model.mesh.field.setNumber(ft, "DistMax", max(h_far - h_near, 0.0) / 0.3)
    gmsh.model.mesh.field.setAsBackgroundMesh(ft)


def _mesh_p2(gmsh, curves, perimeter, h_far, h_near):
    """Mesh the synchronised gmsh model with second-order triangles, h_near on ``curves``
    (see _boundary_size_field); the node coordinates (n, 2) and 6-node cells (gmsh order) of
    the nodes the mesh uses."""
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    _boundary_size_field(gmsh, curves, perimeter, h_far, h_near)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.model.mesh.generate(2)
    gmsh.model.mesh.setOrder(2)
    tags, coords, _ = gmsh.model.mesh.getNodes()
    _, enodes = gmsh.model.mesh.getElementsByType(9)
    coords = np.asarray(coords, dtype=np.float64).reshape(-1, 3)[:, :2]
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    cells = index[np.asarray(enodes, dtype=np.int64)].reshape(-1, 6)
    used = np.unique(cells)
    remap = np.full(len(coords), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return coords[used].copy(), remap[cells]


def _build_mesh_arrays(L, H, major, minor, center, theta, h_far, h_near, mirror, verbose):
    """Return (x [n,2], cells [m,6] in dolfinx P2 order) of the fluid region."""
    import gmsh

    X, Y = center
    tol = 1e-9 * max(L, H)
    has_particle = major > 0
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
        gmsh.model.add("bpf_reference")
        occ = gmsh.model.occ
        if mirror:
            p = [occ.addPoint(0, 0, 0), occ.addPoint(L, 0, 0), occ.addPoint(L, L, 0)]
            lines = [occ.addLine(p[0], p[1]), occ.addLine(p[1], p[2]), occ.addLine(p[2], p[0])]
            surf = occ.addPlaneSurface([occ.addCurveLoop(lines)])
        else:
            surf = occ.addRectangle(0, 0, 0, L, H)
        if has_particle:
            disk = occ.addDisk(X, Y, 0, major, minor)
            occ.rotate([(2, disk)], X, Y, 0, 0, 0, 1, math.pi / 2 - theta)
            occ.cut([(2, surf)], [(2, disk)])
        occ.synchronize()
        left, right, bottom, top, diag, part = _classify_curves(gmsh, L, H, 1e-6 * max(L, H),
                                                                mirror)
        if mirror:
            # right edge (L, y) is the image of the bottom edge (x, 0) under (x, y) -> (L - y, x)
            assert len(right) == 1 and len(bottom) == 1 and not left and not top
            gmsh.model.mesh.setPeriodic(1, right, bottom,
                                        [0, -1, 0, L, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
        else:
            assert len(left) == len(right) == len(bottom) == len(top) == 1, \
                "the particle must not touch the frame edges"
            gmsh.model.mesh.setPeriodic(1, right, left,
                                        [1, 0, 0, L, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
            gmsh.model.mesh.setPeriodic(1, top, bottom,
                                        [1, 0, 0, 0, 0, 1, 0, H, 0, 0, 1, 0, 0, 0, 0, 1])
        x, cells = _mesh_p2(gmsh, part if has_particle else [], _perimeter(major, minor), h_far, h_near)
    finally:
        gmsh.finalize()

    if mirror:
        on_diag = np.abs(x[:, 0] - x[:, 1]) < tol
        x[on_diag] = 0.5 * (x[on_diag, :1] + x[on_diag, 1:])
        n = len(x)
        img = np.where(on_diag, np.arange(n), n + np.cumsum(~on_diag) - 1)
        x = np.vstack([x, x[~on_diag][:, ::-1]])
        cells = np.vstack([cells, img[cells]])
    return x, cells[:, _PERM_TRI6]


# --------------------------------------------------------------------------------------------
# solve
# --------------------------------------------------------------------------------------------
def petsc_to_scipy(A):
    """The assembled PETSc matrix A (serial) as scipy CSR; A is destroyed."""
    A.assemble()
    ai, aj, av = A.getValuesCSR()
    out = sp.csr_matrix((av.copy(), aj.copy(), ai.copy()), shape=A.getSize())
    A.destroy()
    return out


def _match(src, dst, coord, tol, what):
    """For each node in dst, the node in src with the same value of coordinate ``coord``."""
    if len(src) != len(dst):
        raise RuntimeError(f"periodic {what}: {len(src)} vs {len(dst)} nodes")
    tree = cKDTree(coord[src][:, None])
    d, k = tree.query(coord[dst][:, None])
    if len(d) and d.max() > tol:
        raise RuntimeError(f"periodic {what}: nodes do not match (max gap {d.max():.3e})")
    return src[k]


def _lu_solve(M, rhs):
    from petsc4py import PETSc

    M = M.tocsr()
    M.sort_indices()
    A = PETSc.Mat().createAIJ(size=M.shape, comm=PETSc.COMM_SELF,
                              csr=(M.indptr.astype(PETSc.IntType),
                                   M.indices.astype(PETSc.IntType), M.data))
    A.assemble()
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOperators(A)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType("mumps")
    b, z = A.createVecLeft(), A.createVecRight()
    b.array[:] = rhs
    ksp.solve(b, z)
    sol = z.array.copy()
    for _ in range(2):  # iterative refinement
        b.array[:] = rhs - M @ sol
        ksp.solve(b, z)
        sol += z.array
    ksp.destroy()
    A.destroy()
    b.destroy()
    z.destroy()
    return sol


def _master_entries(nodes, master, col):
    """Entries (rows, cols, values: lists of arrays) of T that give both velocity components of
    ``nodes`` the value of their master's columns ``col[master]`` (masters without a column, i.e.
    fixed by the gauge, give none)."""
    mc = col[master[nodes]]
    keep = mc >= 0
    rows = [2 * nodes[keep] + comp for comp in (0, 1)]
    cols = [mc[keep] + comp for comp in (0, 1)]
    return rows, cols, [np.ones(keep.sum()), np.ones(keep.sum())]


def _solve_eliminated(K, T, g):
    """Solve K x = r with x = T z + g, r = 0 on the columns of T (T^T K T z = -T^T K g).

    Returns z, x, the full residual r = K x (the nodal reactions at the constrained dofs) and the
    relative residual of the reduced system."""
    Tt = T.T.tocsr()
    rhs = -(Tt @ (K @ g))
    z = _lu_solve((Tt @ K @ T).tocsr(), rhs)
    xs = T @ z + g
    res = K @ xs
    return z, xs, res, float(np.linalg.norm(Tt @ res) / max(np.linalg.norm(rhs), 1e-300))


class TaylorHood:
    """P2/P1 Stokes on given second-order triangles (serial): the full matrix K (scipy, no
    boundary conditions, velocity blocked (x, y) per node, then pressure) and functionals.

    ``eta`` is a number (Newtonian) or a generalized-Newtonian law η(γ̇), a callable taking the
    UFL shear rate γ̇ = √(2D:D + δ²) (δ = 1e-12, so that η is evaluated at rest too); then K is
    that at the velocity passed to ``set_velocity`` and ``jacobian`` its Newton linearisation.
    """

    def __init__(self, x, cells, eta):
        from mpi4py import MPI
        from petsc4py import PETSc
        import basix.ufl
        import ufl
        import dolfinx.fem as fem
        import dolfinx.fem.petsc  # noqa: F401
        import dolfinx.mesh as dmesh

        import bpf.core.jit  # noqa: F401  (a form another process compiles is waited for)

        cel = basix.ufl.element("Lagrange", "triangle", 2, shape=(2,))
        self.mesh = msh = dmesh.create_mesh(MPI.COMM_SELF, cells, x, ufl.Mesh(cel))
        self.V = fem.functionspace(msh, ("Lagrange", 2, (2,)))
        self.Q = fem.functionspace(msh, ("Lagrange", 1))
        u, v = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
        p = ufl.TrialFunction(self.Q)
        self.nonlinear = callable(eta)
        self.B = petsc_to_scipy(fem.petsc.assemble_matrix(fem.form(-p * ufl.div(v) * ufl.dx)))
        if not self.nonlinear:
            self._eta = fem.Constant(msh, PETSc.ScalarType(eta))
        else:
            self.w = fem.Function(self.V)
            rate = lambda w: ufl.sqrt(2 * ufl.inner(_eps(w), _eps(w)) + 1e-24)  # noqa: E731
            self._stress = lambda w: 2 * eta(rate(w)) * _eps(w)
            self._dx = ufl.dx(metadata={"quadrature_degree": 6})
            eta_w = eta(rate(self.w))
            self._picard = fem.form(2 * eta_w * ufl.inner(_eps(u), _eps(v)) * self._dx)
            self._newton = fem.form(ufl.derivative(ufl.inner(self._stress(self.w), _eps(v)) * self._dx, self.w, u))
        A = (self._assemble(fem.form(2 * self._eta * ufl.inner(_eps(u), _eps(v)) * ufl.dx))
             if not self.nonlinear else self._assemble(self._picard))
        self.K = self._saddle(A)

    def _saddle(self, A):
        return sp.bmat([[A, self.B], [self.B.T, None]], format="csr")

    def _assemble(self, form):
        import dolfinx.fem.petsc  # noqa: F401
        import dolfinx.fem as fem

        return petsc_to_scipy(fem.petsc.assemble_matrix(form))

    def set_velocity(self, velocity):
        """Re-evaluate η at the velocity (blocked coefficients): K = K(u) (Picard), and return
        the Newton matrix J(u) (K's velocity block replaced by d/du [A(u)u])."""
        self.w.x.array[: len(velocity)] = velocity
        self.w.x.scatter_forward()
        self.K = self._saddle(self._assemble(self._picard))
        return self._saddle(self._assemble(self._newton))

    def dissipation(self, velocity):
        """∫ σ(u):D(u) dA (2η D:D) of the velocity with (blocked) coefficients ``velocity``."""
        import ufl
        import dolfinx.fem as fem

        uh = fem.Function(self.V)
        uh.x.array[: len(velocity)] = velocity
        uh.x.scatter_forward()
        if not self.nonlinear:
            return float(fem.assemble_scalar(fem.form(2 * self._eta * ufl.inner(_eps(uh), _eps(uh)) * ufl.dx)))
        return float(fem.assemble_scalar(fem.form(ufl.inner(self._stress(uh), _eps(uh)) * self._dx)))

    def convected_strain_rate(self, velocity):
        """∫ (∇u·D + D·∇uᵀ) dA over the fluid (2×2): the frame average of it, times 2η_pλ, is the
        polymer stress's first order in λ (bpf/verification/second_order_fluid.py)."""
        import ufl
        import dolfinx.fem as fem

        uh = fem.Function(self.V)
        uh.x.array[: len(velocity)] = velocity
        uh.x.scatter_forward()
        G = ufl.grad(uh)
        M = G * _eps(uh) + _eps(uh) * G.T
        return np.array([[float(fem.assemble_scalar(fem.form(M[i, j] * ufl.dx))) for j in range(2)] for i in range(2)])

    def area(self):
        """The discrete fluid area."""
        from petsc4py import PETSc
        import ufl
        import dolfinx.fem as fem

        return float(fem.assemble_scalar(fem.form(fem.Constant(self.mesh, PETSc.ScalarType(1.0)) * ufl.dx)))


def solve_nonlinear(th, T, g, rtol=1e-10, max_iterations=40):
    """Newton's method for the generalized-Newtonian K(u) x = r on x = T z + g (r = 0 on T's
    columns), from the Newtonian solution of the law's current K. Returns what
    ``_solve_eliminated`` does, with K = K(u) at the solution, and the iteration count."""
    z, xs, res, rnorm = _solve_eliminated(th.K, T, g)
    nV = th.B.shape[0]
    Tt = T.T.tocsr()
    scale = max(np.max(np.abs(xs[:nV])), 1e-300)
    for k in range(1, max_iterations + 1):
        J = th.set_velocity(xs[:nV])
        r = th.K @ xs  # the residual K(u)u of the current iterate
        dz = _lu_solve((Tt @ J @ T).tocsr(), -(Tt @ r))
        z = z + dz
        step = T @ dz
        xs = xs + step
        change = np.max(np.abs(step[:nV])) / scale
        if change < rtol:
            th.set_velocity(xs[:nV])
            res = th.K @ xs
            return z, xs, res, float(np.linalg.norm(Tt @ res) / max(np.linalg.norm(Tt @ (th.K @ g)), 1e-300)), k
    raise RuntimeError(f"reference Newton iteration did not converge in {max_iterations} iterations "
                       f"(last change {change:.2e})")


def _eps(w):
    import ufl

    return ufl.sym(ufl.grad(w))


def solve_reference(L, H, shear_rate, viscosity, major, minor, center, theta, h_far, h_near,
                    *, mirror=False, verbose=False):
    """Body-fitted Taylor-Hood reference for one rigid ellipse in a bi-periodic shear frame.

    Serial only.  ``major`` = b >= ``minor`` = a are the semi-axes; ``major = 0`` means an empty
    frame (then the velocity gauge is u = 0 at the corner and ``omega`` is nan).  ``theta`` is
    clockwise from +y.  ``mirror=True``: mesh exactly symmetric under y <-> x (see the module
    docstring); ``verbose``: gmsh terminal output.  Returns a dict:

      omega                  particle angular velocity (counter-clockwise positive)
      U                      particle velocity, = (0, 0) by the gauge
      sigma_xy               <sigma_yx> = (1/L) * x-reaction summed over the top nodes
      sigma_xy_right         <sigma_xy> = (1/H) * y-reaction summed over the right nodes
      sigma_xy_dissipation   dissipation / (shear_rate L H)
      dissipation            int 2 eta D(u):D(u) dA over the fluid
      n1                     <sigma_xx> - <sigma_yy> from the reactions
      force, torque          residual force/torque on the particle (checks, ~ rounding)
      fluid_area, phi_mesh   discrete fluid area and 1 - fluid_area/(L H)
      ndofs, ndofs_reduced, ncells, residual (relative, of the reduced system)
    """

    L, H, gdot, eta = float(L), float(H), float(shear_rate), float(viscosity)
    major, minor, theta = float(major), float(minor), float(theta)
    X, Y = float(center[0]), float(center[1])
    has_particle = major > 0
    if has_particle:
        if minor <= 0 or minor > major:
            raise ValueError("need 0 < minor <= major")
        r = major + 1e-3 * h_near
        if not (r < X < L - r and r < Y < H - r):
            raise ValueError("the particle must lie inside the frame, away from its edges")
    if mirror:
        ok = abs(L - H) < 1e-14 * L and abs(X - L / 2) < 1e-14 * L and abs(Y - H / 2) < 1e-14 * H
        sym_t = math.isclose(major, minor) or any(
            abs(math.remainder(theta - t, math.pi)) < 1e-14 for t in (math.pi / 4, 3 * math.pi / 4))
        if not (ok and (sym_t or not has_particle)):
            raise ValueError("mirror=True needs a square frame, a centred particle, and a disk "
                             "or theta = pi/4, 3pi/4")
    tol = 1e-9 * max(L, H)

    x, cells = _build_mesh_arrays(L, H, major, minor, (X, Y), theta, h_far, h_near, mirror,
                                  verbose)
    th = TaylorHood(x, cells, eta)
    msh, V, Q, K = th.mesh, th.V, th.Q, th.K

    nn = V.dofmap.index_map.size_local
    nq = Q.dofmap.index_map.size_local
    nV = 2 * nn
    xv = V.tabulate_dof_coordinates()[:nn, :2]

    sides, corner, c00, rigid = _classify_nodes(msh, V, xv, L, H, has_particle, tol)
    on_l, on_r, on_b, on_t = sides
    T, g, col_om = _elimination(xv, nq, sides, corner, c00, rigid, has_particle, gdot, H, (X, Y), tol)
    nz = T.shape[1]

    # ---- solve --------------------------------------------------------------------------
    z, xs, res, rnorm = _solve_eliminated(K, T, g)

    rv = res[:nV].reshape(nn, 2)
    top_all, right_all = on_t, on_r
    Ftop = rv[top_all].sum(axis=0)
    Fright = rv[right_all].sum(axis=0)
    if has_particle:
        omega = float(z[col_om])
        dx_, dy_ = xv[rigid, 0] - X, xv[rigid, 1] - Y
        force = rv[rigid].sum(axis=0)
        torque = float((dx_ * rv[rigid, 1] - dy_ * rv[rigid, 0]).sum())
    else:
        omega, force, torque = float("nan"), np.zeros(2), 0.0

    diss, area = th.dissipation(xs[:nV]), th.area()

    return {
        "omega": omega,
        "U": np.zeros(2),
        "sigma_xy": float(Ftop[0] / L),
        "sigma_xy_right": float(Fright[1] / H),
        "sigma_xy_dissipation": float(diss / (gdot * L * H)) if gdot != 0 else 0.0,
        "dissipation": float(diss),
        "n1": float(Fright[0] / H - Ftop[1] / L),
        "force": force,
        "torque": torque,
        "fluid_area": float(area),
        "phi_mesh": float(1.0 - area / (L * H)),
        "ndofs": int(nV + nq),
        "ndofs_reduced": int(nz),
        "ncells": int(len(cells)),
        "residual": float(rnorm),
    }


def _classify_nodes(msh, V, xv, L, H, has_particle, tol):
    """Side masks (left, right, bottom, top), the corners, the corner (0, 0) and the rigid
    (particle-boundary) velocity nodes of the one-particle mesh."""
    import dolfinx.fem as fem
    import dolfinx.mesh as dmesh

    nn = len(xv)
    on_l, on_r = np.abs(xv[:, 0]) < tol, np.abs(xv[:, 0] - L) < tol
    on_b, on_t = np.abs(xv[:, 1]) < tol, np.abs(xv[:, 1] - H) < tol
    corner = (on_l | on_r) & (on_b | on_t)
    c00 = np.flatnonzero(on_l & on_b)
    assert len(c00) == 1 and corner.sum() == 4, "corner nodes not found"
    c00 = c00[0]
    rigid = np.zeros(nn, dtype=bool)
    if has_particle:
        msh.topology.create_connectivity(1, 2)
        bf = dmesh.exterior_facet_indices(msh.topology)
        mid = dmesh.compute_midpoints(msh, 1, bf)
        frame = ((np.abs(mid[:, 0]) < tol) | (np.abs(mid[:, 0] - L) < tol)
                 | (np.abs(mid[:, 1]) < tol) | (np.abs(mid[:, 1] - H) < tol))
        pdofs = fem.locate_dofs_topological(V, 1, bf[~frame])
        rigid[pdofs[pdofs < nn]] = True
        assert not (rigid & (on_l | on_r | on_b | on_t)).any()

    return (on_l, on_r, on_b, on_t), corner, c00, rigid


def _elimination(xv, nq, sides, corner, c00, rigid, has_particle, gdot, H, center, tol):
    """x = T z + g: periodic groups (the top row shifted by γ̇H), rigid nodes on the rotation
    column, the velocity gauge without a particle, one pressure dof fixed. Returns T, g and the
    rotation column (−1 without a particle)."""
    on_l, on_r, on_b, on_t = sides
    X, Y = center
    nn, nV = len(xv), 2 * len(xv)
    master = np.arange(nn)
    shift = np.zeros((nn, 2))
    left = np.flatnonzero(on_l & ~corner)
    right = np.flatnonzero(on_r & ~corner)
    bottom = np.flatnonzero(on_b & ~corner)
    top = np.flatnonzero(on_t & ~corner)
    master[right] = _match(left, right, xv[:, 1], tol, "left/right")
    master[top] = _match(bottom, top, xv[:, 0], tol, "bottom/top")
    shift[top, 0] = gdot * H
    for c in np.flatnonzero(corner):
        master[c] = c00
        if on_t[c]:
            shift[c, 0] = gdot * H

    own = (master == np.arange(nn)) & ~rigid
    if not has_particle:
        own[c00] = False  # velocity gauge u = 0 at the corners (no particle to carry U = 0)
    ncol_u = 2 * int(own.sum())
    col = np.full(nn, -1, dtype=np.int64)
    col[own] = 2 * np.arange(own.sum())
    col_om = ncol_u if has_particle else -1
    ncol_v = ncol_u + (1 if has_particle else 0)

    rows, cols, vals = _master_entries(np.flatnonzero(~rigid), master, col)
    if has_particle:
        ri = np.flatnonzero(rigid)
        rows += [2 * ri, 2 * ri + 1]
        cols += [np.full(len(ri), col_om), np.full(len(ri), col_om)]
        vals += [-(xv[ri, 1] - Y), xv[ri, 0] - X]
    p_fix = 0  # pressure gauge
    pk = np.delete(np.arange(nq), p_fix)
    rows.append(nV + pk)
    cols.append(ncol_v + np.arange(len(pk)))
    vals.append(np.ones(len(pk)))
    nz = ncol_v + len(pk)
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(nV + nq, nz))
    g = np.zeros(nV + nq)
    g[:nV] = shift.ravel()
    return T, g, col_om
