"""The paper's single- and ten-particle problems in a shear-thinning (Carreau) fluid.

The same frames as demos/single_particle.py (one particle of area π 0.15² at the centre: the disk
and the a_s = 4 ellipse) and demos/ten_particles.py (ten a_s = 4 ellipses or ten disks, φ = 31.4 %,
the same random configuration), each run twice: in the Newtonian fluid and in a Carreau fluid

    η(γ̇) = η0 (1 + (λγ̇)²)^((n−1)/2),   η0 = 1, λ = 2, n = 0.5   (Carreau number λγ̇ = 2),

whose viscosity at the frame's shear rate γ̇ = 1 is η_m = 5^(−1/4) = 0.669: the relative viscosity
is ⟨σ_xy⟩/(η_m γ̇), the stress of the suspension over that of its fluid under the same shear.
Each step solves the Carreau problem by Newton's method on the same nest system (bulk.csv's
fluid_iterations). Every number carries bpf's two-grid error bar.

Run:  docker/run python3 demos/shear_thinning.py [--quick] [--plot-only] [--reuse] [--nx 48]
Writes out/shear_thinning[_quick]/<case>/ and fig_st_single.png, fig_st_ten.png,
fig_st_viscosity.png, and a table of the averages (shear_thinning_summary.csv).
"""

import csv
import sys
from pathlib import Path

import numpy as np

import matplotlib.pyplot as plt  # noqa: E402

from bpf.app.batch import demo_parser, run_cases  # noqa: E402
from bpf.app.sampling import sampling_error  # noqa: E402
from bpf.particles.correction import period_error, window_mean  # noqa: E402
from bpf.fluids import fluid_from_parameters  # noqa: E402
from bpf.core.frame import Frame  # noqa: E402
from bpf.particles.shapes import Ellipse  # noqa: E402
from bpf.particles.placement import random_configuration  # noqa: E402
from bpf.app.plot import full_rotation_period, load_run, save  # noqa: E402

CARREAU = {"model": "carreau", "zero_shear_viscosity": 1.0, "infinite_shear_viscosity": 0.0,
           "time_constant": 2.0, "power_index": 0.5, "yasuda_exponent": 2.0}
FLUIDS = {"newtonian": {"model": "newtonian", "viscosity": 1.0}, "carreau": CARREAU}
RADIUS = 0.15
SINGLE = {"disk": (RADIUS, RADIUS), "ellipse": (RADIUS * 2.0, RADIUS / 2.0)}  # a_s = 1, 4
TEN = {"ten_ellipses": (0.2, 0.05), "ten_disks": (0.1, 0.1)}
SEED, MIN_GAP = 20051127, 0.02  # as demos/ten_particles.py


def case(fluid: dict, particles: list[dict], nx: int, dt: float, t_end: float) -> dict:
    return {"frame": {"length": 1.0, "height": 1.0, "shear_rate": 1.0}, "fluid": dict(fluid),
            "mesh": {"nx": nx, "ny": nx}, "time": {"dt": dt, "t_end": t_end},
            "output": {"checkpoint_every": 10}, "repulsion": {"enabled": len(particles) > 1},
            "particle": particles}


def single(axes) -> list[dict]:
    return [{"center": [0.5, 0.5], "semi_axes": list(axes), "theta": 0.0}]


def ten(axes) -> list[dict]:
    X, theta = random_configuration(Frame(1.0, 1.0, 1.0, 1.0), [Ellipse(*axes)] * 10, SEED, MIN_GAP)
    return [{"center": [float(x), float(y)], "semi_axes": list(axes), "theta": float(t)} for (x, y), t in zip(X, theta)]


