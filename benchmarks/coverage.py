"""Coverage of the 95 % profile-likelihood intervals of `fitting.fit`, on synthetic replicates.

The discrete model is simulated once at known (s0, t0, σ_prot,max) at two ligand densities;
each replicate draws new measurement noise (σ² = a² + (r·A)², the fit's own error model) and
new time origins, and is fitted with the defaults (global search from a start 30 % off, local
polish, profiles). A parameter's coverage is the fraction of replicates whose interval holds the
truth (target ≥ 85 % for nominal 95 %); an open end counts as reaching the search box. Every
replicate is printed as one JSON line when done, so a partial run still counts what it reached.

    python benchmarks/coverage.py [--replicates 20] [--n-free 8] [--starts 8] [--json]
    python benchmarks/coverage.py --quick          # 1 replicate, 1 density, short curves
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import numpy as np

TRUTH = {"s0": 0.7, "t0": 50.0, "sigma_prot_max": 3200.0}
OFF = {"s0": 1.3, "t0": 0.7, "sigma_prot_max": 1.3}  # the start, relative to the truth


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--replicates", type=int, default=20)
    parser.add_argument("--n-free", type=int, default=8)
    parser.add_argument("--starts", type=int, default=8)
    parser.add_argument("--t-end", type=float, default=120.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON line too")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)

    from fitting import ErrorModel, FitProblem, MultiStart, fit
    from fitting.example import noisy_curves, true_areas
    from jaxspread import Config, Params, get_model

    densities = (300.0,) if args.quick else (300.0, 3000.0)
    replicates = 1 if args.quick else args.replicates
    t_end = 50.0 if args.quick else args.t_end
    config = Config(n_free=args.n_free, n_disk=max(args.n_free // 2, 4))
    errors = ErrorModel(absolute=0.5, relative=0.03)
    t, areas = true_areas(Params(**TRUTH), densities, config, t_end)
    start = Params(**{n: v * OFF[n] for n, v in TRUTH.items()})
    names = list(TRUTH) + ["s0*sigma_prot_max"]
    truth = {**TRUTH, "s0*sigma_prot_max": TRUTH["s0"] * TRUTH["sigma_prot_max"]}
    rows = []
    for k in range(replicates):
        data, _ = noisy_curves(t, areas, errors, args.seed + k, t_end - 10.0)
        problem = FitProblem(data, get_model("discrete"), tuple(TRUTH), start=start, config=config, errors=errors)
        t0 = time.perf_counter()
        result = fit(problem, search=MultiStart(starts=2 if args.quick else args.starts, polish=1 if args.quick else 2),
                     progress=False)
        intervals = {**result.intervals, **{n: tuple(c["interval"]) for n, c in result.combinations.items()}}
        opened = {**result.intervals_open, **{n: tuple(c["open"]) for n, c in result.combinations.items()}}
        row = {"replicate": k, "seconds": time.perf_counter() - t0, "loss": result.loss, "outcome": result.outcome,
               "values": result.values, "intervals": {n: list(v) for n, v in intervals.items()},
               "open": {n: list(v) for n, v in opened.items()},
               "covered": {n: bool(intervals[n][0] <= truth[n] <= intervals[n][1]) for n in intervals}}
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(f"\n{len(rows)} replicates, discrete model, {len(densities)} densities, {args.n_free} elements, "
          f"start 30 % off, {args.starts} starts")
    print(f"{'parameter':>18} {'coverage':>9} {'open':>5} {'median width / truth':>21}")
    summary = {}
    for n in names:
        got = [r for r in rows if n in r["covered"]]
        if not got:
            continue
        cover = float(np.mean([r["covered"][n] for r in got]))
        n_open = sum(any(r["open"][n]) for r in got)
        width = float(np.median([(r["intervals"][n][1] - r["intervals"][n][0]) / truth[n] for r in got]))
        summary[n] = {"coverage": cover, "open": n_open, "median_relative_width": width, "replicates": len(got)}
        print(f"{n:>18} {cover:9.2f} {n_open:5d} {width:21.3f}")
    if args.json:
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
