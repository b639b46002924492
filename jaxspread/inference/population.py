"""Cell-to-cell variability: a log-normal population with per-cell random effects (Laplace).

Cells differ. For the parameters named in `RandomEffects`, cell c has its own value
θ_c = θ_med · exp(η_c), η_c ~ N(0, ω²): the population median θ_med and the spread ω (the sd of
ln θ) are fitted, the per-cell η_c are estimated and reported. The other free parameters are
shared, and every curve keeps its own onset. Each curve is simulated with its own parameters
(`FitProblem.simulator(…, per_curve=True)`).

Method (Lindstrom & Bates 1990, the standard of nonlinear mixed-effects software):
1. penalised nonlinear least squares (PNLS) at fixed ω: minimise ‖r(β, η)‖² + Σ_c ‖η_c/ω‖² over
   the population parameters, the η_c and the onsets (β), by Levenberg–Marquardt with the problem's
   finite-difference Jacobian. Curve c depends on η_c alone, so one perturbation of every cell at
   once gives all the per-cell columns: p sets of n_cells runs per difference step, as for p
   shared parameters (`FiniteDifferences.grid_jacobian`: the base point is the solver's last
   trial, run alone);
2. the ω step: maximise the Laplace approximation of the marginal likelihood, linearised at the
   PNLS optimum (exact for a model linear in β and η),
       −2 ln L(ω) = min_δ [‖r + J δ‖² + Σ_c ‖(η_c + δ_c)/ω‖²] + Σ_c ln det(I + Ω J_cᵀJ_c),
   with Ω = diag(ω²) and J_c the columns of η_c, every β and η re-optimised (δ) in the linear model;
3. repeat from the step's predicted optimum until ω changes by less than `tol` (relative).

Uncertainty: 95 % intervals of the medians, the shared parameters and ω are profiles of the same
linearised Laplace objective (every other unknown and ω re-optimised, Δ(−2 ln L) = 3.84): they
carry the uncertainty of ω into the medians, but are not non-linear profiles. The noise is the
`ErrorModel`'s σ (not rescaled): with the variability modelled, χ²/n near 1 checks the error model.
σ is taken at each cell's own model curve, as in `jaxspread.inference.fit` (`jaxspread.inference.reweighting`): at the
start of every round at the current unknowns, held fixed through its PNLS and ω step, and the
rounds end only once those weights settle too.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import minimize, minimize_scalar

from .fitter import FitResult, prepare
from .intervals import LEVEL_95, crossing
from .objective import Objective
from .problem import FiniteDifferences, FitProblem
from .solvers import LevenbergMarquardt

__all__ = ["Laplace", "PopulationObjective", "PopulationResult", "RandomEffects", "fit_population", "format_population"]


@dataclasses.dataclass(frozen=True)
class RandomEffects:
    """Which free parameters vary from cell to cell (log-normally), and how the fit iterates.

    **Fields:**
    - `names`: free parameters of the problem with a random effect, e.g. ("s0",).
    - `spread`: starting ω, the sd of ln θ (0.2: cells within ≈ ±20 %).
    - `rounds`: most PNLS + ω rounds; `tol`: relative change of ω (and of the weights, σ at each
      cell's model, where σ has a relative part) that ends them.
    - `solver`: the PNLS solver (a `LevenbergMarquardt`).
    - `bounds`: the range searched for ω.
    """

    names: tuple[str, ...] = ("s0",)
    spread: float = 0.2
    rounds: int = 6
    tol: float = 0.02
    solver: LevenbergMarquardt = LevenbergMarquardt(max_iter=12)
    bounds: tuple[float, float] = (1e-3, 3.0)

    def __post_init__(self):
        object.__setattr__(self, "names", tuple(self.names))
        if not self.names:
            raise ValueError("RandomEffects needs at least one parameter name")
        if not (self.bounds[0] < self.spread < self.bounds[1]):
            raise ValueError(f"spread {self.spread} must lie within the bounds {self.bounds}")


class PopulationObjective(Objective):
    """Residuals and Jacobian of the PNLS problem at spread `omega` (set it between rounds).

    Unknowns z = [u (p: population medians and shared parameters, fit units), η (n_cells × q,
    cell-major), onsets (n_cells)]; residuals [data (per curve, `FitProblem.curve_residuals`),
    η/ω (n_cells × q), priors on u]. The weights `sigma` (σ of every data entry) are held fixed,
    as in `Objective`; `model_sigma(z)` is σ at each cell's own model curve.
    """

    def __init__(self, problem: FitProblem, effects: RandomEffects, onsets, max_steps, omega):
        if not isinstance(problem.jacobian, FiniteDifferences):
            raise ValueError("random effects use the finite-difference Jacobian (FitProblem.jacobian)")
        for name in effects.names:
            if name not in problem.free:
                raise ValueError(f"random effect {name!r} is not a free parameter ({', '.join(problem.free)})")
        super().__init__(problem, onsets, max_steps)
        n, p = problem.n_curves, problem.n_free
        self.effects = effects
        self.columns = np.asarray([problem.free.index(name) for name in effects.names])
        q = self.q = len(self.columns)
        self.omega = np.asarray(omega, float) * np.ones(q)
        self.max_step = np.concatenate([np.full(p + n * q, 0.3), np.full(n, 10.0)])
        self.batch = p  # the perturbed sets of one difference step (`FiniteDifferences.grid_jacobian`)
        S = len(problem.series) * n  # simulated rows: observable-major, then curve
        self.cell_of_row = np.tile(np.arange(n), len(problem.series))[:S]
        t_grid = self.t_grid

        def residuals(z, a, omega, sigma):
            u, eta, onsets = self.split(z)
            data = problem.curve_residuals(onsets, a, t_grid, per_curve=True, sigma=sigma).ravel()
            return jnp.concatenate([data, (eta / omega[None, :]).ravel(), problem.prior_residuals(u)])

        def chain(z, a, d, omega, sigma):
            """r and J from the simulated rows a (S, G) and their sensitivities d (p, S, G)."""
            r = residuals(z, a, omega, sigma)
            mine = jnp.asarray(self.cell_of_row[None, :] == np.arange(n)[:, None], float)  # (n, S)
            per_cell = d[self.columns][None, :, :, :] * mine[:, None, :, None]  # (n, q, S, G)
            tangents = jnp.concatenate([d, per_cell.reshape(n * q, *d.shape[1:])])
            through = jax.vmap(lambda t: jax.jvp(lambda a_: residuals(z, a_, omega, sigma), (a,), (t,))[1])(tangents)
            direct = jax.jacfwd(lambda z_: residuals(z_, a, omega, sigma))(z)
            return r, direct.at[:, :p + n * q].add(through.T)

        self._pnls = jax.jit(residuals)
        self._pnls_chain = jax.jit(chain)

    def _simulator(self, config, reverse=False):
        return self.problem.simulator(config, per_curve=True, reverse=reverse)

    def split(self, z):
        """(u, η (n_cells, q), onsets) of the packed unknowns."""
        n, p, q = self.problem.n_curves, self.problem.n_free, self.q
        return z[:p], z[p:p + n * q].reshape(n, q), z[p + n * q:]

    def pack(self, u, eta, onsets):
        return np.concatenate([np.asarray(u, float), np.asarray(eta, float).ravel(), np.asarray(onsets, float)])

    def cell_rows(self, z):
        """Each cell's free parameters in fit units, (n_cells, p): u plus its η on the effects."""
        u, eta, _ = self.split(jnp.asarray(z, float))
        return jnp.broadcast_to(u, (self.problem.n_curves, u.shape[0])).at[:, self.columns].add(eta)

    def residuals_many(self, Z):
        Z = jnp.atleast_2d(jnp.asarray(Z, float))
        a = self.areas(jax.vmap(self.cell_rows)(Z))
        omega, sigma = jnp.asarray(self.omega), self.sigma
        return np.asarray(jax.vmap(lambda z, a_: self._pnls(z, a_, omega, sigma))(Z, a))

    def model_sigma(self, z):
        """σ at each cell's own model curve at the unknowns z (`FitProblem.model_sigma`)."""
        z = jnp.asarray(z, float)
        a = self.areas(self.cell_rows(z)[None])[0]
        return self.problem.model_sigma(self.split(z)[2], a, self.t_grid, per_curve=True)

    def jacobian_at(self, z, step):
        z = jnp.asarray(z, float)
        a, da = self.problem.jacobian.grid_jacobian(self, self.cell_rows(z), jnp.asarray(step, float))
        return self._pnls_chain(z, a, jnp.moveaxis(da, -1, 0), jnp.asarray(self.omega), self.sigma)

    def laplace(self, z, r, J):
        """The linearised Laplace objective at z (`Laplace`)."""
        problem = self.problem
        return Laplace(z, r, J, problem.n_curves, problem.n_free, self.q, len(problem.priors))

    def cost_and_gradient(self, x):
        raise NotImplementedError("random-effects fits use LevenbergMarquardt (no gradient-only solver)")

    def traceable_cost(self):
        raise NotImplementedError("random-effects fits use LevenbergMarquardt (no gradient-only solver)")


# --- the ω step and the intervals: the linearised Laplace objective ------------------------------

class Laplace:
    """−2 ln L of the population, linearised at z: residuals r and Jacobian J of the PNLS (rows:
    data, then the n·q penalties η/ω, then `n_priors` priors; columns: p, then η cell-major, then
    the rest), at any ω.

    `value(omega, pinned=None)` re-optimises every unknown in the linear model (δ), optionally with
    δ_k pinned so that z_k takes a value; `delta(omega)` is that optimum's step.
    """

    def __init__(self, z, r, J, n, p, q, n_priors=0):
        n_data = r.size - n * q - n_priors
        keep = np.ones(r.size, bool)
        keep[n_data:n_data + n * q] = False
        self.r, self.J = np.asarray(r)[keep], np.asarray(J)[keep]  # data and prior rows only
        self.z, self.n, self.p, self.q = np.asarray(z), n, p, q
        self.failures = []  # scipy's messages where an ω optimisation did not succeed
        self.eta_cols = p + np.arange(n * q)
        self.eta = self.z[self.eta_cols]
        Jc = self.J[:, self.eta_cols].reshape(-1, n, q)
        self.H = np.einsum("rci,rcj->cij", Jc, Jc)  # J_cᵀJ_c, (n, q, q)

    def _solve(self, omega, pinned):
        w = np.tile(1.0 / np.asarray(omega) * np.ones(self.q), self.n)
        P = np.zeros((self.n * self.q, self.z.size))
        P[np.arange(self.n * self.q), self.eta_cols] = w
        A = np.concatenate([self.J, P])
        b = np.concatenate([-self.r, -self.eta * w])
        free = np.ones(self.z.size, bool)
        delta = np.zeros(self.z.size)
        if pinned is not None:
            k, value = pinned
            free[k] = False
            delta[k] = value - self.z[k]
        delta[free] = np.linalg.lstsq(A[:, free], b - A[:, ~free] @ delta[~free], rcond=None)[0]
        res = A @ delta - b
        return delta, float(res @ res)

    def value(self, omega, pinned=None):
        omega = np.asarray(omega) * np.ones(self.q)
        _, fit = self._solve(omega, pinned)
        logdet = sum(np.linalg.slogdet(np.eye(self.q) + np.diag(omega) @ h @ np.diag(omega))[1] for h in self.H)
        return fit + logdet

    def delta(self, omega):
        return self._solve(np.asarray(omega) * np.ones(self.q), None)[0]

    def best_omega(self, bounds, pinned=None, fixed=None, start=None):
        """(ω, −2 ln L) minimising `value`; `fixed` = (j, ω_j) holds one spread. Where scipy does
        not report success (or the minimum is not finite), its message is added to `failures`."""
        lo, hi = np.log(bounds[0]), np.log(bounds[1])
        free = [j for j in range(self.q) if fixed is None or j != fixed[0]]

        def full(s):
            w = np.empty(self.q)
            w[free] = np.exp(np.clip(s, lo, hi))
            if fixed is not None:
                w[fixed[0]] = fixed[1]
            return w

        if not free:
            w = full(np.zeros(0))
            return w, self.value(w, pinned)
        if len(free) == 1:
            out = minimize_scalar(lambda s: self.value(full(np.atleast_1d(s)), pinned), bounds=(lo, hi),
                                  method="bounded", options={"xatol": 1e-4})
        else:
            s0 = np.log(np.asarray(start if start is not None else np.full(self.q, 0.2)))[free]
            out = minimize(lambda s: self.value(full(s), pinned), s0, method="Nelder-Mead",
                           options={"xatol": 1e-4, "fatol": 1e-6})
        if not (out.success and np.isfinite(out.fun)):  # recorded: `fit_population` reports it
            self.failures.append(str(getattr(out, "message", "no success")))
        return full(np.atleast_1d(out.x)), float(out.fun)


def _profile_interval(f, center, scale, level=LEVEL_95, points=24, reach=5.0):
    """(lo, hi, open_lo, open_hi, lowest) of the profile f (−2 ln L with the rest re-optimised).

    Δ(v) = f(v) − f_min is the likelihood-ratio statistic, with f_min the lowest f met: the
    interval is where Δ ≤ `level`. The walk goes out from `center` (the fitted value) to
    ±reach·scale in `points` steps per side, each side until f(v) − f(center) ≥ level; the ends
    are `intervals.crossing`'s, and an end that does not cross is the end of the walk, marked
    open. `lowest` = f_min − f(center): negative where the profile found a lower value than the
    fit's (then `center` was not the optimum). Δ used to be f − f(center) clipped at 0, which
    hid such a point and put the interval around `center` instead of the minimum (too wide on
    the side of the minimum, too narrow on the other); `fit_population` now reports it.
    """
    base = f(center)
    values, raw = [center], [0.0]
    for sign in (-1.0, 1.0):
        for k in range(1, points + 1):
            values.append(center + sign * reach * scale * k / points)
            raw.append(f(values[-1]) - base)
            if raw[-1] >= level:
                break
    order = np.argsort(values)
    raw = np.asarray(raw)
    lowest = float(np.min(raw))
    lo, hi = crossing(np.asarray(values)[order], (raw - lowest)[order], level)
    open_lo, open_hi = not np.isfinite(lo), not np.isfinite(hi)
    return (center - reach * scale if open_lo else lo, center + reach * scale if open_hi else hi,
            open_lo, open_hi, lowest)


# --- the result ---------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class PopulationResult:
    """A random-effects fit (interface units).

    **Fields:**
    - `effects`: the parameters with random effects; `names`: every free parameter.
    - `medians`: {name: population median} (the shared value for parameters without an effect),
      `median_intervals`: {name: (lo, hi)} 95 %; `spreads`: {name: ω} the sd of ln θ,
      `spread_intervals`: {name: (lo, hi)}; `open`: {name: (lo open, hi open)} for either.
    - `cells`: {cell_id: {name: value}} each cell's parameters; `eta`: {cell_id: {name: η}};
      `onsets`: {cell_id: s}.
    - `chi2_per_point`: Σ r²/n of the data (the fixed-effects fit's in `pooled_chi2_per_point`
      when it was given); `n_data`; `neg2_log_likelihood`: −2 ln L (Laplace, up to a constant).
    - `rounds`: [{"omega", "loss", "outcome", "iterations", "weights_change"}] one per PNLS round
      ("weights_change": the largest relative change of σ at the cells' models since the last
      round, which held its weights fixed); `outcome`,
      `message`: the last PNLS's, with the failed checks; `converged`: the rounds ended by `tol`
      with a converged PNLS and every check passed. `checks`: {check: message} of the failed
      ones: "omega" (scipy did not report success for an ω optimisation), "optimum" (a profile
      found a lower −2 ln L than the fit's).
    - `wall_time` (s); `z`: the unknowns at the optimum (fit units).
    """

    effects: tuple
    names: tuple
    medians: dict
    median_intervals: dict
    spreads: dict
    spread_intervals: dict
    open: dict
    cells: dict
    eta: dict
    onsets: dict
    chi2_per_point: float
    pooled_chi2_per_point: float | None
    n_data: int
    neg2_log_likelihood: float
    rounds: list
    outcome: str
    message: str
    converged: bool
    wall_time: float
    z: np.ndarray = dataclasses.field(repr=False)
    checks: dict = dataclasses.field(default_factory=dict)

    def to_json(self):
        def pair(v):
            return [float(x) for x in v]

        return {
            "effects": list(self.effects), "names": list(self.names), "medians": self.medians,
            "median_intervals": {k: pair(v) for k, v in self.median_intervals.items()},
            "spreads": self.spreads, "spread_intervals": {k: pair(v) for k, v in self.spread_intervals.items()},
            "open": {k: list(v) for k, v in self.open.items()}, "cells": self.cells, "eta": self.eta,
            "onsets_s": self.onsets, "chi2_per_point": self.chi2_per_point,
            "pooled_chi2_per_point": self.pooled_chi2_per_point, "n_data": self.n_data,
            "neg2_log_likelihood": self.neg2_log_likelihood, "rounds": self.rounds, "outcome": self.outcome,
            "message": self.message, "converged": self.converged, "wall_time_s": self.wall_time,
            "z": np.asarray(self.z).tolist(), "checks": self.checks,
        }


def format_population(result: PopulationResult) -> str:
    """A plain-text table of the population fit."""
    lines = [f"{'parameter':<16}{'median':>12}{'95 % interval':>28}{'spread ω':>10}{'95 % interval':>20}"]
    for name in result.names:
        lo, hi = result.median_intervals[name]
        row = f"{name:<16}{result.medians[name]:>12.4g}{f'[{lo:.4g}, {hi:.4g}]':>28}"
        if name in result.spreads:
            a, b = result.spread_intervals[name]
            row += f"{result.spreads[name]:>10.3g}{f'[{a:.3g}, {b:.3g}]':>20}"
        lines.append(row)
    pooled = "" if result.pooled_chi2_per_point is None else f" (fixed effects: {result.pooled_chi2_per_point:.3g})"
    lines.append(f"χ²/n = {result.chi2_per_point:.3g}{pooled}; {result.outcome}: {result.message}")
    return "\n".join(lines)


# --- the fit ------------------------------------------------------------------------------------

def fit_population(problem: FitProblem, start: FitResult, effects: RandomEffects = RandomEffects(), *,
                   progress=True, max_steps=None) -> PopulationResult:
    """Fit a log-normal population to `problem`'s curves (module docstring: PNLS and the Laplace ω step).

    `start`: a fixed-effects `FitResult` of the same problem (`fit(problem)`): its values start the
    medians, its onsets the cells', and its χ²/n is reported beside the population's.
    **Returns** a `PopulationResult`.
    """
    t_start = time.perf_counter()
    say = print if progress else (lambda *a, **k: None)
    n, p = problem.n_curves, problem.n_free
    u0, onsets0 = np.asarray(start.x[:p], float), np.asarray(start.x[p:], float)
    if onsets0.size != n:
        raise ValueError(f"start has {onsets0.size} onsets for {n} curves: it is not a fit of this problem")
    objective = PopulationObjective(problem, effects, onsets0 - 10.0, prepare(problem, max_steps).max_steps,
                                    effects.spread)
    q = objective.q
    z = objective.pack(u0, np.zeros((n, q)), onsets0)
    say(f"random effects on {', '.join(effects.names)}: {n} cells, {p} population parameters, "
        f"{problem.n_data} points; each cell simulated with its own parameters", flush=True)
    rounds, converged, step_failures = [], False, []
    data = problem.data_mask()[:np.asarray(objective.sigma).size]
    for k in range(effects.rounds):
        omega = objective.omega.copy()
        reweight = 0.0  # the largest relative change of σ at the cells' models since the last round
        if problem.reweighted:
            sigma = np.asarray(objective.model_sigma(z))
            if np.all(np.isfinite(sigma)):
                if k > 0:  # the first: σ at the start's model, the fixed-effects fit's weights
                    old = np.asarray(objective.sigma).ravel()[data]
                    reweight = float(np.max(np.abs(sigma.ravel()[data] / old - 1.0), initial=0.0))
                objective.sigma = jnp.asarray(sigma)
        say(f"round {k + 1}: PNLS at ω = {', '.join(f'{w:.3g}' for w in omega)}", flush=True)
        z, info = effects.solver.run(objective, z, progress=progress)
        r, J = np.asarray(info["residuals"]), np.asarray(info["jacobian"])
        laplace = objective.laplace(z, r, J)
        new, value = laplace.best_omega(effects.bounds, start=omega)
        step_failures += laplace.failures
        rounds.append({"omega": omega.tolist(), "loss": 0.5 * float(r @ r), "outcome": info["outcome"],
                       "iterations": int(info["iterations"]), "next_omega": new.tolist(), "neg2_log_l": value,
                       "weights_change": reweight})
        say(f"  PNLS {info['outcome']} (loss {0.5 * float(r @ r):.6g}); Laplace ω step: "
            f"{', '.join(f'{w:.3g}' for w in new)}", flush=True)
        done = bool(np.all(np.abs(new / omega - 1.0) < effects.tol)) and reweight < effects.tol
        if done or k == effects.rounds - 1 or info["outcome"] == "failed":
            converged = done and info["outcome"] == "converged"
            break
        z = np.asarray(z) + laplace.delta(new)  # the linear model's optimum at the new ω
        objective.omega = new
    counted = len(laplace.failures)  # the last round's, already in step_failures
    # the spreads and the intervals: the linearised Laplace objective at the last PNLS optimum
    omega, value0 = laplace.best_omega(effects.bounds, start=objective.omega)
    cov = _covariance(laplace, omega)
    medians, median_iv, spreads, spread_iv, opened, lower = {}, {}, {}, {}, {}, {}
    _, eta, onsets = objective.split(np.asarray(z))
    for i, name in enumerate(problem.free):
        se = math.sqrt(max(cov[i, i], 1e-12))
        lo, hi, o_lo, o_hi, low = _profile_interval(
            lambda v, i=i: laplace.best_omega(effects.bounds, pinned=(i, v), start=omega)[1], float(z[i]), se)
        lower[name] = low
        medians[name] = float(problem.from_u(name, z[i]))
        median_iv[name] = (float(problem.from_u(name, lo)), float(problem.from_u(name, hi)))
        opened[name] = (o_lo, o_hi)
    lo_w, hi_w = effects.bounds
    for j, name in enumerate(effects.names):
        def f(s, j=j):
            return laplace.best_omega(effects.bounds, fixed=(j, math.exp(s)), start=omega)[1]

        reach = min(6.0, max(math.log(omega[j] / lo_w), math.log(hi_w / omega[j])))
        lo, hi, o_lo, o_hi, low = _profile_interval(f, math.log(omega[j]), 1.0, points=40, reach=reach)
        lower[f"{name} spread"] = low
        spreads[name] = float(omega[j])
        spread_iv[name] = (max(math.exp(lo), lo_w), min(math.exp(hi), hi_w))
        opened[f"{name} spread"] = (o_lo or math.exp(lo) <= lo_w, o_hi or math.exp(hi) >= hi_w)
    # The result's checks: an ω optimisation that failed, a profile below the optimum.
    checks = {}
    failures = step_failures + laplace.failures[counted:]
    if failures:
        checks["omega"] = (f"{len(failures)} ω optimisations did not succeed (scipy: "
                           f"{'; '.join(sorted(set(failures)))})")
    below = {k: v for k, v in lower.items() if v < -0.1}
    if below:
        checks["optimum"] = ("a profile of the Laplace objective found a lower −2 ln L ("
                             + ", ".join(f"{k}: {v:.3g}" for k, v in below.items()) + "): not at the optimum")
    message = info["message"] + "".join(f"; {text}" for text in checks.values())
    converged = converged and not checks
    ids = [c.cell_id for c in problem.curves]
    rows = np.asarray(objective.cell_rows(z))
    mask = problem.data_mask()
    n_data = int(mask.sum())
    return PopulationResult(
        effects=effects.names, names=problem.free, medians=medians, median_intervals=median_iv,
        spreads=spreads, spread_intervals=spread_iv, open=opened,
        cells={cid: {name: float(problem.from_u(name, rows[c, i])) for i, name in enumerate(problem.free)}
               for c, cid in enumerate(ids)},
        eta={cid: dict(zip(effects.names, np.asarray(eta[c]).tolist())) for c, cid in enumerate(ids)},
        onsets=dict(zip(ids, np.asarray(onsets).tolist())),
        chi2_per_point=float(np.sum(r[:mask.size][mask] ** 2)) / n_data,
        pooled_chi2_per_point=_chi2_per_point(start), n_data=n_data, neg2_log_likelihood=float(value0),
        rounds=rounds, outcome=info["outcome"], message=message, converged=converged,
        wall_time=float(time.perf_counter() - t_start), z=np.asarray(z), checks=checks)


def _chi2_per_point(result: FitResult):
    """Σ r²/n of a fixed-effects fit's data: s²·(n − p)/n."""
    return float(result.residual_variance * max(result.n_data - result.n_unknowns, 1) / result.n_data)


def _covariance(laplace: Laplace, omega):
    """(JᵀJ + penalty)⁻¹ of the linear model at ω: the conditional covariance of the unknowns."""
    w = np.tile(1.0 / np.asarray(omega), laplace.n)
    H = laplace.J.T @ laplace.J
    H[laplace.eta_cols, laplace.eta_cols] += w**2
    return np.linalg.pinv(H)
