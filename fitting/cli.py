"""`jaxspread fit` and `jaxspread demo` (registered by `jaxspread.cli.build_parser`).

- `jaxspread fit DATA.csv --model M --free a,b,c --out DIR [--set name=value ...]` fits the
  model to the curves and writes `DIR/fit.json` (DESIGN.md §5 keys first), `DIR/fit.png` and,
  after every iteration, `DIR/fit_state.json`; `--resume` continues from that state (the same
  command line is required). `--profile` adds profile likelihoods (`DIR/profiles.png`, in fit.json).
- `jaxspread demo [--out DIR]`: the main job on the bundled synthetic example data: the paper's
  sigmoid analysis (table, `summary.png`), then the discrete model fitted for s0, t0 and
  σ_prot,max (`fit.json`, `fit.png`), compared with the values the data were made with.
Exit status 2 for bad options or data (one line naming the problem), 1 if the fit did not converge.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

from .data import DataError, load_curves

STATE_FILE = "fit_state.json"


class FitError(ValueError):
    """A bad `fit` option (reported as one line, exit status 2)."""


def _split_pairs(items, what):
    """['name=a:b', ...] -> {name: (a, b)} with floats."""
    out = {}
    for text in items or ():
        name, sep, rest = text.partition("=")
        lo, sep2, hi = rest.partition(":")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise FitError(f"--{what} {text!r}: expected name=A:B with numbers A and B") from None
        if not (sep and sep2):
            raise FitError(f"--{what} {text!r}: expected name=A:B")
    return out


def build_problem(args, curves):
    from jaxspread import Config, Params, get_model
    from jaxspread.params import params_from_strings

    from .problem import FitProblem

    try:
        options = {} if args.bond_width is None else {"bond_width": args.bond_width}
        if options and not args.model.startswith("discrete"):
            raise FitError(f"--bond-width applies to the discrete models, not {args.model!r}")
        model = get_model(args.model, **options)
        free = tuple(n.strip() for n in args.free.split(",") if n.strip())
        start = params_from_strings(Params(mu=model.viscosity), args.set or ())
        if args.n_free is not None and args.n_free < 8:
            raise FitError(f"--n-free must be at least 8 elements, got {args.n_free}")
        if args.max_iter < 1 or args.shifts < 1:
            raise FitError("--max-iter and --shifts must be at least 1")
        config = Config() if args.n_free is None else Config(n_free=args.n_free, n_disk=max(args.n_free // 2, 4))
        return FitProblem(curves, model, free, start=start, config=config,
                          bounds=_split_pairs(args.bounds, "bounds"), priors=_split_pairs(args.prior, "prior"),
                          shifts=args.shifts)
    except ValueError as e:
        raise FitError(str(e)) from None


def _options(args):
    keys = ("data", "model", "free", "set", "bounds", "prior", "shifts", "n_free", "bond_width", "solver")
    return {k: getattr(args, k) for k in keys}


def run_fit(args, curves, out):
    """Fit with progress, state file and resume; write fit.json and fit.png. Returns the result."""
    from .fit import fit, profile_likelihood
    from .plots import plot_fit
    from .solvers import LevenbergMarquardt, OptaxSolver

    problem = build_problem(args, curves)
    solver = LevenbergMarquardt(max_iter=args.max_iter) if args.solver == "lm" else OptaxSolver(max_iter=args.max_iter)
    state_path = out / STATE_FILE
    state = None
    if getattr(args, "resume", False):
        if not state_path.is_file():
            raise FitError(f"--resume: no {state_path} to resume from")
        saved = json.loads(state_path.read_text())
        if saved.get("options") != _options(args):
            raise FitError(f"--resume: {state_path} was written by a different command line "
                           f"({saved.get('options')}); rerun without --resume or with the same options")
        state = saved["state"]
        print(f"resuming from iteration {state['iteration']} ({state_path})", flush=True)

    def save_state(s):
        tmp = state_path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"options": _options(args), "state": s}))
        tmp.replace(state_path)

    result = fit(problem, solver=solver, state=state, callback=save_state, progress=True)
    payload = result.to_json()
    payload["model"] = problem.model.name
    payload["data"] = str(args.data)
    if getattr(args, "profile", False):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(problem.free), figsize=(3.2 * len(problem.free), 3.0), squeeze=False)
        payload["profiles"] = {}
        for ax, name in zip(axes[0], problem.free):
            print(f"profile likelihood of {name} ...", flush=True)
            prof = profile_likelihood(problem, result, name, progress=True)
            payload["profiles"][name] = {"values": prof.values.tolist(), "delta_chi2": prof.delta_chi2.tolist(),
                                         "interval95": list(prof.interval)}
            ax.plot(prof.values, prof.delta_chi2, "o-")
            ax.axhline(3.84, color="k", ls="--", lw=0.8)
            ax.set_xlabel(name)
            ax.set_ylabel("Δχ²")
        fig.tight_layout()
        fig.savefig(out / "profiles.png", dpi=100)
        plt.close(fig)
    (out / "fit.json").write_text(json.dumps(payload, indent=2))
    plot_fit(problem, result, out / "fit.png")
    return problem, result


def format_result(result, truth=None):
    lines = [f"{'parameter':>16} {'value':>12} {'std error':>12}" + (f" {'true':>10}" if truth else "")]
    for n in result.names:
        row = f"{n:>16} {result.values[n]:12.5g} {result.std_errors[n]:12.3g}"
        if truth:
            row += f" {truth.get(n, float('nan')):10.5g}"
        lines.append(row)
    lines.append(f"loss {result.loss:.5g}, {result.iterations} iterations, {result.message}, "
                 f"{result.wall_time:.0f} s")
    if len(result.names) > 1:
        c = np.asarray(result.correlation)
        pairs = [f"{a}–{b} {c[i, j]:+.2f}" for i, a in enumerate(result.names)
                 for j, b in enumerate(result.names) if j > i]
        lines.append("correlations: " + ", ".join(pairs))
    return "\n".join(lines)


def _prepare_out(out):
    out = pathlib.Path(out)
    if out.exists() and not out.is_dir():
        raise FitError(f"--out {out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    return out


def _cmd_fit(args):
    try:
        curves = load_curves(args.data)
        out = _prepare_out(args.out)
        for s in curves.skipped:
            print(f"note: skipped line {s.row} ({s.reason})", flush=True)
        _, result = run_fit(args, curves, out)
    except (FitError, DataError, FileNotFoundError) as e:
        print(f"jaxspread fit: error: {e}", file=sys.stderr)
        return 2
    print(format_result(result))
    print(f"wrote {out / 'fit.json'} and {out / 'fit.png'}")
    return 0 if result.converged else 1


def _add_common(p):
    p.add_argument("--free", default="s0,t0,sigma_prot_max", metavar="A,B,...",
                   help="parameters to fit, comma-separated (any Params field but rho_l, site_shift; "
                   "default: %(default)s)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="starting value (free parameters) or fixed value (the others); repeatable")
    p.add_argument("--bounds", action="append", metavar="NAME=LO:HI", help="bounds of a free parameter")
    p.add_argument("--prior", action="append", metavar="NAME=VALUE:SDLOG",
                   help="log-normal prior on a free parameter (sd of the natural log)")
    p.add_argument("--shifts", type=int, default=1, metavar="K", help="site shifts averaged (discrete models)")
    p.add_argument("--n-free", type=int, default=None, metavar="N",
                   help="free-surface elements of the simulations (default: the simulator's converged "
                   "default, jaxspread.Config().n_free)")
    p.add_argument("--bond-width", type=float, default=None, metavar="W",
                   help="width of the soft bond rule of the discrete models (µm; default: the model's)")
    p.add_argument("--solver", choices=("lm", "optax"), default="lm",
                   help="Levenberg–Marquardt (default) or optax Adam + L-BFGS")
    p.add_argument("--max-iter", type=int, default=20, metavar="N", help="iterations (default %(default)s)")
    p.add_argument("--profile", action="store_true", help="also compute profile likelihoods")


def add_fit(subparsers):
    from jaxspread.models import MODELS

    p = subparsers.add_parser("fit", help="fit a model to RICM contact-area curves",
                              description="Fit model parameters (and one onset per curve) to a long CSV "
                              "(cell_id, ligand_density_per_um2, time_s, contact_area_um2).")
    p.add_argument("data", metavar="DATA.csv")
    p.add_argument("--model", required=True, choices=tuple(MODELS), help="model version")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--resume", action="store_true", help=f"continue from DIR/{STATE_FILE}")
    _add_common(p)
    p.set_defaults(handler=_cmd_fit)


def _cmd_demo(args):
    from .example import example_data_path
    from .metrics import fit_sigmoids, format_table, plot_summary, summarize

    t_start = time.perf_counter()
    try:
        out = _prepare_out(args.out)
        args.data = example_data_path()
        curves = load_curves(args.data)
        print(f"bundled example data (synthetic, see README): {len(curves)} cells at densities "
              f"{', '.join(f'{d:g}' for d in curves.densities)} µm⁻²\n")
        sigmoids = fit_sigmoids(curves)
        print("the paper's analysis (Fig 2): sigmoid fit per cell, mean ± SEM per density")
        print(format_table(summarize(curves, sigmoids)) + "\n")
        plot_summary(curves, sigmoids, out / "summary.png")
        problem, result = run_fit(args, curves, out)
    except (FitError, DataError) as e:
        print(f"jaxspread demo: error: {e}", file=sys.stderr)
        return 2
    from jaxspread import Params

    truth = {n: getattr(Params(), n) for n in result.names}
    print("\nfit (truth: the population median the synthetic cells were drawn around)")
    print(format_result(result, truth))
    print(f"\nwrote {out}/summary.png, fit.json, fit.png in {time.perf_counter() - t_start:.0f} s")
    return 0 if result.converged else 1


def add_demo(subparsers):
    p = subparsers.add_parser("demo", help="the main job on the bundled example data: analysis and fit",
                              description="Sigmoid analysis and a discrete-model fit of the bundled "
                              "synthetic RICM data; writes summary.png, fit.json, fit.png.")
    p.add_argument("--out", default="jaxspread_demo_out", metavar="DIR",
                   help="output directory (default: %(default)s)")
    p.add_argument("--model", default="discrete", help=argparse.SUPPRESS)
    p.add_argument("--resume", action="store_true", help=f"continue from DIR/{STATE_FILE}")
    _add_common(p)
    p.set_defaults(handler=_cmd_demo)
