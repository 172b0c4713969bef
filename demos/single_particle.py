"""Single particle in a sliding bi-periodic frame (paper §4.1, Figs. 5–8).

One ellipse at the centre of a 1×1 frame, γ̇ = η = 1, area fraction 7.068 % (the area of a disk
of radius 0.15: b·a = 0.15²), aspect ratios a_s = 1, 1.96, 4, and 1.5, 2.5, 3, 5 for the period
of a full rotation. Each run lasts 1.15 Jeffery periods (eq. 26).

Run:  docker/run python3 demos/single_particle.py [--quick] [--plot-only]
Writes out/single_particle[_quick]/<case>/ (run folders) and the figures fig5_omega.png,
fig6_theta.png, fig7_period.png, fig8_stress.png next to them.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import matplotlib.pyplot as plt  # noqa: E402

from bpf.batch import demo_parser, run_cases  # noqa: E402
from bpf.particles import jeffery_period  # noqa: E402
from bpf.plot import save, full_rotation_period, load_run, plot_particles, plot_series  # noqa: E402

RADIUS = 0.15  # the disk of the same area
FIGURE_RATIOS = (1.0, 1.96, 4.0)
PERIOD_RATIOS = (1.0, 1.5, 1.96, 2.5, 3.0, 4.0, 5.0)


def case(aspect: float, nx: int, dt: float, t_end: float) -> dict:
    b, a = RADIUS * np.sqrt(aspect), RADIUS / np.sqrt(aspect)
    return {"frame": {"length": 1.0, "height": 1.0, "shear_rate": 1.0, "viscosity": 1.0},
            "mesh": {"nx": nx, "ny": nx}, "time": {"dt": dt, "t_end": t_end},
            "output": {"fields_every": 0, "checkpoint_every": 10},
            "particle": [{"center": [0.5, 0.5], "semi_axes": [float(b), float(a)], "theta": 0.0}]}


def main() -> None:
    ap = demo_parser(__doc__)
    args = ap.parse_args()
    root = Path("out") / ("single_particle_quick" if args.quick else "single_particle")
    if args.quick:
        ratios, nx, dt = (1.0, 4.0), 16, 0.1
        cases = {f"as{r:g}": case(r, nx, dt, 1.0) for r in ratios}
    else:
        ratios, nx, dt = PERIOD_RATIOS, 48, 0.02
        cases = {f"as{r:g}": case(r, nx, dt, round(1.15 * jeffery_period(r, 1.0), 1)) for r in ratios}
    codes = {} if args.plot_only else run_cases(cases, root, workers=args.workers)
    runs = {f"a_s = {r:g}": load_run(root / f"as{r:g}") for r in ratios if (root / f"as{r:g}" / "bulk.csv").exists()}
    shown = {k: v for k, v in runs.items() if float(k.split("=")[1]) in FIGURE_RATIOS}

    fig, ax = plt.subplots(figsize=(6, 3.5))
    plot_particles(ax, shown, "omega", r"$\omega$")
    ax.set_title("Fig. 5: angular velocity")
    save(fig, root / "fig5_omega.png")

    fig, ax = plt.subplots(figsize=(6, 3.5))
    plot_particles(ax, {k: v for k, v in shown.items() if k == "a_s = 4"}, "theta", r"$\Theta$ (rad)", jeffery=True)
    plot_particles(ax, {k: v for k, v in shown.items() if k != "a_s = 4"}, "theta", r"$\Theta$ (rad)")
    ax.set_title("Fig. 6: orientation (dashed: Jeffery, eq. 25)")
    save(fig, root / "fig6_theta.png")

    measured = {float(k.split("=")[1]): full_rotation_period(r.particles[0]["t"], r.particles[0]["theta"])
                for k, r in runs.items()}
    fig, ax = plt.subplots(figsize=(5, 3.5))
    grid = np.linspace(1, max(PERIOD_RATIOS), 100)
    ax.plot(grid, [jeffery_period(g, 1.0) for g in grid], "k-", label="Jeffery (eq. 26)")
    ax.plot(list(measured), list(measured.values()), "o", label="bpf, φ = 7.07 %")
    ax.set_xlabel(r"$a_s$"); ax.set_ylabel("period of a full rotation"); ax.legend()
    ax.set_title("Fig. 7: rotation period")
    save(fig, root / "fig7_period.png")

    fig, ax = plt.subplots(figsize=(6, 3.5))
    plot_series(ax, shown, "sigma_xy", r"$\langle\sigma_{xy}\rangle$")
    ax.set_title("Fig. 8: bulk shear stress")
    save(fig, root / "fig8_stress.png")

    with open(root / "periods.csv", "w") as f:
        f.write("aspect_ratio,period,jeffery_period,relative_difference,mean_sigma_xy\n")
        for r, T in measured.items():
            TJ = jeffery_period(r, 1.0)
            mean = float(np.mean(runs[f"a_s = {r:g}"].bulk["sigma_xy"]))
            f.write(f"{r},{T},{TJ},{T / TJ - 1},{mean}\n")
    print((root / "periods.csv").read_text())
    print(f"outputs and figures in {root}")
    sys.exit(0 if all(c == 0 for c in codes.values()) else 1)


if __name__ == "__main__":
    main()
