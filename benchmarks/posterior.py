"""Profile intervals against NUTS credible intervals on one synthetic set, and the posterior's cost.

    python benchmarks/posterior.py [--model discrete] [--n-free 8] [--t-end 150] [--chains 4]
                                   [--warmup 500] [--samples 500] [--gradient forward]
                                   [--out DIR] [--json PATH] [--quick] [--stand-in] [--rescale]

Synthetic curves of one cell (s0 = 0.7 µm, t0 = 50 s, σ_prot,max = 3200 Pa) at four IgG
densities (100, 300, 1000, 3000 µm⁻²), simulated at the fit's own `Config(n_free, n_disk =
max(n_free // 2, 4))` (so no discretisation error between data and model), every 2 s for
t_end − 10 s with the noise of ErrorModel(0.5, 0.03) (the fit's error model, so s² ≈ 1) and
onsets uniform in 15–40 s (`jaxspread.inference.example.true_areas`, `noisy_curves`, seed 0). Then:

1. `jaxspread.inference.fit` from the truth (`MultiStart(starts=1, polish=1)`: a local fit, as the global
   search is not what is compared) with its 95 % profile-likelihood intervals (`Profiles()`);
2. `jaxspread.inference.sample_posterior` from that fit (chains around its optimum, its Gauss–Newton
   covariance as the first mass matrix): the same likelihood, flat priors in log units.

Prints per parameter the profile interval, the 95 % equal-tailed credible interval, the
posterior mean, R-hat and bulk/tail ESS; then the cost: wall times (compilation included),
leapfrog gradients, batched gradients (one `vmap` over the chains) and seconds per batch.
`--out` saves the posterior (posterior.nc, summary.json, trace.png, pair.png); `--json PATH`
writes the numbers. `--quick`: 2 densities, 40 s curves, 4 + 4 elements, no profiles, 2 chains
of 6 + 4 iterations (a smoke run).

`--stand-in`: the statistics of the method, not of the simulator: the closed-form stand-in
`jaxspread.inference.example.ClosedForm` replaces `jaxspread.inference.problem.make_simulator` (as in
benchmarks/population_coverage.py) for the data and the fit; it depends on s0 and σ_prot,max
only, so those two are free (model name "protrusive", save grid dt = 1 s), and the truth is
sampled from `closed_form_area` on a 0.1 s grid. Its loss is smooth and nearly quadratic in log
units, so with flat priors there the credible and profile intervals should nearly agree.
`--rescale`: σ_obs × √s² of the fit (`Posterior.error_scale`), the footing of the profile
intervals, which rescale Δχ² by s²; without it the posterior takes the `ErrorModel` as known.
"""

import argparse
import json
import math
import time

import jax

