"""Does the global search find the optimum from a poor start? The issue's test, at a chosen size.

    python benchmarks/global_search.py [--densities 300,3000] [--n-free 8] [--t-end 120] [--off 0.4]
                                       [--starts 16] [--seeds 1] [--json] [--quick]

Synthetic curves of the discrete model at known (s0, t0, σ_prot,max) (`jaxspread.inference.example`), then
three fits without intervals: the default global search (`MultiStart(starts)`) from a start
`--off` off in every parameter (s0 and σ_prot,max up, t0 down); a local fit from the same start
(`MultiStart(starts=1)`, what `fit` did before the search); and a local fit from the truth. The
target: the global search's loss within 0.5 % of the fit from the truth. Prints a table and JSON.
"""

import argparse
import json
import time

import jax

TRUTH = {"s0": 0.7, "t0": 50.0, "sigma_prot_max": 3200.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--densities", default="300,3000")
    ap.add_argument("--n-free", type=int, default=8)
    ap.add_argument("--t-end", type=float, default=120.0)
    ap.add_argument("--off", type=float, default=0.4)
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=1, help="noise realisations")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    from jaxspread.inference import ErrorModel, FitProblem, LevenbergMarquardt, MultiStart, fit
    from jaxspread.inference.example import noisy_curves, true_areas
    from jaxspread import Config, Params

    densities = (300.0,) if args.quick else tuple(float(d) for d in args.densities.split(","))
    t_end, starts = (40.0, 2) if args.quick else (args.t_end, args.starts)
    config = Config(n_free=args.n_free, n_disk=max(args.n_free // 2, 4))
    errors = ErrorModel(absolute=0.5, relative=0.03)
    f = 1.0 + args.off
    poor = {"s0": TRUTH["s0"] * f, "t0": TRUTH["t0"] / f, "sigma_prot_max": TRUTH["sigma_prot_max"] * f}
    t, areas = true_areas(Params(**TRUTH), densities, config, t_end)
    solver = LevenbergMarquardt(max_iter=2 if args.quick else 30)
    rows = []
    for seed in range(1 if args.quick else args.seeds):
        data, _ = noisy_curves(t, areas, errors, seed, t_end - 10.0)
        row = {"seed": seed}
        for name, start, search in (("global search from the poor start", poor, MultiStart(starts=starts)),
                                    ("local fit from the poor start", poor, MultiStart(starts=1, polish=1)),
                                    ("local fit from the truth", TRUTH, MultiStart(starts=1, polish=1))):
            problem = FitProblem(data, "discrete", tuple(TRUTH), start=Params(**start), config=config, errors=errors)
            t0 = time.perf_counter()
            r = fit(problem, solver=solver, search=search, intervals=None, progress=False)
            row[name] = {"loss": r.loss, "outcome": r.outcome, "seconds": time.perf_counter() - t0,
                         "values": r.values, "optima": [o["loss"] for o in r.optima]}
            print(json.dumps({"seed": seed, name: row[name]}), flush=True)
        rows.append(row)
    print(f"\ndiscrete model at {', '.join(f'{d:g}' for d in densities)} µm⁻², {args.n_free} elements, "
          f"curves of {t_end - 4:.0f} s, start {args.off:.0%} off, {starts} starts")
    print(f"{'seed':>4} {'fit':36s} {'loss':>10s} {'/ truth fit':>11s} {'outcome':>10s} {'wall s':>7s}")
    for row in rows:
        ref = row["local fit from the truth"]["loss"]
        for name, r in row.items():
            if name != "seed":
                print(f"{row['seed']:4d} {name:36s} {r['loss']:10.4g} {r['loss'] / ref:11.4f} {r['outcome']:>10s} "
                      f"{r['seconds']:7.0f}")
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
