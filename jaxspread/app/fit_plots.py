"""Plots of a fit: data with the fitted curves and residuals (`plot_fit`); the global search's
waterfall and its best starts' parameters (`plot_waterfall`); the profiles (`plot_profiles`); the
population's random effects (`plot_population`); the posterior's trace and pair plots
(`plot_posterior`); the paper's Fig 2C-E analysis of the data (`plot_summary`). Each writes one
file per figure, its format the path's suffix, at `dpi` dots per inch (`plotting.save`); axes are
labelled with their units (`axis_label`), and the fit's title shows the 95 % profile intervals and
says where the fit did not converge (`fit_title`).

The inference layer returns the results; these draw them (the application layer).
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from jaxspread.app import plotting

__all__ = ["axis_label", "fit_title", "fitted_curves", "interval_text", "plot_fit", "plot_population",
           "plot_posterior", "plot_profiles", "plot_summary", "plot_waterfall", "trend_intervals", "unit_of"]


# How a table or title marks an interval end that is not closed (`jaxspread.inference.intervals.END_REASONS`).
END_MARKS = {"closed": "", "bound": "", "points": "(p)", "failed": "(f)", "unconverged": "(u)", "rough": "(g)"}


def trend_intervals(result):
    """Whether every interval of `result` is the Gauss–Newton one of a loss too rough for a
    profile (every end "rough": `jaxspread.inference.intervals.Profiles.max_roughness`)."""
    return {e for pair in result.interval_ends.values() for e in pair} == {"rough"}


def interval_text(lo, hi, opened, ends=None):
    """A 95 % interval as text, "[lo, hi]" (4 significant digits): an end open to the search box
    (`opened`, or `ends` "bound") gets < or >, an end not established its `END_MARKS`."""
    ends = ends or tuple("bound" if o else "closed" for o in opened)
    lo_text = ("<" if ends[0] == "bound" else "") + f"{lo:.4g}" + END_MARKS.get(ends[0], "?")
    hi_text = (">" if ends[1] == "bound" else "") + f"{hi:.4g}" + END_MARKS.get(ends[1], "?")
    return f"[{lo_text}, {hi_text}]"


def unit_of(name):
    """The interface unit of the `jaxspread.Params` field `name` ("µm", "Pa"; "" for a dimensionless
    field, one whose unit is a description such as site_shift's, or a name that is no field)."""
    from jaxspread.physics.params import FIELDS

    unit = FIELDS[name].unit if name in FIELDS else ""
    return "" if unit.startswith("(") else unit


def axis_label(name, unit=None):
    """An axis label for the parameter `name`: "name (unit)", the unit `unit` or else `unit_of(name)`;
    the name alone where there is no unit."""
    unit = unit_of(name) if unit is None else unit
    return f"{name} ({unit})" if unit else name


def fit_title(problem, result):
    """The fit figure's title: the model, then each free parameter's value and unit with its 95 %
    profile interval (`result.intervals`; "no profile interval" where it has none, e.g. with
    --no-intervals), two a line; a first line "NOT CONVERGED (outcome): message" where the
    result's `outcome` is not "converged" (a stalled, failed or unfinished fit)."""
    parts = []
    for n in result.names:
        text = f"{n} = {result.values[n]:.4g}" + (f" {unit_of(n)}" if unit_of(n) else "")
        if n in result.intervals:
            text += " " + interval_text(*result.intervals[n], result.intervals_open.get(n, (False, False)),
                                        result.interval_ends.get(n))
        else:
            text += " (no profile interval)"
        parts.append(text)
    lines = [", ".join(parts[k:k + 2]) for k in range(0, len(parts), 2)]
    kind = ("Gauss–Newton intervals of the loss's trend (g: too rough for a profile)" if trend_intervals(result)
            else "profile intervals")
    head = f"{problem.model.name}" + (f": 95 % {kind}" if result.intervals else "")
    if result.outcome != "converged":
        head = f"NOT CONVERGED ({result.outcome}): {result.message}\n{head}"
    return "\n".join([head, *lines])


def fitted_curves(problem, result):
    """Model time grid (s) and the fitted contact area (µm²) per density, shape (n_d, n_t): the
    fit's own curves (`FitResult.model_curves`), or simulated anew for a result without them."""
    import jax
    import jax.numpy as jnp

    if result.model_curves is not None:
        return np.asarray(result.model_time), np.asarray(result.model_curves)[:len(problem.densities)]

    onsets = np.asarray([result.onsets[c.cell_id] for c in problem.curves])
    t = jnp.asarray(problem.grid(onsets))
    config = dataclasses.replace(problem.config, max_steps=int(result.max_steps))
    areas = jax.jit(problem.simulator(config, reverse=False))
    a, _ = areas(jnp.asarray(result.x)[None, :problem.n_free], t)
    return np.asarray(t), np.asarray(a[0][:len(problem.densities)])  # the contact-area rows


def plot_fit(problem, result, path, bin_width=6.0, dpi=None):
    """Write the figure (format: `path`'s suffix; `plotting.save`): data (mean ± SEM per density, aligned at the fitted onsets) and the fit;
    below, the weighted residuals of every observation against model time."""
    import matplotlib

    t, a = fitted_curves(problem, result)
    densities = problem.densities
    colors = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, len(densities)))
    fig = plotting.figure((7.0, 6.5))
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1.2])
    idx = problem.density_index()
    for k, rho in enumerate(densities):
        cells = [(c, result.onsets[c.cell_id]) for c, i in zip(problem.curves, idx) if i == k]
        tau = np.concatenate([c.t - o for c, o in cells])
        area = np.concatenate([c.area for c, _ in cells])
        tm, am, se = plotting.binned_mean(tau, area, bin_width)
        top.errorbar(tm, am, yerr=se, fmt="o", ms=3, color=colors[k], alpha=0.8, lw=1,
                     label=f"{rho:g} µm⁻² ({len(cells)} cells)")
        top.plot(t, a[k], "-", color=colors[k], lw=2)
        for c, o in cells:
            model = np.interp(c.t - o, t, a[k])
            bottom.plot(c.t - o, (model - c.area) / problem.area_sigma(c, model), ".",
                        ms=2, color=colors[k], alpha=0.6)
    top.set_title(fit_title(problem, result), fontsize=9, color="C3" if result.outcome != "converged" else "k")
    top.set_ylabel("contact area (µm²)")
    top.legend(fontsize=8, title="data: mean ± SEM; lines: fit", title_fontsize=8)
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.set_ylabel("residual / σ")
    bottom.set_xlabel("time since contact (s)")
    top.set_xlim(min(-10.0, float(t[0])), float(t[-1]))
    plotting.save(fig, path, dpi)



