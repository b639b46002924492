"""`fit(problem)`: the model fitted to RICM curves, with Gauss–Newton uncertainties.

Steps:
1. onsets: each curve's onset starts where the data's half-rise time (sigmoid fit,
   `fitting.metrics`) matches the model's half-rise at the starting parameters;
2. step budget: the vmapped simulator runs a fixed-length scan in which every member pays
   every step (under `vmap`, `lax.cond` becomes a select), so the budget is sized from the runs
   at the start (`budget_from_steps` of 1.2× their largest step count) and doubled if a trial
   exhausts it;
3. optimisation by a solver strategy (`LevenbergMarquardt` by default, `OptaxSolver`);
4. uncertainty: covariance s²(JᵀJ)⁻¹ of all unknowns at the optimum (Fisher / Gauss–Newton;
   J from the Jacobian strategy's covariance rule: central differences of ±10 % by default,
   the mean of the forward differences at +10 % and −10 %, so no extra compilation),
   with the residual variance s² = Σr²/(n − p) estimated from the data, mapped to interface
   units by the transforms' derivatives; standard errors and the correlation matrix of the
   physical parameters are read off it (the onsets are marginalised, not fixed).

`profile_likelihood(problem, result, name)` re-fits the other unknowns on a grid of one parameter
(`profile_path`, on one compiled objective with that unknown pinned: `Pinned`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread import Status, simulate
from jaxspread.timeloop import budget_from_steps

from .metrics import fit_sigmoids
from .problem import FitProblem
from .solvers import LevenbergMarquardt

__all__ = ["FitResult", "Objective", "Pinned", "Profile", "fit", "load_result", "profile_likelihood", "profile_path"]


class Objective:
    """Residuals, Jacobian, cost and gradient of a `FitProblem` (jit-compiled, budget managed).

    `onsets` fixes the simulated time grid (`FitProblem.grid`); `max_steps` is the scan length of
    the vmapped simulator, doubled (and recompiled) whenever a call exhausts it.
    """

    def __init__(self, problem: FitProblem, onsets, max_steps):
        self.problem = problem
        self.t_grid = jnp.asarray(problem.grid(onsets))
        self.max_steps = int(max_steps)
        self.max_step = np.concatenate([np.full(problem.n_free, 0.3), np.full(problem.n_curves, 10.0)])
        self._compiled = {}
        self._called = set()

    def _build(self):
        problem, t_grid, p = self.problem, self.t_grid, self.problem.n_free
        areas = problem.simulator(dataclasses.replace(problem.config, max_steps=self.max_steps))

        def residuals(x):
            a, aux = areas(x, t_grid)
            return problem.residuals(x, a, t_grid), aux

        def residuals_and_jacobian(x, step):
            # ∂A/∂u on the grid, shape (n_densities, n_grid, p), by the problem's strategy.
            a, da, aux = problem.jacobian.grid_jacobian(
                lambda u: areas(jnp.concatenate([u, x[p:]]), t_grid), x[:p], step)
            r = problem.residuals(x, a, t_grid)

            def column(da_k, e_k):  # chain rule through the simulated grid (and the priors)
                return jax.jvp(lambda a_, x_: problem.residuals(x_, a_, t_grid), (a, x), (da_k, e_k))[1]

            j_phys = jax.vmap(column, in_axes=(-1, 0), out_axes=1)(da, jnp.eye(x.shape[0])[:p])
            # The onsets only enter the interpolation: exact and cheap.
            j_onset = jax.jacfwd(lambda o: problem.residuals(jnp.concatenate([x[:p], o]), a, t_grid))(x[p:])
            return (r, jnp.concatenate([j_phys, j_onset], axis=1)), aux

        def cost(x):
            r, aux = residuals(x)
            return 0.5 * jnp.sum(r * r), aux

        def cost_and_gradient(x):
            (c, aux), g = jax.value_and_grad(cost, has_aux=True)(x)
            return (c, g), aux

        return tuple(jax.jit(f) for f in (residuals, residuals_and_jacobian, cost_and_gradient))

    def _call(self, which, x, *args):
        while True:
            if self.max_steps not in self._compiled:
                self._compiled[self.max_steps] = self._build()
            first = which not in self._called
            t = time.perf_counter()
            out, (status, steps) = self._compiled[self.max_steps][which](jnp.asarray(x, float), *args)
            if first:
                jax.block_until_ready(out)
                self._called.add(which)
                print(f"  ({('residuals', 'Jacobian', 'gradient')[which]}: compiled and ran in "
                      f"{time.perf_counter() - t:.0f} s)", flush=True)
            status = np.asarray(status)
            if not np.any(status == Status.MAX_STEPS):
                self.status, self.steps = status, np.asarray(steps)
                return out
            self.max_steps = 2 * self.max_steps
            self._called = set()
            print(f"  step budget exhausted: max_steps raised to {self.max_steps} (recompiling)", flush=True)

    def residuals(self, x):
        return np.asarray(self._call(0, x))

    def residuals_and_jacobian(self, x, covariance=False):
        """Residuals and Jacobian: the mean of the strategy's Jacobians over its steps.

        A simulation that fails at a perturbed point (an invalid contour, say: status 1, 2 or 4)
        leaves NaN in the entries of its density; those are averaged over the steps that did not
        fail, and a one-sided difference that failed is replaced by the difference on the other
        side (−h), so one failing neighbour does not blind the fit. Entries that fail on both
        sides stay NaN.
        """
        steps = self.problem.jacobian.steps(covariance)
        outs = [self._call(1, x, jnp.asarray(h, float)) for h in steps]
        J = _finite_mean([np.asarray(J) for _, J in outs])
        mirrored = [-h for h in steps if -h not in steps]
        if mirrored and not np.all(np.isfinite(J)):
            n_bad, failed = int(np.sum(~np.isfinite(J))), int(np.max(self.status))
            other = _finite_mean([np.asarray(self._call(1, x, jnp.asarray(h, float))[1]) for h in mirrored])
            J = np.where(np.isfinite(J), J, other)
            print(f"  a perturbed simulation failed (status {failed}): {n_bad} Jacobian entries "
                  f"from the other side, {int(np.sum(~np.isfinite(J)))} still missing", flush=True)
        return np.asarray(outs[0][0]), J

    def cost_and_gradient(self, x):
        c, g = self._call(2, x)
        return c, g

    def covariance_jacobian(self, x):
        """Residuals and the Jacobian used for the covariance (the strategy's wider difference)."""
        return self.residuals_and_jacobian(x, covariance=True)

    def cost(self, x):
        r = self.residuals(x)
        return 0.5 * float(r @ r)

    def traceable_cost(self):
        """A pure x -> ½‖r‖² at the current step budget (for line searches that trace it)."""
        if self.max_steps not in self._compiled:
            self._compiled[self.max_steps] = self._build()
        residuals = self._compiled[self.max_steps][0]
        return lambda x: 0.5 * jnp.sum(residuals(x)[0] ** 2)


def _finite_mean(arrays):
    """Entry-wise mean of the finite values of `arrays` (NaN where none is finite)."""
    a = np.stack(arrays)
    ok = np.isfinite(a)
    n = ok.sum(axis=0)
    return np.where(n > 0, np.where(ok, a, 0.0).sum(axis=0) / np.maximum(n, 1), np.nan)


@dataclasses.dataclass(frozen=True)
class FitResult:
    """A fitted model (interface units).

    **Fields:**
    - `names`: the free parameters; `values`, `std_errors`: {name: value} (std_errors from the
      Gauss–Newton covariance with the estimated residual variance).
    - `covariance`, `correlation`: (p, p) arrays in the order of `names` (onsets marginalised).
    - `onsets`, `onset_errors`: {cell_id: s} time of first contact on each curve's own clock.
    - `loss`: final cost ½Σr²; `loss_history`: the cost after each accepted iteration.
    - `iterations`, `converged`, `message`: the solver's report.
    - `residual_variance`: s² = Σr²/(n − p); `n_data`, `n_unknowns`: n and p.
    - `log_likelihood`: Gaussian log-likelihood with σ_i = s·σ_obs,i (σ² at its MLE);
      `aic`, `bic`: the information criteria with k = p + 1 (the noise scale).
    - `wall_time`: seconds; `method`: the solver's name; `max_steps`: the scan length used.
    """

    names: tuple
    values: dict
    std_errors: dict
    covariance: np.ndarray
    correlation: np.ndarray
    onsets: dict
    onset_errors: dict
    loss: float
    loss_history: list
    iterations: int
    converged: bool
    message: str
    residual_variance: float
    n_data: int
    n_unknowns: int
    log_likelihood: float
    aic: float
    bic: float
    wall_time: float
    method: str
    max_steps: int
    x: np.ndarray = dataclasses.field(repr=False)

    def params(self, problem: FitProblem):
        """`Params` of the fit (the problem's fixed values plus the fitted ones)."""
        return problem.params(jnp.asarray(self.x))

    def to_json(self):
        """The fit as a JSON-ready dict (the keys of docs/numerics.md §5 first)."""
        return {
            "values": self.values, "std_errors": self.std_errors,
            "covariance": np.asarray(self.covariance).tolist(), "loss": self.loss,
            "iterations": self.iterations, "converged": self.converged,
            "names": list(self.names), "correlation": np.asarray(self.correlation).tolist(),
            "onsets_s": self.onsets, "onset_errors_s": self.onset_errors,
            "loss_history": self.loss_history, "message": self.message,
            "residual_variance": self.residual_variance, "n_data": self.n_data,
            "n_unknowns": self.n_unknowns, "log_likelihood": self.log_likelihood,
            "aic": self.aic, "bic": self.bic, "wall_time_s": self.wall_time, "method": self.method,
            "max_steps": self.max_steps, "x": np.asarray(self.x).tolist(),
        }

    def save(self, path):
        with open(path, "w") as f:
            json.dump(self.to_json(), f, indent=2)


def load_result(path) -> FitResult:
    """A `FitResult` from a `fit.json` written by `FitResult.save`."""
    with open(path) as f:
        d = json.load(f)
    return FitResult(
        tuple(d["names"]), d["values"], d["std_errors"], np.asarray(d["covariance"]),
        np.asarray(d["correlation"]), d["onsets_s"], d["onset_errors_s"], d["loss"],
        d["loss_history"], d["iterations"], d["converged"], d["message"], d["residual_variance"],
        d["n_data"], d["n_unknowns"], d["log_likelihood"], d["aic"], d["bic"], d["wall_time_s"],
        d["method"], d["max_steps"], np.asarray(d["x"]),
    )


def initial_onsets(problem: FitProblem, t_half_model):
    """Onsets (s) aligning each curve's sigmoid half-rise with the model's at its density."""
    fits = fit_sigmoids(problem.curves)
    idx = problem.density_index()
    onsets = []
    for c, f, k in zip(problem.curves, fits, idx):
        t_half = f.t_half if f.converged and np.isfinite(f.t_half) else float(np.median(c.t))
        onsets.append(t_half - t_half_model[k])
    return np.asarray(onsets)


def _half_rise_time(t, a):
    """First time a curve reaches half its maximum (linear interpolation), s."""
    a = np.asarray(a)
    half = 0.5 * np.nanmax(a)
    k = int(np.argmax(a >= half))
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (half - a[k - 1]) / (a[k] - a[k - 1]) * (t[k] - t[k - 1]))


