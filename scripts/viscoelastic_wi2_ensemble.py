"""The ten-disk representations' gap over several configurations and meshes (issue 13).

Reads the rows `scripts/viscoelastic_wi2.py --seeds ...` wrote to results/viscoelastic_wi2.csv
and, for the averages over t ≥ 4, gives what the README's four-configuration tables quote:

- per mesh: each configuration's gap between evolving c and log c, (c − log c)/c, in ⟨σ_xy⟩ and
  N1; their mean, standard error, two-sided p (Student t on n − 1 degrees of freedom: is the gap
  zero?) and 95 % interval;
- per pair of meshes (each coarser one against the finer ones): the gap's change paired by
  configuration, and each representation's relative change, with the same statistics.

Only configurations run on every mesh compared enter a paired row; a configuration missing a
run is named. Nothing is run; the summary goes to results/viscoelastic_wi2_ensemble.csv.

Run:  docker/run python3 scripts/viscoelastic_wi2_ensemble.py [--wi 1] [--t-end 10] [--dt 0.0125]
                                                            [--nx 48 64 96] [--seeds 1 2 3]
"""

from __future__ import annotations

import argparse
import csv
import itertools
from pathlib import Path

import numpy as np
from scipy import stats

from bpf.app.io import write_rows

QUANTITIES = {"sigma_xy": "⟨σ_xy⟩", "n1": "N1"}
REPRESENTATIONS = ("c", "log")


def mean_statistics(x: np.ndarray) -> dict[str, float]:
    """Mean, standard error, two-sided p of a zero mean and the 95 % interval (Student t)."""
    n = len(x)
    mean, se = float(np.mean(x)), float(np.std(x, ddof=1) / np.sqrt(n))
    t = mean / se if se > 0 else np.inf
    half = float(stats.t.ppf(0.975, n - 1)) * se
    return {"n": n, "mean": mean, "standard_error": se, "p": float(2 * stats.t.sf(abs(t), n - 1)),
            "low_95": mean - half, "high_95": mean + half}


def run_name(wi: float, t_end: float, nx: int, dt: float, rep: str, seed: int | None) -> str:
    """The run's name as scripts/viscoelastic_wi2.py gives it."""
    return f"wi{wi:g}_t{t_end:g}_nx{nx}_dt{dt:g}_{rep}" + ("" if seed is None else f"_seed{seed}")


def late_means(rows: dict[str, dict], wi: float, t_end: float, nx: int, dt: float,
               seeds: list[int | None]) -> dict[int | None, dict[tuple[str, str], float]]:
    """Each configuration's means over t ≥ 4, by (representation, quantity); only those with both runs."""
    found = {}
    for seed in seeds:
        names = {rep: run_name(wi, t_end, nx, dt, rep, seed) for rep in REPRESENTATIONS}
        if all(n in rows and rows[n]["mean_sigma_xy_4_end"] not in ("", "nan") for n in names.values()):
            found[seed] = {(rep, q): float(rows[names[rep]][f"mean_{q}_4_end"])
                           for rep in REPRESENTATIONS for q in QUANTITIES}
    return found


def gap(m: dict[tuple[str, str], float], q: str) -> float:
    """The representations' gap relative to c, as in the README's tables."""
    return (m[("c", q)] - m[("log", q)]) / m[("c", q)]


def label(seed: int | None) -> str:
    return "the demo's" if seed is None else f"seed {seed}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--wi", type=float, default=1.0)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--dt", type=float, default=0.0125)
    ap.add_argument("--nx", type=int, nargs="+", default=[48, 64, 96])
    ap.add_argument("--seeds", type=int, nargs="*", default=[1, 2, 3],
                    help="the configurations besides the demo's")
    ap.add_argument("--csv", type=Path, default=Path("results/viscoelastic_wi2.csv"))
    args = ap.parse_args()
    if not args.csv.exists():
        raise SystemExit(f"{args.csv} does not exist: run scripts/viscoelastic_wi2.py --seeds ... first")
    with args.csv.open(newline="") as f:
        rows = {r["run"]: r for r in csv.DictReader(f)}
    seeds: list[int | None] = [None, *args.seeds]
    means = {nx: late_means(rows, args.wi, args.t_end, nx, args.dt, seeds) for nx in args.nx}
    summary = []

    def report(what: str, nx: str, q: str, values: dict, unit: str = "%") -> None:
        if len(values) < 2:
            print(f"{what}, nx = {nx}, {QUANTITIES[q]}: fewer than two configurations, left out")
            return
        s = mean_statistics(np.array(list(values.values())))
        print(f"{what}, nx = {nx}, {QUANTITIES[q]}: "
              + ", ".join(f"{label(k)} {100 * v:+.2f}" for k, v in values.items())
              + f" → {100 * s['mean']:+.2f} ± {100 * s['standard_error']:.2f} {unit} (p = {s['p']:.2g}, 95 % "
              f"{100 * s['low_95']:+.1f} to {100 * s['high_95']:+.1f} {unit})")
        summary.append({"what": what, "nx": nx, "quantity": q,
                        "configurations": " ".join("demo" if k is None else str(k) for k in values), **s})

    for nx, found in means.items():
        missing = [label(s) for s in seeds if s not in found]
        if missing:
            print(f"nx = {nx}: no c and log c pair for {', '.join(missing)}")
        for q in QUANTITIES:
            report("gap (c − log c)/c", str(nx), q, {s: gap(m, q) for s, m in found.items()})
    for coarse, fine in itertools.combinations(args.nx, 2):
        both = [s for s in seeds if s in means[coarse] and s in means[fine]]
        a, b = means[coarse], means[fine]
        for q in QUANTITIES:
            report("gap change, paired", f"{coarse}→{fine}", q,
                   {s: gap(b[s], q) - gap(a[s], q) for s in both}, unit="points")
            for rep in REPRESENTATIONS:
                report(f"{rep}: relative change", f"{coarse}→{fine}", q,
                       {s: b[s][(rep, q)] / a[s][(rep, q)] - 1 for s in both})
    if summary:
        print(f"wrote {write_rows(Path('results/viscoelastic_wi2_ensemble.csv'), summary)}")


if __name__ == "__main__":
    main()