def plot_waterfall(result, path, best=8, dpi=None):
    """Write a figure of the global search, as parameter-estimation toolboxes show it first.

    Left: the loss of every start, sorted (screened: after its onsets were fitted; polished: the
    local fits' final losses), relative to the best, on a log scale. Right: the free parameters
    of the `best` lowest starts (polished first) side by side, relative to the best fit.
    """
    fig = plotting.figure((10.0, 3.8))
    left, right = fig.subplots(1, 2)
    screened = np.sort([s["loss"] for s in result.starts if s["loss"] is not None])
    polished = np.sort([o["loss"] for o in result.optima])
    floor = result.loss
    left.semilogy(np.arange(1, screened.size + 1), screened - floor + 1.0, "o", mfc="none", color="0.5",
                  label="screened starts")
    left.semilogy(np.arange(1, polished.size + 1), polished - floor + 1.0, "o", color="C3",
                  label="polished (local fits)")
    left.set_xlabel("start (sorted by loss)")
    left.set_ylabel("loss − best loss + 1")
    left.set_title(f"{len(result.starts)} starts, best loss {floor:.6g}", fontsize=9)
    left.legend(fontsize=8)
    rows = [(f"fit {k + 1}", o["values"], "C3") for k, o in enumerate(result.optima)]
    order = np.argsort([s["loss"] if s["loss"] is not None else np.inf for s in result.starts])
    rows += [(f"start {i}", result.starts[i]["values"], "0.6") for i in order[:max(best - len(rows), 0)]]
    names = list(result.names)
    for label, values, color in rows:
        ratio = [values[n] / result.values[n] for n in names]
        right.plot(ratio, np.arange(len(names)), "o-", color=color, alpha=0.8, lw=1, ms=4)
    right.axvline(1.0, color="k", lw=0.8)
    right.set_xscale("log")
    right.set_yticks(np.arange(len(names)), names)
    right.set_xlabel("value / best fit's value")
    right.set_title("red: polished fits; grey: best screened starts", fontsize=9)
    plotting.save(fig, path, dpi, default=100)


