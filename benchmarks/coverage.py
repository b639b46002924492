"""Coverage of the 95 % profile-likelihood intervals of `jaxspread.inference.fit`, on synthetic replicates.

The discrete model is simulated once at known (s0, t0, σ_prot,max) at two ligand densities;
each replicate draws new measurement noise (σ² = a² + (r·A)², the fit's own error model) and
new time origins, and is fitted with the defaults (global search from a start 30 % off, local
polish, profiles). A parameter's coverage is the fraction of replicates whose interval holds the
truth (target ≥ 85 % for nominal 95 %); an open end counts as reaching the search box. Every
replicate is printed as one JSON line when done, so a partial run still counts what it reached.

`--stand-in`: the statistics of the method, not of the simulator. The curves and the fits use
the closed-form stand-in `jaxspread.inference.example.ClosedForm` (as benchmarks/population_coverage.py
does: it replaces `jaxspread.inference.problem.make_simulator`), whose contact area depends on s0 and
σ_prot,max only, so those two are fitted (model name "protrusive", save grid dt = 1 s); the
truth is sampled from `closed_form_area` on a 0.1 s grid. Its loss is smooth and a replicate
takes seconds, so the coverage it measures is that of the profile intervals themselves.

    python benchmarks/coverage.py [--replicates 20] [--n-free 8] [--starts 8] [--json]
    python benchmarks/coverage.py --stand-in --replicates 60
    python benchmarks/coverage.py --quick          # 1 replicate, 1 density, short curves
"""

from __future__ import annotations

import argparse
import json
import math
import time

import jax
import numpy as np