TRUTH = {"s0": 0.7, "t0": 50.0, "sigma_prot_max": 3200.0}
STAND_IN_TRUTH = {"s0": 0.7, "sigma_prot_max": 3200.0}  # ClosedForm depends on these two only
DENSITIES = (100.0, 300.0, 1000.0, 3000.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="discrete")
    ap.add_argument("--n-free", type=int, default=8)
    ap.add_argument("--t-end", type=float, default=150.0)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--warmup", type=int, default=500)
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--gradient", default="forward", choices=("forward", "reverse"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="folder for posterior.nc, summary.json, trace.png, pair.png")
    ap.add_argument("--json", help="write the numbers to this file")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--stand-in", action="store_true",
                    help="the closed-form stand-in jaxspread.inference.example.ClosedForm instead of the simulator")
    ap.add_argument("--rescale", action="store_true", help="σ_obs × √s² of the fit, as the profile intervals")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    try:
        import arviz  # noqa: F401
        import blackjax  # noqa: F401
    except ImportError:
        print("the posterior needs blackjax and arviz (pip install -e '.[posterior]'); skipped")
        return

    from jaxspread.inference import ErrorModel, FitProblem, MultiStart, Posterior, Profiles, fit, sample_posterior
    from jaxspread.inference.example import noisy_curves, true_areas
    from jaxspread import Config, Params

    quick = args.quick
    n_free, t_end = (4, 40.0) if quick else (args.n_free, args.t_end)
    densities = (300.0, 3000.0) if quick else DENSITIES
    config = Config(n_free=n_free, n_disk=max(n_free // 2, 4))
    errors = ErrorModel(absolute=0.5, relative=0.03)
    if args.stand_in:
        import numpy as np

        import jaxspread.inference.problem
        from jaxspread.inference.example import ClosedForm, closed_form_area

        jaxspread.inference.problem.make_simulator = lambda model, config, **options: ClosedForm  # the stand-in (docstring)
        truth, model, dt = STAND_IN_TRUTH, "protrusive", 1.0
        t = np.arange(0.0, t_end + 0.05, 0.1)  # fine, so that noisy_curves' linear interpolation is exact enough
        areas = {rho: np.asarray(closed_form_area(truth["s0"], truth["sigma_prot_max"], rho, t)) for rho in densities}
    else:
        truth, model, dt = TRUTH, args.model, 2.0
        t, areas = true_areas(Params(**TRUTH), densities, config, t_end, model=args.model)
    data, onsets = noisy_curves(t, areas, errors, args.seed, t_end - 10.0)
    problem = FitProblem(data, model, tuple(truth), start=Params(**truth), config=config, errors=errors, dt=dt)

    t0 = time.perf_counter()
    result = fit(problem, search=MultiStart(starts=1, polish=1), intervals=None if quick else Profiles(),
                 progress=True)
    fit_time = time.perf_counter() - t0
    scale = math.sqrt(result.residual_variance) if args.rescale else 1.0
    settings = (Posterior(chains=2, warmup=6, samples=4, chunk=5, seed=args.seed, gradient=args.gradient,
                          error_scale=scale) if quick
                else Posterior(chains=args.chains, warmup=args.warmup, samples=args.samples, seed=args.seed,
                               gradient=args.gradient, error_scale=scale))
    post = sample_posterior(problem, result, settings, progress=True)
    if args.out:
        from jaxspread.app.fit_output import save_posterior

        save_posterior(post, args.out)

    rows = {}
    for name in truth:
        s = post.summary[name]
        rows[name] = {"truth": truth[name], "fit": result.values[name],
                      "profile": list(result.intervals.get(name, (math.nan, math.nan))),
                      "profile_open": list(result.intervals_open.get(name, (False, False))),
                      "mean": s["mean"], "credible": [s["q2.5"], s["q97.5"]], "r_hat": s["r_hat"],
                      "ess_bulk": s["ess_bulk"], "ess_tail": s["ess_tail"]}
    cost = {"fit_s": fit_time, "posterior_s": post.wall_time, "warmup_s": post.warmup_time,
            "gradients": post.gradients, "batches": post.batches, "seconds_per_batch": post.seconds_per_batch,
            "divergences": post.divergences, "failures": post.failures, "step_size": post.step_size,
            "residual_variance": result.residual_variance, "max_steps": post.max_steps}
    onset_ess = min(post.summary[f"onset[{c}]"]["ess_bulk"] for c in post.cells)
    onset_rhat = max(post.summary[f"onset[{c}]"]["r_hat"] for c in post.cells)

    what = ("closed-form stand-in (jaxspread.inference.example.ClosedForm)" if args.stand_in
            else f"{args.model} model, {n_free} + {config.n_disk} elements")
    print(f"\n{what}, {len(densities)} curves "
          f"({', '.join(f'{d:g}' for d in densities)} µm⁻²) of {t_end - 4:.0f} s, {settings.chains} chains × "
          f"({settings.warmup} warm-up + {settings.samples}) iterations, {settings.gradient}-mode gradients")
    print(f"{'parameter':15s} {'truth':>8s} {'fit':>8s} {'profile 95 %':>21s} {'posterior mean':>14s} "
          f"{'credible 95 %':>21s} {'R-hat':>6s} {'ESS bulk':>8s} {'ESS tail':>8s}")
    for name, r in rows.items():
        lo, hi = r["profile"]
        mark = ["*" if o else "" for o in r["profile_open"]]
        profile = f"{lo:.4g}{mark[0]} – {hi:.4g}{mark[1]}"
        credible = f"{r['credible'][0]:.4g} – {r['credible'][1]:.4g}"
        print(f"{name:15s} {r['truth']:8.4g} {r['fit']:8.4g} {profile:>21s} {r['mean']:14.4g} {credible:>21s} "
              f"{r['r_hat']:6.3f} {r['ess_bulk']:8.0f} {r['ess_tail']:8.0f}")
    print(f"onsets: R-hat ≤ {onset_rhat:.3f}, bulk ESS ≥ {onset_ess:.0f};  fit's s² = {result.residual_variance:.3f}")
    print(f"cost: fit with profiles {fit_time:.0f} s; posterior {post.wall_time:.0f} s (warm-up {post.warmup_time:.0f} s, "
          f"compilation included), {post.gradients} leapfrog gradients in {post.batches} batches of "
          f"{settings.chains}: {post.seconds_per_batch:.3f} s per batch; {post.divergences} divergences, "
          f"failed runs {post.failures or 'none'}; step size {post.step_size:.3g}, scan of {post.max_steps} steps")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "cost": cost, "onsets_true": onsets,
                       "settings": {"model": model, "stand_in": args.stand_in, "error_scale": scale,
                                    "n_free": n_free, "n_disk": config.n_disk,
                                    "t_end": t_end, "densities": list(densities), "chains": settings.chains,
                                    "warmup": settings.warmup, "samples": settings.samples,
                                    "gradient": settings.gradient}}, f, indent=2)


if __name__ == "__main__":
    main()