def plot_profiles(result, path, dpi=None):
    """Write a figure of each profile likelihood (Δχ² against the value) with the 95 % threshold
    and interval; an open end (the profile stays below 3.84 to the search box) is marked."""
    from ..inference.intervals import LEVEL_95

    profiles = result.profiles
    fig = plotting.figure((3.2 * max(len(profiles), 1), 3.2))
    axes = np.atleast_1d(fig.subplots(1, max(len(profiles), 1)))
    for ax, (name, p) in zip(axes, profiles.items()):
        ax.plot(p["values"], p["delta_chi2"], "o-", ms=4)
        ax.axhline(LEVEL_95, color="k", ls="--", lw=0.8)
        lo, hi = (result.intervals.get(name) or result.combinations[name]["interval"])
        ax.axvspan(lo, hi, color="C0", alpha=0.12)
        opened = p.get("open", [False, False])
        title = name + ("  (open " + " and ".join(s for s, o in zip(("below", "above"), opened) if o) + ")"
                        if any(opened) else "")
        ax.set_title(title, fontsize=9)
        ax.set_xscale("log")
        ax.set_xlabel(axis_label(name, result.combinations.get(name, {}).get("unit")))
        ax.set_ylabel("Δχ² (profile − best fit)")
    plotting.save(fig, path, dpi, default=100)


def plot_population(problem, result, path, dpi=None):
    """Write a figure of a random-effects fit: each cell's value of every parameter with a random
    effect against its ligand density (log scale), the population median (line) and its 95 %
    interval (band), and the median·exp(±1.96 ω) range that holds 95 % of the population (dashes)."""
    effects = list(result.effects)
    fig = plotting.figure((3.6 * len(effects), 3.4))
    axes = np.atleast_1d(fig.subplots(1, len(effects)))
    densities = np.asarray([c.density for c in problem.curves])
    for ax, name in zip(axes, effects):
        values = np.asarray([result.cells[c.cell_id][name] for c in problem.curves])
        median, (lo, hi), w = result.medians[name], result.median_intervals[name], result.spreads[name]
        ax.axhspan(lo, hi, color="C0", alpha=0.15, label="median, 95 % interval")
        ax.axhline(median, color="C0", lw=1.5)
        for f in (np.exp(-1.96 * w), np.exp(1.96 * w)):
            ax.axhline(median * f, color="C0", ls="--", lw=0.8)
        ax.semilogx(densities, values, "o", color="C3", ms=4, label="cells")
        ax.set_yscale("log")
        ax.set_xlabel("ligand density (µm⁻²)")
        ax.set_ylabel(axis_label(name))
        ax.set_title(f"{name}: median {median:.3g}, ω = {w:.2g}", fontsize=9)
        ax.legend(fontsize=7)
    plotting.save(fig, path, dpi, default=100)


