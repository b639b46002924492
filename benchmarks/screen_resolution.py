"""Does the global search's ranking of its starts survive a coarser screen (`MultiStart.screen_n_free`)?

    python benchmarks/screen_resolution.py [--starts 16] [--polish 2] [--n-free 12] [--coarse 8]
                                           [--json] [--quick]

The bundled example (`jaxspread demo`'s data, discrete model, s0, t0, σ_prot,max free) is
screened twice with the same design: at the fit's resolution (`--n-free`, the demo's 12 + 6) and
at `--coarse` elements. Prints both losses per start, the Spearman rank correlation of the
starts that ran at both, whether the `--polish` starts each screen picks are the same, and each
screen's compile and run seconds with the load average (a timing counts only on a quiet machine).
`--quick`: 4 starts on the 100 µm⁻² curves only, 8 against 6 elements.
"""

import argparse
import json
import os
import time

import jax
import numpy as np


def screen(problem, search):
    """The screen of `search` on `search.screen_problem(problem)`, as `fit` runs it."""
    from jaxspread.inference.fitter import _distinct_best, prepare
    from jaxspread.inference.search import data_half_rise

    problem = search.screen_problem(problem)
    objective = prepare(problem, scale=search.budget_scale)
    t = time.perf_counter()
    result = search.screen(objective, search.design(problem), data_half_rise(problem), progress=False)
    wall = time.perf_counter() - t
    return {"n_free": problem.config.n_free, "loss": [float(v) for v in result.loss],
            "picks": [int(i) for i in _distinct_best(result, search.polish)],
            "compile_s": round(objective.compile_seconds, 1), "run_s": round(wall - objective.compile_seconds, 1)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--polish", type=int, default=2)
    ap.add_argument("--n-free", type=int, default=12)
    ap.add_argument("--coarse", type=int, default=8)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)
    from scipy.stats import spearmanr

    from jaxspread import Config, Params, get_model
    from jaxspread.inference import CurveSet, FitProblem, MultiStart, load_curves
    from jaxspread.inference.example import example_data_path

    curves = load_curves(example_data_path())
    if args.quick:
        curves = CurveSet(tuple(c for c in curves if c.density == 100.0))
        args.starts, args.polish, args.n_free, args.coarse = 4, 1, 8, 6
    model = get_model("discrete")
    problem = FitProblem(curves, model, ("s0", "t0", "sigma_prot_max"), start=Params(mu=model.viscosity),
                         config=Config(n_free=args.n_free, n_disk=max(args.n_free // 2, 4)))
    load = os.getloadavg()[0]
    fine, coarse = (screen(problem, MultiStart(starts=args.starts, polish=args.polish, screen_n_free=n))
                    for n in (None, args.coarse))
    a, b = np.asarray(fine["loss"]), np.asarray(coarse["loss"])
    both = np.isfinite(a) & np.isfinite(b)
    rho = float(spearmanr(a[both], b[both]).correlation) if both.sum() > 2 else float("nan")
    print(f"{'start':>5} {'loss at ' + str(args.n_free):>14} {'loss at ' + str(args.coarse):>14}")
    for i, (x, y) in enumerate(zip(a, b)):
        print(f"{i:5d} {x:14.6g} {y:14.6g}")
    for r in (fine, coarse):
        print(f"{r['n_free']} elements: picks {r['picks']}, compile {r['compile_s']} s, run {r['run_s']} s")
    same = sorted(fine["picks"]) == sorted(coarse["picks"])
    print(f"Spearman ρ over the {int(both.sum())} starts that ran at both: {rho:.3f}; the same "
          f"{args.polish} picked: {same}; load average {load:.2f} → {os.getloadavg()[0]:.2f}")
    if args.json:
        print(json.dumps({"fine": fine, "coarse": coarse, "spearman": rho, "same_picks": same,
                          "load_before": round(load, 2), "load_after": round(os.getloadavg()[0], 2)}))


if __name__ == "__main__":
    main()
