"""How smooth is what the local solver sees: the simulated curve and the fit's loss, in each parameter.

Two measurements (issues 25 and 26):

1. `derivative`: ∂/∂s0 of Σₜ A(t) for one cell (discrete model, 12 + 6 elements, 300 µm⁻²,
   s0 = 0.8 µm, saves every 2 s over 0–230 s) by central differences at h = 1e-2 … 1e-5 µm and by
   forward-mode AD (`jax.jvp` through the while-loop simulator), and by forward differences at
   relative steps 1e-12 … 1e-6 (equal if the curve responds in proportion: no rounding noise, no
   chaos). On a smooth curve the differences agree with each other and with AD as h shrinks.
2. `loss`: the loss of the bundled example's fit (the demo's problem: discrete model, s0, t0,
   σ_prot,max free, onsets fixed at their best for the start) along each free parameter, over
   ±`span` (relative) at `spacing`, plotted (`--plot PATH`). Its roughness is the rms deviation of
   χ² = 2·loss from a quartic fitted over the scan, beside the number of interior local minima;
   compare with what the solver's convergence gate resolves (`LevenbergMarquardt.chi2_tol`, 0.1 in χ²).
   With `--at FIT.json` the scan is about a fit's optimum (the demo's fit.json), and
   "centre − trend" says whether the optimum sits in a dip narrower than the spacing: χ² at
   the optimum minus the quartic through the other points.

With `--fixed-step DT` and `--lower-reference fixed` the derivative part isolates what forward
mode leaves out: the time grid's motion with the parameters (held by `stop_gradient`) and the
consistent Eq 11's dA_c,trans/dθ (`Protrusion`); with both, AD and small-h differences agree.

`--shifts K` averages each density's curve over K lateral shifts of the ligand rings (as
`FitProblem.shifts` does). Prints a table and the load average; `--json PATH` writes it.

Usage::

    python benchmarks/smoothness.py [--part derivative|loss|both] [--shifts 1] [--span 0.05]
        [--spacing 0.0005] [--params s0,t0,sigma_prot_max] [--bond-width W] [--at FIT.json] [--plot PATH]
        [--json PATH] [--quick]

The issue's full loss scan (±5 % at 0.05 %, three parameters) is 603 evaluations of 4 × K runs:
about 25 min per shift on a 2-core CPU; `--quick` is a smoke test (8 elements, 5 points).
"""

import argparse
import json
import os
import sys
import time


