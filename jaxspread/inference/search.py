"""The global search of `jaxspread.inference.fit`: many starts screened in batches, the best polished.

A local fit of these curves can stop far from the optimum: s0, σ_prot,max and t0 trade off along
ridges, and the loss of the discrete model is rough where a ring more or less bonds. `MultiStart`
spreads starts over a box in fit units (log space for positive parameters) with a scrambled
Sobol' design, simulates them all (batched evaluations of the objective's one compiled
program), gives each its best onsets (these only enter the interpolation, so they are found
for free), and polishes the best few by the local solver.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread import Status
from jaxspread.physics.params import FIELDS

from .sigmoids import fit_sigmoids

__all__ = ["MultiStart", "Screening", "search_box"]


def search_box(problem, spread=3.0):
    """(lower, upper) of the free parameters in fit units: the bounds where given, else start·spread^±1.

    Bounded parameters span their bounds less 1 % at each end (their fit unit, a logit, is
    infinite at the bounds). Positive parameters are searched in log space.
    """
    lo, hi = [], []
    for name in problem.free:
        if name in problem.bounds:
            a, b = problem.bounds[name]
            pad = 0.01 * (b - a)
            lo.append(float(problem.to_u(name, a + pad)))
            hi.append(float(problem.to_u(name, b - pad)))
        else:
            value, info = getattr(problem.start, name), FIELDS[name]
            a, b = value / spread, value * spread
            if info.lower > 0:
                a = max(a, info.lower * 1.001)
            b = min(b, info.upper)
            lo.append(math.log(a))
            hi.append(math.log(b))
    return np.asarray(lo), np.asarray(hi)


@dataclasses.dataclass(frozen=True)
class Screening:
    """The screened starts: fit-unit vectors `x` (m, p + n_curves) with their best onsets, their
    `loss` (inf where a run failed or exhausted the screening budget) and `steps` (the most any
    of its runs took)."""

    x: np.ndarray
    loss: np.ndarray
    steps: np.ndarray

    def order(self):
        """Indices from the lowest loss up (non-finite losses last)."""
        return np.argsort(np.where(np.isfinite(self.loss), self.loss, np.inf), kind="stable")


@dataclasses.dataclass(frozen=True)
class MultiStart:
    """A global search: `starts` points, the best `polish` of them refined by the local solver.

    **Fields:**
    - `starts`: number of starts, the problem's own start first, then a scrambled Sobol'
      sequence over `search_box` (at least 1; 1 is a local fit from the start).
    - `polish`: how many of the best screened starts the local solver refines.
    - `spread`: the box is start·spread^±1 for parameters without bounds (a factor 3 by
      default: starts up to 3× off are inside).
    - `seed`: the design's scrambling seed (the search is reproducible).
    - `onset_window`: each start's onsets are searched ±this many seconds (1 s grid) around the
      alignment of the data's and the model's half-rise times, then refined by Newton steps.
    - `budget_scale`: the fit's step budget, in units of the default (`Config.budget`): under
      `vmap` every run pays all of it, and a start whose runs need more counts as failed
      (the budget is not grown for a few fast-spreading starts; the local fits grow it).
    - `screen_n_free`: free-surface elements of the screen's runs (the contact disk gets half,
      at least 4), or None (default): the fit's own `Config`. A coarser screen ranks the starts
      at about half the cost of a run, and the starts it picks are polished at the fit's
      resolution; it compiles a program of its own, so it pays where the screen's runs outweigh
      one compile (many starts, or a warm compilation cache). Check that the ranking survives
      before relying on it (`benchmarks/screen_resolution.py`).
    """

    starts: int = 16
    polish: int = 3
    spread: float = 3.0
    seed: int = 0
    onset_window: float = 30.0
    budget_scale: float = 1.5
    screen_n_free: int | None = None

    def __post_init__(self):
        if self.starts < 1 or self.polish < 1:
            raise ValueError(f"MultiStart needs starts >= 1 and polish >= 1, got {self.starts}, {self.polish}")
        if not self.spread > 1:
            raise ValueError(f"MultiStart.spread must be > 1, got {self.spread}")
        if self.screen_n_free is not None and not (isinstance(self.screen_n_free, (int, np.integer))
                                                   and 4 <= self.screen_n_free <= 128):
            raise ValueError(f"MultiStart.screen_n_free must be an integer in 4 … 128 or None, got {self.screen_n_free!r}")

    def screen_problem(self, problem):
        """The problem the screen simulates: `problem`, or at `screen_n_free` elements."""
        if self.screen_n_free is None:
            return problem
        k = int(self.screen_n_free)
        return dataclasses.replace(problem, config=dataclasses.replace(problem.config, n_free=k, n_disk=max(k // 2, 4)))

    def design(self, problem):
        """The starts in fit units, shape (starts, n_free): the problem's start, then Sobol' points."""
        from scipy.stats import qmc

        u0 = np.asarray([float(problem.to_u(n, getattr(problem.start, n))) for n in problem.free])
        n = self.starts - 1
        if n == 0:
            return u0[None]
        lo, hi = search_box(problem, self.spread)
        with warnings.catch_warnings():  # the balance warning for n not a power of 2
            warnings.simplefilter("ignore")
            unit = qmc.Sobol(problem.n_free, scramble=True, seed=self.seed).random(n)
        return np.concatenate([u0[None], lo + unit * (hi - lo)])

    def screen(self, objective, U, data_half_rise, progress=True):
        """Simulate every start (`objective.areas`), give each its best onsets, and its loss."""
        problem = objective.problem
        n = U.shape[0]
        grids, status, steps = objective.areas(U, grow=False)
        ok, steps = np.all(status == Status.OK, axis=1), np.max(steps, axis=1)
        if progress:
            print(f"  screened {n} starts: {int(np.sum(ok))} ran", flush=True)
        t_grid = np.asarray(objective.t_grid)
        idx = problem.density_index()
        t_model = np.asarray([[_half_rise_time(t_grid, a) for a in g] for g in grids])  # (m, n_d)
        onsets0 = data_half_rise[None, :] - t_model[:, idx]
        search = _onset_search(problem, objective.t_grid, self.onset_window, objective.sigma)
        onsets, loss = jax.vmap(search)(jnp.asarray(U), jnp.asarray(grids), jnp.asarray(onsets0))
        x = np.concatenate([U, np.asarray(onsets)], axis=1)
        loss = np.where(ok & np.isfinite(np.asarray(loss)), np.asarray(loss), np.inf)
        return Screening(x, loss, steps)


def data_half_rise(problem):
    """Each curve's half-rise time on its own clock (sigmoid fit; the median time where it fails)."""
    fits = fit_sigmoids(problem.curves)
    return np.asarray([f.t_half if f.converged and np.isfinite(f.t_half) else float(np.median(c.t))
                       for c, f in zip(problem.curves, fits)])