def main() -> None:
    ap = demo_parser(__doc__)
    ap.add_argument("--nx", type=int, default=48, help="elements per side (default 48)")
    args = ap.parse_args()
    root = Path("out") / ("shear_thinning_quick" if args.quick else "shear_thinning")
    nx = 16 if args.quick else args.nx
    t_single, dt_single = (1.0, 0.1) if args.quick else (30.0, 0.04)
    t_ten, dt_ten = (0.2, 0.05) if args.quick else (10.0, 0.02)
    cases = {}
    for fname, fluid in FLUIDS.items():
        for sname, axes in SINGLE.items():
            cases[f"{sname}_{fname}"] = case(fluid, single(axes), nx, dt_single, t_single)
        for sname, axes in TEN.items():
            cases[f"{sname}_{fname}"] = case(fluid, ten(axes), nx, dt_ten, t_ten)
    codes = {} if args.plot_only else run_cases(cases, root, workers=args.workers, mpi_ranks=args.ranks, reuse_complete=args.reuse)
    runs = {name: load_run(root / name) for name in cases if (root / name / "bulk.csv").exists()}

    # the law
    law = fluid_from_parameters(CARREAU)
    rate = np.logspace(-2, 2, 200)
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.loglog(rate, law.viscosity(rate), label="Carreau, λ = 2, n = 0.5")
    ax.axvline(1.0, color="k", lw=0.6, ls=":")
    ax.set_xlabel(r"$\dot\gamma$"); ax.set_ylabel(r"$\eta$"); ax.legend(fontsize="small")
    save(fig, root / "fig_st_viscosity.png")

    rows = []
    # single particles: Θ(t) and ω(t) of the ellipse, ω of the disk, in both fluids
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for fname, style in (("newtonian", "-"), ("carreau", "--")):
        for sname, ax_id in (("ellipse", 0), ("disk", 2)):
            run = runs.get(f"{sname}_{fname}")
            if run is None:
                continue
            p = run.particles[0]
            if sname == "ellipse":
                axes[0].plot(p["t"], p["theta"], style, label=fname)
                (line,) = axes[1].plot(p["t"], p["omega"], style, label=fname)
                axes[1].fill_between(p["t"], p["omega"] - p["omega_error"], p["omega"] + p["omega_error"],
                                     color=line.get_color(), alpha=0.25, lw=0)
                T = full_rotation_period(p["t"], p["theta"])
                rows.append({"case": f"{sname}_{fname}", "quantity": "period", "value": T,
                             "error": period_error(p["t"], p["omega"], p["omega_error"], T)})
            else:
                axes[2].plot(p["t"], p["omega"], style, label=fname)
                rows.append({"case": f"{sname}_{fname}", "quantity": "omega",
                             "value": float(np.mean(p["omega"])), "error": float(np.mean(p["omega_error"]))})
            tau = run.frame.viscosity * run.frame.shear_rate
            t = run.bulk["t"]
            rows.append({"case": f"{sname}_{fname}", "quantity": "relative_viscosity",
                         "value": window_mean(t, run.bulk["sigma_xy"], t[0], t[-1]) / tau,
                         "error": window_mean(t, run.bulk["sigma_xy_error"], t[0], t[-1]) / abs(tau)})
    axes[0].set_ylabel(r"$\Theta$ (a$_s$ = 4)"); axes[1].set_ylabel(r"$\omega$ (a$_s$ = 4)")
    axes[2].set_ylabel(r"$\omega$ (disk)")
    for ax in axes:
        ax.set_xlabel("t"); ax.legend(fontsize="small")
    fig.suptitle("One particle: Newtonian against Carreau (λγ̇ = 2)", fontsize="small")
    save(fig, root / "fig_st_single.png")

    # ten particles: relative viscosity against t
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    for sname in TEN:
        for fname, style in (("newtonian", "-"), ("carreau", "--")):
            run = runs.get(f"{sname}_{fname}")
            if run is None:
                continue
            tau = run.frame.viscosity * run.frame.shear_rate
            t, s, e = run.bulk["t"], run.bulk["sigma_xy"] / tau, run.bulk["sigma_xy_error"] / abs(tau)
            (line,) = ax.plot(t, s, style, label=f"{sname.replace('_', ' ')}, {fname}")
            ax.fill_between(t, s - e, s + e, color=line.get_color(), alpha=0.25, lw=0)
            # the ten particles' stress fluctuates: its average also has a sampling error (bpf.app.sampling)
            rows.append({"case": f"{sname}_{fname}", "quantity": "relative_viscosity",
                         "value": window_mean(t, s, t[0], t[-1]), "error": window_mean(t, e, t[0], t[-1]),
                         "sampling_error": sampling_error(t, s).error})
            rows.append({"case": f"{sname}_{fname}", "quantity": "mean_fluid_iterations",
                         "value": float(np.mean(run.bulk["fluid_iterations"])), "error": 0.0})
    ax.set_xlabel("t"); ax.set_ylabel(r"$\langle\sigma_{xy}\rangle / (\eta(\dot\gamma)\dot\gamma)$")
    ax.legend(fontsize="small"); ax.set_title("Ten particles, φ = 31.4 %: relative viscosity", fontsize="small")
    save(fig, root / "fig_st_ten.png")

    with open(root / "shear_thinning_summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["case", "quantity", "value", "error", "sampling_error"])
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        sampling = f" (sampling {r['sampling_error']:.2g})" if "sampling_error" in r else ""
        print(f"{r['case']:>24} {r['quantity']:>22}: {r['value']:.5g} ± {r['error']:.2g}{sampling}")
    print(f"outputs and figures in {root}")
    sys.exit(0 if all(c == 0 for c in codes.values()) else 1)


if __name__ == "__main__":
    main()