def _config(n_free, fixed_step=None):
    """The resolution; with `fixed_step` (s), every step that long (Courant and contact-advance limits off)."""
    from jaxspread import Config, SemiImplicit

    config = Config(n_free=n_free, n_disk=max(n_free // 2, 4))
    if fixed_step is None:
        return config
    return Config(n_free=n_free, n_disk=max(n_free // 2, 4), dt_max=fixed_step, step=SemiImplicit(courant=1e3),
                  contact_advance=1e3)


def _model(bond_width, lower_reference=None):
    from jaxspread import get_model

    options = {k: v for k, v in (("bond_width", bond_width), ("lower_reference", lower_reference)) if v is not None}
    return get_model("discrete", **options)


def derivative(n_free, shifts, bond_width=None, steps=(1e-2, 1e-3, 1e-4, 1e-5), fixed_step=None,
               lower_reference=None):
    """Central differences of Σₜ A(t) in s0 at each step, and the forward-mode derivative."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxspread import Params, make_simulator

    t_save = jnp.arange(0.0, 230.01, 2.0)
    run = make_simulator(_model(bond_width, lower_reference), _config(n_free, fixed_step), 230.0, reverse=False)
    shift = jnp.arange(shifts) / shifts
    base = Params(rho_l=300.0)

    def total(s0):
        p = base.replace(s0=jnp.full(shifts, s0), site_shift=shift) if shifts > 1 else base.replace(s0=s0)
        return jnp.sum(jnp.mean(jnp.reshape(run(p, t_save).contact_area, (shifts, -1)), axis=0))

    values = jax.jit(jax.vmap(total))
    s0 = 0.8
    tiny = (1e-12, 1e-10, 1e-8, 1e-6)  # relative: does the curve respond in proportion (no rounding noise)?
    points = np.concatenate([[s0 + h, s0 - h] for h in steps] + [[s0, s0 * (1 + e)] for e in tiny])
    t0 = time.perf_counter()
    sums = np.asarray(values(jnp.asarray(points)))
    rows = [{"h": h, "central_difference": float((sums[2 * i] - sums[2 * i + 1]) / (2 * h))}
            for i, h in enumerate(steps)]
    k = 2 * len(steps)
    rows += [{"h": s0 * e, "forward_difference": float((sums[k + 2 * i + 1] - sums[k + 2 * i]) / (s0 * e))}
             for i, e in enumerate(tiny)]
    value, slope = jax.jit(lambda s: jax.jvp(total, (s,), (jnp.ones(()),)))(jnp.asarray(s0))
    rows.append({"h": 0.0, "forward_mode": float(slope), "sum": float(value)})
    return rows, time.perf_counter() - t0


def loss_scan(n_free, shifts, span, spacing, names, bond_width=None, quick=False, at=None):
    """The fit's loss along each free parameter (relative offsets), onsets at their best for the
    start; with `at` (a fit.json of the bundled example at this resolution), about that fit's
    optimum instead, every unknown but the scanned one at its fitted value and σ at its model
    (the fit's final weights)."""
    import jax.numpy as jnp
    import numpy as np

    from jaxspread.inference.data import load_curves
    from jaxspread.inference.example import example_data_path
    from jaxspread.inference.fitter import prepare
    from jaxspread.inference.problem import FitProblem
    from jaxspread.inference.search import data_half_rise, MultiStart
    from jaxspread import Params

    model = _model(bond_width)
    problem = FitProblem(load_curves(example_data_path()), model, ("s0", "t0", "sigma_prot_max"),
                         start=Params(mu=model.viscosity), config=_config(n_free), shifts=shifts)
    objective = prepare(problem, scale=1.5)
    if at is None:
        start = MultiStart(starts=1)  # the problem's start, with its best onsets
        x0 = start.screen(objective, start.design(problem), data_half_rise(problem), progress=False).x[0]
    else:
        saved = json.loads(open(at).read())
        if len(saved["x"]) != problem.n_free + problem.n_curves:
            raise SystemExit(f"{at}: not a fit of the bundled example ({len(saved['x'])} unknowns)")
        x0 = np.asarray(saved["x"], float)
        objective.sigma = objective.model_sigma(x0)
    n = 2 if quick else int(round(span / spacing))
    offsets = np.linspace(-span, span, 2 * n + 1)
    scans, t0 = {}, time.perf_counter()
    for name in names:
        i = problem.free.index(name)
        X = np.repeat(x0[None], offsets.size, axis=0)
        X[:, i] = x0[i] + np.log1p(offsets)  # the fit unit of a positive parameter is its log
        r = np.asarray(objective.residuals_many(jnp.asarray(X)))
        chi2 = np.sum(r * r, axis=1)
        scans[name] = {"offset": offsets.tolist(), "chi2": chi2.tolist(), **roughness(offsets, chi2)}
    return scans, time.perf_counter() - t0


def roughness(offsets, chi2):
    """rms of χ² about a quartic fitted over the scan, and its interior local minima."""
    import numpy as np

    ok = np.isfinite(chi2)
    if ok.sum() < 6:
        return {"rms_about_quartic": float("nan"), "local_minima": 0, "centre_minus_trend": float("nan")}
    fit = np.polyval(np.polyfit(offsets[ok], chi2[ok], 4), offsets[ok])
    c = chi2[ok]
    minima = int(np.sum((c[1:-1] < c[:-2]) & (c[1:-1] < c[2:])))
    # The centre against the quartic through every other point: a narrow dip (or spike) there.
    others = ok & (np.arange(chi2.size) != chi2.size // 2)
    centre = chi2[chi2.size // 2] - np.polyval(np.polyfit(offsets[others], chi2[others], 4), offsets[chi2.size // 2])
    return {"rms_about_quartic": float(np.sqrt(np.mean((c - fit) ** 2))), "local_minima": minima,
            "centre_minus_trend": float(centre)}


def plot(scans, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(scans), figsize=(4 * len(scans), 3.2), squeeze=False)
    for ax, (name, s) in zip(axes[0], scans.items()):
        chi2 = np.asarray(s["chi2"])
        ax.plot(100 * np.asarray(s["offset"]), chi2 - np.nanmin(chi2), ".-", ms=2, lw=0.6)
        ax.set_xlabel(f"{name}: change (%)")
        ax.set_title(f"rms {s['rms_about_quartic']:.2g}, {s['local_minima']} local minima", fontsize=9)
    axes[0][0].set_ylabel("χ² − min χ²")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--part", choices=("derivative", "loss", "both"), default="both")
    p.add_argument("--shifts", type=int, default=1)
    p.add_argument("--n-free", type=int, default=12)
    p.add_argument("--bond-width", type=float, help="DiscreteContact.bond_width (µm; default the model's)")
    p.add_argument("--fixed-step", type=float, metavar="DT",
                   help="derivative part: every step DT s long (a time grid that does not move with s0)")
    p.add_argument("--lower-reference", choices=("consistent", "fixed"),
                   help="derivative part: Eq 11's A_trans_ref (Protrusion.lower_reference; default the model's)")
    p.add_argument("--span", type=float, default=0.05)
    p.add_argument("--spacing", type=float, default=0.0005)
    p.add_argument("--params", default="s0,t0,sigma_prot_max")
    p.add_argument("--plot")
    p.add_argument("--json")
    p.add_argument("--at", metavar="FIT.json",
                   help="loss part: scan about this fit's optimum (a fit.json of the bundled example, e.g. "
                   "the demo's, at --n-free) with σ at its model, instead of about the start")
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    n_free = 8 if args.quick else args.n_free

    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxspread.app.cache

    jaxspread.app.cache.enable()
    out = {"n_free": n_free, "shifts": args.shifts, "bond_width": args.bond_width, "load_before": os.getloadavg()[0]}
    if args.part in ("derivative", "both"):
        rows, wall = derivative(n_free, args.shifts, args.bond_width,
                                (1e-2, 1e-4) if args.quick else (1e-2, 1e-3, 1e-4, 1e-5),
                                args.fixed_step, args.lower_reference)
        out["derivative"], out["derivative_wall_s"] = rows, wall
        print(f"∂/∂s0 of Σ A(t) (µm²/µm), discrete, 300 µm⁻², {n_free} elements, {args.shifts} shift(s):")
        for row in rows:
            kind = "central" if "central_difference" in row else "forward" if "forward_difference" in row else ""
            label = f"{kind} h = {row['h']:.1e}" if row["h"] else "forward mode (AD)"
            value = row.get("central_difference", row.get("forward_difference", row.get("forward_mode")))
            print(f"  {label:>22}  {value:10.1f}")
    if args.part in ("loss", "both"):
        names = [n for n in args.params.split(",") if n]
        scans, wall = loss_scan(n_free, args.shifts, args.span, args.spacing, names, args.bond_width, args.quick,
                                args.at)
        out["loss"], out["loss_wall_s"] = scans, wall
        print(f"χ² along each parameter, ±{100 * args.span:g} % at {100 * args.spacing:g} %:")
        print(f"  {'parameter':<16}{'rms about quartic':>18}{'local minima':>14}{'centre − trend':>16}")
        for name, s in scans.items():
            print(f"  {name:<16}{s['rms_about_quartic']:18.3g}{s['local_minima']:14d}{s['centre_minus_trend']:16.3g}")
        if args.plot:
            plot(scans, args.plot, f"bundled example, discrete, {n_free} elements, {args.shifts} shift(s)")
    out["load_after"] = os.getloadavg()[0]
    print(f"load average {out['load_before']:.2f} → {out['load_after']:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
