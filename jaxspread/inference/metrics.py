"""The paper's Fig 2 analysis of contact-area curves: sigmoid fits and per-density summaries.

Per cell, a logistic sigmoid (no baseline)::

    A(t) = A_max / (1 + exp(-(t - t_half) / w))

is fitted by least squares. A_max (µm²) is the plateau ("maximal contact area", Fig 2E), t_half (s)
the half-rise time, w (s) the rise width, and the maximal slope A_max / (4 w) (µm²/s, at t = t_half)
is the "spreading speed" of Fig 2D. There is no baseline A_0 on purpose: RICM contact area is zero
before first contact, so a baseline would only trade off against t_half and A_max on curves that
start part-way up the rise, without describing any physics.

Per density, speeds and plateaus are summarized as mean, standard deviation and standard error of
the mean over the cells whose fit converged (the paper's Fig 2D-E error bars are SDs; Fig 2C's are
SEMs: both are reported). Mean curves (Fig 2C) are computed after aligning every cell at its fitted
half-rise time t_half. The figure of this analysis is `jaxspread.app.fit_plots.plot_summary`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .data import Curve, CurveSet

__all__ = [
    "AlignedMean",
    "DensitySummary",
    "SigmoidFit",
    "aligned_curves",
    "aligned_mean_curves",
    "fit_sigmoids",
    "format_table",
    "mean_sd_sem",
    "summarize",
]

# Tolerances of the Levenberg-Marquardt termination test, applied to the dimensionless parameters
# (log plateau, centred half-rise time and log width, all O(1)) and to the scaled residual.
_RTOL = 1e-10
_ATOL = 1e-10
_MAX_STEPS = 256


@dataclasses.dataclass(frozen=True)
class SigmoidFit:
    """The sigmoid fitted to one cell's curve.

    **Fields:**
    - `cell_id`, `density` (molecules/µm²): the cell it belongs to.
    - `a_max`: plateau contact area A_max, µm².
    - `t_half`: half-rise time, s (time axis of the data).
    - `w`: rise width, s (10%-90% rise time is 2 ln(9) w ≈ 4.39 w).
    - `rms`: root-mean-square residual of the fit, µm².
    - `n_points`: number of observations fitted.
    - `converged`: the solver reported success and every value is finite. This is not a check of
      identifiability: a curve that is already on its plateau at the first frame, or that jumps
      within one sampling interval, converges to a t_half or w the data do not determine.
    """

    cell_id: str
    density: float
    a_max: float
    t_half: float
    w: float
    rms: float
    n_points: int
    converged: bool

    @property
    def max_slope(self) -> float:
        """Maximal slope A_max / (4 w) of the sigmoid, at t = t_half: the spreading speed, µm²/s."""
        return self.a_max / (4.0 * self.w)

    def area(self, t) -> np.ndarray:
        """The fitted contact area at times `t` (s), µm²."""
        # tanh form of the logistic: no overflow of exp for t far from t_half.
        x = (np.asarray(t, dtype=np.float64) - self.t_half) / (2.0 * self.w)
        return 0.5 * self.a_max * (1.0 + np.tanh(x))


def _crossing_time(t: np.ndarray, envelope: np.ndarray, level: float) -> float:
    """First time at which the non-decreasing `envelope` reaches `level` (linear interpolation)."""
    i = int(np.searchsorted(envelope, level, side="left"))
    if i == 0:
        return float(t[0])
    if i == t.size:
        return float(t[-1])
    a0, a1 = envelope[i - 1], envelope[i]
    return float(t[i - 1] + (t[i] - t[i - 1]) * (level - a0) / (a1 - a0))


def _initial_guess(curve: Curve) -> tuple[float, float, float]:
    """(A_max, t_half, w) read off a monotone envelope of the data, robust to isolated noise."""
    t, a = curve.t, curve.area
    # Average of the running maximum and the reversed running minimum: non-decreasing, and a
    # single noisy spike moves it by half as much as it moves either bound.
    envelope = 0.5 * (np.maximum.accumulate(a) + np.minimum.accumulate(a[::-1])[::-1])
    a_max = max(float(envelope[-1]), 1e-12)
    t_half = _crossing_time(t, envelope, 0.5 * a_max)
    rise = _crossing_time(t, envelope, 0.9 * a_max) - _crossing_time(t, envelope, 0.1 * a_max)
    w = max(rise / (2.0 * math.log(9.0)), float(np.min(np.diff(t))))
    return a_max, t_half, w


def _scaled_residuals(y, args):
    """Masked residuals of the dimensionless sigmoid (log amplitude, centre, log width)."""
    tau, a, mask = args
    log_amp, centre, log_width = y[0], y[1], y[2]
    model = jnp.exp(log_amp) * jax.nn.sigmoid((tau - centre) / jnp.exp(log_width))
    return jnp.where(mask, model - a, 0.0)


def _solve_one(y0, tau, a, mask):
    solver = optx.LevenbergMarquardt(rtol=_RTOL, atol=_ATOL)
    sol = optx.least_squares(
        _scaled_residuals, solver, y0, args=(tau, a, mask), max_steps=_MAX_STEPS, throw=False
    )
    residual = _scaled_residuals(sol.value, (tau, a, mask))
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(sol.value))
    return sol.value, jnp.sum(residual**2), ok


_solve_batch = eqx.filter_jit(jax.vmap(_solve_one))


def fit_sigmoids(curveset: CurveSet) -> tuple[SigmoidFit, ...]:
    """Fit A(t) = A_max / (1 + exp(-(t - t_half)/w)) to every cell by least squares.

    Levenberg-Marquardt (optimistix) in float64, vmapped over cells on the padded arrays with a
    mask. Each cell is made dimensionless first (area by its maximum, time centred on and divided by
    its span) and fitted for (log A_max, t_half, log w), which keeps A_max and w positive and every
    cell's problem equally conditioned. Initial guesses come from the data: A_max from the end of a
    monotone envelope, t_half from its half-crossing, w from its 10%-90% rise time.

    **Arguments:**
    - `curveset`: the curves.

    **Returns:** one `SigmoidFit` per cell, in the order of `curveset`. A fit whose solver did not
    report success has `converged=False` and is left out of `summarize` and the aligned curves.
    """
    padded = curveset.padded()
    t_lo = np.array([c.t[0] for c in curveset])
    span = np.array([c.t[-1] - c.t[0] for c in curveset])
    scale = np.array([c.area.max() if c.area.max() > 0 else 1.0 for c in curveset])
    t_mid = t_lo + 0.5 * span
    guesses = np.array([_initial_guess(c) for c in curveset])
    y0 = np.stack(
        [
            np.log(guesses[:, 0] / scale),
            (guesses[:, 1] - t_mid) / span,
            np.log(guesses[:, 2] / span),
        ],
        axis=1,
    )
    tau = (padded.t - t_mid[:, None]) / span[:, None]
    a = padded.area / scale[:, None]
    # The fit is only meaningful in float64; enable it here rather than globally at import.
    with jax.enable_x64(True):
        y, sum_sq, ok = _solve_batch(
            jnp.asarray(y0), jnp.asarray(tau), jnp.asarray(a), jnp.asarray(padded.mask)
        )
        y, sum_sq, ok = np.asarray(y), np.asarray(sum_sq), np.asarray(ok)

    n_points = padded.mask.sum(axis=1)
    fits = []
    for i, c in enumerate(curveset):
        a_max = float(scale[i] * np.exp(y[i, 0]))
        t_half = float(t_mid[i] + span[i] * y[i, 1])
        w = float(span[i] * np.exp(y[i, 2]))
        rms = float(scale[i] * np.sqrt(sum_sq[i] / n_points[i]))
        valid = all(math.isfinite(v) and v > 0 for v in (a_max, w)) and math.isfinite(rms)
        fits.append(
            SigmoidFit(
                cell_id=c.cell_id,
                density=c.density,
                a_max=a_max,
                t_half=t_half,
                w=w,
                rms=rms,
                n_points=int(n_points[i]),
                converged=bool(ok[i]) and valid,
            )
        )
    return tuple(fits)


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
