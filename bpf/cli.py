"""Command line: ``python3 -m bpf run CASE.toml --out DIR``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mpi4py import MPI


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m bpf", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a case file")
    run.add_argument("case", type=Path, help="case file (TOML)")
    run.add_argument("--out", type=Path, required=True, help="output folder")
    run.add_argument("--quiet", action="store_true", help="no progress output")
    args = parser.parse_args(argv)

    from .case import CaseError, load
    from .simulation import OverlapError, Simulation
    from .system import SolverError

    comm = MPI.COMM_WORLD
    try:
        case = load(args.case)
        sim = Simulation(case, comm)
        summary = sim.run(args.out, progress=not args.quiet)
    except (CaseError, OverlapError, SolverError, ValueError) as err:
        if comm.rank == 0:
            print(f"bpf: error: {err}", file=sys.stderr)
        return 2
    if comm.rank == 0 and not args.quiet:
        print(f"bpf: {summary['steps'] + 1} solves written to {args.out} "
              f"({summary['wall_time_s']:.1f} s, {summary['dofs']} velocity/pressure dofs)", file=sys.stderr)
    return 0
