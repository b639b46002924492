"""The cost of one fit evaluation: the compiled simulator programs of `jaxspread.inference.Objective`.

On the bundled example (discrete model, 4 densities, the save grid of the fit), at the demo's
resolution (12 + 6 elements) unless `--n-free` is given: the compile time and the median wall
time of the single-set program (a solver's trial step: one run per density) and of the batch
program (the p perturbed sets of a finite-difference Jacobian's step, also the global search's
chunks), with the
steps the runs took and the scan length a `lax.scan` would have paid. Prints a table and the
load average; `--json PATH` also writes it.

With `--jacobian`, also the Levenberg–Marquardt Jacobian of the curves at the start by each
strategy of `jaxspread.inference.problem`: `FiniteDifferences` (the batch program: p sets per step) and
`ForwardMode` (`jax.jacfwd` through the while loop: its own program), with the largest relative
difference of their parameter columns (a 3 % secant against the pathwise derivative).

Usage::

    python benchmarks/objective.py [--n-free 12] [--repeats 3] [--jacobian] [--json PATH] [--quick]

`--quick`: 8 elements, one repeat (a smoke test).
"""

import argparse
import json
import os
import statistics
import sys
import time


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n-free", type=int, default=12)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--jacobian", action="store_true")
    p.add_argument("--json")
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    n_free, repeats = (8, 1) if args.quick else (args.n_free, args.repeats)

    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    from jaxspread.inference.data import load_curves
    from jaxspread.inference.example import example_data_path
    from jaxspread.inference.fitter import prepare
    from jaxspread.inference.problem import FitProblem
    from jaxspread.inference.search import MultiStart
    from jaxspread import Config, Params, get_model

    model = get_model("discrete")
    config = Config(n_free=n_free, n_disk=max(n_free // 2, 4))
    problem = FitProblem(load_curves(example_data_path()), model, ("s0", "t0", "sigma_prot_max"),
                         start=Params(mu=model.viscosity), config=config)
    objective = prepare(problem, scale=1.5)
    u = MultiStart(starts=1).design(problem)[0]  # the problem's start in fit units
    rows = []
    load = os.getloadavg()[0]
    for name, sets in (("single set", 1), (f"batch of {objective.batch}", objective.batch)):
        U = np.repeat(u[None], sets, axis=0)
        before = objective.compile_seconds
        walls = []
        for _ in range(repeats + 1):  # the first call compiles
            t0 = time.perf_counter()
            _, status, steps = objective.areas(U, grow=False)
            walls.append(time.perf_counter() - t0)
        rows.append({"program": name, "runs": int(np.size(status)),
                     "compile_s": round(objective.compile_seconds - before, 2),
                     "run_s": round(statistics.median(walls[1:]), 3), "max_steps_taken": int(np.max(steps)),
                     "scan_length": objective.max_steps, "all_ok": bool(np.all(status == 0))})
    if args.jacobian:
        rows += jacobian_rows(problem, objective, repeats)
    print(f"# discrete, bundled example, {n_free} + {max(n_free // 2, 4)} elements, {objective.t_grid.size} save "
          f"times; load average {load:.2f} → {os.getloadavg()[0]:.2f}; jax {jax.__version__}")
    print("| program | runs | compile (s) | run (s, median) | most steps taken | scan length |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['program']} | {r['runs']} | {r['compile_s']:.1f} | {r['run_s']:.2f} | {r['max_steps_taken']} | "
              f"{r['scan_length']} |" + (f" columns differ by ≤ {r['max_rel_diff']:.2g}" if "max_rel_diff" in r else ""))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "load": load, "n_free": n_free}, f, indent=2)
    return 0 if all(r["all_ok"] for r in rows) else 1


def jacobian_rows(problem, objective, repeats):
    """Compile and run time of one Jacobian by finite differences and by forward mode, at the start."""
    import dataclasses

    import numpy as np

    from jaxspread.inference.fitter import prepare
    from jaxspread.inference.problem import FiniteDifferences, ForwardMode
    from jaxspread.inference.search import MultiStart, data_half_rise

    start = MultiStart(starts=1)  # the problem's start, with its best onsets
    x = start.screen(objective, start.design(problem), data_half_rise(problem), progress=False).x[0]
    rows, columns = [], {}
    for strategy in (FiniteDifferences(), ForwardMode()):
        prob = dataclasses.replace(problem, jacobian=strategy)
        obj = prepare(prob, scale=1.5)
        walls = []
        for _ in range(repeats + 1):  # the first call compiles
            t0 = time.perf_counter()
            _, J = obj.jacobian_at(x, strategy.steps()[0])
            J = np.asarray(J)
            walls.append(time.perf_counter() - t0)
        columns[type(strategy).__name__] = J[:, :problem.n_free]
        rows.append({"program": f"Jacobian, {type(strategy).__name__}", "runs": int(np.size(obj.status)),
                     "compile_s": round(obj.compile_seconds, 2), "run_s": round(statistics.median(walls[1:]), 3),
                     "max_steps_taken": int(np.max(obj.steps)), "scan_length": obj.max_steps,
                     "all_ok": bool(np.all(obj.status == 0))})
    a, b = columns["FiniteDifferences"], columns["ForwardMode"]
    rows[-1]["max_rel_diff"] = float(np.max(np.linalg.norm(a - b, axis=0) / np.linalg.norm(a, axis=0)))
    return rows


if __name__ == "__main__":
    sys.exit(main())
