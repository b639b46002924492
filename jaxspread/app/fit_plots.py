"""Plots of a fit: data with the fitted curves and residuals (`plot_fit`); the global search's
waterfall and its best starts' parameters (`plot_waterfall`); the profiles (`plot_profiles`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxspread.app import plotting

__all__ = ["fitted_curves", "plot_fit", "plot_population", "plot_profiles", "plot_waterfall"]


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


def plot_fit(problem, result, path, bin_width=6.0):
    """Write a PNG: data (mean ± SEM per density, aligned at the fitted onsets) and the fit;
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
            bottom.plot(c.t - o, (model - c.area) / problem.area_sigma(c), ".",
                        ms=2, color=colors[k], alpha=0.6)
    values = ", ".join(f"{n} = {result.values[n]:.4g}" + ("" if result.std_errors[n] is None
                                                          else f" ± {result.std_errors[n]:.2g}") for n in result.names)
    top.set_title(f"{problem.model.name}: {values}", fontsize=9)
    top.set_ylabel("contact area (µm²)")
    top.legend(fontsize=8, title="data: mean ± SEM; lines: fit", title_fontsize=8)
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.set_ylabel("residual / σ")
    bottom.set_xlabel("time since contact (s)")
    top.set_xlim(min(-10.0, float(t[0])), float(t[-1]))
    fig.savefig(path, dpi=110)



def plot_waterfall(result, path, best=8):
    """Write a PNG of the global search, as parameter-estimation toolboxes show it first.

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
    fig.savefig(path, dpi=100)


def plot_profiles(result, path):
    """Write a PNG of each profile likelihood (Δχ² against the value) with the 95 % threshold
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
        ax.set_xlabel(name)
        ax.set_ylabel("Δχ²")
    fig.savefig(path, dpi=100)


def plot_population(problem, result, path):
    """Write a PNG of a random-effects fit: each cell's value of every parameter with a random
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
        ax.set_ylabel(name)
        ax.set_title(f"{name}: median {median:.3g}, ω = {w:.2g}", fontsize=9)
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=100)