def _start(problem: FitProblem):
    """Model half-rise per density and the steps taken, from runs at the starting values.

    The runs (`jaxspread.simulate`, one batch over the densities) span the longest curve plus
    60 s (the fit's grid is about as long).
    """
    t_end = problem.t_end or max(float(c.t[-1] - c.t[0]) for c in problem.curves) + 60.0
    t_grid = np.arange(0.0, t_end + problem.dt, problem.dt)
    traj = simulate(problem.start.replace(rho_l=np.asarray(problem.densities, float)), problem.model, t_grid,
                    problem.config)
    for rho, status in zip(problem.densities, traj.status):
        if status != Status.OK:
            raise RuntimeError(f"the simulation at the starting values failed at {rho:g} µm⁻²: "
                               f"{Status(int(status)).message}; check the starting parameters")
    t_half = [_half_rise_time(t_grid, a) for a in traj.contact_area]
    return np.asarray(t_half), int(np.max(traj.steps))


def fit(problem: FitProblem, solver=LevenbergMarquardt(), state=None, callback=None, progress=True,
        onsets=None, max_steps=None) -> FitResult:
    """Fit the free parameters and the curve onsets of `problem`.

    **Arguments:**
    - `problem`: the `FitProblem`.
    - `solver`: `LevenbergMarquardt()` (default: fastest and most robust in `benchmarks/fit.py`)
      or `OptaxSolver()`.
    - `state`, `callback`: resume from / report the solver state (see `fitting.solvers`); the
      state also records the onsets' starting values and the step budget, so a resumed fit
      continues the same problem exactly.
    - `progress`: print iteration and loss.
    - `onsets`, `max_steps`: override the automatic starting onsets and step budget.

    **Returns:** a `FitResult`.
    """
    t0 = time.perf_counter()
    state = dict(state or {})
    if "onsets0" in state:
        onsets, max_steps = np.asarray(state["onsets0"]), int(state["max_steps"])
    if onsets is None or max_steps is None:
        t_half, steps = _start(problem)
        onsets = initial_onsets(problem, t_half) if onsets is None else np.asarray(onsets)
        # Site shifts and parameter changes move the step count: a wider margin than a rerun's.
        max_steps = budget_from_steps(1.2 * steps) if max_steps is None else max_steps
    objective = Objective(problem, onsets, max_steps)
    x0 = problem.pack(problem.start, onsets)
    if progress:
        print(f"fitting {', '.join(problem.free)} and {problem.n_curves} onsets to {problem.n_data} points "
              f"at {len(problem.densities)} densities ({type(solver).__name__}, scan of {max_steps} steps)",
              flush=True)

    def report(s):
        if callback is not None:
            callback({**s, "onsets0": np.asarray(onsets).tolist(), "max_steps": objective.max_steps})

    x, info = solver.run(objective, x0, state=state, callback=report, progress=progress)
    _, info["jacobian"] = objective.covariance_jacobian(x)
    # The residuals the solver minimised (the Jacobian's vmapped base run agrees to rounding,
    # which matters only where a run is at the edge of failing).
    info["residuals"] = objective.residuals(x)
    return _result(problem, x, info, type(solver).__name__, objective.max_steps, time.perf_counter() - t0)


