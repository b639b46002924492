"""The paper's Fig 2 analysis of contact-area curves: per-density summaries of the sigmoid fits.

The per-cell sigmoid fits are `jaxspread.inference.sigmoids` (`fit_sigmoids`, `SigmoidFit`).
Per density, speeds and plateaus are summarized as mean, standard deviation and standard error of
the mean over the cells whose fit converged (the paper's Fig 2D-E error bars are SDs; Fig 2C's are
SEMs: both are reported). Mean curves (Fig 2C) are computed after aligning every cell at its fitted
half-rise time t_half. The figure of this analysis is `jaxspread.app.fit_plots.plot_summary`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from .data import CurveSet

__all__ = [
    "AlignedMean",
    "DensitySummary",
    "aligned_curves",
    "aligned_mean_curves",
    "format_table",
    "mean_sd_sem",
    "summarize",
]


def _check_matching(curveset: CurveSet, fits) -> None:
    ids = [c.cell_id for c in curveset]
    fit_ids = [f.cell_id for f in fits]
    if ids != fit_ids:
        raise ValueError(f"fits do not match the curves: cells {ids} but fits for {fit_ids}")


def mean_sd_sem(values) -> tuple[float, float, float]:
    """Mean, sample standard deviation (ddof=1) and standard error SD/sqrt(n) of `values`.

    SD and SEM are NaN for fewer than 2 values; all three are NaN for none.
    """
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    if x.size == 1:
        return float(x[0]), math.nan, math.nan
    sd = float(np.std(x, ddof=1))
    return float(np.mean(x)), sd, sd / math.sqrt(x.size)


@dataclasses.dataclass(frozen=True)
class DensitySummary:
    """Fig 2D-E statistics at one ligand density, over the cells whose fit converged.

    Speeds are maximal slopes in µm²/s, plateaus are A_max in µm²; `*_sd` is the sample standard
    deviation and `*_sem` the standard error of the mean. `n_failed` counts cells left out because
    their fit did not converge.
    """

    density: float
    n_cells: int
    n_failed: int
    speed_mean: float
    speed_sd: float
    speed_sem: float
    plateau_mean: float
    plateau_sd: float
    plateau_sem: float


def summarize(curveset: CurveSet, fits) -> list[DensitySummary]:
    """Per-density mean, SD and SEM of the spreading speed and the plateau (paper Fig 2D-E).

    **Arguments:**
    - `curveset`: the curves.
    - `fits`: `fit_sigmoids(curveset)`.

    **Returns:** one `DensitySummary` per density, in increasing density.
    """
    _check_matching(curveset, fits)
    rows = []
    for rho in curveset.densities:
        group = [f for f in fits if f.density == rho]
        good = [f for f in group if f.converged]
        speed = mean_sd_sem([f.max_slope for f in good])
        plateau = mean_sd_sem([f.a_max for f in good])
        rows.append(
            DensitySummary(
                density=float(rho),
                n_cells=len(good),
                n_failed=len(group) - len(good),
                speed_mean=speed[0],
                speed_sd=speed[1],
                speed_sem=speed[2],
                plateau_mean=plateau[0],
                plateau_sd=plateau[1],
                plateau_sem=plateau[2],
            )
        )
    return rows


def format_table(rows) -> str:
    """The rows of `summarize` as a plain-text table, one line per density."""
    header = (
        f"{'density (/µm²)':>14}  {'n':>3}  {'failed':>6}  "
        f"{'speed (µm²/s) mean ± SEM':>24}  {'SD':>7}  "
        f"{'plateau (µm²) mean ± SEM':>24}  {'SD':>7}"
    )
    lines = [header, "-" * len(header)]
    for r in rows:
        speed = f"{r.speed_mean:.3g} ± {r.speed_sem:.2g}"
        plateau = f"{r.plateau_mean:.4g} ± {r.plateau_sem:.3g}"
        lines.append(
            f"{r.density:>14.4g}  {r.n_cells:>3d}  {r.n_failed:>6d}  "
            f"{speed:>24}  {r.speed_sd:>7.2g}  {plateau:>24}  {r.plateau_sd:>7.3g}"
        )
    return "\n".join(lines)


def aligned_curves(curveset: CurveSet, fits) -> CurveSet:
    """The converged cells' curves with time measured from their fitted half-rise: t - t_half (s).

    Non-converged cells are left out (their t_half is not trustworthy).
    """
    _check_matching(curveset, fits)
    shifted = tuple(
        dataclasses.replace(c, t=c.t - f.t_half) for c, f in zip(curveset, fits) if f.converged
    )
    return CurveSet(shifted, source=curveset.source)


class AlignedMean(NamedTuple):
    """Mean aligned curve at one density (Fig 2C): time from half-rise (s), mean and SEM of the
    contact area (µm²) and the number of cells averaged at each time."""

    t: np.ndarray
    mean: np.ndarray
    sem: np.ndarray
    n: np.ndarray


def aligned_mean_curves(curveset: CurveSet, fits, dt: float = 1.0) -> dict[float, AlignedMean]:
    """Mean ± SEM contact area per density, after aligning each cell at its half-rise t_half.

    Each converged cell's curve, on the time axis t - t_half, is linearly interpolated onto the
    grid k·dt (so t = 0, the half-rise, is a grid point) within its own observed range only, never
    extrapolated. At each grid time the mean and SEM (SD with ddof=1 over sqrt(n)) are taken over
    the cells observed there; grid times with fewer than 2 cells are dropped.

    **Arguments:**
    - `curveset`, `fits`: the curves and `fit_sigmoids(curveset)`.
    - `dt`: grid spacing, s.

    **Returns:** density (molecules/µm²) -> `AlignedMean`, for every density of `curveset`; the
    arrays are empty where fewer than 2 cells converged.
    """
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    aligned = aligned_curves(curveset, fits)
    result = {}
    for rho in curveset.densities:
        group = [c for c in aligned if c.density == rho]
        if len(group) < 2:
            empty = np.zeros(0)
            result[float(rho)] = AlignedMean(empty, empty, empty, np.zeros(0, dtype=int))
            continue
        k_lo = math.ceil(min(c.t[0] for c in group) / dt)
        k_hi = math.floor(max(c.t[-1] for c in group) / dt)
        grid = np.arange(k_lo, k_hi + 1) * dt
        values = np.full((len(group), grid.size), np.nan)
        for i, c in enumerate(group):
            inside = (grid >= c.t[0]) & (grid <= c.t[-1])
            values[i, inside] = np.interp(grid[inside], c.t, c.area)
        n = np.sum(~np.isnan(values), axis=0)
        keep = n >= 2
        values, n = values[:, keep], n[keep]
        mean = np.nanmean(values, axis=0)
        sem = np.nanstd(values, axis=0, ddof=1) / np.sqrt(n)
        result[float(rho)] = AlignedMean(grid[keep], mean, sem, n)
    return result
