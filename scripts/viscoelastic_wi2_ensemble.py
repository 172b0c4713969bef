"""The ten-disk representations' gap over several configurations and meshes (issue 13).

Reads the rows `scripts/viscoelastic_wi2.py --seeds ...` wrote to results/viscoelastic_wi2.csv
and, for the averages over t ≥ 4, gives what the README's four-configuration tables quote:

- per resolution (mesh and step): each configuration's gap between evolving c and log c,
  (c − log c)/c, in ⟨σ_xy⟩ and N1; their mean, standard error, two-sided p (Student t on n − 1
  degrees of freedom: is the gap zero?) and 95 % interval;
- per pair of resolutions (each earlier one given against the later ones): the gap's change
  paired by configuration, and each representation's relative change, with the same statistics.

A configuration enters a row only if it has the runs the row needs (both representations for a
gap, the one representation for its change, at both resolutions for a change); those missing are
named. Nothing is run; the summary goes to results/viscoelastic_wi2_ensemble.csv (--out).

Run:  docker/run python3 scripts/viscoelastic_wi2_ensemble.py [--wi 1] [--t-end 10]
                  [--resolutions 48:0.0125 64:0.0125 96:0.0125] [--seeds 1 2 3] [--out CSV]
"""

from __future__ import annotations

import argparse
import csv
import itertools
from pathlib import Path

import numpy as np
from scipy import stats

from viscoelastic_wi2 import run_name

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


def late_means(rows: dict[str, dict], wi: float, t_end: float, nx: str, dt: str,
               seeds: list[int | None]) -> dict[int | None, dict[tuple[str, str], float]]:
    """Each configuration's means over t ≥ 4 by (representation, quantity), of the runs it has."""
    found: dict[int | None, dict[tuple[str, str], float]] = {}
    for seed in seeds:
        for rep in REPRESENTATIONS:
            row = rows.get(run_name(wi, t_end, nx, dt, rep, seed))
            if row is not None and row["mean_sigma_xy_4_end"] not in ("", "nan"):
                found.setdefault(seed, {}).update({(rep, q): float(row[f"mean_{q}_4_end"]) for q in QUANTITIES})
    return found


def has(m: dict | None, rep: str) -> bool:
    return m is not None and (rep, "sigma_xy") in m


def gap(m: dict[tuple[str, str], float], q: str) -> float:
    """The representations' gap relative to c, as in the README's tables."""
    return (m[("c", q)] - m[("log", q)]) / m[("c", q)]


def label(seed: int | None) -> str:
    return "the demo's" if seed is None else f"seed {seed}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--wi", type=float, default=1.0)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--resolutions", nargs="+", default=["48:0.0125", "64:0.0125", "96:0.0125"],
                    help="nx:dt of the runs to compare")
    ap.add_argument("--seeds", type=int, nargs="*", default=[1, 2, 3],
                    help="the configurations besides the demo's")
    ap.add_argument("--csv", type=Path, default=Path("results/viscoelastic_wi2.csv"), help="the runs' rows")
    ap.add_argument("--out", type=Path, default=Path("results/viscoelastic_wi2_ensemble.csv"), help="the summary")
    args = ap.parse_args()
    if not args.csv.exists():
        raise SystemExit(f"{args.csv} does not exist: run scripts/viscoelastic_wi2.py --seeds ... first")
    with args.csv.open(newline="") as f:
        rows = {r["run"]: r for r in csv.DictReader(f)}
    seeds: list[int | None] = [None, *args.seeds]
    bad = [res for res in args.resolutions if len(res.split(":")) != 2]
    if bad:
        ap.error(f"--resolutions {' '.join(bad)}: each must be nx:dt as viscoelastic_wi2.py's --runs writes them, e.g. 48:0.0125")
    grid = {res: tuple(res.split(":")) for res in args.resolutions}
    means = {res: late_means(rows, args.wi, args.t_end, nx, dt, seeds) for res, (nx, dt) in grid.items()}
    summary = []

    def report(what: str, res: str, q: str, values: dict, unit: str = "%") -> None:
        if len(values) < 2:
            print(f"{what}, {res}, {QUANTITIES[q]}: fewer than two configurations, left out")
            return
        s = mean_statistics(np.array(list(values.values())))
        print(f"{what}, {res}, {QUANTITIES[q]}: "
              + ", ".join(f"{label(k)} {100 * v:+.2f}" for k, v in values.items())
              + f" → {100 * s['mean']:+.2f} ± {100 * s['standard_error']:.2f} {unit} (p = {s['p']:.2g}, 95 % "
              f"{100 * s['low_95']:+.1f} to {100 * s['high_95']:+.1f} {unit})")
        summary.append({"what": what, "nx:dt": res, "quantity": q,
                        "configurations": " ".join("demo" if k is None else str(k) for k in values), **s})

    paired = {res: [s for s in seeds if all(has(found.get(s), rep) for rep in REPRESENTATIONS)]
              for res, found in means.items()}
    for res, found in means.items():
        missing = [label(s) for s in seeds if s not in paired[res]]
        if missing:
            print(f"{res}: no c and log c pair for {', '.join(missing)}")
        for q in QUANTITIES:
            report("gap (c − log c)/c", res, q, {s: gap(found[s], q) for s in paired[res]})
    for first, second in itertools.combinations(args.resolutions, 2):
        a, b = means[first], means[second]
        for q in QUANTITIES:
            report("gap change, paired", f"{first}→{second}", q,
                   {s: gap(b[s], q) - gap(a[s], q) for s in paired[first] if s in paired[second]}, unit="points")
            for rep in REPRESENTATIONS:
                report(f"{rep}: relative change", f"{first}→{second}", q,
                       {s: b[s][(rep, q)] / a[s][(rep, q)] - 1 for s in seeds if has(a.get(s), rep) and has(b.get(s), rep)})
    if summary:
        print(f"wrote {write_rows(args.out, summary)}")


if __name__ == "__main__":
    main()
