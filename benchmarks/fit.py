"""Which derivatives the local fit should use: finite differences, forward-mode or reverse-mode AD.

    python benchmarks/fit.py [--densities 2] [--n-free 12] [--cells 1] [--off 0.4] [--quick] [--json]

On the bundled example data (`--cells` per density at the first `--densities` densities), from a
start `--off` (40 %) off in every parameter (s0 and σ_prot,max up, t0 down), one local fit each
(`MultiStart(starts=1)`, no intervals, onsets from the start's own screening):

- Levenberg–Marquardt with finite-difference Jacobians (`FiniteDifferences`, the default: the
  p perturbed runs in the batch of the base run);
- Levenberg–Marquardt with forward-mode AD Jacobians (`ForwardMode`: `jax.jacfwd`, p tangents);
- optax Adam then L-BFGS with reverse-mode gradients (`OptaxSolver`, checkpointed scan).

Prints the final loss (and its ratio to the finite-difference fit's), the outcome, iterations and
wall time including compilation, as a table and a JSON line. The targets: both AD variants within
1 % of the finite-difference optimum in loss; the default is what is faster and at least as robust.
`--quick`: one density, one cell's first 12 frames, 8 elements, 2 iterations each (a smoke run).
"""

import argparse
import dataclasses
import json
import time

import jax


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--densities", type=int, default=2)
    ap.add_argument("--cells", type=int, default=1, help="cells per density")
    ap.add_argument("--n-free", type=int, default=12)
    ap.add_argument("--off", type=float, default=0.4, help="relative offset of the start from the defaults")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    from jaxspread.inference import (Curve, CurveSet, FitProblem, ForwardMode, LevenbergMarquardt, MultiStart,
                                     OptaxSolver, example_data_path, fit, load_curves)
    from jaxspread import Config, Params

    data = load_curves(example_data_path())
    n_dens, n_cells, n_free = (1, 1, 8) if args.quick else (args.densities, args.cells, args.n_free)
    chosen = []
    for d in data.densities[:n_dens]:
        chosen += [c for c in data if c.density == d][:n_cells]
    if args.quick:
        chosen = [Curve(c.cell_id, c.density, c.t[:12], c.area[:12]) for c in chosen]
    curves = CurveSet(tuple(chosen))
    base = Params()
    f = 1.0 + args.off
    start = base.replace(s0=base.s0 * f, sigma_prot_max=base.sigma_prot_max * f, t0=base.t0 / f)
    problem = FitProblem(curves, "discrete", ("s0", "t0", "sigma_prot_max"), start=start,
                         config=Config(n_free=n_free, n_disk=max(n_free // 2, 4)))
    iters = 2 if args.quick else 30
    variants = {
        "LM, finite differences": (problem, LevenbergMarquardt(max_iter=iters)),
        "LM, forward-mode AD": (dataclasses.replace(problem, jacobian=ForwardMode()), LevenbergMarquardt(max_iter=iters)),
        "optax Adam + L-BFGS, reverse-mode AD": (problem, OptaxSolver(max_iter=iters if args.quick else 150)),
    }
    rows = {}
    for name, (p, solver) in variants.items():
        print(f"--- {name}", flush=True)
        t = time.perf_counter()
        result = fit(p, solver=solver, search=MultiStart(starts=1, polish=1), intervals=None, progress=True)
        rows[name] = {"loss": result.loss, "outcome": result.outcome, "iterations": result.iterations,
                      "seconds": time.perf_counter() - t, "values": result.values}
    ref = rows["LM, finite differences"]["loss"]
    print(f"\ndiscrete model, {len(curves)} curves at {n_dens} densities, {n_free} elements, start {args.off:.0%} off")
    print(f"{'local fit':40s} {'loss':>12s} {'/ FD':>7s} {'outcome':>10s} {'iter':>5s} {'wall s':>8s}")
    for name, r in rows.items():
        print(f"{name:40s} {r['loss']:12.6g} {r['loss'] / ref:7.4f} {r['outcome']:>10s} {r['iterations']:5d} "
              f"{r['seconds']:8.0f}")
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
