# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 3. The rigid ring: collocation points on an ellipse
#
# A particle in `bpf` is not cut out of the mesh. Its boundary is a **rigid ring**: at points
# $\mathbf x_k$ on the ellipse the fluid velocity is forced to the rigid-body motion,
#
# $$ \mathbf u(\mathbf x_k) = \mathbf U + \omega\,\mathbf e_z\times(\mathbf x_k - \mathbf X), $$
#
# by Lagrange multipliers $\boldsymbol\lambda_k$ (eq. 20), point forces on the fluid that add up
# to zero force and torque (eqs. 13–15). The fluid inside the ring is carried along rigidly.
# This notebook looks at where the points go (eqs. 21–23) and how many of them there should be.

# %%
# %matplotlib inline
import sys
import time
from pathlib import Path

from mpi4py import MPI

import matplotlib.pyplot as plt
import numpy as np
from scipy.special import ellipeinc

try:
    import bpf  # noqa: F401
except ImportError:  # opened from notebooks/ without the tree on PYTHONPATH
    sys.path.insert(0, str(Path.cwd().parent))

from bpf.core.frame import Frame
from bpf.particles.shapes import Ellipse, arclength_angles, collocation_count, jeffery_omega
from bpf.core.problem import FrameProblem
from bpf.verification.reference import solve_reference
from bpf.constraints.rigid import RingBlocks

COMM = MPI.COMM_SELF
T0 = time.perf_counter()

# %% [markdown]
# ## Equal arclength against equal angle
#
# In the body frame the ellipse is $\mathbf p'(\theta) = (a\cos\theta, b\sin\theta)$ with the
# major semi-axis $b$ along $y'$. Equal steps in $\theta$ crowd the points at the ends of the
# major axis. The paper spaces them equally in arclength instead: with the incomplete elliptic
# integral of the second kind, $s(\theta) = b\,E(\theta, k)$, $k^2 = 1 - a^2/b^2$, solve
# $s(\theta_k) = kP/M$ for the perimeter $P = 4bE(\pi/2, k)$ (eqs. 21–23) —
# `bpf.particles.shapes.arclength_angles` does it by a safeguarded Newton iteration.
# **Try:** another aspect ratio or number of points.

# %%
shape = Ellipse(major=0.3, minor=0.075)  # a_s = 4: the paper's single-particle ellipse
M = 32
a, b, m = shape.minor, shape.major, shape.k_squared

theta_arc = arclength_angles(b, a, M)
theta_naive = 2 * np.pi * np.arange(M) / M
points = {"equal arclength (bpf, eqs. 21–23)": shape.body_points(M),
          "equal angle (naive)": np.column_stack([a * np.cos(theta_naive), b * np.sin(theta_naive)])}
arc = {"equal arclength (bpf, eqs. 21–23)": b * ellipeinc(theta_arc, m),
       "equal angle (naive)": b * ellipeinc(theta_naive, m)}

t = np.linspace(0, 2 * np.pi, 400)
fig, axes = plt.subplots(1, 3, figsize=(13, 5), gridspec_kw={"width_ratios": [0.7, 0.7, 1.4]})
for ax, (name, pts), color in zip(axes[:2], points.items(), ("tab:blue", "tab:orange")):
    ax.plot(a * np.cos(t), b * np.sin(t), "k-", lw=0.6)
    ax.plot(pts[:, 0], pts[:, 1], "o", color=color, ms=4)
    ax.set_aspect("equal"); ax.set_title(name, fontsize=9)
    ax.set_xlim(-1.6 * a, 1.6 * a)
ax = axes[2]
for (name, s), color in zip(arc.items(), ("tab:blue", "tab:orange")):
    ds = np.diff(np.append(s, shape.perimeter)) / (shape.perimeter / M)
    ax.plot(np.arange(M), ds, "o-", color=color, ms=3, label=name)
ax.axhline(1, color="k", lw=0.6)
ax.set_xlabel("point k"); ax.set_ylabel(r"arclength to the next point / $(P/M)$")
ax.set_title(f"spacing along the boundary, a_s = {shape.aspect_ratio:g}, M = {M}")
ax.legend(fontsize=8); ax.grid(True, alpha=0.3)
fig.tight_layout()

