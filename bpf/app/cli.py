"""Command line.

    python3 -m bpf run CASE.toml --out DIR [--force] [--quiet]   run a case
    python3 -m bpf run --restart DIR                              continue an interrupted run
    python3 -m bpf plot DIR [...]                                 standard figures of a run
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mpi4py import MPI


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python3 -m bpf", description="bpf: particles in a sliding bi-periodic frame")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a case file, or continue one with --restart")
    run.add_argument("case", type=Path, nargs="?", help="case file (TOML)")
    run.add_argument("--out", type=Path, help="output folder")
    run.add_argument("--restart", type=Path, metavar="DIR", help="continue the run in DIR from its checkpoint")
    run.add_argument("--force", action="store_true", help="overwrite an output folder that holds a run")
    run.add_argument("--quiet", action="store_true", help="no progress output")
    plot = sub.add_parser("plot", help="draw the standard figures of a run folder")
    plot.add_argument("run_dir", type=Path, help="output folder of a run")
    plot.add_argument("--out", type=Path, help="folder for the PNGs (default: RUN_DIR/figures)")
    plot.add_argument("--jeffery", action="store_true", help="overlay the Jeffery orbit on Θ(t)")
    plot.add_argument("--times", type=float, nargs="*", help="times of the configuration snapshots")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    comm = MPI.COMM_WORLD
    if args.command == "plot":
        from bpf.app.plot import standard_figures

        if comm.rank == 0:
            try:
                written = standard_figures(args.run_dir, args.out, jeffery=args.jeffery, times=args.times)
            except (FileNotFoundError, ValueError) as err:
                print(f"bpf: error: {err}", file=sys.stderr)
                return 2
            for path in written:
                print(path)
        return 0
    return _run(args, comm)


def _run(args, comm: MPI.Comm) -> int:
    from bpf.app.case import CaseError, load
    from bpf.app.blas import reference_blas_warning
    from bpf.app.simulation import Interrupted, OverlapError, Simulation
    from bpf.core.system import SolverError

    def fail(message: str, code: int = 2) -> int:
        if comm.rank == 0:
            print(f"bpf: error: {message}", file=sys.stderr, flush=True)
        return code

    def stopped(message: str, code: int) -> int:
        """A run that stopped early also says why in DIR/stopped.txt (under mpirun, a signal
        may end the launcher before the ranks' last words reach the terminal)."""
        if comm.rank == 0 and out.is_dir():
            (out / "stopped.txt").write_text(message + "\n")
        return fail(message, code)

    if args.restart is not None:
        if args.case is not None or args.out is not None:
            return fail("--restart DIR takes the case and the output folder from DIR; give neither")
        out, case_path = args.restart, args.restart / "case.toml"
    else:
        if args.case is None or args.out is None:
            return fail("give a case file and --out DIR (or --restart DIR)")
        out, case_path = args.out, args.case
        if (out / "bulk.csv").exists() and not args.force:
            return fail(f"{out} already holds a run; use --force to overwrite it, or --restart {out} to continue it")
    try:
        case = load(case_path)
        sim = Simulation(case, comm)
        if comm.rank == 0:
            blas = reference_blas_warning()
            for warning in sim.warnings + ([blas] if blas else []):
                print(f"bpf: warning: {warning}", file=sys.stderr)
        summary = sim.run(out, progress=not args.quiet, restart=args.restart is not None)
    except Interrupted as err:
        return stopped(str(err), 130)
    except (OverlapError, SolverError) as err:
        return stopped(str(err), 2)
    except (CaseError, ValueError, FileNotFoundError) as err:
        return fail(str(err))
    if comm.rank == 0 and (out / "stopped.txt").exists():
        (out / "stopped.txt").unlink()  # the run has now been completed
    lost = summary.get("conformation_lost_positive_definiteness_at")
    if comm.rank == 0 and lost is not None:
        print(f"bpf: warning: the conformation lost positive definiteness at t = {lost:g} (smallest eigenvalue "
              f"over the run {summary['min_conformation_eigenvalue']:.3g}, bulk.csv's c_min_eigenvalue): the numbers from there "
              "on are not those of the fluid model; set [solver] log_conformation = true, reduce time.dt or "
              "refine the mesh", file=sys.stderr)
    if comm.rank == 0 and not args.quiet:
        lines = [f"bpf: {summary['steps'] + 1 - summary['restarted_at_step']} solves written to {out} "
                 f"({summary['wall_time_s']:.1f} s, {summary['dofs']} velocity/pressure unknowns)"]
        if "relative_viscosity" in summary:
            t0, t1 = summary["average_window"]
            eta = "eta" if summary["fluid"]["model"] == "newtonian" else f"eta(gamma_dot) = {summary['matrix_viscosity']:.6g}"
            lines.append(f"bpf: over t in [{t0:g}, {t1:g}]: relative viscosity <sigma_xy>/(eta gamma_dot) = "
                         f"{summary['relative_viscosity']:.6f} ({eta}), mean N1 = {summary['mean_n1']:.6g}")
            lines.append(sampling_line(summary))
        print("\n".join(lines), file=sys.stderr)
    return 0


def sampling_line(summary: dict) -> str:
    """The averages' error bars: the two-grid discretisation error and the sampling error
    (bpf.app.sampling), with the independent samples the window held."""
    s = summary["sampling"]["sigma_xy"]
    if summary["relative_viscosity_sampling_error"] is None:
        return "bpf: sampling error: not estimated (fewer than 8 rows in the averaging window)"

    def bar(key: str) -> str:
        value = summary.get(key)
        return "not estimated" if value is None else f"{value:.2g}"
    line = (f"bpf: error bars of the relative viscosity: discretisation {bar('relative_viscosity_error')}, "
            f"sampling {bar('relative_viscosity_sampling_error')} ({s['independent_samples']:.3g} independent "
            f"samples, correlation time {s['correlation_time']:.3g}")
    if not s["reliable"]:
        line += "; the window is too short to measure it: a lower bound"
    return line + ")"
