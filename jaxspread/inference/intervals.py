"""Profile-likelihood intervals: what the data say about each parameter, checked rather than assumed.

The Gauss–Newton standard errors of `jaxspread.inference.fit` assume a quadratic loss; here they are not
(t0 is traded against s0 and σ_prot,max along a ridge, and the discrete model's loss is rough),
so the default intervals are profiles: for a parameter θ (or a combination aᵀu of fit units),
re-fit every other unknown, onsets included, with θ pinned, and take the 95 % interval where
Δχ²(θ) = 2(loss(θ) − loss_min)/s² ≤ 3.84 (s² the residual variance; χ²₁ quantile).

- `Pinned`: an objective with one linear combination of the unknowns held fixed.
- `locate_end`: each end by root finding on Δχ² = level from the Gauss–Newton prediction, with
  warm starts (a regular profile: 1–3 re-fits per end).
- `profile_walk`, `walk_side`: the adaptive walk from the optimum outwards (the step doubles where
  the profile is flat), ending on each side once Δχ² passes the level or at the search box (open);
  where the profile is not regular.

Each point is a re-fit; only a converged one (or one whose remaining Gauss–Newton decrease is
below the solver's tolerance) may define the profile: one that ran out of iterations is
continued (`Profiles.continue_iter`), and an end whose crossing rests on a re-fit that still did
not converge is "unconverged", not established. Every end says why it is where it is
(`Profile.ends`: "closed", "bound", "points", "failed", "unconverged"). On a loss rougher than
the level itself (`Profiles.max_roughness`) no profile runs: each interval is the Gauss–Newton
one of the loss's trend, its ends "rough".
- `Profiles`: the strategy `jaxspread.inference.fit` uses by default: every free parameter and the
  identifiable combination s0·σ_prot,max (the protrusive force per unit length of contact line,
  µm·Pa = µN/m, which the paper holds fixed in Fig 5D).
- `profile_likelihood`, `profile_path`: one parameter on a default or given grid.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from .objective import Objective
from .search import search_box
from .solvers import LevenbergMarquardt, predicted_chi2

__all__ = ["COMBINATIONS", "Pinned", "Profile", "Profiles", "locate_end", "profile_likelihood", "profile_path",
           "profile_walk", "walk_side"]

LEVEL_95 = 3.84  # χ²₁ 95 % quantile (3.8415 to five figures): the one level of every profile interval
REFIT_CHI2 = 0.1  # a re-fit whose predicted remaining decrease of χ² is below this may define a point
RESTART_CHI2 = 0.1  # a profile point this much lower in χ² = 2·loss than the fit: not the optimum
# Why an interval's end is where it is; only the first two are established.
END_REASONS = {"closed": "Δχ² crossed the level", "bound": "open to the search box",
               "points": "the walk ran out of points below the level", "failed": "a re-fit's simulation failed",
               "unconverged": "the re-fit that crossed the level did not converge",
               "rough": "the loss is too rough for a profile: the Gauss–Newton interval of its trend"}
ESTABLISHED = ("closed", "bound")
# Identifiable combinations, as products of free parameters: name → (factors, unit).
COMBINATIONS = {"s0*sigma_prot_max": (("s0", "sigma_prot_max"), "µN/m")}


class Pinned:
    """An objective over the unknowns y with the linear constraint aᵀx = c (fit units) imposed.

    `weights` is an index (a single unknown pinned at `value`) or {index: a_i}. The last index
    of the constraint is eliminated: x = x_c + M·y. It has the solvers' interface (residuals,
    batched residuals, Jacobian, gradient, traced cost, trust region) and
    shares the compiled functions of `objective`, so a whole profile compiles nothing new.
    """

    def __init__(self, objective, weights, value):
        weights = {int(weights): 1.0} if np.isscalar(weights) else {int(i): float(a) for i, a in weights.items()}
        self.objective, self.weights, self.value = objective, weights, float(value)
        self.k = max(weights)
        limit = getattr(objective, "max_step", None)
        self.max_step = None if limit is None else np.delete(np.asarray(limit), self.k)
        self._n = None

    def residuals_many(self, Y):
        many = getattr(self.objective, "residuals_many", None)
        X = np.stack([self.full(y) for y in np.atleast_2d(Y)])
        return many(X) if many is not None else np.stack([self.objective.residuals(x) for x in X])

    def _map(self, n):
        """(x_c, M) of x = x_c + M·y for n unknowns in all."""
        if self._n != n:
            a_k = self.weights[self.k]
            self.M = np.delete(np.eye(n), self.k, axis=1)
            for i, a in self.weights.items():
                if i != self.k:
                    self.M[self.k, i if i < self.k else i - 1] = -a / a_k
            self.x_c = np.zeros(n)
            self.x_c[self.k] = self.value / a_k
            self._n = n
        return self.x_c, self.M

    def full(self, y):
        y = np.asarray(y, float)
        x_c, M = self._map(y.size + 1)
        return x_c + M @ y

    def reduce(self, x):
        """The y of a full vector x (its eliminated component is recomputed by `full`)."""
        return np.delete(np.asarray(x, float), self.k)

    def residuals(self, y):
        return self.objective.residuals(self.full(y))

    def residuals_and_jacobian(self, y):
        r, J = self.objective.residuals_and_jacobian(self.full(y))
        return r, np.asarray(J) @ self._map(np.size(y) + 1)[1]

    def cost(self, y):
        return self.objective.cost(self.full(y))

    def cost_and_gradient(self, y):
        c, g = self.objective.cost_and_gradient(self.full(y))
        return c, jnp.asarray(self._map(np.size(y) + 1)[1].T) @ g

    def traceable_cost(self):
        f = self.objective.traceable_cost()

        def cost(y):
            x_c, M = self._map(y.shape[0] + 1)
            return f(jnp.asarray(x_c) + jnp.asarray(M) @ y)

        return cost


@dataclasses.dataclass(frozen=True)
class Profile:
    """A profile: Δχ²(value) = 2(loss − loss_min)/s² on `values` (interface units), its 95 % interval.

    `ends`: (lower, upper) why each end is where it is (`END_REASONS`): "closed", "bound" (Δχ²
    stayed below the level up to the search box), "points", "failed", "unconverged" (the end is
    the last value reached or rests on an unconverged re-fit: not established). `open`: True
    where an end is not "closed": the end there is the last value reached, not a bound.
    `fits` holds, for each value, the re-fitted free parameters. `lowest` is the lowest loss
    met (below the fit's own when the fit had not reached the optimum), `lowest_x` its full
    vector of unknowns (fit units).
    """

    name: str
    values: np.ndarray
    delta_chi2: np.ndarray
    interval: tuple
    fits: tuple = ()
    open: tuple = (False, False)
    lowest: float = float("nan")
    ends: tuple = ("closed", "closed")
    lowest_x: np.ndarray | None = None


def _refit(objective, weights, c, guess, solver, continue_iter=30):
    """(cost, full optimum, ok) of the re-fit with aᵀx pinned at c, started from `guess`.

    `ok`: the re-fit converged, or the Gauss–Newton model predicts it would lower χ² by no more
    than `REFIT_CHI2` (0.1, the default solver's gate; a stricter solver's stall just above its
    own tolerance is still usable): only such a point may define the profile. One that ran
    out of iterations goes on once with `continue_iter` more (a `LevenbergMarquardt`, from its
    last damping).
    """
    pinned = Pinned(objective, weights, c)
    y, info = solver.run(pinned, pinned.reduce(guess), progress=False)
    if info["outcome"] == "max_iter" and continue_iter and isinstance(solver, LevenbergMarquardt):
        more = dataclasses.replace(solver, max_iter=continue_iter, damping=info.get("damping", solver.damping))
        y, info = more.run(pinned, y, progress=False)
    r, J = np.asarray(info["residuals"]), np.asarray(info["jacobian"])
    ok = info["outcome"] == "converged"
    if not ok and np.all(np.isfinite(r)) and np.all(np.isfinite(J)):
        ok = predicted_chi2(r, J) <= max(getattr(solver, "chi2_tol", REFIT_CHI2), REFIT_CHI2)
    return 0.5 * float(r @ r), pinned.full(y), bool(ok)


def _conditional_direction(covariance, w):
    """Σa/aᵀΣa: how the Gauss–Newton optimum of the other unknowns moves per unit of c = aᵀx."""
    if covariance is None or not np.all(np.isfinite(covariance)):
        return None
    sw = covariance @ w
    return sw / float(w @ sw) if float(w @ sw) > 0 else None


def _weights_vector(weights, n):
    w = np.zeros(n)
    for i, a in weights.items():
        w[i] = a
    return w


def walk_side(objective, x_best, loss_best, s2, weights, side, edge, step0, solver, direction=None,
              level=LEVEL_95, max_points=6, report=None, continue_iter=30):
    """One side (`side` = ±1) of the adaptive walk of `profile_walk`, from the optimum `x_best`.
    Returns ([(c, cost, x, ok)], reason): "closed" once Δχ² passes the level at a converged
    re-fit, "unconverged" where the re-fit that passed it did not converge, "bound" at `edge`,
    "failed" where a re-fit's simulation failed, "points" after `max_points` (`END_REASONS`)."""
    c, x = float(_weights_vector(weights, x_best.size) @ x_best), x_best
    step, last_delta, points = float(step0), 0.0, []
    for _ in range(max_points):
        c_new = c + side * step
        at_edge = side * (c_new - edge) >= 0
        c_new = edge if at_edge else c_new
        guess = x + (direction * (c_new - c) if direction is not None else 0.0)
        cost, x_new, ok = _refit(objective, weights, c_new, guess, solver, continue_iter)
        if not np.isfinite(cost):
            return points, "failed"
        x, c = x_new, c_new
        points.append((c, cost, x, ok))
        delta = 2.0 * (cost - loss_best) / s2
        if report is not None:
            report(c, cost, delta)
        if delta > level:
            return points, "closed" if ok else "unconverged"
        if at_edge:
            return points, "bound"
        if delta - last_delta < 0.5:
            step *= 2.0
        last_delta = delta
    return points, "points"


def profile_walk(objective, x_best, loss_best, s2, weights, c_lo, c_hi, step0, solver, covariance=None,
                 level=LEVEL_95, max_points=6, report=None):
    """Walk c = aᵀx from its optimum to both sides, re-fitting the rest at each point.

    Each re-fit starts from the previous point's optimum, moved along the Gauss–Newton
    conditional mean (Σa/aᵀΣa per unit of c) when `covariance` (fit units) is given. The step
    starts at `step0` and doubles after a point that raised Δχ² by less than 0.5 (flat
    profiles are crossed fast); a side ends once Δχ² > level (closed), at c_lo/c_hi (open), when
    a simulation fails (open) or after `max_points`. Returns (c values, costs, full optima,
    (open_lo, open_hi)), sorted by c, the optimum included.
    """
    x_best = np.asarray(x_best, float)
    w = _weights_vector(weights, x_best.size)
    direction = _conditional_direction(covariance, w)
    points = [(float(w @ x_best), float(loss_best), x_best)]
    opened = []
    for side, edge in ((1.0, c_hi), (-1.0, c_lo)):
        found, reason = walk_side(objective, x_best, loss_best, s2, weights, side, edge, step0, solver,
                                  direction, level, max_points, report)
        points += [p[:3] for p in found]
        opened.append(reason != "closed")
    points.sort(key=lambda p: p[0])
    return (np.asarray([p[0] for p in points]), np.asarray([p[1] for p in points]), [p[2] for p in points],
            (opened[1], opened[0]))


def locate_end(objective, x_best, loss_best, s2, weights, side, edge, se, solver, direction=None,
               level=LEVEL_95, tol=0.1, max_points=4, report=None, continue_iter=30, settle=False):
    """One end of the interval by root finding on √Δχ²(c) = √level (secant steps, warm starts).

    The first point is the Gauss–Newton prediction c_best ± √level·se; each next one is the
    secant (√Δχ² is linear in c for a quadratic profile) through the last two points (the
    optimum, √Δχ² = 0, first), each re-fit started from the previous optimum moved along the
    conditional mean `direction`. Done once a point's √Δχ² is within `tol` of √level: the end
    is then interpolated (or, a short way, extrapolated) linearly in √Δχ² from the two last
    points; open where the profile stays below the level at `edge`. Returns
    ([(c, cost, x, ok)], end, reason) with reason "closed", "bound" or, with `settle`,
    "unconverged" (`END_REASONS`), or None
    where the profile is not regular (a failed or unconverged re-fit, √Δχ² not rising outwards,
    no end within `max_points`): then walk it (`walk_side`).

    With `settle` (a loss too rough for a re-fit to converge, `Profiles.attach`), unconverged
    re-fits are used as they are instead: such a point's loss is an upper bound of the profile
    there. One above the level ends the side at the crossing interpolated from the last two
    points; one below it, the secant goes on from it (the end lies further out); at `edge`
    below the level the end is "bound", established all the same. An end that rests on an
    unconverged point is "unconverged" (not established). A walk would only repeat such
    re-fits nearer the optimum.
    """
    x_best = np.asarray(x_best, float)
    c_best = float(_weights_vector(weights, x_best.size) @ x_best)
    root = math.sqrt(level)
    c1, q1, x1 = c_best, 0.0, x_best  # the last point: c, √Δχ² and the re-fitted unknowns
    points = []
    c = c_best + side * root * se
    for _ in range(max_points):
        at_edge = side * (c - edge) >= 0
        c = edge if at_edge else c
        guess = x1 + (direction * (c - c1) if direction is not None else 0.0)
        cost, x, ok = _refit(objective, weights, c, guess, solver, continue_iter)
        if not (np.isfinite(cost) and (ok or settle)):
            return None
        delta = 2.0 * (cost - loss_best) / s2
        points.append((c, cost, x, ok))
        if report is not None:
            report(c, cost, delta)
        c2, q2 = c, math.sqrt(max(delta, 0.0))
        if (q2 - q1) * (abs(c2 - c_best) - abs(c1 - c_best)) <= 0:  # not rising outwards: flat, kinked
            return None
        end = c1 + (root - q1) * (c2 - c1) / (q2 - q1)
        established = all(p[3] for p in points[-2:])  # the two points the end is interpolated from
        if abs(q2 - root) <= tol or (q2 > root and not ok):
            return points, end, "closed" if established else "unconverged"
        if at_edge and q2 < root:
            return points, edge, "bound"
        # The next point: the secant's root, moved at most 3× as far out as the current point.
        c1, q1, x1 = c2, q2, x
        c = c2 + float(np.clip(end - c2, -3.0 * abs(c2 - c_best), 3.0 * abs(c2 - c_best)))
    return None


def crossing(c, delta, level=LEVEL_95):
    """The 95 % interval (lo, hi) of c where Δχ² ≤ level around the minimum: each end between the
    last point below and the first above, interpolated in √Δχ² (linear for a quadratic profile);
    NaN where the points do not cross."""
    c, delta = np.asarray(c, float), np.maximum(np.asarray(delta, float), 0.0)
    root = math.sqrt(level)

    def between(i, j):  # delta[i] <= level < delta[j]
        a, b = math.sqrt(delta[i]), math.sqrt(delta[j])
        return float(c[i] + (root - a) / (b - a) * (c[j] - c[i]))

    j_lo, j_hi = _brackets(delta, level)
    lo = between(j_lo + 1, j_lo) if j_lo is not None else float("nan")
    hi = between(j_hi - 1, j_hi) if j_hi is not None else float("nan")
    return lo, hi


def _brackets(delta, level):
    """(j_lo, j_hi): the index of the first point above `level` on each side of the minimum of
    `delta`, outwards (None where there is none): the points each end of `crossing` rests on."""
    i0 = int(np.nanargmin(delta))
    j_lo = next((i - 1 for i in range(i0, 0, -1) if delta[i - 1] > level >= delta[i]), None)
    j_hi = next((i + 1 for i in range(i0, len(delta) - 1) if delta[i + 1] > level >= delta[i]), None)
    return j_lo, j_hi


@dataclasses.dataclass(frozen=True)
class Profiles:
    """95 % profile-likelihood intervals of every free parameter (and of `COMBINATIONS`).

    **Fields:**
    - `level`: Δχ² threshold (3.84: 95 % for one parameter).
    - `max_points`: re-fits per side at most.
    - `combinations`: also profile the identifiable combinations whose factors are all free
      and fitted in log space (s0·σ_prot,max).
    - `solver`: the re-fits' local solver (few iterations: each starts next to its answer).
    - `names`: the free parameters to profile (default: all).
    - `locate`: find each end by root finding from the Gauss–Newton prediction (`locate_end`:
      2–3 re-fits per end where the profile is regular), and walk (`walk_side`) only where it
      is not; False: walk every side.
    - `max_roughness`: the largest roughness of the loss at the optimum (`FitResult.roughness`,
      the rms of χ² about a parabola, `jaxspread.inference.roughness.Roughness`), in units of
      the residual variance s² (so in units of Δχ²), at which the intervals are profiles. A
      profile point's Δχ² carries an error of about that size, and Δχ² rises at the end by
      2√level per standard error, so an end is located to about roughness/(s²·2√3.84) SE: ¼ SE
      at 1. Above it (the bundled example: 6.9) each interval is the Gauss–Newton one,
      c ± √level·SE in fit units from the covariance Jacobian, whose ±10 % central differences
      average over the roughness: the curvature of the loss's trend. Such ends are "rough"
      (not established), and no re-fit runs. None: always profile.
    - `continue_iter`: iterations of the one continuation of a re-fit that ran out of them
      (0: none); a re-fit that still did not converge does not establish an end. Not used on a
      loss whose roughness check failed (`FitResult.checks["loss_roughness"]`, measured by
      `jaxspread.inference.roughness.Roughness` before the intervals): there χ² departs from a
      parabola by more than 1 between points 0.05 % apart, ten times the gate (0.1) a re-fit
      must pass, so more iterations chase the jumps rather than converge (docs/fitting.md, "How
      smooth the loss is"); nor is an end located at an unconverged re-fit walked again. Such
      ends are "unconverged", as they would be after the continuation.
    """

    level: float = LEVEL_95
    max_points: int = 6
    combinations: bool = True
    solver: LevenbergMarquardt = LevenbergMarquardt(max_iter=6)
    names: tuple | None = None
    locate: bool = True
    max_roughness: float | None = 1.0
    continue_iter: int = 30

    def targets(self, problem):
        """{name: ({index: weight}, to interface units, unit)} of what is profiled."""
        out = {}
        for i, name in enumerate(problem.free):
            if self.names is None or name in self.names:
                out[name] = ({i: 1.0}, lambda u, n=name: float(problem.from_u(n, u)), None)
        if self.combinations:
            for name, (factors, unit) in COMBINATIONS.items():
                if all(f in problem.free and f not in problem.bounds for f in factors):
                    out[name] = ({problem.free.index(f): 1.0 for f in factors}, math.exp, unit)
        return out

    def profile(self, problem, result, objective, box, name, progress=False, rough=False):
        """The `Profile` of one target of `targets` within `box` (fit units of the free parameters).
        `rough`: the loss's roughness check failed (`attach`): re-fits are not continued, and an
        end located at an unconverged re-fit is not walked again (`locate_end`'s `settle`)."""
        continue_iter, settle = (0, True) if rough else (self.continue_iter, False)
        weights, to_value, _ = self.targets(problem)[name]
        lo_u, hi_u = np.asarray(box[0]), np.asarray(box[1])
        w = np.zeros(problem.n_free)
        for i, a in weights.items():
            w[i] = a
        c_lo, c_hi = float(w @ np.where(w > 0, lo_u, hi_u)), float(w @ np.where(w > 0, hi_u, lo_u))
        cov = result.covariance_x
        se = math.sqrt(max(float(w @ cov[:problem.n_free, :problem.n_free] @ w), 0.0)) if cov is not None else 0.05
        step0 = min(max(se if np.isfinite(se) else 0.05, 0.01), 0.25)

        def report(c, cost, delta):
            if progress:
                print(f"  {name} = {to_value(c):.6g}: loss {cost:.6e}  Δχ² {delta:.2f}", flush=True)

        x = np.asarray(result.x, float)
        s2, c_best = result.residual_variance, float(w @ x[:problem.n_free])
        edges = {1.0: max(c_hi, c_best), -1.0: min(c_lo, c_best)}
        direction = _conditional_direction(cov, _weights_vector(weights, x.size))
        points, ends, reasons = [(c_best, float(result.loss), x, True)], {}, {}
        for side, edge in edges.items():
            located = None
            if self.locate and cov is not None and np.isfinite(se) and se > 0:
                located = locate_end(objective, x, result.loss, s2, weights, side, edge, se, self.solver,
                                     direction, self.level, report=report, continue_iter=continue_iter,
                                     settle=settle)
            if located is None:
                found, reasons[side] = walk_side(objective, x, result.loss, s2, weights, side, edge, step0,
                                                 self.solver, direction, self.level, self.max_points, report,
                                                 continue_iter)
            else:
                found, ends[side], reasons[side] = located
            points += found
        points.sort(key=lambda p: p[0])
        c = np.asarray([p[0] for p in points])
        costs = np.asarray([p[1] for p in points])
        k_low = int(np.argmin(costs))
        lowest = float(costs[k_low])
        delta = 2.0 * (costs - min(lowest, result.loss)) / s2
        crossed = dict(zip((-1.0, 1.0), crossing(c, delta, self.level)))
        above = dict(zip((-1.0, 1.0), _brackets(np.maximum(delta, 0.0), self.level)))
        for side in (-1.0, 1.0):  # a walked end: where it crossed the level, or the last point
            if side not in ends:
                if np.isfinite(crossed[side]):  # established only by a converged point above the level
                    ends[side] = crossed[side]
                    reasons[side] = "closed" if points[above[side]][3] else "unconverged"
                else:
                    ends[side] = c[0] if side < 0 else c[-1]
                    reasons[side] = "points" if reasons[side] == "closed" else reasons[side]
        lo, hi = ends[-1.0], ends[1.0]
        values = np.asarray([to_value(v) for v in c])
        why = (reasons[-1.0], reasons[1.0])
        return Profile(name, values, delta, (to_value(lo), to_value(hi)),
                       tuple(problem.values(jnp.asarray(p[2])) for p in points),
                       tuple(r != "closed" for r in why), lowest, why, np.asarray(points[k_low][2]))

    def attach(self, problem, result, objective, box, progress=False):
        """`result` with `intervals`, `intervals_open`, `interval_ends`, `combinations`, `profiles`,
        `std_error_flags`, and their checks: an end that is not established, a value outside its
        own interval ("intervals"), and a profile point below the fit's loss by more than
        `RESTART_CHI2` in χ² ("optimum", with the point in `lower_point`: `fit` goes on from it)."""
        scale = self.roughness_scale(result)
        if scale is not None and scale > self.max_roughness:
            return self.trend_intervals(problem, result, scale)
        intervals, opened, ends, combos, profiles, flags = {}, {}, {}, {}, {}, []
        targets = self.targets(problem)
        rough = "loss_roughness" in result.checks  # see `continue_iter`
        lowest, lowest_x, problems = result.loss, None, []
        for name, (_, _, unit) in targets.items():
            if progress:
                print(f"profile likelihood of {name} ...", flush=True)
            p = self.profile(problem, result, objective, box, name, progress, rough)
            if p.lowest < lowest:
                lowest, lowest_x = p.lowest, p.lowest_x
            profiles[name] = {"values": p.values.tolist(), "delta_chi2": p.delta_chi2.tolist(),
                              "open": list(p.open), "ends": list(p.ends)}
            value = result.values[name] if unit is None else math.prod(result.values[f] for f in COMBINATIONS[name][0])
            problems += [f"{name}'s {side} end: {END_REASONS[why]}" for side, why in zip(("lower", "upper"), p.ends)
                         if why not in ESTABLISHED]
            if not (p.interval[0] <= value <= p.interval[1]):
                problems.append(f"{name} = {value:.6g} lies outside its own interval [{p.interval[0]:.6g}, "
                                f"{p.interval[1]:.6g}]")
            if unit is None:
                intervals[name], opened[name], ends[name] = p.interval, p.open, p.ends
                if _disagrees(result.values[name], result.std_errors[name], p.interval, p.open):
                    flags.append(name)
            else:
                combos[name] = {"value": value, "interval": list(p.interval), "open": list(p.open),
                                "ends": list(p.ends), "unit": unit}
        message, checks, lower = result.message, dict(result.checks), None
        checks.pop("intervals", None)
        checks.pop("optimum", None)
        if problems:
            checks["intervals"] = "not established: " + "; ".join(problems)
            if rough and self.continue_iter:
                checks["intervals"] += (" (on this rough loss the re-fits are not continued when they run "
                                        "out of iterations: see the check loss_roughness)")
        if 2.0 * (result.loss - lowest) > RESTART_CHI2:
            lower = {"loss": float(lowest), "x": np.asarray(lowest_x).tolist()}
            message += (f"; a profile found a lower loss ({lowest:.6g} < {result.loss:.6g}): the fit had not "
                        "reached the optimum, and the intervals are relative to the lower loss")
            checks["optimum"] = f"a profile found a lower loss ({lowest:.6g} < {result.loss:.6g})"
        return dataclasses.replace(result, intervals=intervals, intervals_open=opened, interval_ends=ends,
                                   combinations=combos, profiles=profiles, std_error_flags=tuple(flags),
                                   message=message, checks=checks, lower_point=lower)

    def roughness_scale(self, result):
        """The loss's worst roughness at the optimum over s² (Δχ² units), or None where no
        profile can be replaced: no roughness measured, no covariance, or `max_roughness` None."""
        rough = [v for v in (result.roughness or {}).values() if v is not None]
        if self.max_roughness is None or not rough or result.covariance_x is None or not result.residual_variance > 0:
            return None
        return max(rough) / result.residual_variance

    def trend_intervals(self, problem, result, scale):
        """`result` with the Gauss–Newton interval of every target (`max_roughness`): c ± √level·SE
        in fit units, SE² = aᵀΣa from the covariance Σ of `result.covariance_x`; ends "rough",
        the check "intervals" saying why; no profiles, no re-fits."""
        x, cov, root = np.asarray(result.x, float), np.asarray(result.covariance_x), math.sqrt(self.level)
        intervals, opened, ends, combos = {}, {}, {}, {}
        for name, (weights, to_value, unit) in self.targets(problem).items():
            w = _weights_vector(weights, x.size)
            c, se = float(w @ x), math.sqrt(max(float(w @ cov @ w), 0.0))
            interval = (to_value(c - root * se), to_value(c + root * se))
            if unit is None:
                intervals[name], opened[name], ends[name] = interval, (False, False), ("rough", "rough")
            else:
                value = math.prod(result.values[f] for f in COMBINATIONS[name][0])
                combos[name] = {"value": value, "interval": list(interval), "open": [False, False],
                                "ends": ["rough", "rough"], "unit": unit}
        checks = {k: v for k, v in result.checks.items() if k not in ("intervals", "optimum")}
        checks["intervals"] = (
            f"not established: the loss is too rough for profiles (its roughness at the optimum is {scale:.3g} "
            f"in Δχ², above {self.max_roughness:g}: a profile's ends would be uncertain by about "
            f"{scale / (2.0 * root):.2g} standard errors), so each interval is the Gauss–Newton one of the "
            f"loss's trend, ±{root:.3g} standard errors from the covariance Jacobian's central differences")
        return dataclasses.replace(result, intervals=intervals, intervals_open=opened, interval_ends=ends,
                                   combinations=combos, profiles={}, std_error_flags=(), checks=checks,
                                   lower_point=None)


def _disagrees(value, se, interval, opened, factor=2.0):
    """Whether the Gauss–Newton 95 % interval (±1.96 SE in log space) and the profile's differ
    in width by more than `factor` (always, when the profile is open)."""
    if any(opened) or se is None or not (se > 0 and np.isfinite(se)):
        return True
    gn = value * (math.exp(1.96 * se / value) - math.exp(-1.96 * se / value))
    width = interval[1] - interval[0]
    return not (gn / factor <= width <= gn * factor)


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


def profile_likelihood(problem, result, name, values=None, profiles=Profiles(), spread=3.0, progress=False):
    """The `Profile` of one free parameter (or combination) of a `FitResult`.

    By default the adaptive walk of `Profiles` within the global search's box (start·spread^±1);
    with `values` (interface units) the re-fits at exactly those values (`profile_path`). The
    weights are the fit's: σ at the model of `result.x`, held fixed.
    """
    targets = profiles.targets(problem)
    if name not in targets:
        raise ValueError(f"{name!r} is not a fitted parameter or combination of this result ({', '.join(targets)})")
    if problem.n_free + problem.n_curves < 2:
        raise ValueError("a profile needs at least two unknowns")
    objective = Objective(problem, result.x[problem.n_free:], result.max_steps)
    if problem.reweighted:
        objective.sigma = objective.model_sigma(result.x)  # the fit's final weights: σ at its model
    if values is None:
        return profiles.profile(problem, result, objective, search_box(problem, spread), name, progress)
    if name not in problem.free:
        raise ValueError(f"profile values are for a free parameter; {name!r} is not one ({', '.join(problem.free)})")
    index = problem.free.index(name)
    values = np.sort(np.asarray(values, float))
    grid = np.asarray([float(problem.to_u(name, v)) for v in values])
    costs, optima = profile_path(objective, np.asarray(result.x), index, grid, profiles.solver)
    delta = 2.0 * (costs - min(np.nanmin(costs), result.loss)) / result.residual_variance
    lo, hi = crossing(values, delta, profiles.level)
    k = int(np.nanargmin(costs))
    return Profile(name, values, delta, (lo, hi), tuple(problem.values(jnp.asarray(x)) for x in optima),
                   (not np.isfinite(lo), not np.isfinite(hi)), float(costs[k]),
                   tuple("closed" if np.isfinite(v) else "points" for v in (lo, hi)), np.asarray(optima[k]))
