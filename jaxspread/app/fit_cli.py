"""`jaxspread fit` and `jaxspread demo` (registered by the console script, `jaxspread.app.main`).

- `jaxspread fit DATA.csv --model M --free a,b,c --out DIR [--set name=value ...]` fits the
  model to the curves (a global search of `--starts` starts, the best `--polish` refined, then
  95 % profile-likelihood intervals unless `--no-intervals`) and writes `DIR/fit.json`,
  `DIR/fit.png`, `DIR/waterfall.png`, `DIR/profiles.png` and, after every iteration and before
  it is printed, `DIR/fit_state.json`; `--resume` continues from that state (the same options
  are required). Optional columns `cell_area_um2` and `cell_height_um` of the data enter the fit
  when present. `--random-effects s0[,...]` then fits a log-normal population with per-cell
  values of those parameters (`DIR/population.json`, `DIR/population.png`); `--posterior`
  samples the posterior by NUTS around the fit (`DIR/posterior/`: posterior.nc, summary.json,
  trace.png, pair.png; for small problems); `--petab` writes the problem as PEtab tables with the
  fit's values (`DIR/petab/`, `jaxspread.app.petab_export`).
- `jaxspread demo [--out DIR]`: the main job on the bundled synthetic example data: the paper's
  sigmoid analysis (table, `summary.png`), then the discrete model fitted for s0, t0 and
  σ_prot,max (`fit.json`, `fit.png`), compared with the values the data were made with.
- Both write `DIR/run.log` and take `--quiet`, `--json` (`SUMMARY_KEYS` of fit.json on stdout)
  and `--overwrite` (`jaxspread.app.cli.add_output_options`): without it a DIR holding the outputs
  of an earlier run is refused, except by `--resume`, which goes on with them.

Every option and the data are checked before the output folder is created. Exit status 2 for
bad options or data (one line naming the problem), 3 if the best fit stalled (no step lowers the
loss while the gradient is not small: not an optimum), 1 if it failed otherwise or ran out of
iterations, 4 if it converged but failed one of its own checks (`FitResult.checks`: standard
errors unavailable, an interval end not established, a value outside its interval, a lower
loss still found after the restarts; or, with `--posterior`, R-hat, bulk ESS, divergences or
an exhausted step budget), 130 on Ctrl-C (the last state stays in `DIR/fit_state.json` for
`--resume`). With `--random-effects`, a population fit that did not converge sets 3 (stalled)
or 1 (otherwise). The first non-zero status of the fit, the population and the posterior is
the command's.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pathlib
import time
import warnings

import numpy as np

from jaxspread.app import output, provenance
from jaxspread.app.cli import (EXIT_FAILED, EXIT_INTERRUPTED, add_model_options, add_output_options,
                               add_set_option, elements, error, model_from_args, number)
from jaxspread.app.console import LOG_FILE
from jaxspread.app.fit_output import posterior_files, save_fit, save_posterior
from jaxspread.app.fit_plots import interval_text, trend_intervals

from ..inference.data import DataError, load_curves

STATE_FILE = "fit_state.json"
# The options a resumed fit must share with the run that wrote the state.
RESUME_OPTIONS = ("data", "model", "adhesion", "lower_reference", "eq11", "free", "set", "bounds", "prior", "shifts",
                  "n_free", "bond_width", "solver", "starts", "polish", "screen_n_free", "seed", "sigma_abs",
                  "sigma_rel")
EXIT_STALLED = 3
EXIT_CHECKS = 4  # converged, but a check of the result failed (`FitResult.checks`, `PosteriorResult.checks`)
DEMO = {"n_free": 12, "starts": 8, "polish": 2}  # the demo's defaults (see add_demo)
# The keys of fit.json that `--json` prints (left out: covariances, starts, profiles, curves).
SUMMARY_KEYS = ("model", "data", "names", "values", "intervals", "intervals_open", "interval_ends", "combinations",
                "std_errors", "std_error_reason", "onsets_s", "loss", "outcome", "message", "converged", "checks",
                "n_data", "log_likelihood", "aic", "bic", "wall_time_s", "seed", "error_model", "provenance")
POPULATION_KEYS = ("effects", "medians", "median_intervals", "spreads", "spread_intervals", "outcome", "message",
                   "converged", "checks")


# The optional packages an option needs: option -> (the extra that installs them, its modules).
EXTRAS = {"posterior": ("posterior", ("blackjax", "arviz"))}


def missing_extra(args):
    """None if every optional package the given options need imports, else one line naming the
    option, the missing package and the `pip install` that brings it (checked before any work,
    so that a missing package is not a traceback after the fit)."""
    for option, (extra, modules) in EXTRAS.items():
        if not getattr(args, option, False):
            continue
        for module in modules:
            try:
                with warnings.catch_warnings():  # ArviZ 0.23 announces its 1.0 refactor on import
                    warnings.simplefilter("ignore", FutureWarning)
                    importlib.import_module(module)
            except ImportError:
                return (f"--{option} needs the optional packages {' and '.join(modules)}, and {module} cannot be "
                        f"imported: pip install 'jaxspread[{extra}]'")
    return None


class FitError(ValueError):
    """A bad `fit` option, data or state file (reported as one line, exit status 2)."""


def _split_pairs(items, what):
    """['name=a:b', ...] -> {name: (a, b)} with floats."""
    out = {}
    for text in items or ():
        name, sep, rest = text.partition("=")
        lo, sep2, hi = rest.partition(":")
        if not (sep and sep2):
            raise FitError(f"--{what} {text!r}: expected name=A:B")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise FitError(f"--{what} {text!r}: expected name=A:B with numbers A and B") from None
    return out


def build_problem(args, curves):
    """The `FitProblem` of the options and data; `FitError` for anything the library rejects,
    including ligand densities of the data outside the model's range."""
    from jaxspread import Config, Params, get_model, params_from_strings

    from ..inference.problem import ErrorModel, FitProblem

    try:
        options = {} if args.bond_width is None else {"bond_width": args.bond_width}
        if args.bond_width is not None and not get_model(args.model).discrete:
            raise FitError(f"--bond-width applies to the discrete models, not {args.model!r}")
        model = model_from_args(args.model, getattr(args, "adhesion", None), getattr(args, "lower_reference", None),
                                getattr(args, "eq11", None), **options)
        free = tuple(n.strip() for n in args.free.split(",") if n.strip())
        start = params_from_strings(Params(mu=model.viscosity), args.set)
        try:
            model.check(start.replace(rho_l=np.asarray(curves.densities, dtype=float)))
        except ValueError as e:
            raise FitError(f"{args.data}: {e}") from None
        config = Config() if args.n_free is None else Config(n_free=args.n_free, n_disk=max(args.n_free // 2, 4))
        given = {"absolute": args.sigma_abs, "relative": args.sigma_rel}
        errors = ErrorModel(**{k: v for k, v in given.items() if v is not None})
        return FitProblem(curves, model, free, start=start, config=config,
                          bounds=_split_pairs(args.bounds, "bounds"), priors=_split_pairs(args.prior, "prior"),
                          shifts=args.shifts, errors=errors)
    except ValueError as e:
        raise FitError(str(e)) from None


def _options(args):
    return {k: getattr(args, k, None) for k in RESUME_OPTIONS}


def _option_name(key):
    return "DATA.csv" if key == "data" else "--" + key.replace("_", "-")


def load_state(args, path):
    """The saved solver state for `--resume`, checked against the current options."""
    if not path.is_file():
        raise FitError(f"--resume: no {path} to resume from")
    try:
        saved = json.loads(path.read_text())
        options, state = saved["options"], saved["state"]
        len(state["screening"]["x"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise FitError(f"--resume: {path} is not a readable fit state ({type(e).__name__}); "
                       "rerun without --resume") from None
    current = _options(args)
    differ = [_option_name(k) for k in RESUME_OPTIONS if options.get(k) != current[k]]
    if differ:
        raise FitError(f"--resume: {path} was written with other {', '.join(differ)}; rerun with "
                       "the same options or without --resume")
    return state


def prepare(args, curves):
    """Check every option against the data (and the state to resume), then create `--out` and
    claim it (`output.claim_out_dir`: earlier outputs refused, or removed with --overwrite).

    **Returns:** (problem, state or None, output folder); `FitError` or `OutputError` before
    anything is created.
    """
    if args.resume and args.overwrite:
        raise FitError(f"--overwrite would remove the {STATE_FILE} that --resume continues from; give one of them")
    problem = build_problem(args, curves)
    _random_effects(args, problem)
    state = load_state(args, pathlib.Path(args.out) / STATE_FILE) if args.resume else None
    out, _ = output.prepare_out_dir(args.out)
    if not args.resume:  # a resumed run goes on with the files of the run it continues
        hint = " (or --resume to continue the fit)" if (out / STATE_FILE).is_file() else ""
        output.claim_out_dir(out, args.overwrite, hint=hint)
    return problem, state, out


def run_fit(args, problem, state, out):
    """Fit with progress and state file; write fit.json and the plots. Returns the result.

    The state is written after every iteration, before its line is printed, so an interrupted
    fit can always resume from the last iteration shown.
    """
    from ..inference.fitter import fit
    from ..inference.intervals import Profiles
    from .fit_plots import plot_fit, plot_profiles, plot_waterfall
    from ..inference.search import MultiStart
    from ..inference.solvers import LevenbergMarquardt, OptaxSolver

    solver = LevenbergMarquardt(max_iter=args.max_iter) if args.solver == "lm" else OptaxSolver(max_iter=args.max_iter)
    search = MultiStart(starts=args.starts, polish=min(args.polish, args.starts), seed=args.seed,
                        screen_n_free=args.screen_n_free)
    state_path = out / STATE_FILE
    if state is not None:
        done = len(state.get("polished", []))
        print(f"resuming ({state_path}): screening kept, {done} local fit(s) done", flush=True)

    def save_state(s):
        output.write_json(state_path, {"options": _options(args), "state": s})

    result = fit(problem, solver=solver, search=search, intervals=None if args.no_intervals else Profiles(),
                 state=state, callback=save_state, progress=True)
    save_fit(result, out / "fit.json", fit_extra(args, problem))
    figure = figure_paths(args, out)
    plot_fit(problem, result, figure("fit"), dpi=args.dpi)
    plot_waterfall(result, figure("waterfall"), dpi=args.dpi)
    if result.profiles:
        plot_profiles(result, figure("profiles"), dpi=args.dpi)
    return result


def figure_paths(args, out):
    """A function: a figure's name (`output.FIGURES`) → its path in the folder `out`, in the
    format of `--format` (`output.figure_file`)."""
    return lambda name: out / output.figure_file(name, args.format)


def fit_extra(args, problem):
    """What fit.json holds after `FitResult.to_json` (`fit_output.save_fit`): the model, the data
    file, the seed, the error models and the provenance."""
    return {"model": problem.model.name, "data": str(args.data), "seed": args.seed,
            "error_model": error_record(problem), "provenance": run_provenance(args, problem)}


def run_provenance(args, problem):
    """The `provenance` entry of the files a fit writes (`jaxspread.app.provenance.record`); its end
    time is now."""
    return provenance.record(args.command_line, args.started_utc, problem.model, problem.config, data=args.data)


def error_record(problem):
    """The error models of the fit: each observable's `absolute` a and `relative` b of
    σ² = a² + (b·value)² (units of the observable), and how many contact-area frames gave their
    own σ instead (the data's sigma_um2 column)."""
    own = int(np.isfinite(problem.curves.padded_sigma()).sum())
    record = {"contact_area": {"absolute": problem.errors.absolute, "relative": problem.errors.relative,
                               "frames_with_own_sigma": own}}
    for name, errors in problem.observables.items():
        record[name] = {"absolute": errors.absolute, "relative": errors.relative}
    return record


def error_text(problem):
    """The contact area's error model in one line, for the progress."""
    e, own = problem.errors, int(np.isfinite(problem.curves.padded_sigma()).sum())
    text = f"contact-area error model: σ² = ({e.absolute:g} µm²)² + ({e.relative:g}·A)²"
    return text + (f"; {own} of {problem.curves.padded().mask.sum()} frames give their own σ (sigma_um2)"
                   if own else "")


def fit_summary(out, population=None, posterior=None):
    """What `--json` prints of a fit: the `SUMMARY_KEYS` of the fit.json in `out` (as written),
    and those of the population's and the posterior's results where they ran."""
    record = json.loads((out / "fit.json").read_text(encoding="utf-8"))
    summary = {k: record[k] for k in SUMMARY_KEYS}
    if population is not None:
        summary["population"] = {k: population.to_json()[k] for k in POPULATION_KEYS}
    if posterior is not None:
        summary["posterior"] = {"intervals": posterior.intervals, "summary": posterior.summary,
                                "checks": posterior.checks, "divergences": posterior.divergences}
    return summary


def fit_files(result, fmt=output.FIGURE_FORMATS[0]):
    """The files `run_fit` writes besides the state, fit.json first; the figures in the format `fmt`."""
    figures = ["fit", "waterfall"] + (["profiles"] if result.profiles else [])
    return ["fit.json"] + [output.figure_file(name, fmt) for name in figures]


def _se_text(se):
    return f"{'n/a':>10}" if se is None else f"{se:10.3g}"


def format_result(result, truth=None):
    """The fit as a table: value, 95 % profile interval (first: the uncertainty to read), the
    Gauss–Newton standard error (`!` where it disagrees with the profile by more than 2×)."""
    has = bool(result.intervals)
    ends = {e for pair in result.interval_ends.values() for e in pair}
    kind = "Gauss–Newton" if trend_intervals(result) else "profile"
    head = f"{'parameter':>18} {'value':>11}" + (f" {f'95 % interval ({kind})':>26}" if has else "")
    lines = [head + f" {'std error':>11}" + (f" {'true':>10}" if truth else "")]
    for n in result.names:
        row = f"{n:>18} {result.values[n]:11.5g}"
        if has:  # a parameter left out of the profiles (`Profiles.names`) has none
            text = (interval_text(*result.intervals[n], result.intervals_open[n], result.interval_ends.get(n))
                    if n in result.intervals else "not computed")
            row += f" {text:>26}"
        flag = "!" if n in result.std_error_flags else " "
        row += f" {_se_text(result.std_errors[n])}{flag}"
        if truth:
            row += f" {truth.get(n, float('nan')):10.5g}"
        lines.append(row)
    for n, c in result.combinations.items():
        row = f"{n:>18} {c['value']:11.5g} {interval_text(*c['interval'], c['open'], c.get('ends')):>26}"
        lines.append(row + f" {'':11} {c['unit']} (the identifiable combination)")
    if has:
        if kind == "profile":
            lines.append("intervals: Δχ² ≤ 3.84 on the profile likelihood; < or > marks an end open to the search box"
                         + ("; ! the standard error disagrees with the profile by more than 2×"
                            if result.std_error_flags else ""))
        if ends & {"points", "failed", "unconverged"}:
            lines.append("ends not established: (p) the walk ran out of points below the level, (f) a re-fit's "
                         "simulation failed, (u) the re-fit that crossed the level did not converge")
        if "rough" in ends:
            lines.append("(g) ±1.96 standard errors of the loss's trend (Gauss–Newton, central differences of "
                         "±10 %): the loss is too rough at the optimum for a profile (check intervals)")
    if result.std_error_reason:
        lines.append(f"std errors n/a: {result.std_error_reason}")
    if result.one_sided:
        lines.append("covariance Jacobian one-sided (a perturbed run failed on the other side) in "
                     + ", ".join(f"{k} ({m} entries)" for k, m in result.one_sided.items()))
    ident = result.identifiability
    if ident and ident["poorly_determined"]:
        for d in ident["poorly_determined"]:
            se = "inf" if d["se"] is None else f"{d['se']:.3g}"
            lines.append("poorly determined direction (fit units): "
                         + " ".join(f"{w:+.2f}·{k}" for k, w in d["direction"].items() if abs(w) >= 0.05)
                         + f", SE {se} (Fisher eigenvalue {d['eigenvalue']:.3g}, condition "
                         + ("inf" if ident["condition"] is None else f"{ident['condition']:.3g}") + ")")
    if result.restarts:
        lines.append(f"restarts: {result.restarts} (a profile found a lower loss; the fit went on from there)")
    weights = result.reweighting or {}
    if weights.get("rounds"):
        change = weights.get("change_se")
        change = "n/a" if change is None or not np.isfinite(change) else f"{change:.2g}"
        lines.append(f"weights: σ at the fitted model after {weights['rounds']} reweighting rounds (recomputing it "
                     f"moves the optimum by {change} SE; the polished starts' losses are at σ of the data)")
    n_conv = sum(o["outcome"] == "converged" for o in result.optima)
    lines.append(f"loss {result.loss:.6g} ({result.outcome}: {result.message}); {len(result.starts)} starts, "
                 f"{len(result.optima)} polished ({n_conv} converged), losses "
                 + ", ".join(f"{o['loss']:.6g}" for o in result.optima) + f"; {result.wall_time:.0f} s")
    for check, text in result.checks.items():
        lines.append(f"CHECK FAILED ({check}): {text}")
    if len(result.names) > 1:
        c = np.asarray(result.correlation)
        pairs = [f"{a}–{b} {c[i, j]:+.2f}" for i, a in enumerate(result.names)
                 for j, b in enumerate(result.names) if j > i]
        lines.append("correlations (Gauss–Newton): " + ", ".join(pairs))
    return "\n".join(lines)


def exit_status(result):
    """0 converged, 4 converged but a check failed (`FitResult.checks`), 3 stalled (not an
    optimum), 1 otherwise (failed, out of iterations, an unknown outcome)."""
    if result.outcome == "converged":
        return EXIT_CHECKS if getattr(result, "checks", None) else 0
    return EXIT_STALLED if result.outcome == "stalled" else EXIT_FAILED


def population_status(population):
    """0 converged, 3 a stalled PNLS, 1 otherwise (failed, rounds or ω step not converged)."""
    if population.converged:
        return 0
    return EXIT_STALLED if population.outcome == "stalled" else EXIT_FAILED


def _interrupted(command, out):
    state = out / STATE_FILE
    kept = f"the last state is in {state} (continue with --resume)" if state.is_file() else \
        "before the first iteration: nothing to resume"
    return error(command, kept, EXIT_INTERRUPTED, kind="interrupted")


def _guarded(command, args, work):
    """Load and check everything, then `work(curves, problem, state, out)` → exit status; every
    error is one line (2: options, data, folder; 1: the fit failed; 130: Ctrl-C)."""
    try:
        curves = load_curves(args.data)
        problem, state, out = prepare(args, curves)
    except (FitError, DataError, output.OutputError, OSError) as e:
        return error(command, e)
    args.console.open_log(out / LOG_FILE, append=args.resume)
    try:
        return work(curves, problem, state, out)
    except FitError as e:
        return error(command, e)
    except (RuntimeError, ValueError, MemoryError) as e:  # a simulation or the solver failed
        return error(command, f"the fit failed: {e}", EXIT_FAILED)
    except KeyboardInterrupt:
        return _interrupted(command, out)


def run_population(args, problem, result, out):
    """The random-effects fit started from the fixed-effects `result`; writes population.json/.png."""
    from .fit_plots import plot_population
    from ..inference.population import RandomEffects, fit_population, format_population

    effects = RandomEffects(_random_effects(args, problem))
    population = fit_population(problem, result, effects)
    payload = {**population.to_json(), "model": problem.model.name, "data": str(args.data),
               "provenance": run_provenance(args, problem)}
    output.write_json(out / "population.json", payload)
    plot_population(problem, population, figure_paths(args, out)("population"), dpi=args.dpi)
    args.console.result("\npopulation (random effects on " + ", ".join(effects.names) + ")",
                        format_population(population))
    return population


def run_posterior(args, problem, result, out):
    """NUTS around the fit's optimum (`jaxspread.inference.sample_posterior`); writes DIR/posterior/."""
    from ..inference.posterior import Posterior, sample_posterior

    settings = Posterior(chains=args.chains, warmup=args.posterior_samples, samples=args.posterior_samples,
                         seed=args.seed)
    print(f"\nposterior: NUTS, {settings.chains} chains × ({settings.warmup} warm-up + {settings.samples}) draws",
          flush=True)
    post = sample_posterior(problem, result, settings)
    paths = save_posterior(post, out / "posterior", extra={"provenance": run_provenance(args, problem)},
                           fmt=args.format, dpi=args.dpi)
    lines = [f"{'parameter':>18} {'mean':>11} {'95 % credible':>26} {'95 % profile':>26} {'R-hat':>6} {'ESS':>6}"]
    for name in problem.free:
        s, (lo, hi) = post.summary[name], post.intervals[name]
        prof = result.intervals.get(name)
        prof_text = "" if prof is None else interval_text(*prof, result.intervals_open.get(name, (False, False)),
                                                            result.interval_ends.get(name))
        lines.append(f"{name:>18} {s['mean']:11.5g} {f'[{lo:.4g}, {hi:.4g}]':>26} {prof_text:>26} "
                     f"{s['r_hat']:6.3f} {s['ess_bulk']:6.0f}")
    lines.append(f"{post.gradients} gradients in {post.wall_time:.0f} s ({post.seconds_per_batch:.2f} s per batch "
                 f"of {settings.chains} chains), {post.divergences} divergences; wrote "
                 + ", ".join(paths.values()))
    args.console.result(*lines)
    return post


def run_petab(problem, result, out):
    """The problem as PEtab tables, nominal values the fit's (`jaxspread.app.petab_export.write_petab`),
    in DIR/petab/; returns their names relative to DIR."""
    from .petab_export import write_petab

    return [f"petab/{name}" for name in write_petab(problem, out / "petab", result)]


def _random_effects(args, problem):
    names = tuple(n.strip() for n in (getattr(args, "random_effects", None) or "").split(",") if n.strip())
    for name in names:
        if name not in problem.free:
            raise FitError(f"--random-effects {name!r}: not a free parameter (--free {','.join(problem.free)})")
    return names


def _cmd_fit(args):
    missing = missing_extra(args)
    if missing:
        return error("fit", missing)

    def work(curves, problem, state, out):
        for s in curves.skipped:
            print(f"note: skipped line {s.row} ({s.reason})", flush=True)
        print(error_text(problem), flush=True)
        if problem.observables:
            print("observables besides the contact area: " + ", ".join(problem.observables), flush=True)
        say = args.console.result
        result = run_fit(args, problem, state, out)
        files = fit_files(result, args.format)
        say(format_result(result), f"wrote {out / 'fit.json'}, " + ", ".join(files[1:]))
        status = exit_status(result)
        if getattr(args, "petab", False):
            files += run_petab(problem, result, out)
            say(f"wrote {out / 'petab'}/: the problem as PEtab tables (what they leave out: petab/README.md)")
        stages = {}  # the population's and the posterior's results, for --json
        if getattr(args, "random_effects", None):
            population = run_population(args, problem, result, out)
            files += ["population.json", output.figure_file("population", args.format)]
            say(f"wrote {out / 'population.json'}, {files[-1]}")
            if not population.converged:
                say(f"population fit not converged ({population.outcome}): {population.message}")
            status = status or population_status(population)
            stages["population"] = population
        if getattr(args, "posterior", False):
            post = run_posterior(args, problem, result, out)
            files += [f"posterior/{name}" for name in posterior_files(args.format).values()]
            for check, text in post.checks.items():
                say(f"CHECK FAILED (posterior {check}): {text}")
            status = status or (EXIT_CHECKS if post.checks else 0)
            stages["posterior"] = post
        if args.console.json:
            args.console.document({**fit_summary(out, **stages), "exit_status": status,
                                   "out": str(out), "files": files + [STATE_FILE, LOG_FILE]})
        return status

    return _guarded("fit", args, work)


def _n_free_help(n_free):
    """The help of `--n-free` with the default `n_free` (None: the simulator's, `Config().n_free`)."""
    default = ("the simulator's converged default, jaxspread.Config().n_free" if n_free is None
               else f"{n_free}, with {max(n_free // 2, 4)} on the contact disk")
    return f"free-surface elements of the simulations (default: {default})"


def _add_common(p, n_free=None):
    """The options `fit` and `demo` share; `n_free` the default of `--n-free` (None: the simulator's)."""
    from ..inference.problem import ErrorModel

    p.add_argument("--free", default="s0,t0,sigma_prot_max", metavar="A,B,...",
                   help="parameters to fit, comma-separated (any Params field but rho_l, site_shift; "
                   "default: %(default)s)")
    add_set_option(p, "; the starting value of a free parameter, the fixed value of the others")
    p.add_argument("--bounds", action="append", metavar="NAME=LO:HI", help="bounds of a free parameter")
    p.add_argument("--prior", action="append", metavar="NAME=VALUE:SDLOG",
                   help="log-normal prior on a free parameter (sd of the natural log)")
    default = ErrorModel()
    p.add_argument("--sigma-abs", type=number(0, 1000, lower_open=True), default=None, metavar="A",
                   help=f"error model of the contact area, σ² = A² + (B·area)²: A in µm² (default {default.absolute:g})")
    p.add_argument("--sigma-rel", type=number(0, 1), default=None, metavar="B",
                   help=f"B of the error model, a fraction (default {default.relative:g}); a data column sigma_um2 "
                   "gives frames their own σ instead")
    p.add_argument("--shifts", type=number(1, 64, integer=True), default=1, metavar="K",
                   help="site shifts averaged (discrete models; default: %(default)s)")
    p.add_argument("--n-free", type=elements, default=n_free, metavar="N", help=_n_free_help(n_free))
    p.add_argument("--bond-width", type=number(0, 1, lower_open=True), default=None, metavar="W",
                   help="width of the soft bond rule of the discrete models (µm, in (0, 1]; "
                   "default: the model's)")
    p.add_argument("--solver", choices=("lm", "optax"), default="lm",
                   help="Levenberg–Marquardt (default) or optax Adam + L-BFGS")
    p.add_argument("--max-iter", type=number(1, 10000, integer=True), default=20, metavar="N",
                   help="iterations (default %(default)s)")
    p.add_argument("--starts", type=number(1, 4096, integer=True), default=16, metavar="N",
                   help="starts of the global search (Sobol' design over start·3^±1 in log space, or the "
                   "bounds; 1: a local fit from the start; default %(default)s)")
    p.add_argument("--polish", type=number(1, 64, integer=True), default=3, metavar="K",
                   help="best starts refined by the local solver (default %(default)s)")
    p.add_argument("--screen-n-free", type=elements, default=None, metavar="N",
                   help="screen the starts at N free-surface elements (coarser than --n-free: about half "
                   "the cost of a run, one more compile), polish at --n-free; pays with many starts or a warm "
                   "cache (default: screen at --n-free)")
    p.add_argument("--seed", type=number(0, 2**32 - 1, integer=True), default=0, metavar="N",
                   help="seed of every random draw: the global search's scrambled Sobol' design and, with "
                   "--posterior, the NUTS chains (default %(default)s; recorded in fit.json)")
    p.add_argument("--no-intervals", action="store_true",
                   help="skip the 95 %% profile-likelihood intervals (Gauss–Newton errors only)")
    p.add_argument("--resume", action="store_true", help=f"continue from DIR/{STATE_FILE}")
    add_output_options(p)


def add_fit(subparsers):
    from jaxspread import MODELS

    p = subparsers.add_parser("fit", help="fit a model to RICM contact-area curves",
                              description="Fit model parameters (and one onset per curve) to a long CSV "
                              "(cell_id, ligand_density_per_um2, time_s, contact_area_um2).")
    p.add_argument("data", metavar="DATA.csv")
    p.add_argument("--model", required=True, choices=tuple(MODELS), help="model version")
    add_model_options(p)
    p.add_argument("--out", required=True, metavar="DIR")
    _add_common(p)
    p.add_argument("--random-effects", default=None, metavar="A,B,...",
                   help="after the fit, fit a log-normal population: per-cell values of these free "
                   "parameters, their median and spread (Laplace; population.json)")
    p.add_argument("--posterior", action="store_true",
                   help="after the fit, sample the posterior by NUTS (small problems: each draw "
                   "simulates every density several times; DIR/posterior/)")
    p.add_argument("--posterior-samples", type=number(1, 100000, integer=True), default=500, metavar="N",
                   help="warm-up and kept draws per chain (default %(default)s)")
    p.add_argument("--chains", type=number(1, 64, integer=True), default=4, metavar="N",
                   help="posterior chains, run in one vmap (default %(default)s)")
    p.add_argument("--petab", action="store_true",
                   help="after the fit, write the problem as PEtab v1 tables with the fitted values "
                   "(DIR/petab/: problem.yaml, conditions, measurements, observables, parameters; what "
                   "PEtab cannot express, such as the model itself, in DIR/petab/README.md)")
    p.set_defaults(handler=_cmd_fit)


def _cmd_demo(args):
    from jaxspread import Params

    from ..inference.example import example_data_path
    from ..inference.metrics import format_table, summarize
    from ..inference.sigmoids import fit_sigmoids
    from .fit_plots import plot_summary

    t_start = time.perf_counter()
    args.data = example_data_path()

    def work(curves, problem, state, out):
        say = args.console.result
        say(f"bundled example data (synthetic, see README): {len(curves)} cells at densities "
            f"{', '.join(f'{d:g}' for d in curves.densities)} µm⁻²\n")
        sigmoids = fit_sigmoids(curves)
        say("the paper's analysis (Fig 2): sigmoid fit per cell, mean ± SEM per density",
            format_table(summarize(curves, sigmoids)) + "\n")
        plot_summary(curves, sigmoids, figure_paths(args, out)("summary"), dpi=args.dpi)
        print(error_text(problem), flush=True)
        result = run_fit(args, problem, state, out)
        truth = {n: getattr(Params(), n) for n in result.names}
        files = [output.figure_file("summary", args.format), *fit_files(result, args.format)]
        say("\nfit (truth: the population median the synthetic cells were drawn around)",
            format_result(result, truth),
            f"\nwrote {out}/{', '.join(files)} in {time.perf_counter() - t_start:.0f} s")
        status = exit_status(result)
        if args.console.json:
            args.console.document({**fit_summary(out), "truth": truth, "exit_status": status,
                                   "out": str(out), "files": files + [STATE_FILE, LOG_FILE]})
        return status

    return _guarded("demo", args, work)


def add_demo(subparsers):
    p = subparsers.add_parser("demo", help="the main job on the bundled example data: analysis and fit",
                              description="Sigmoid analysis and a discrete-model fit of the bundled "
                              "synthetic RICM data: s0, t0 and sigma_prot_max free, a global search of "
                              f"{DEMO['starts']} starts with the best {DEMO['polish']} polished, at "
                              f"{DEMO['n_free']} + {max(DEMO['n_free'] // 2, 4)} elements, then the 95 % intervals "
                              "(profiles, or on a loss too rough for them the Gauss–Newton ones of its trend; "
                              "--no-intervals skips them); writes summary.png, fit.json, fit.png, waterfall.png, "
                              "profiles.png where it profiled (or .pdf, .svg: --format) and run.log. It takes "
                              "about a quarter of an hour on a 2-core CPU (docs/performance.md).")
    p.add_argument("--out", default="jaxspread_demo_out", metavar="DIR",
                   help="output directory (default: %(default)s)")
    p.add_argument("--model", default="discrete", help=argparse.SUPPRESS)
    _add_common(p, n_free=DEMO["n_free"])
    # A demo should finish in minutes rather than hours on a laptop: a coarser resolution (12 + 6
    # elements) and a smaller search than `fit`'s defaults (docs/fitting.md gives their cost).
    p.set_defaults(handler=_cmd_demo, starts=DEMO["starts"], polish=DEMO["polish"])
