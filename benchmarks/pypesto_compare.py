"""pyPESTO's multi-start and profiles against `jaxspread.inference.fit`, on one problem: optima, intervals, time.

    python benchmarks/pypesto_compare.py [--starts 5] [--duration 180] [--json] [--quick] [--hdf5 FILE]

Needs the `pypesto` extra (`pip install -e '.[pypesto]'`); without it the script says so in one
line on stderr and exits with status 1, before any work. `--hdf5 FILE` also writes pyPESTO's
result (starts and profiles) with pyPESTO's own store (`jaxspread.app.fit_output.save_pypesto`).

The problem: the discrete model (Config(n_free=8, n_disk=4)) at 300 and 3000 µm⁻², data
simulated at s0 = 0.7, t0 = 50 s, σ_prot,max = 3200 Pa every 2 s for `--duration` s with 3 %
noise and arbitrary onsets (as tests/test_fit.py), fitted for (s0, t0, σ_prot,max) and the two
onsets from a start 30 % off, with ErrorModel(0.5, 0.03) (the noise's size, so s² ≈ 1).

- ours: `jaxspread.inference.fit(problem)` as a user calls it: the global search (`MultiStart`: 16 starts,
  the best 3 polished by Levenberg–Marquardt) and the 95 % profile intervals `result.intervals`;
- pyPESTO: `to_pypesto` (bounds start·3^±1 as our search box, onsets ± 20 s) on the same
  objective (`jaxspread.inference.objective.Objective`: residuals and finite-difference Jacobian; its weights
  `Objective.sigma` are those `fit` leaves in it, σ at our fitted model, held fixed),
  `pypesto.optimize.minimize` with scipy's trust-region least squares (`ls_trf`) from `--starts`
  starts (the first the problem's start with our starting onsets, the others uniform in the
  bounds, resampled where the simulation fails), then `pypesto.profile.parameter_profile` of
  the three parameters (re-fits by `ls_trf` of at most 6 residual evaluations, as our profiles'
  re-fits of at most 6 Levenberg–Marquardt iterations; steps of 0.05 in log units, adaptive up
  to 0.2).

Both intervals are where Δχ² = 2(loss − loss_min)/s² ≤ 3.84, s² = 2·loss_min/(n − p) from each
side's own optimum (pyPESTO's own rule, likelihood ratio ≥ exp(−3.84/2) with s² = 1, is in the
JSON as `interval_ratio`); an end marked * is where the profile stopped at its box without
crossing. Both sides run on one objective, compiled before either starts (time: "compile"; `fit`
gets it through `jaxspread.inference.fitter.prepare`, patched for the call), so the
wall times are of the work; a step budget one side doubles stays doubled for the other (the JSON
has `max_steps`). Prints one table; `--json` also one JSON line with the same numbers.
`--quick` (smoke test): 40 s curves; ours one LM iteration from the start, no intervals;
pyPESTO 2 starts in a box start·1.5^±1, 2 evaluations each, then t0's profile in fixed steps
with one-evaluation re-fits.
"""

import argparse
import contextlib
import inspect
import json
import math
import os
import sys
import time

TRUTH = {"s0": 0.7, "t0": 50.0, "sigma_prot_max": 3200.0}
START = {"s0": 0.7 * 1.3, "t0": 50.0 * 0.7, "sigma_prot_max": 3200.0 * 1.3}
ONSETS = {300.0: 20.0, 3000.0: 35.0}
LEVEL = 3.841458820694124  # χ²₁ 95 %
WINDOW = 20.0  # pyPESTO's onset bounds: starting onset ± this (s)
SPREAD = {False: 3.0, True: 1.5}  # both sides' boxes: start·spread^±1 (quick: narrow, few profile steps)


