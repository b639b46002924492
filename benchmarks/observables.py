"""How much do the cell's surface area and height narrow t0's interval? Profiles on synthetic data.

    python benchmarks/observables.py [--model discrete] [--n-free 8] [--densities 300,3000]
                                     [--duration 200] [--seed 0] [--json PATH] [--quick]

After the contact area stops growing, the protrusion decays with t0 while the cell's area,
tension and height relax on the viscous time µR/τ: observables that see the relaxation should
constrain t0 where the contact area's plateau does not. One synthetic cell per density
(`jaxspread.inference.example.true_series`, s0 = 0.8 µm, t0 = 66 s, σ_prot,max = 3529 Pa, simulated at the
fit's own resolution, so there is no model error), frames every 2 s for `--duration` s with
the default noise of each observable (`jaxspread.inference.ErrorModel()`, `jaxspread.inference.OBSERVABLE_ERRORS`),
all drawn once. The same curves are then fitted (s0, t0, σ_prot,max and the onsets; a local fit
from the truth) with the contact area only, plus the cell area, plus the height, and plus both,
and t0 profiled (`Profiles(names=("t0",))`). Prints each 95 % interval, its width relative to
t0 and the narrowing against the contact area alone; `--quick`: 6 + 4 elements, one density, 60 s.
"""

import argparse
import json
import time

import jax

TRUTH = {"s0": 0.8, "t0": 66.0, "sigma_prot_max": 3529.0}
SETS = {"contact area": (), "+ cell area": ("cell_area",), "+ cell height": ("cell_height",),
        "+ both": ("cell_area", "cell_height")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="discrete")
    ap.add_argument("--n-free", type=int, default=8)
    ap.add_argument("--densities", default="300,3000")
    ap.add_argument("--duration", type=float, default=200.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    from jaxspread.inference import (OBSERVABLE_ERRORS, ErrorModel, FitProblem, LevenbergMarquardt, MultiStart,
                                     Profiles, fit)
    from jaxspread.inference.example import noisy_curves, true_series
    from jaxspread import Config, Params

    n_free = 6 if args.quick else args.n_free
    densities = (3000.0,) if args.quick else tuple(float(d) for d in args.densities.split(","))
    duration = 60.0 if args.quick else args.duration
    config = Config(n_free=n_free, n_disk=max(n_free // 2, 4))
    truth = Params(mu=1660.0, **TRUTH)
    t, series = true_series(truth, densities, config, duration + 10.0, args.model)
    areas = {rho: s["contact_area"] for rho, s in series.items()}
    observed = {rho: {n: s[n] for n in ("cell_area", "cell_height")} for rho, s in series.items()}
    errors = ErrorModel()
    curves, onsets = noisy_curves(t, areas, errors, args.seed, duration, observed=observed)
    solver = LevenbergMarquardt(max_iter=2 if args.quick else 20)
    profiles = Profiles(names=("t0",), combinations=False, max_points=2 if args.quick else 6)
    rows = {}
    for label, names in SETS.items():
        problem = FitProblem(curves, args.model, tuple(TRUTH), start=truth, config=config, errors=errors,
                             observables={n: OBSERVABLE_ERRORS[n] for n in names})
        t0 = time.perf_counter()
        result = fit(problem, solver=solver, search=MultiStart(starts=1, polish=1), intervals=profiles,
                     progress=False)
        lo, hi = result.intervals["t0"]
        rows[label] = {"t0": result.values["t0"], "interval": [lo, hi], "open": list(result.intervals_open["t0"]),
                       "width_rel": (hi - lo) / TRUTH["t0"], "chi2_per_point": 2 * result.loss / result.n_data,
                       "n_data": result.n_data, "outcome": result.outcome, "seconds": time.perf_counter() - t0,
                       "profile": result.profiles.get("t0")}
        print(json.dumps({label: {k: v for k, v in rows[label].items() if k != "profile"}}), flush=True)
    base = rows["contact area"]["width_rel"]
    print(f"\nt0 = {TRUTH['t0']} s; {len(densities)} cell(s), {n_free} + {max(n_free // 2, 4)} elements, "
          f"{duration:g} s of frames, {args.model} model")
    print(f"{'observables':<16}{'t0 (s)':>9}{'95 % interval (s)':>24}{'width / t0':>12}{'narrowing':>11}{'χ²/n':>7}")
    for label, r in rows.items():
        lo, hi = r["interval"]
        text = f"[{'<' if r['open'][0] else ''}{lo:.4g}, {'>' if r['open'][1] else ''}{hi:.4g}]"
        print(f"{label:<16}{r['t0']:>9.4g}{text:>24}{r['width_rel']:>12.3f}{base / r['width_rel']:>10.2f}×"
              f"{r['chi2_per_point']:>7.3g}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"truth": TRUTH, "onsets": onsets, "densities": densities, "n_free": n_free,
                       "duration": duration, "rows": rows}, f, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else float(o))


if __name__ == "__main__":
    main()