def _result(problem, x, info, method, max_steps, wall):
    r, J = np.asarray(info["residuals"]), np.asarray(info["jacobian"])
    mask = problem.data_mask()
    n, p = int(mask.sum()), x.size
    rss = float(np.sum(r[mask] ** 2))
    dof = max(n - p, 1)
    s2 = rss / dof
    try:
        cov_x = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:  # not identifiable at all: say so with infinite errors
        cov_x = np.full((p, p), np.inf)
    q = problem.n_free
    d = problem.value_jacobian(x)
    cov = d[:, None] * cov_x[:q, :q] * d[None, :]
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    corr = cov / np.where(se[:, None] * se[None, :] > 0, se[:, None] * se[None, :], 1.0)
    onset_se = np.sqrt(np.maximum(np.diag(cov_x)[q:], 0.0))
    # Gaussian likelihood with σ_i = s·σ_obs,i and s² at its maximum-likelihood value RSS/n.
    sigma_obs = np.asarray(problem.errors.sigma(jnp.asarray(problem.curves.padded().area.ravel())))
    log_sigma = np.sum(np.log(sigma_obs[problem.curves.padded().mask.ravel()]))
    loglik = -0.5 * n * (math.log(2 * math.pi * rss / n) + 1.0) - log_sigma
    k = p + 1
    ids = [c.cell_id for c in problem.curves]
    return FitResult(
        names=problem.free, values=problem.values(x), std_errors=dict(zip(problem.free, se.tolist())),
        covariance=cov, correlation=corr, onsets=dict(zip(ids, x[q:].tolist())),
        onset_errors=dict(zip(ids, onset_se.tolist())), loss=float(0.5 * r @ r),
        loss_history=[float(h) for h in info["history"]], iterations=int(info["iterations"]),
        converged=bool(info["converged"]), message=info["message"], residual_variance=s2, n_data=n,
        n_unknowns=p, log_likelihood=float(loglik), aic=float(2 * k - 2 * loglik),
        bic=float(k * math.log(n) - 2 * loglik), wall_time=float(wall), method=method,
        max_steps=int(max_steps), x=np.asarray(x),
    )


