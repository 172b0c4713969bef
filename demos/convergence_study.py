"""Short convergence study that fixes the mesh and time step of the demos.

One a_s = 4 ellipse (b = 0.3, a = 0.075, φ = 7.07 %) at the centre of a 1×1 frame, Θ0 = 0,
γ̇ = η = 1, over t ∈ [0, 4] (the fast first half-turn, where the error is largest). Compared:
meshes nx = 32, 48, 64, 96 at Δt = 0.02, and Δt = 0.04, 0.02, 0.01 at nx = 48. Prints Θ(4) and
the mean and maximum of ⟨σ_xy⟩(t), and the differences to the finest run of each sweep.

Run: docker/run python3 demos/convergence_study.py [--quick]    (about 10 min on 2 cores)
"""

import argparse
import sys
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bpf.case import validate  # noqa: E402
from bpf.io import read_series  # noqa: E402
from bpf.simulation import Simulation  # noqa: E402


def run(n: int, dt: float, t_end: float, out: Path):
    case = validate({"frame": {"length": 1.0, "height": 1.0, "shear_rate": 1.0, "viscosity": 1.0},
                     "mesh": {"nx": n, "ny": n}, "time": {"dt": dt, "t_end": t_end},
                     "particle": [{"center": [0.5, 0.5], "semi_axes": [0.3, 0.075], "theta": 0.0}]})
    start = time.monotonic()
    Simulation(case, MPI.COMM_WORLD).run(out, progress=False)
    wall = time.monotonic() - start
    p, b = read_series(out / "particles.csv"), read_series(out / "bulk.csv")
    return p["theta"][-1], float(np.mean(b["sigma_xy"])), float(np.max(b["sigma_xy"])), wall / len(b["t"])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("out/convergence_study"))
    args = ap.parse_args()
    t_end = 0.4 if args.quick else 4.0
    meshes, steps = ([16, 24], [0.1, 0.05]) if args.quick else ([32, 48, 64, 96], [0.04, 0.02, 0.01])
    base_n = meshes[1]
    lines = [f"{'sweep':>6} {'nx':>4} {'dt':>6} {'Theta(t_end)':>13} {'mean sxy':>10} {'max sxy':>10} {'s/step':>7}"]
    results = {}
    for n in meshes:
        results[("mesh", n)] = (n, 0.02 if not args.quick else 0.05, *run(n, 0.02 if not args.quick else 0.05, t_end, args.out / f"n{n}"))
    for dt in steps:
        results[("dt", dt)] = (base_n, dt, *run(base_n, dt, t_end, args.out / f"dt{dt}"))
    for sweep in ("mesh", "dt"):
        rows = [v for k, v in results.items() if k[0] == sweep]
        ref = rows[-1]
        for r in rows:
            lines.append(f"{sweep:>6} {r[0]:4d} {r[1]:6.3f} {r[2]:13.6f} {r[3]:10.6f} {r[4]:10.6f} {r[5]:7.3f}"
                         f"   dTheta={r[2] - ref[2]:+.1e} dmean={r[3] - ref[3]:+.1e} dmax={r[4] - ref[4]:+.1e}")
    text = "\n".join(lines)
    if MPI.COMM_WORLD.rank == 0:
        print(text)
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "table.txt").write_text(text + "\n")
        print(f"written {args.out / 'table.txt'}")


if __name__ == "__main__":
    main()
