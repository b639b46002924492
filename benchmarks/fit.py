"""Cost of the fit's loss + gradient relative to a forward evaluation, and the demo fit's wall time.

    python benchmarks/fit.py [--densities 4] [--n-free 16] [--skip-demo] [--quick]

One batch = the discrete model at `--densities` ligand densities (one `vmap`), 200 s, on the
bundled example data's first cells per density. Measured in one run (after compilation, best of
3): forward (residuals); residuals + Jacobian by finite differences (the default
`FiniteDifferences`: the 3 perturbed runs in the same `vmap`, what Levenberg–Marquardt uses);
loss + gradient by reverse mode (`jax.value_and_grad`, checkpointed scan); residuals + Jacobian
by forward mode (`ForwardMode`, 3 tangents).
Peak memory is XLA's compiled estimate (arguments + outputs + temporaries). Prints a table and
a JSON line. `--quick` (smoke test): one density, 8 elements, each curve's first 10 frames, one
timed call, and a 2-iteration demo fit on those curves.
"""

import argparse
import dataclasses
import json
import time

import jax
import jax.numpy as jnp

from fitting import Curve, CurveSet, FitProblem, ForwardMode, example_data_path, fit, load_curves
from fitting.fitter import Objective, _start, initial_onsets
from fitting.solvers import LevenbergMarquardt


def _measure(f, x, *args, repeat=3):
    """Best-of-`repeat` wall time after compilation, and XLA's peak-memory estimate in MiB."""
    compiled = f.lower(x, *args).compile()
    jax.block_until_ready(compiled(x, *args))
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(compiled(x, *args))
        times.append(time.perf_counter() - t)
    m = compiled.memory_analysis()
    mem = float("nan") if m is None else (m.argument_size_in_bytes + m.output_size_in_bytes
                                          + m.temp_size_in_bytes) / 2**20
    return min(times), mem


def main():
    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--densities", type=int, help="ligand densities in the batch; 4, quick 1")
    ap.add_argument("--n-free", type=int, help="free-surface elements; 16, quick 8")
    ap.add_argument("--skip-demo", action="store_true")
    ap.add_argument("--quick", action="store_true", help="smoke run on tiny sizes (see the docstring)")
    args = ap.parse_args()
    args.densities = args.densities or (1 if args.quick else 4)
    args.n_free = args.n_free or (8 if args.quick else 16)
    repeat = 1 if args.quick else 3
    from jaxspread import Config

    data = load_curves(example_data_path())
    if args.quick:
        first = [next(c for c in data if c.density == d) for d in data.densities[: args.densities]]
        data = CurveSet(tuple(Curve(c.cell_id, c.density, c.t[:10], c.area[:10]) for c in first))
    dens = data.densities[: args.densities]
    curves = CurveSet(tuple(next(c for c in data if c.density == d) for d in dens))
    problem = FitProblem(curves, "discrete", ("s0", "t0", "sigma_prot_max"),
                         config=Config(n_free=args.n_free, n_disk=args.n_free // 2))
    t_half, steps = _start(problem)
    onsets = initial_onsets(problem, t_half)
    obj = Objective(problem, onsets, int(1.5 * steps) + 100)
    x = jnp.asarray(problem.pack(problem.start, onsets))
    res, fd_jac, vg = obj._build()
    forward_mode = dataclasses.replace(problem, jacobian=ForwardMode())
    _, ad_jac, _ = Objective(forward_mode, onsets, obj.max_steps)._build()
    step = jnp.asarray(problem.jacobian.step)
    rows = {
        "forward (residuals)": (res,),
        "residuals + Jacobian, finite differences": (fd_jac, step),
        "loss + gradient, reverse": (vg,),
        "residuals + Jacobian, forward (3 tangents)": (ad_jac, step),
    }
    rows = {name: _measure(f, x, *args, repeat=repeat) for name, (f, *args) in rows.items()}
    base = rows["forward (residuals)"][0]
    print(f"discrete model, {len(dens)} densities in one vmap, scan of {obj.max_steps} steps, "
          f"{args.n_free} elements, grid to {float(obj.t_grid[-1]):.0f} s")
    print(f"{'evaluation':46s} {'time (s)':>9s} {'× forward':>10s} {'peak MiB':>9s}")
    out = {}
    for name, (t, mem) in rows.items():
        print(f"{name:46s} {t:9.2f} {t / base:10.2f} {mem:9.1f}")
        out[name] = {"seconds": t, "ratio": t / base, "peak_MiB": mem}
    if not args.skip_demo:
        problem = FitProblem(data, "discrete", ("s0", "t0", "sigma_prot_max"),
                             config=Config(n_free=args.n_free, n_disk=args.n_free // 2))
        solver = LevenbergMarquardt(max_iter=2) if args.quick else LevenbergMarquardt()
        t = time.perf_counter()
        result = fit(problem, solver, progress=True)
        out["demo_fit_seconds"] = time.perf_counter() - t
        out["demo_fit_iterations"] = result.iterations
        print(f"demo fit (all {len(data)} cells, {len(data.densities)} densities): "
              f"{out['demo_fit_seconds']:.0f} s, {result.iterations} iterations, {result.message}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