@dataclasses.dataclass(frozen=True)
class Profile:
    """Profile likelihood of one parameter: Δχ²(value) = 2(loss − loss_min)/s², and its 95% range.

    `fits` holds, for each grid value, the re-fitted values of the other free parameters.
    """

    name: str
    values: np.ndarray
    delta_chi2: np.ndarray
    interval: tuple
    fits: tuple = ()


class Pinned:
    """An objective with unknown `index` held at `value` (fit units): what a profile re-fits.

    It has the solvers' interface over the other unknowns and shares the compiled functions of
    `objective`, so a whole profile compiles once.
    """

    def __init__(self, objective, index, value):
        self.objective, self.index, self.value = objective, int(index), float(value)
        limit = getattr(objective, "max_step", None)
        self.max_step = None if limit is None else np.delete(np.asarray(limit), self.index)

    def full(self, y):
        return np.insert(np.asarray(y, float), self.index, self.value)

    def residuals(self, y):
        return self.objective.residuals(self.full(y))

    def residuals_and_jacobian(self, y):
        r, J = self.objective.residuals_and_jacobian(self.full(y))
        return r, np.delete(np.asarray(J), self.index, axis=1)

    def cost(self, y):
        return self.objective.cost(self.full(y))

    def cost_and_gradient(self, y):
        c, g = self.objective.cost_and_gradient(self.full(y))
        return c, jnp.delete(g, self.index)

    def traceable_cost(self):
        f, i, v = self.objective.traceable_cost(), self.index, self.value
        return lambda y: f(jnp.insert(y, i, v))