for name, s in arc.items():
    ds = np.diff(np.append(s, shape.perimeter))
    print(f"{name:>34}: spacing min/max = {ds.min():.4f} / {ds.max():.4f}  (P/M = {shape.perimeter / M:.4f}),"
          f" ratio {ds.max() / ds.min():.2f}")

# %% [markdown]
# In the world frame the points are rotated by the orientation $\Theta$ (clockwise from $+y$):
# `Ellipse.boundary_offsets(Θ, M)` gives $\mathbf r_k = R(\Theta)\mathbf p'(\theta_k)$, and
# `collocation_count(shape, h, spacing)` the number of points for a target spacing in element
# sizes $h$ (rounded up to a multiple of four, at least 8, so that the point set keeps both
# mirror symmetries of the ellipse).

# %% [markdown]
# ## Too many or too few points
#
# The paper (§2.4, after Hwang et al. 2004) uses about **one point per element**. With many
# points per element the constraints over-determine the few velocity nodes near the ring (the
# discrete problem "locks" locally and the multipliers oscillate); with few points, the fluid
# slips between them — the ring leaks. We solve one a_s = 4 ellipse at the frame centre for
# spacings of 0.25 to 4 element sizes, on two meshes. **Try:** `MESHES`, the orientation
# `THETA`, the shift.

# %%
frame = Frame(length=1.0, height=1.0, shear_rate=1.0, viscosity=1.0)
MESHES = (32, 64)  # the first one is used for the multiplier plots
THETA = np.pi / 5
SHIFT = 0.0
SPACINGS = (0.25, 0.5, 1.0, 2.0, 4.0)
center = frame.center
dense = shape.boundary_offsets(THETA, 2000)  # to measure the slip between the points


def spacing_study(nx):
    problem = FrameProblem(COMM, frame, nx, nx)
    runs = {}
    for spacing in SPACINGS:
        count = collocation_count(shape, problem.h, spacing)
        rings = RingBlocks.build(frame, SHIFT, [center], [shape.boundary_offsets(THETA, count)])
        sol = problem.solve(SHIFT, rings)
        U, V, omega = sol.rigid[0]
        # slip: fluid velocity minus the rigid motion, on 2000 points of the true boundary
        rows = problem.evaluator.rows(center + dense)
        uh = np.einsum("kj,kjc->kc", rows.values, sol.u.x.array.reshape(-1, 2)[rows.nodes])
        rigid = np.array([U, V]) + omega * np.column_stack([-dense[:, 1], dense[:, 0]])
        runs[spacing] = dict(count=count, lam=sol.multipliers["ring"].reshape(-1, 2), sigma=sol.stress.sigma_xy,
                             omega=omega, slip=float(np.sqrt(np.mean(np.sum((uh - rigid) ** 2, axis=1)))))
        print(f"{nx}x{nx}, spacing {spacing:4}: M = {count:3d} points, <sigma_xy> = {sol.stress.sigma_xy:.5f}, "
              f"omega = {omega:+.5f}, rms slip on the ellipse = {runs[spacing]['slip']:.2e}")
    return problem.h, runs


study = {nx: spacing_study(nx) for nx in MESHES}
NX = MESHES[0]
runs = study[NX][1]

# %% [markdown]
# The traction density on the boundary is approximately $\boldsymbol\lambda_k$ divided by the
# arclength that each point represents, $P/M$. Below its normal and tangential components
# (outward normal from `Ellipse.normals`), against the arclength position $s/P$ counted from
# point 0, which is the end of the minor axis ($\theta = 0$); the tips of the major axis are at
# $s/P = 0.25$ and $0.75$.

# %%
fig, axes = plt.subplots(len(SPACINGS), 2, figsize=(12, 9), sharex=True)
for row, (spacing, r) in zip(axes, runs.items()):
    count = r["count"]
    n = shape.normals(THETA, count)
    tangent = np.column_stack([-n[:, 1], n[:, 0]])
    density = r["lam"] / (shape.perimeter / count)
    s = np.arange(count) / count
    for ax, comp, label in ((row[0], n, "normal"), (row[1], tangent, "tangential")):
        ax.plot(s, np.sum(density * comp, axis=1), ".-", lw=0.8, ms=3)
        ax.set_title(f"spacing {spacing} h (M = {count}): {label}", fontsize=9)
        ax.grid(True, alpha=0.3)
