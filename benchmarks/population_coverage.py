"""Coverage of the random-effects intervals (`fit_population`) over simulated populations.

    python benchmarks/population_coverage.py [--replicates 40] [--cells 3] [--spread 0.2]
                                             [--json PATH] [--quick]

The statistics of the method, not of the simulator: the cells are the closed-form stand-in
`jaxspread.inference.example.ClosedForm` (contact area rising exponentially; s0 sets the plateau, σ_prot,max
the rate), so one replicate takes seconds. Each replicate draws a population
(`closed_form_population`: s0 = 0.8 µm · exp(spread·z) per cell, σ_prot,max = 3529 Pa, four
densities × `--cells` cells, noise of `ErrorModel()`), fits it with fixed effects (a local fit)
and then with a random effect on s0, and records whether each 95 % interval holds the truth:
the s0 median 0.8 µm, the spread, the shared σ_prot,max. Prints the coverage with its binomial
standard error, how many intervals missed below and above the truth, the mean estimates and χ²/n
of both fits.

The draws themselves decide much of the spread's coverage with so few cells, so each replicate
also has the oracle interval of the spread: the 95 % profile-likelihood interval of ω from the
drawn cells' own ln s0 (as if every η_c were measured exactly, the median profiled out:
−2 ln L = n ln ω² + Σ(z − z̄)²/ω²). Its coverage on the same draws is the best the method can
reach on them; that of this maximum-likelihood interval for many draws of n cells is below 95 %
(about 93 % for n = 12), as ω is estimated with the median, not after it (REML).
"""

import argparse
import json
import time

import jax
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=40)
    ap.add_argument("--cells", type=int, default=3, help="cells per density (four densities)")
    ap.add_argument("--spread", type=float, default=0.2, help="sd of ln s0 in the population")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    import jaxspread.inference.problem
    from jaxspread.inference import FitProblem, MultiStart, RandomEffects, fit, fit_population
    from jaxspread.inference.example import ClosedForm, closed_form_population
    from jaxspread import Params

    jaxspread.inference.problem.make_simulator = lambda model, config, **options: ClosedForm  # the stand-in (module docstring)
    replicates = 2 if args.quick else args.replicates
    truth = {"s0": 0.8, "sigma_prot_max": 3529.0, "spread": args.spread}
    rows = []
    for seed in range(replicates):
        t0 = time.perf_counter()
        curves, drawn = closed_form_population(1000 + seed, spread=args.spread, cells=args.cells)
        problem = FitProblem(curves, "protrusive", ("s0", "sigma_prot_max"),
                             start=Params(s0=0.6, sigma_prot_max=3000.0), dt=1.0)
        pooled = fit(problem, search=MultiStart(starts=1, polish=1), intervals=None, progress=False)
        r = fit_population(problem, pooled, RandomEffects(("s0",), spread=0.4), progress=False)
        row = {"seed": 1000 + seed, "s0": r.medians["s0"], "sigma_prot_max": r.medians["sigma_prot_max"],
               "spread": r.spreads["s0"], "chi2_fixed": r.pooled_chi2_per_point, "chi2": r.chi2_per_point,
               "converged": r.converged, "checks": r.checks, "outcome": r.outcome,
               "seconds": time.perf_counter() - t0}
        for name, interval in (("s0", r.median_intervals["s0"]), ("sigma_prot_max", r.median_intervals["sigma_prot_max"]),
                               ("spread", r.spread_intervals["s0"])):
            row[name + "_covered"] = bool(interval[0] <= truth[name] <= interval[1])
            row[name + "_interval"] = list(interval)
        oracle = oracle_spread_interval(np.log(np.asarray(list(drawn.values()))))
        row["oracle_interval"], row["oracle_covered"] = list(oracle), bool(oracle[0] <= args.spread <= oracle[1])
        rows.append(row)
        print(json.dumps(row), flush=True)
    n = len(rows)
    print(f"\n{n} replicates, {4 * args.cells} cells each, spread {args.spread}")
    print(f"{'quantity':<16}{'truth':>8}{'mean estimate':>15}{'coverage of 95 %':>18}{'± se':>7}"
          f"{'missed below':>14}{'above':>7}")
    summary = {"replicates": n, "cells": 4 * args.cells, "spread_truth": args.spread, "rows": rows}
    for name in ("s0", "sigma_prot_max", "spread", "oracle"):
        cover = np.mean([r[name + "_covered"] for r in rows])
        se = np.sqrt(cover * (1 - cover) / n) if n > 1 else float("nan")
        true = truth["spread" if name == "oracle" else name]
        below = sum(r[name + "_interval"][1] < true for r in rows)  # the whole interval below the truth
        above = sum(r[name + "_interval"][0] > true for r in rows)
        mean = float(np.mean([r[name] for r in rows])) if name in truth else float("nan")
        summary[name] = {"coverage": float(cover), "se": float(se), "mean": mean, "below": below, "above": above}
        label = "spread (oracle)" if name == "oracle" else name
        print(f"{label:<16}{true:>8.4g}{mean:>15.4g}{cover:>18.3f}{se:>7.3f}{below:>14d}{above:>7d}")
    failed = {c: sum(c in r["checks"] for r in rows) for c in sorted({c for r in rows for c in r["checks"]})}
    summary["checks_failed"] = failed
    print(f"χ²/n: fixed effects {np.mean([r['chi2_fixed'] for r in rows]):.3g}, random effects "
          f"{np.mean([r['chi2'] for r in rows]):.3g} (means); converged {sum(r['converged'] for r in rows)}/{n}, "
          f"failed checks {failed or 'none'}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)


def oracle_spread_interval(z, level=3.84):
    """95 % profile-likelihood interval of the sd ω of normal draws `z`, their mean profiled out."""
    from scipy.optimize import brentq

    z = np.asarray(z, float)
    n, ss = z.size, float(np.sum((z - z.mean()) ** 2))
    w_hat = np.sqrt(ss / n)

    def delta(w):  # −2 ln L(ω) − its minimum
        return n * np.log(w**2 / w_hat**2) + ss / w**2 - n - level

    return brentq(delta, w_hat * 1e-3, w_hat), brentq(delta, w_hat, w_hat * 1e3)


if __name__ == "__main__":
    main()