def _half_rise_time(t, a):
    """First time a curve reaches half its maximum (linear interpolation), s; NaN for a failed run."""
    a = np.asarray(a)
    if not np.all(np.isfinite(a)) or np.nanmax(a) <= 0:
        return float("nan")
    half = 0.5 * np.max(a)
    k = int(np.argmax(a >= half))
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (half - a[k - 1]) / (a[k] - a[k - 1]) * (t[k] - t[k - 1]))


def _onset_search(problem, t_grid, window, sigma, newton_steps=3):
    """(u, grids, onsets0) → (best onsets, cost): a 1 s grid search of each curve's onset within
    ±window of onsets0, then Newton (Gauss–Newton) steps on each onset, kept where they help.

    Each curve's residuals depend on its own onset only, so every curve is searched separately.
    `sigma`: the weights, held fixed (`Objective.sigma`), so that every start and onset is
    judged by the same weights.
    """
    offsets = jnp.arange(-window, window + 0.5, 1.0)

    def curve_costs(u, grids, onsets):
        r = problem.curve_residuals(onsets, grids, t_grid, sigma=sigma)
        return jnp.sum(r * r, axis=1)

    def search(u, grids, onsets0):
        onsets0 = jnp.where(jnp.isfinite(onsets0), onsets0, 0.0)
        costs = jax.vmap(lambda d: curve_costs(u, grids, onsets0 + d))(offsets)  # (n_off, n_curves)
        costs = jnp.where(jnp.isfinite(costs), costs, jnp.inf)
        onsets = onsets0 + offsets[jnp.argmin(costs, axis=0)]
        best = jnp.min(costs, axis=0)
        for _ in range(newton_steps):
            r, dr = jax.jvp(lambda o: problem.curve_residuals(o, grids, t_grid, sigma=sigma), (onsets,),
                            (jnp.ones_like(onsets),))
            g, h = jnp.sum(r * dr, axis=1), jnp.sum(dr * dr, axis=1)
            trial = onsets - jnp.clip(g / jnp.where(h > 0, h, 1.0), -1.0, 1.0)
            c = curve_costs(u, grids, trial)
            better = jnp.isfinite(c) & (c < best)
            onsets, best = jnp.where(better, trial, onsets), jnp.where(better, c, best)
        x = jnp.concatenate([u, onsets])
        r = problem.residuals(x, grids, t_grid, sigma)
        return onsets, 0.5 * jnp.sum(r * r)

    return search
