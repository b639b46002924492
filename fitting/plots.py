"""Plots of a fit: data (mean ± SEM per density, in model time) with the fitted curves, residuals."""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxspread import plotting

__all__ = ["fitted_curves", "plot_fit"]


def fitted_curves(problem, result):
    """Model time grid (s) and the fitted contact area (µm²) per density, shape (n_d, n_t)."""
    import jax
    import jax.numpy as jnp

    onsets = np.asarray([result.onsets[c.cell_id] for c in problem.curves])
    t = jnp.asarray(problem.grid(onsets))
    config = dataclasses.replace(problem.config, max_steps=int(result.max_steps))
    areas = jax.jit(problem.simulator(config))
    a, _ = areas(jnp.asarray(result.x), t)
    return np.asarray(t), np.asarray(a)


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
            bottom.plot(c.t - o, (model - c.area) / np.asarray(problem.errors.sigma(c.area)), ".",
                        ms=2, color=colors[k], alpha=0.6)
    values = ", ".join(f"{n} = {result.values[n]:.4g} ± {result.std_errors[n]:.2g}" for n in result.names)
    top.set_title(f"{problem.model.name}: {values}", fontsize=9)
    top.set_ylabel("contact area (µm²)")
    top.legend(fontsize=8, title="data: mean ± SEM; lines: fit", title_fontsize=8)
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.set_ylabel("residual / σ")
    bottom.set_xlabel("time since contact (s)")
    top.set_xlim(min(-10.0, float(t[0])), float(t[-1]))
    fig.savefig(path, dpi=110)