def synthetic(duration, config):
    """The discrete model's noisy curves at the two densities (tests/test_fit.py's recipe)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxspread.inference import Curve, CurveSet
    from jaxspread import Params, get_model, make_simulator

    model = get_model("discrete")
    run = jax.jit(make_simulator(model, config, t_end=duration + 10.0))
    rng = np.random.default_rng(1)
    t_model = np.arange(0.0, duration + 10.5, 1.0)
    curves = []
    for rho, onset in ONSETS.items():
        traj = run(Params(rho_l=rho, **TRUTH), jnp.asarray(t_model))
        if int(traj.status) != 0:
            raise RuntimeError(traj.message())
        tau = np.arange(-6.0, duration, 2.0)
        true = np.where(tau < 0, 0.0, np.interp(tau, t_model, np.asarray(traj.contact_area)))
        area = np.maximum(true * (1 + 0.03 * rng.standard_normal(tau.size)), 0.0)
        curves.append(Curve(f"cell_{int(rho)}", rho, tau + onset, area))
    return model, CurveSet(tuple(curves))


def interval(values, delta, level=LEVEL):
    """(lo, hi, lo open, hi open): where a Δχ² profile stays ≤ level around its minimum; an end
    the profile does not cross is its last point, open."""
    import numpy as np

    values, delta = np.asarray(values, float), np.asarray(delta, float)
    keep = np.isfinite(delta)
    order = np.argsort(values[keep])
    values, delta = values[keep][order], delta[keep][order]
    i0 = int(np.argmin(delta))
    lo, hi, lo_open, hi_open = values[0], values[-1], True, True
    for i in range(i0, 0, -1):
        if delta[i - 1] > level >= delta[i]:
            lo, lo_open = float(np.interp(level, [delta[i], delta[i - 1]], [values[i], values[i - 1]])), False
            break
    for i in range(i0, len(values) - 1):
        if delta[i + 1] > level >= delta[i]:
            hi, hi_open = float(np.interp(level, [delta[i], delta[i + 1]], [values[i], values[i + 1]])), False
            break
    return float(lo), float(hi), lo_open, hi_open


@contextlib.contextmanager
def shared(problem, objective):
    """`fit` on `objective` (compiled once for both sides): `jaxspread.inference.fitter.prepare`, which builds
    the fit's objective, returns it for this problem."""
    from jaxspread.inference import fitter

    original = fitter.prepare
    fitter.prepare = lambda p, *args, **kw: objective if p is problem else original(p, *args, **kw)
    try:
        yield
    finally:
        fitter.prepare = original


def ours(problem, objective, names, quick):
    """`fit` as a user calls it: (values, loss, {name: interval}, wall s, extra)."""
    from jaxspread.inference import LevenbergMarquardt, MultiStart, fit

    kw = {}
    if quick:  # a local fit of one iteration from the start, no profiles
        kw = dict(solver=LevenbergMarquardt(max_iter=1), search=MultiStart(starts=1, polish=1), intervals=None)
    t = time.perf_counter()
    with shared(problem, objective):
        result = fit(problem, progress=not quick, **kw)
    wall = time.perf_counter() - t
    intervals = {n: (float(lo), float(hi), *map(bool, result.intervals_open.get(n, (False, False))))
                 for n, (lo, hi) in result.intervals.items() if n in names}
    search = kw.get("search", inspect.signature(fit).parameters["search"].default)
    source = "none (--quick)" if quick else "result.intervals"
    extra = {"intervals_from": source, "converged": bool(result.converged),
             "iterations": int(result.iterations), "residual_variance": float(result.residual_variance),
             "std_errors": {n: None if result.std_errors[n] is None else float(result.std_errors[n])
                            for n in names},  # None: unavailable (result.std_error_reason)
             "search": f"{search.starts} start(s), {search.polish} polished, LM",
             "max_steps": int(result.max_steps)}
    return dict(result.values), float(result.loss), intervals, wall, extra


class Logged:
    """The objective, printing each evaluation's kind and time (a slow CPU shows progress)."""

    def __init__(self, objective):
        self.objective, self.n = objective, 0

    def _log(self, what, f, x):
        t = time.perf_counter()
        out = f(x)
        self.n += 1
        print(f"    pyPESTO evaluation {self.n}: {what} {time.perf_counter() - t:.0f} s", flush=True)
        return out

    def residuals(self, x):
        return self._log("residuals", self.objective.residuals, x)

    def residuals_and_jacobian(self, x):
        return self._log("residuals + Jacobian", self.objective.residuals_and_jacobian, x)