TRUTH = {"s0": 0.7, "t0": 50.0, "sigma_prot_max": 3200.0}
STAND_IN_TRUTH = {"s0": 0.7, "sigma_prot_max": 3200.0}  # ClosedForm depends on these two only
OFF = {"s0": 1.3, "t0": 0.7, "sigma_prot_max": 1.3}  # the start, relative to the truth


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--replicates", type=int, default=20)
    parser.add_argument("--n-free", type=int, default=8)
    parser.add_argument("--starts", type=int, default=8)
    parser.add_argument("--t-end", type=float, default=120.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--densities", default="300,3000", help="IgG densities (µm⁻²), comma-separated")
    parser.add_argument("--relative", type=float, default=0.03,
                        help="relative part r of the noise σ² = 0.5² + (r·A)² (data and fit)")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--stand-in", action="store_true",
                        help="the closed-form stand-in jaxspread.inference.example.ClosedForm instead of the discrete model")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON line too")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)

    import jaxspread.inference.problem
    from jaxspread.inference import ErrorModel, FitProblem, MultiStart, fit
    from jaxspread.inference.example import ClosedForm, closed_form_area, noisy_curves, true_areas
    from jaxspread import Config, Params, get_model

    densities = (300.0,) if args.quick else tuple(float(d) for d in args.densities.split(","))
    replicates = 1 if args.quick else args.replicates
    t_end = 50.0 if args.quick else args.t_end
    config = Config(n_free=args.n_free, n_disk=max(args.n_free // 2, 4))
    errors = ErrorModel(absolute=0.5, relative=args.relative)
    if args.stand_in:
        jaxspread.inference.problem.make_simulator = lambda model, config, **options: ClosedForm  # the stand-in (docstring)
        true_values = STAND_IN_TRUTH
        t = np.arange(0.0, t_end + 0.05, 0.1)  # fine, so that noisy_curves' linear interpolation is exact enough
        areas = {rho: np.asarray(closed_form_area(true_values["s0"], true_values["sigma_prot_max"], rho, t))
                 for rho in densities}
        model, dt, what = "protrusive", 1.0, "closed-form stand-in (jaxspread.inference.example.ClosedForm)"
    else:
        true_values = TRUTH
        t, areas = true_areas(Params(**TRUTH), densities, config, t_end)
        model, dt, what = get_model("discrete"), 2.0, f"discrete model, {args.n_free} elements"
    start = Params(**{n: v * OFF[n] for n, v in true_values.items()})
    names = list(true_values) + ["s0*sigma_prot_max"]
    truth = {**true_values, "s0*sigma_prot_max": true_values["s0"] * true_values["sigma_prot_max"]}
    rows = []
    for k in range(replicates):
        data, _ = noisy_curves(t, areas, errors, args.seed + k, t_end - 10.0)
        problem = FitProblem(data, model, tuple(true_values), start=start, config=config, errors=errors, dt=dt)
        t0 = time.perf_counter()
        result = fit(problem, search=MultiStart(starts=2 if args.quick else args.starts, polish=1 if args.quick else 2),
                     progress=False)
        intervals = {**result.intervals, **{n: tuple(c["interval"]) for n, c in result.combinations.items()}}
        opened = {**result.intervals_open, **{n: tuple(c["open"]) for n, c in result.combinations.items()}}
        ends = {**result.interval_ends, **{n: tuple(c.get("ends", ())) for n, c in result.combinations.items()}}
        row = {"replicate": k, "seconds": time.perf_counter() - t0, "loss": result.loss, "outcome": result.outcome,
               "residual_variance": result.residual_variance, "values": result.values,
               "intervals": {n: list(v) for n, v in intervals.items()},
               "open": {n: list(v) for n, v in opened.items()}, "ends": {n: list(v) for n, v in ends.items()},
               "checks": result.checks, "restarts": result.restarts, "reweighting": result.reweighting,
               "covered": {n: bool(intervals[n][0] <= truth[n] <= intervals[n][1]) for n in intervals}}
        rows.append(row)
        print(json.dumps(row), flush=True)
    n_rows = len(rows)
    print(f"\n{n_rows} replicates, {what}, {len(densities)} densities, start 30 % off, {args.starts} starts")
    print(f"{'parameter':>18} {'coverage':>9} {'± se':>6} {'open':>5} {'not closed':>11} {'median width / truth':>21} "
          f"{'mean z':>7} {'sd z':>5}")
    summary = {}
    for n in names:
        got = [r for r in rows if n in r["covered"]]
        if not got:
            continue
        cover = float(np.mean([r["covered"][n] for r in got]))
        se = float(np.sqrt(cover * (1.0 - cover) / len(got))) if len(got) > 1 else float("nan")
        n_open = sum(any(r["open"][n]) for r in got)
        not_closed = sum(any(e != "closed" for e in r["ends"].get(n, ())) for r in got)
        width = float(np.median([(r["intervals"][n][1] - r["intervals"][n][0]) / truth[n] for r in got]))
        # The error in units of the interval's own standard error (log units, half-width/1.96):
        # mean ≈ 0 ± 1/√replicates and sd ≈ 1 where the intervals are right; a mean off 0 is a bias.
        z = [math.log(_value(r, n) / truth[n]) / (math.log(r["intervals"][n][1] / r["intervals"][n][0]) / (2 * 1.96))
             for r in got]
        summary[n] = {"coverage": cover, "se": se, "open": n_open, "not_closed": not_closed,
                      "median_relative_width": width, "mean_z": float(np.mean(z)),
                      "sd_z": float(np.std(z, ddof=1)) if len(z) > 1 else float("nan"), "replicates": len(got)}
        print(f"{n:>18} {cover:9.3f} {se:6.3f} {n_open:5d} {not_closed:11d} {width:21.3f} "
              f"{summary[n]['mean_z']:7.3f} {summary[n]['sd_z']:5.2f}")
    outcomes = {o: sum(r["outcome"] == o for r in rows) for o in sorted({r["outcome"] for r in rows})}
    failed = {c: sum(c in r["checks"] for r in rows) for c in sorted({c for r in rows for c in r["checks"]})}
    summary["fits"] = {"outcomes": outcomes, "checks_failed": failed, "restarts": sum(r["restarts"] for r in rows),
                       "median_seconds": float(np.median([r["seconds"] for r in rows])),
                       "mean_residual_variance": float(np.mean([r["residual_variance"] for r in rows]))}
    fits = summary["fits"]
    print(f"outcomes {outcomes}; failed checks {failed or 'none'}; restarts {fits['restarts']}; "
          f"mean s² {fits['mean_residual_variance']:.3f}; median {fits['median_seconds']:.1f} s a fit")
    if args.json:
        print(json.dumps(summary))


def _value(row, name):
    """The fitted value of a parameter or of a product of them ("a*b")."""
    return math.prod(row["values"][f] for f in name.split("*"))


if __name__ == "__main__":
    main()
