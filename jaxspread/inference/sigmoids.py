"""Sigmoid fits of contact-area curves, one per cell: the paper's Fig 2 speed and plateau.

Per cell, a logistic sigmoid (no baseline)::

    A(t) = A_max / (1 + exp(-(t - t_half) / w))

is fitted by least squares. A_max (µm²) is the plateau ("maximal contact area", Fig 2E), t_half (s)
the half-rise time, w (s) the rise width, and the maximal slope A_max / (4 w) (µm²/s, at t = t_half)
is the "spreading speed" of Fig 2D. There is no baseline A_0 on purpose: RICM contact area is zero
before first contact, so a baseline would only trade off against t_half and A_max on curves that
start part-way up the rise, without describing any physics.

`fit_sigmoids` fits every cell of a `CurveSet` in one batch (optimistix Levenberg–Marquardt); the
per-density summaries are `jaxspread.inference.metrics`, and the global search starts from these
fits (`jaxspread.inference.search`).
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .data import Curve, CurveSet

__all__ = ["SigmoidFit", "fit_sigmoids"]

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