def pypesto_side(problem, objective, onsets, names, profiled, starts, quick, hdf5=None):
    """to_pypesto + multi-start + profiles: (values, loss, intervals, (fit s, profile s), extra);
    with `hdf5`, pyPESTO's result is written to that file (`save_pypesto`)."""
    import numpy as np
    import pypesto
    import pypesto.optimize
    import pypesto.profile

    from jaxspread.app.fit_output import save_pypesto
    from jaxspread.inference.pypesto_problem import to_pypesto

    t = time.perf_counter()
    pp = to_pypesto(problem, Logged(objective), spread=SPREAD[quick], onset_window=WINDOW, onsets=onsets)
    max_steps = objective.max_steps
    pp.startpoint_method = pypesto.startpoint.UniformStartpoints(check_fval=True)
    opts = {"xtol": 1e-4, "tr_solver": "exact"}
    optimizer = pypesto.optimize.ScipyOptimizer(method="ls_trf", tol=1e-4,
                                                options={**opts, "maxfun": 2 if quick else 30})
    result = pypesto.optimize.minimize(pp, optimizer, n_starts=starts, progress_bar=False)
    t_fit = time.perf_counter() - t
    best = result.optimize_result.list[0]
    x, fbest = np.asarray(best.x), float(best.fval)
    index = [problem.free.index(n) for n in profiled]
    t = time.perf_counter()
    refit = pypesto.optimize.ScipyOptimizer(method="ls_trf", tol=1e-4,
                                            options={**opts, "maxfun": 1 if quick else 6})
    options = pypesto.profile.ProfileOptions(
        default_step_size_absolute=0.4 if quick else 0.05, min_step_size_absolute=0.01,
        max_step_size_absolute=0.4 if quick else 0.2, step_size_precheck_mode="off")
    result = pypesto.profile.parameter_profile(
        pp, result, refit, profile_index=index, profile_options=options, progress_bar=False,
        next_guess_method="fixed_step" if quick else "adaptive_step_order_1")
    t_prof = time.perf_counter() - t
    if hdf5:
        save_pypesto(result, hdf5)
    profiles = result.profile_result.list[0]
    fmin = min([fbest] + [float(np.nanmin(profiles[i].fval_path)) for i in index])
    s2 = 2.0 * fmin / max(problem.n_data - x.size, 1)
    intervals, native = {}, {}
    for name, i in zip(profiled, index):
        prof = profiles[i]
        values = [float(problem.from_u(name, u)) for u in prof.x_path[i]]
        intervals[name] = interval(values, 2.0 * (np.asarray(prof.fval_path) - fmin) / s2)
        lo, hi = pypesto.profile.calculate_approximate_ci(prof.x_path[i], prof.ratio_path, math.exp(-LEVEL / 2))
        native[name] = (float(problem.from_u(name, lo)), float(problem.from_u(name, hi)))
    extra = {"start_fvals": [float(r.fval) for r in result.optimize_result.list], "residual_variance": s2,
             "interval_ratio": native, "evaluations": dict(pp.objective.evaluator.calls),
             "profile_points": {n: int(len(profiles[i].fval_path)) for n, i in zip(profiled, index)},
             "search": f"{starts} starts, ls_trf", "max_steps": [max_steps, int(objective.max_steps)]}
    return problem.values(x), fbest, intervals, (t_fit, t_prof), extra


