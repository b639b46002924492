"""Coverage of the random-effects intervals (`fit_population`) over simulated populations.

    python benchmarks/population_coverage.py [--replicates 40] [--cells 3] [--spread 0.2]
                                             [--json PATH] [--quick]

The statistics of the method, not of the simulator: the cells are the closed-form stand-in
`fitting.example.ClosedForm` (contact area rising exponentially; s0 sets the plateau, σ_prot,max
the rate), so one replicate takes seconds. Each replicate draws a population
(`closed_form_population`: s0 = 0.8 µm · exp(spread·z) per cell, σ_prot,max = 3529 Pa, four
densities × `--cells` cells, noise of `ErrorModel()`), fits it with fixed effects (a local fit)
and then with a random effect on s0, and records whether each 95 % interval holds the truth:
the s0 median 0.8 µm, the spread, the shared σ_prot,max. Prints the coverage with its binomial
standard error, the mean estimates and χ²/n of both fits.
"""

import argparse
import json
import time

import jax


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=40)
    ap.add_argument("--cells", type=int, default=3, help="cells per density (four densities)")
    ap.add_argument("--spread", type=float, default=0.2, help="sd of ln s0 in the population")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    import numpy as np

    import fitting.problem
    from fitting import FitProblem, MultiStart, RandomEffects, fit, fit_population
    from fitting.example import ClosedForm, closed_form_population
    from jaxspread import Params

    fitting.problem.make_simulator = lambda model, config, **options: ClosedForm  # the stand-in (module docstring)
    replicates = 2 if args.quick else args.replicates
    truth = {"s0": 0.8, "sigma_prot_max": 3529.0, "spread": args.spread}
    rows = []
    for seed in range(replicates):
        t0 = time.perf_counter()
        curves, _ = closed_form_population(1000 + seed, spread=args.spread, cells=args.cells)
        problem = FitProblem(curves, "protrusive", ("s0", "sigma_prot_max"),
                             start=Params(s0=0.6, sigma_prot_max=3000.0), dt=1.0)
        pooled = fit(problem, search=MultiStart(starts=1, polish=1), intervals=None, progress=False)
        r = fit_population(problem, pooled, RandomEffects(("s0",), spread=0.4), progress=False)
        row = {"seed": 1000 + seed, "s0": r.medians["s0"], "sigma_prot_max": r.medians["sigma_prot_max"],
               "spread": r.spreads["s0"], "chi2_fixed": r.pooled_chi2_per_point, "chi2": r.chi2_per_point,
               "converged": r.converged, "seconds": time.perf_counter() - t0}
        for name, interval in (("s0", r.median_intervals["s0"]), ("sigma_prot_max", r.median_intervals["sigma_prot_max"]),
                               ("spread", r.spread_intervals["s0"])):
            row[name + "_covered"] = bool(interval[0] <= truth[name] <= interval[1])
            row[name + "_interval"] = list(interval)
        rows.append(row)
        print(json.dumps(row), flush=True)
    n = len(rows)
    print(f"\n{n} replicates, {4 * args.cells} cells each, spread {args.spread}")
    print(f"{'quantity':<16}{'truth':>8}{'mean estimate':>15}{'coverage of 95 %':>18}{'± se':>7}")
    summary = {"replicates": n, "cells": 4 * args.cells, "spread": args.spread, "rows": rows}
    for name in ("s0", "sigma_prot_max", "spread"):
        cover = np.mean([r[name + "_covered"] for r in rows])
        se = np.sqrt(cover * (1 - cover) / n) if n > 1 else float("nan")
        summary[name] = {"coverage": float(cover), "se": float(se), "mean": float(np.mean([r[name] for r in rows]))}
        print(f"{name:<16}{truth[name]:>8.4g}{summary[name]['mean']:>15.4g}{cover:>18.2f}{se:>7.2f}")
    print(f"χ²/n: fixed effects {np.mean([r['chi2_fixed'] for r in rows]):.3g}, random effects "
          f"{np.mean([r['chi2'] for r in rows]):.3g} (means); converged {sum(r['converged'] for r in rows)}/{n}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)


if __name__ == "__main__":
    main()
