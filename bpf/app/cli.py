"""Command line.

    python3 -m bpf run CASE.toml --out DIR [--force] [--quiet]   run a case
    python3 -m bpf run --restart DIR                              continue an interrupted run
    python3 -m bpf plot DIR [...]                                 standard figures of a run
    python3 -m bpf sweep CASE.toml --vary KEY V1 V2 ... --out DIR  a parameter sweep (bpf/app/sweep.py)
"""

from __future__ import annotations

import argparse
import signal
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
    sweep = sub.add_parser("sweep", help="run a case with some values varied, side by side, into one table")
    sweep.add_argument("case", type=Path, help="case file (TOML) the sweep starts from")
    sweep.add_argument("--vary", nargs="+", action="append", metavar=("KEY", "VALUE"), required=True,
                       help="a dotted key (fluid.relaxation_time, mesh.nx, particle.0.theta, particle.*.semi_axes) "
                            "and its values, as TOML reads them; repeat for more keys (every combination)")
    sweep.add_argument("--zip", action="store_true", help="take the --vary lists in step instead of every combination")
    sweep.add_argument("--out", type=Path, required=True, help="folder of the sweep: one folder per case, sweep.csv")
    sweep.add_argument("--workers", type=int, default=None,
                       help="runs side by side (default: as many as cores, at most the cases)")
    sweep.add_argument("--ranks", type=int, default=1, help="MPI ranks per run (mpirun -n RANKS)")
    sweep.add_argument("--reuse", action="store_true",
                       help="keep case folders that already hold a finished run of the same case and continue "
                            "unfinished ones from their checkpoints (resume a sweep)")
    sweep.add_argument("--force", action="store_true", help="overwrite case folders that hold another run")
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
                return _error(str(err), comm)
            for path in written:
                print(path)
        return 0
    if args.command == "sweep":
        return _sweep(args, comm)
    return _run(args, comm)


def _error(message: str, comm: MPI.Comm, code: int = 2) -> int:
    """A clear error on rank 0, no traceback; the exit code."""
    if comm.rank == 0:
        print(f"bpf: error: {message}", file=sys.stderr, flush=True)
    return code


def _sweep(args, comm: MPI.Comm) -> int:
    """Set up every case (all validated before anything runs), run them, tabulate them."""
    from bpf.app.batch import available_cores, run_cases, same_case
    from bpf.app.case import CaseError, read_raw
    from bpf.app.sweep import SweepError, parse_value, sweep_cases, sweep_rows, write_table
    from bpf.app.plot import plot_sweep

    def fail(message: str) -> int:
        return _error(message, comm)

    if comm.size > 1:
        return fail("run a sweep on one process; give each of its runs MPI ranks with --ranks")
    try:
        base = read_raw(args.case)
    except CaseError as err:
        return fail(str(err))
    for vary in args.vary:
        if len(vary) < 2:
            return fail(f"--vary {vary[0]}: give the key and at least one value")
    if args.ranks < 1 or (args.workers is not None and args.workers < 1):
        return fail("--workers and --ranks must be at least 1")
    try:
        cases = sweep_cases(base, [(v[0], [parse_value(x) for x in v[1:]]) for v in args.vary], args.zip)
    except SweepError as err:
        return fail(str(err))
    root = args.out
    ours = {name for name, (_, case) in cases.items() if args.reuse and same_case(root / name / "input.toml", case)}
    kept = {name for name in ours if (root / name / "summary.json").exists()}
    held = [name for name in cases if name not in ours and (root / name / "bulk.csv").exists()]
    if held and not args.force:
        return fail(f"{root} already holds runs in {', '.join(held)}: --reuse keeps finished runs of the same case "
                    "(and continues unfinished ones from their checkpoints), --force overwrites")
    workers = args.workers or max(1, min(len(cases) - len(kept), available_cores() // args.ranks))
    print(f"bpf: sweep of {len(cases)} cases into {root} ({workers} side by side, {args.ranks} rank(s) each)",
          file=sys.stderr, flush=True)
    interrupted = None

    def on_term(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        run_cases({name: case for name, (_, case) in cases.items()}, root, workers=workers,
                  mpi_ranks=args.ranks, reuse_complete=args.reuse)
    except KeyboardInterrupt:
        interrupted = ("the sweep was interrupted (its runs stopped with their series and checkpoints on disk); "
                       "run the same command with --reuse to finish it")
    finally:
        signal.signal(signal.SIGTERM, previous)
    keys = [v[0] for v in args.vary]
    rows = sweep_rows(root, cases)
    write_table(rows, keys, root / "sweep.csv")
    figure = plot_sweep(rows, keys, root / "sweep.png")
    for row in rows:
        if row["status"] == "finished" and row.get("relative_viscosity") is not None:
            err = row.get("relative_viscosity_error")
            bar = f" ± {err:.2g} (two-grid)" if err is not None else ""
            print(f"bpf: {row['name']}: relative viscosity {row['relative_viscosity']:.6f}{bar}", file=sys.stderr)
        else:
            print(f"bpf: {row['name']}: {row['status']}, see {root / row['name'] / 'run.log'}", file=sys.stderr)
    drawn = f", figure {figure}" if figure else " (no figure: no varied value is a number, or no run finished)"
    print(f"bpf: table {root / 'sweep.csv'}{drawn}", file=sys.stderr, flush=True)
    if interrupted:
        return fail(interrupted + ": finished runs are kept, unfinished ones continue from their checkpoints")
    stopped = [row["name"] for row in rows if row["status"] != "finished"]
    if stopped:
        return fail(f"{len(stopped)} of {len(rows)} runs did not finish: {', '.join(stopped)} (their rows say why; "
                    "the finished ones are in the table)")
    return 0


def _run(args, comm: MPI.Comm) -> int:
    from bpf.app.case import CaseError, load
    from bpf.app.blas import reference_blas_warning
    from bpf.app.simulation import Interrupted, OverlapError, Simulation
    from bpf.core.system import SolverError

    def fail(message: str, code: int = 2) -> int:
        return _error(message, comm, code)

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