def profile_path(objective, x_best, index, grid, solver, report=None, done=None):
    """Minimum cost over the other unknowns at each `grid` value of unknown `index` (fit units).

    Walks outwards from the grid value nearest `x_best[index]`, each re-fit starting from its
    neighbour's optimum; `report(i, cost)` is called after each. A side's walk ends early once
    `done(offset, cost)` is true (offset: grid points from the start, |i − i0|); the points not
    reached stay NaN (cost) and None (optimum). Returns (costs, optima as full vectors).
    """
    grid = np.asarray(grid, float)
    i0 = int(np.argmin(np.abs(grid - x_best[index])))
    costs, optima = [np.nan] * grid.size, [None] * grid.size
    for order in (range(i0, grid.size), range(i0 - 1, -1, -1)):
        y = np.delete(np.asarray(x_best, float), index)
        for i in order:
            pinned = Pinned(objective, index, grid[i])
            y, info = solver.run(pinned, y, progress=False)
            r = np.asarray(info["residuals"])
            costs[i], optima[i] = 0.5 * float(r @ r), pinned.full(y)
            if report is not None:
                report(i, costs[i])
            if done is not None and done(abs(i - i0), costs[i]):
                break
    return np.asarray(costs), optima


def profile_likelihood(problem: FitProblem, result: FitResult, name, n_points=7, width=3.0, values=None,
                       max_points=21, solver=LevenbergMarquardt(max_iter=10), progress=False) -> Profile:
    """Re-fit everything else (onsets included) with `name` fixed on a grid of values.

    The grid is `values` (interface units), or by default log-spaced around the fit with
    `n_points` within ±`width` standard errors, continued outwards at the same spacing (up to
    `max_points` in all) on each side until Δχ² exceeds 3.84: where the loss is flat or rough
    the Gauss–Newton error can be far too small, and the profile then finds the real range; a
    side also ends at the first grid value where the simulation fails (NaN loss). The
    re-fits share one compiled objective and start from their neighbour's optimum
    (`profile_path`); the loss is the fit's, priors included (that of `name` too). The 95%
    interval is where Δχ² ≤ 3.84, by linear interpolation on the grid (NaN where the grid does
    not reach it).
    """
    if name not in problem.free:
        raise ValueError(f"{name!r} is not a fitted parameter of this result ({', '.join(problem.free)})")
    if len(problem.free) < 2:
        raise ValueError("a profile needs at least two free parameters")
    s2, level = result.residual_variance, 3.84
    done = None
    if values is None:
        half = max((n_points - 1) // 2, 1)
        rel = max(result.std_errors[name] / result.values[name], 1e-3)
        reach = max(half, (max_points - 1) // 2)
        values = result.values[name] * np.exp(np.arange(-reach, reach + 1) * width * rel / half)

        def done(offset, cost):  # a failed simulation (NaN) also ends the side
            return not np.isfinite(cost) or (offset >= half and 2.0 * (cost - result.loss) / s2 > level)

    values = np.sort(np.asarray(values, float))
    index = problem.free.index(name)
    objective = Objective(problem, result.x[problem.n_free:], result.max_steps)
    grid = np.asarray([problem.to_u(name, v) for v in values])

    def report(i, cost):
        if progress:
            print(f"  {name} = {values[i]:.6g}: loss {cost:.6e}", flush=True)

    costs, optima = profile_path(objective, np.asarray(result.x), index, grid, solver, report, done)
    keep = np.asarray([x is not None for x in optima])  # the grid values the walks reached
    values, costs = values[keep], costs[keep]
    delta = 2.0 * (costs - min(np.nanmin(costs), result.loss)) / s2
    fits = tuple(problem.values(jnp.asarray(x)) for x in optima if x is not None)
    return Profile(name, values, delta, _interval(values, delta, level), fits)


def _interval(x, y, level):
    i0 = int(np.nanargmin(y))
    lo = hi = float("nan")
    for i in range(i0, 0, -1):
        if y[i - 1] > level >= y[i]:
            lo = float(x[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (x[i] - x[i - 1]))
            break
    for i in range(i0, len(x) - 1):
        if y[i + 1] > level >= y[i]:
            hi = float(x[i] + (level - y[i]) / (y[i + 1] - y[i]) * (x[i + 1] - x[i]))
            break
    return (lo, hi)
