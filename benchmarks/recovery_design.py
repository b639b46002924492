"""How well can a recovery experiment identify s0, t0, σ_prot,max?

    python benchmarks/recovery_design.py [--cells 1] [--every 2] [--densities 300,3000]
                                         [--shifts 1] [--scan] [--profile] [--fit] [--quick]

Simulates the discrete model at the recovery test's truth (s0 0.7 µm, t0 50 s, σ_prot,max
3200 Pa; 12 + 6 elements) at each density, makes `--cells` noisy curves per density (3 %
multiplicative noise, frames every `--every` s from 6 s before contact to 180 s after it, onsets
20 s, 35 s, … plus 7 s per extra cell), and prints the Gauss–Newton standard errors AT THE TRUTH
(central differences ±10 %, residual variance from the data): the Cramér–Rao scale of what such
data can fix. With `--shifts K` the true curves and the fitted model are both the mean over K
lateral site shifts (`FitProblem(shifts=K)`). `--scan` prints the cost along t0 (0.7–1.3× the
truth) with s0, σ_prot,max and the onsets at the truth: how rough the cost is where t0 is
informative; `--profile` the profile of t0 on every other point of that grid (s0, σ_prot,max
and the onsets re-fitted at each t0, from the truth: `jaxspread.inference.intervals.profile_path`), i.e. what the
data say of t0 whatever the optimizer. `--fit` then runs the default Levenberg–Marquardt fit
from 30 % off and prints the relative errors and the costs at the fit and at the truth. Printed as one JSON line per stage.
`--quick` (smoke test): every stage on 8 + 4 elements, one density, frames to 30 s after contact,
5 scan points (3 profiled) and 2 optimizer iterations.
"""

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread.inference import Curve, CurveSet, ErrorModel, FitProblem, MultiStart, fit
from jaxspread.inference.objective import Objective
from jaxspread.inference.intervals import profile_path
from jaxspread.inference.solvers import LevenbergMarquardt
from jaxspread import Config, Params, simulate

TRUTH = {"s0": 0.7, "t0": 50.0, "sigma_prot_max": 3200.0}
CONFIG = Config(n_free=12, n_disk=6, max_steps=2000)
QUICK_CONFIG = Config(n_free=8, n_disk=4, max_steps=800)


def synthetic(densities, cells, every, shifts=1, seed=1, config=CONFIG, t_after=180.0):
    """Noisy curves at the truth: `cells` per density; returns (CurveSet, true onsets).

    With `shifts` > 1 the true curve is the mean over that many lateral site shifts (k/shifts).
    """
    rng = np.random.default_rng(seed)
    curves, onsets = [], []
    tau = np.arange(-6.0, t_after, every)
    for j, rho in enumerate(densities):
        params = Params(rho_l=rho, site_shift=np.arange(shifts) / shifts, **TRUTH)
        traj = simulate(params, "discrete", np.unique(np.maximum(tau, 0.0)), config)
        area = np.interp(np.maximum(tau, 0.0), np.unique(np.maximum(tau, 0.0)), traj.contact_area.mean(axis=0))
        true = np.where(tau < 0, 0.0, area)
        for k in range(cells):
            onset = 20.0 + 15.0 * j + 7.0 * k
            noisy = np.maximum(true * (1 + 0.03 * rng.standard_normal(tau.size)), 0.0)
            curves.append(Curve(f"cell_{int(rho)}_{k}", rho, tau + onset, noisy))
            onsets.append(onset)
    return CurveSet(tuple(curves)), onsets


def main():
    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=1)
    ap.add_argument("--every", type=float, default=2.0)
    ap.add_argument("--densities", help="comma-separated ligand densities; 300,3000, quick 3000")
    ap.add_argument("--shifts", type=int, default=1, help="site shifts averaged in the data and the fit")
    ap.add_argument("--scan", action="store_true", help="also print the cost along t0 at the true s0, σ")
    ap.add_argument("--profile", action="store_true", help="also print the profile of t0 (others re-fitted)")
    ap.add_argument("--fit", action="store_true")
    ap.add_argument("--quick", action="store_true", help="smoke run of every stage on tiny sizes")
    args = ap.parse_args()
    if args.quick:
        args.scan = args.profile = args.fit = True
    config = QUICK_CONFIG if args.quick else CONFIG
    profile_solver = LevenbergMarquardt(max_iter=2 if args.quick else 10)
    fit_solver = LevenbergMarquardt(max_iter=2) if args.quick else LevenbergMarquardt()
    densities = [float(v) for v in (args.densities or ("3000" if args.quick else "300,3000")).split(",")]
    data, onsets = synthetic(densities, args.cells, args.every, args.shifts, config=config,
                             t_after=30.0 if args.quick else 180.0)
    start = Params(s0=0.7 * 1.3, t0=50.0 * 0.7, sigma_prot_max=3200.0 * 1.3)
    problem = FitProblem(data, "discrete", tuple(TRUTH), start=start, config=config,
                         errors=ErrorModel(absolute=0.5, relative=0.03), shifts=args.shifts)
    truth = problem.pack(Params(**TRUTH), onsets)
    objective = Objective(problem, truth[problem.n_free:], config.max_steps)
    t = time.perf_counter()
    r, J = objective.covariance_jacobian(truth)
    cov = np.linalg.inv(J.T @ J)[:3, :3] * float(r @ r) / (r.size - J.shape[1])
    se = np.sqrt(np.diag(cov))
    print(json.dumps({"design": {"densities": densities, "cells": args.cells, "every_s": args.every,
                                 "points": problem.n_data},
                      "cost_at_truth": 0.5 * float(r @ r),
                      "relative_se_at_truth": dict(zip(TRUTH, np.round(se, 4).tolist())),
                      "correlation": np.round(cov / np.outer(se, se), 3).tolist(),
                      "seconds": round(time.perf_counter() - t, 1)}), flush=True)
    grid = TRUTH["t0"] * np.geomspace(0.7, 1.3, 5 if args.quick else 15)
    if args.scan:
        costs = [objective.cost(problem.pack(Params(**{**TRUTH, "t0": v}), onsets)) for v in grid]
        print(json.dumps({"scan_t0": np.round(grid, 2).tolist(), "cost": np.round(costs, 2).tolist()}), flush=True)
    if args.profile:
        t = time.perf_counter()
        index, coarse = problem.free.index("t0"), grid[::2]
        costs, optima = profile_path(objective, truth, index, np.log(coarse), profile_solver,
                                     report=lambda i, c: print(f"  t0 {coarse[i]:.2f}: cost {c:.2f}", flush=True))
        fitted = [problem.values(jnp.asarray(x)) for x in optima]
        print(json.dumps({"profile_t0": np.round(coarse, 2).tolist(), "cost": np.round(costs, 2).tolist(),
                          "s0": [round(v["s0"], 4) for v in fitted],
                          "sigma_prot_max": [round(v["sigma_prot_max"], 1) for v in fitted],
                          "seconds": round(time.perf_counter() - t, 1)}), flush=True)
    if args.fit:
        result = fit(problem, fit_solver, search=MultiStart(starts=1, polish=1), intervals=None, progress=False)
        print(json.dumps({"fit": {n: [result.values[n], result.std_errors[n], result.values[n] / TRUTH[n] - 1]
                                  for n in TRUTH},
                          "cost_at_fit": result.loss, "cost_at_truth": objective.cost(truth),
                          "message": result.message, "iterations": result.iterations,
                          "seconds": round(result.wall_time, 1)}), flush=True)


if __name__ == "__main__":
    main()