def _fmt(iv):
    if iv is None:
        return "—"
    lo, hi, lo_open, hi_open = iv
    return f"[{lo:.4g}{'*' if lo_open else ''}, {hi:.4g}{'*' if hi_open else ''}]"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, help="pyPESTO's multi-start starts; 5, quick 2")
    ap.add_argument("--duration", type=float, help="length of the curves (s); 180, quick 40")
    ap.add_argument("--json", action="store_true", help="also print one JSON line")
    ap.add_argument("--quick", action="store_true", help="smoke run on tiny sizes (see the docstring)")
    ap.add_argument("--hdf5", metavar="FILE", help="also write pyPESTO's result (starts, profiles) to this HDF5 file")
    args = ap.parse_args()
    try:
        import pypesto  # noqa: F401
    except ImportError:
        print("pypesto_compare.py: error: pyPESTO is not installed: pip install -e '.[pypesto]'", file=sys.stderr)
        return 1
    if args.hdf5 and not os.path.isdir(os.path.dirname(os.path.abspath(args.hdf5))):
        print(f"pypesto_compare.py: error: --hdf5 {args.hdf5}: no such folder", file=sys.stderr)
        return 2
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxspread.inference import ErrorModel, FitProblem
    from jaxspread.inference.pypesto_problem import default_objective
    from jaxspread import Config, Params

    starts = args.starts or (2 if args.quick else 5)
    duration = args.duration or (40.0 if args.quick else 180.0)
    config = Config(n_free=8, n_disk=4)
    t = time.perf_counter()
    model, data = synthetic(duration, config)
    names = tuple(TRUTH)
    problem = FitProblem(data, model, names, start=Params(**START), config=config,
                         errors=ErrorModel(absolute=0.5, relative=0.03))
    t_data = time.perf_counter() - t
    t = time.perf_counter()
    objective, onsets = default_objective(problem)
    x0 = problem.pack(problem.start, onsets)
    objective.residuals(x0)
    objective.residuals_and_jacobian(x0)
    t_compile = time.perf_counter() - t
    print(f"{problem.n_data} points, {len(names)} parameters + {problem.n_curves} onsets; data {t_data:.0f} s, "
          f"compile {t_compile:.0f} s", flush=True)

    print("ours ...", flush=True)
    o_values, o_loss, o_iv, o_wall, o_extra = ours(problem, objective, names, args.quick)
    print(f"  loss {o_loss:.6g} in {o_wall:.0f} s", flush=True)
    print("pyPESTO ...", flush=True)
    profiled = ("t0",) if args.quick else names
    q_values, q_loss, q_iv, (q_fit, q_prof), q_extra = pypesto_side(
        problem, objective, onsets, names, profiled, starts, args.quick, args.hdf5)
    print(f"  loss {q_loss:.6g} in {q_fit:.0f} s + profiles {q_prof:.0f} s", flush=True)
    if args.hdf5:
        print(f"  wrote pyPESTO's result to {args.hdf5}", flush=True)

    head = f"{'':22s} {'truth':>7s} | {'ours':>8s} {'95 % profile':>20s} | {'pyPESTO':>8s} {'95 % profile':>20s}"
    print()
    print(head)
    print("-" * len(head))
    for n in names:
        print(f"{n:22s} {TRUTH[n]:7.4g} | {o_values[n]:8.4g} {_fmt(o_iv.get(n)):>20s} | "
              f"{q_values[n]:8.4g} {_fmt(q_iv.get(n)):>20s}")
    print(f"{'best loss':22s} {'':7s} | {o_loss:8.6g} {'':20s} | {q_loss:8.6g}")
    print(f"{'wall: fit + intervals':22s} {'':7s} | {o_wall:8.0f} {'s':>20s} | {q_fit + q_prof:8.0f} "
          f"{f'({q_fit:.0f} + {q_prof:.0f}) s':>20s}")
    print(f"{'search':22s} {'':7s} | {o_extra['search']:>29s} | {q_extra['search']:>29s}")
    print(f"(compile, shared, {t_compile:.0f} s; pyPESTO's starts ended at losses "
          f"{', '.join(f'{f:.5g}' for f in q_extra['start_fvals'])}; its objective evaluations "
          f"{q_extra['evaluations']}; s² ours {o_extra['residual_variance']:.3g}, pyPESTO "
          f"{q_extra['residual_variance']:.3g}; * an open end)")
    if args.json:
        out = {"truth": TRUTH, "n_data": problem.n_data, "duration_s": duration, "starts": starts,
               "data_s": t_data, "compile_s": t_compile,
               "ours": {"values": o_values, "loss": o_loss, "intervals": o_iv, "wall_s": o_wall, **o_extra},
               "pypesto": {"values": q_values, "loss": q_loss, "intervals": q_iv, "fit_s": q_fit,
                           "profile_s": q_prof, **q_extra}}
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