def plot_posterior(result, trace_path, pair_path, dpi=None):
    """Trace plot of every variable and pair plot of the free parameters (ArviZ; format: each
    path's suffix)."""
    from jaxspread.inference.posterior import _arviz

    az = _arviz()
    idata = result.inference_data
    names = list(result.names)
    rows = len(names) + 1
    fig = plotting.figure((9.0, 2.0 * rows))
    az.plot_trace(idata, var_names=names + ["onset"], axes=fig.subplots(rows, 2, squeeze=False))
    plotting.save(fig, trace_path, dpi, default=100)
    pair = names if len(names) > 1 else names + ["onset"]  # one parameter: against the onsets
    k = (len(names) if len(names) > 1 else 1 + len(result.cells)) - 1
    fig = plotting.figure((2.6 * k, 2.6 * k))
    az.plot_pair(idata, var_names=pair, divergences=True, ax=fig.subplots(k, k, squeeze=False))
    plotting.save(fig, pair_path, dpi, default=100)


def _density_axis(ax, densities: np.ndarray) -> None:
    """Log density axis; symmetric-log if a zero (ligand-free control) density is present."""
    positive = densities[densities > 0]
    if positive.size < densities.size:
        ax.set_xscale("symlog", linthresh=float(positive.min()) if positive.size else 1.0)
    else:
        ax.set_xscale("log")
    ax.set_xlabel("ligand density (molecules/µm²)")


def plot_summary(curveset, fits, path: str | os.PathLike, dt: float = 1.0, dpi: float | None = None) -> None:
    """Write a three-panel figure of the paper's Fig 2C-E analysis to `path`.

    Panels: (1) aligned mean ± SEM contact area per density against t - t_half; (2) spreading speed
    (maximal slope, µm²/s) and (3) plateau A_max (µm²) against density on a log axis, each cell as a
    dot and the per-density mean ± SEM as an error bar.
    """
    import matplotlib
    from jaxspread.inference.metrics import aligned_mean_curves, summarize

    rows = summarize(curveset, fits)
    means = aligned_mean_curves(curveset, fits, dt=dt)
    densities = curveset.densities
    fig = plotting.figure((13.0, 4.0))
    ax_curve, ax_speed, ax_plateau = fig.subplots(1, 3)
    palette = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.9, densities.size))

    for color, row in zip(palette, rows):
        m = means[row.density]
        label = f"{row.density:g} /µm² ({row.n_cells} cells)"
        ax_curve.plot(m.t, m.mean, color=color, label=label)
        ax_curve.fill_between(m.t, m.mean - m.sem, m.mean + m.sem, color=color, alpha=0.25)
    ax_curve.set_xlabel("time from half-rise, t − t_half (s)")
    ax_curve.set_ylabel("contact area (µm²)")
    ax_curve.set_title("aligned mean ± SEM")
    ax_curve.legend(fontsize="small")

    good = [f for f in fits if f.converged]
    cell_density = [f.density for f in good]
    row_density = [r.density for r in rows]
    panels = (
        (ax_speed, [f.max_slope for f in good], [(r.speed_mean, r.speed_sem) for r in rows],
         "spreading speed (µm²/s)"),
        (ax_plateau, [f.a_max for f in good], [(r.plateau_mean, r.plateau_sem) for r in rows],
         "maximal contact area (µm²)"),
    )
    for ax, cell_values, mean_sem, ylabel in panels:
        ax.scatter(cell_density, cell_values, s=12, color="0.6", label="cells")
        mean, sem = zip(*mean_sem)
        ax.errorbar(row_density, mean, yerr=sem, fmt="o", color="k", capsize=3,
                    label="mean ± SEM")
        _density_axis(ax, densities)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{ylabel.split(' (')[0]}: cells and mean ± SEM")
        ax.set_ylim(bottom=0.0)
        ax.legend(fontsize="small")
    plotting.save(fig, os.fspath(path), dpi, default=120)
