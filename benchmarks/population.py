"""Random effects on the bundled example: population medians and spreads against the recipe.

    python benchmarks/population.py [--effects s0] [--n-free 12] [--model discrete] [--cells K]
                                    [--t-max T] [--fixed-iter N] [--json PATH] [--quick]

The bundled example (`jaxspread.inference.example`) has 20 cells at four IgG densities whose s0, σ_prot,max
and t0 are the defaults (0.8 µm, 3529 Pa, 66 s) times log-normal factors (sd of the log 0.1,
0.1, 0.2), d0 varied by 4 %, simulated at 24 + 12 elements. The fit: s0, t0, σ_prot,max free;
first the fixed-effects fit (a local Levenberg–Marquardt fit from the defaults, no intervals),
then `fit_population` with random effects on `--effects`. Prints the medians and spreads with
their 95 % intervals beside the recipe's values, χ²/n of both fits, and the wall time of each
stage (the target: ≤ 10 min for the population stage of 20 cells, 3 parameters, one effect).
`--cells K` keeps the first K cells of each density, `--t-max T` the frames before T s (on the
cells' clocks), `--fixed-iter N` caps the fixed-effects fit (it only starts the population fit,
which re-fits every parameter). `--quick`: two cells at two densities, 6 + 4 elements, 60 s (a
smoke test).
"""

import argparse
import json
import time

import jax

RECIPE = {"s0": (0.8, 0.1), "t0": (66.0, 0.2), "sigma_prot_max": (3529.0, 0.1)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--effects", default="s0", help="comma-separated parameters with a random effect")
    ap.add_argument("--n-free", type=int, default=12)
    ap.add_argument("--model", default="discrete")
    ap.add_argument("--cells", type=int, default=5, help="cells per density kept (the example has 5)")
    ap.add_argument("--t-max", type=float, default=None, help="frames before this time (s) kept")
    ap.add_argument("--fixed-iter", type=int, default=30, help="iterations of the fixed-effects fit")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    from jaxspread.inference import (Curve, CurveSet, FitProblem, LevenbergMarquardt, MultiStart, RandomEffects,
                                     example_data_path, fit, fit_population, format_population, load_curves)
    from jaxspread import Config

    curves = load_curves(example_data_path())
    n_free, cells, t_max = args.n_free, args.cells, args.t_max
    if args.quick:
        n_free, cells, t_max, curves = 6, 2, 60.0, CurveSet(tuple(c for c in curves if c.density in (300.0, 3000.0)))
    picked = [c for rho in curves.densities for c in list(curves.by_density(rho))[:cells]]
    if t_max is not None:
        picked = [Curve(c.cell_id, c.density, c.t[c.t < t_max], c.area[c.t < t_max]) for c in picked]
    curves = CurveSet(tuple(picked))
    config = Config(n_free=n_free, n_disk=max(n_free // 2, 4))
    problem = FitProblem(curves, args.model, tuple(RECIPE), config=config)
    effects = RandomEffects(tuple(n.strip() for n in args.effects.split(",")),
                            solver=LevenbergMarquardt(max_iter=2 if args.quick else 12),
                            rounds=1 if args.quick else 6)
    t0 = time.perf_counter()
    pooled = fit(problem, solver=LevenbergMarquardt(max_iter=2 if args.quick else args.fixed_iter),
                 search=MultiStart(starts=1, polish=1), intervals=None)
    t_pooled = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = fit_population(problem, pooled, effects)
    t_population = time.perf_counter() - t0
    print(format_population(result))
    print(f"\n{'parameter':<16}{'recipe median':>14}{'fitted':>10}{'inside':>8}{'recipe ω':>10}{'fitted ω':>10}{'inside':>8}")
    rows = {}
    for name, (median, sd) in RECIPE.items():
        lo, hi = result.median_intervals[name]
        row = {"recipe_median": median, "median": result.medians[name], "interval": [lo, hi],
               "inside": bool(lo <= median <= hi)}
        line = f"{name:<16}{median:>14.4g}{result.medians[name]:>10.4g}{str(row['inside']):>8}"
        if name in result.spreads:
            a, b = result.spread_intervals[name]
            row.update(recipe_spread=sd, spread=result.spreads[name], spread_interval=[a, b],
                       spread_inside=bool(a <= sd <= b))
            line += f"{sd:>10.3g}{result.spreads[name]:>10.3g}{str(row['spread_inside']):>8}"
        rows[name] = row
        print(line)
    summary = {"cells": problem.n_curves, "t_max": t_max, "fixed_iter": args.fixed_iter, "n_free": n_free,
               "model": args.model, "effects": list(effects.names),
               "chi2_per_point_fixed": result.pooled_chi2_per_point, "chi2_per_point_population": result.chi2_per_point,
               "seconds_fixed_effects_fit": t_pooled, "seconds_population_fit": t_population,
               "rounds": result.rounds, "outcome": result.outcome, "converged": result.converged, "parameters": rows,
               "cells_fitted": result.cells, "lm_iterations": sum(r["iterations"] for r in result.rounds)}
    print(f"\nχ²/n: fixed effects {result.pooled_chi2_per_point:.3g}, population {result.chi2_per_point:.3g}; "
          f"wall: fixed-effects fit {t_pooled:.0f} s, population fit {t_population:.0f} s "
          f"({summary['lm_iterations']} LM iterations in {len(result.rounds)} rounds)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)


if __name__ == "__main__":
    main()