for ax in axes[-1]:
    ax.set_xlabel("s / P (from the end of the minor axis; 0.25, 0.75: tips of the major axis)")
fig.supylabel(r"traction density $\lambda_k\cdot n_k\,/\,(P/M)$, $\lambda_k\cdot t_k\,/\,(P/M)$")
fig.suptitle(f"ring multipliers as traction density, a_s = 4, Θ = π/5, {NX}x{NX} mesh (note the y-scales)")
fig.tight_layout()

# %% [markdown]
# From one point per element to coarser, the densities of the different spacings trace one curve,
# peaked at the tips of the major axis. At 0.5 element sizes the multipliers start to oscillate
# from point to point, and at 0.25 they are four orders of magnitude too large with alternating
# signs: the extra constraints fall on the same few velocity nodes, and their forces are no
# longer determined by the flow (only their sum and moment are). The integral quantities are
# much less sensitive; here they are against the body-fitted reference solution of
# `bpf.verification.reference` (Taylor–Hood on a mesh fitted to the ellipse, coarse: `h_near = 0.01`,
# `h_far = 0.04`):

# %%
ref = solve_reference(frame.length, frame.height, frame.shear_rate, frame.viscosity,
                      shape.major, shape.minor, tuple(center), THETA, h_far=0.04, h_near=0.01)
print(f"body-fitted reference (bpf.verification.reference, P2/P1 on a fitted mesh): <sigma_xy> = {ref['sigma_xy']:.5f}, "
      f"omega = {ref['omega']:+.5f}")

sp = np.array(SPACINGS)
fig, axes = plt.subplots(1, 3, figsize=(14, 4))
for nx, (h, r) in study.items():
    label = f"{nx}x{nx}"
    axes[0].semilogx(sp, [r[s]["sigma"] for s in SPACINGS], "o-", label=label)
    axes[1].semilogx(sp, [r[s]["omega"] for s in SPACINGS], "o-", label=label)
    axes[2].loglog(sp, [r[s]["slip"] for s in SPACINGS], "o-", label=label)
axes[0].axhline(ref["sigma_xy"], color="k", ls="--", lw=0.8, label="body-fitted reference")
axes[0].set_ylabel(r"$\langle\sigma_{xy}\rangle$")
axes[1].axhline(ref["omega"], color="k", ls="--", lw=0.8, label="body-fitted reference")
axes[1].set_ylabel(r"$\omega$  (Jeffery, unbounded: %.4f)" % float(jeffery_omega(THETA, shape.aspect_ratio, frame.shear_rate)))
axes[2].set_ylabel("rms slip |u_h − rigid| on the ellipse")
for ax in axes:
    ax.set_xlabel("collocation spacing / h"); ax.grid(True, which="both", alpha=0.3)
    ax.set_xticks(sp, [f"{s:g}" for s in sp])
    ax.legend(fontsize=8)
fig.suptitle("one a_s = 4 ellipse at the frame centre, Θ = π/5")
fig.tight_layout()

# %% [markdown]
# **Reading the plots.** The rms slip between the points grows quickly once the spacing exceeds an
# element: the ring leaks, the particle carries less stress and $\langle\sigma_{xy}\rangle$
# drops below the body-fitted value (by about 7 % of the particle contribution at 4 element
# sizes on the 64×64 mesh). Below one point per element the slip keeps falling, but the
# multipliers oscillate, $\langle\sigma_{xy}\rangle$ rises above the reference and $\omega$
# wanders (locking: the ring is stiffer than the ellipse). At one point per element on 64×64 the
# particle contribution $\langle\sigma_{xy}\rangle - \eta\dot\gamma$ is within about 1.3 % of
# the reference and $\omega$ within $10^{-4}$. This is the compromise `bpf` uses by default
# (`[collocation] spacing = 1.0` in a case file).

# %%
print(f"notebook ran in {time.perf_counter() - T0:.1f} s")
