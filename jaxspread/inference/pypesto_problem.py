"""A jaxspread `FitProblem` as a pyPESTO problem: pyPESTO's optimizers, profiles, samplers and plots.

    pip install -e '.[pypesto]'

    from jaxspread.inference.pypesto_problem import to_pypesto
    import pypesto.optimize, pypesto.profile

    pproblem = to_pypesto(problem)                      # problem: a jaxspread.inference.FitProblem
    result = pypesto.optimize.minimize(pproblem, pypesto.optimize.ScipyOptimizer(method="ls_trf"),
                                       n_starts=5)
    result = pypesto.profile.parameter_profile(pproblem, result, pypesto.optimize.ScipyOptimizer(
        method="ls_trf"), profile_index=range(problem.n_free))

pyPESTO works on the fit's packed vector x = [u_1 … u_p, onset_1 … onset_n] itself
(`FitProblem.pack`), nothing re-transformed:

- u_i = ln θ_i for the free physical parameters without bounds, so these coordinates are already
  natural-log scale: their pyPESTO scale is "log" (plots label them log(name)), and values are
  exp(x_i). For a parameter with `FitProblem.bounds`, u_i is the logistic coordinate
  logit((θ − lo)/(hi − lo)); pyPESTO has no such scale, so it is marked "lin" (of u) and
  θ = `problem.from_u(name, x_i)`.
- onset_c: the time (s) at which curve c touched the substrate, scale "lin".

x_names: the free parameter names, then "onset[<cell_id>]". Bounds (pyPESTO needs finite ones to
sample starts and to step profiles): ln(start/spread) … ln(start·spread) for an unbounded
parameter; for a bounded one, its `FitProblem.bounds` pulled in by 10⁻³ of the range (the logistic
coordinate of lo and hi is ∓∞); each onset within ± `onset_window` s of its starting value.

The objective is the fit's own (`jaxspread.inference.objective.Objective`): cost f = ½‖r‖² (r: the weighted
residuals, priors included; weighted by the objective's `sigma`, held fixed: σ at the
observations for a new `Objective`, the pilot weights of `jaxspread.inference.fit`'s search; for a fit's
final weights, σ at its model, set `objective.sigma = objective.model_sigma(result.x)`), gradient Jᵀr, Hessian approximated by Gauss–Newton JᵀJ, residuals r
and sensitivities J (finite differences of the simulated curves by default, `FitProblem.jacobian`).
A request for f or r alone runs one simulation; one that needs a derivative runs the Jacobian's
batch, which also gives r; the last point's (x, r, J) are cached, so every quantity at the same x
costs one simulation. Simulations that fail give NaN residuals and f = inf.

pyPESTO's f is its negative log-likelihood up to a constant only if the residual scale s² = 1,
i.e. when the `ErrorModel` is the right size; `jaxspread.inference.profile_likelihood` instead scales Δχ² by
the estimated s² = Σr²/(n − p). Compare intervals with that in mind (benchmarks/pypesto_compare.py
reads both off with the same s²). The objective shares compiled simulators between copies
(pyPESTO deep-copies problems), and cannot be pickled: use pyPESTO's default single-core engine.

A pyPESTO `Result` is written to its HDF5 file by the application (`jaxspread.app.fit_output.save_pypesto`).

The bounds, names and cached evaluator (`packed_bounds`, `x_names`, `x_scales`,
`CachedEvaluator`) need no pyPESTO; only `to_pypesto` imports it.
"""

from __future__ import annotations

import copy
import math

import numpy as np

__all__ = ["CachedEvaluator", "default_objective", "packed_bounds", "to_pypesto", "x_names",
           "x_scales"]

BOUND_MARGIN = 1e-3  # fraction of a FitProblem bound's range kept off each end (logit(1e-3) ≈ −6.9)


def x_names(problem):
    """The free parameters' names, then "onset[<cell_id>]" per curve (the order of x)."""
    return list(problem.free) + [f"onset[{c.cell_id}]" for c in problem.curves]


def x_scales(problem):
    """pyPESTO scales of x: "log" for unbounded physical parameters (x = ln θ), else "lin"."""
    return ["lin" if n in problem.bounds else "log" for n in problem.free] + ["lin"] * problem.n_curves


def packed_bounds(problem, onsets, spread=3.0, onset_window=60.0):
    """(lb, ub) of the packed x: see the module docstring."""
    if not spread > 1:
        raise ValueError(f"spread must be > 1, got {spread}")
    if not onset_window > 0:
        raise ValueError(f"onset_window must be > 0, got {onset_window}")
    onsets = np.asarray(onsets, float)
    if onsets.shape != (problem.n_curves,):
        raise ValueError(f"need {problem.n_curves} onsets, got shape {onsets.shape}")
    lb, ub = [], []
    for name in problem.free:
        if name in problem.bounds:
            lo, hi = problem.bounds[name]
            m = BOUND_MARGIN * (hi - lo)
            lb.append(float(problem.to_u(name, lo + m)))
            ub.append(float(problem.to_u(name, hi - m)))
        else:
            u = math.log(getattr(problem.start, name))
            lb.append(u - math.log(spread))
            ub.append(u + math.log(spread))
    return np.concatenate([lb, onsets - onset_window]), np.concatenate([ub, onsets + onset_window])


class CachedEvaluator:
    """f, ∇f, JᵀJ, r and J of an objective with `.residuals(x)` and `.residuals_and_jacobian(x)`.

    Keeps the last point's (x, r, J): f and r at a new x compute r only (J stays unknown), ∇f,
    JᵀJ and J compute (r, J) in one call unless J at that x is cached. `calls` counts the
    objective's evaluations by kind. Copies (`copy.deepcopy`, as pyPESTO makes of a problem to
    profile it) share the objective, its compiled programs and `calls`.
    """

    def __init__(self, objective):
        self.objective = objective
        self.calls = {"residuals": 0, "residuals_and_jacobian": 0}
        self._x = self._r = self._J = None

    def __deepcopy__(self, memo):
        return copy.copy(self)

    def _at(self, x):
        return self._x is not None and x.shape == self._x.shape and np.array_equal(x, self._x)

    def evaluate(self, x, jacobian=False):
        """(r, J) at x, J None unless `jacobian` or already cached at x."""
        x = np.array(x, dtype=float)  # a copy: optimizers may change x in place
        if not self._at(x):
            self._x, self._J = x, None
            if jacobian:
                self._evaluate_jacobian(x)
            else:
                self.calls["residuals"] += 1
                self._r = np.asarray(self.objective.residuals(x), float)
        elif jacobian and self._J is None:
            self._evaluate_jacobian(x)
        return self._r, self._J

    def _evaluate_jacobian(self, x):
        self.calls["residuals_and_jacobian"] += 1
        r, J = self.objective.residuals_and_jacobian(x)
        self._r, self._J = np.asarray(r, float), np.asarray(J, float)

    def fval(self, x):
        r, _ = self.evaluate(x)
        return 0.5 * float(r @ r) if np.all(np.isfinite(r)) else math.inf

    def grad(self, x):
        r, J = self.evaluate(x, jacobian=True)
        return J.T @ r

    def hess(self, x):
        _, J = self.evaluate(x, jacobian=True)
        return J.T @ J

    def res(self, x):
        return self.evaluate(x)[0].copy()

    def sres(self, x):
        return self.evaluate(x, jacobian=True)[1].copy()


def default_objective(problem):
    """(objective, onsets): the objective `jaxspread.inference.fit` builds (`jaxspread.inference.fitter.prepare`, with the
    global search's step budget), and the onsets its search gives the problem's start (one batch
    of runs at the starting values: about a minute to compile)."""
    from .fitter import prepare
    from .search import MultiStart, data_half_rise

    search = MultiStart(starts=1)
    objective = prepare(problem, scale=search.budget_scale)
    screening = search.screen(objective, search.design(problem), data_half_rise(problem), progress=False)
    return objective, screening.x[0, problem.n_free:]


def to_pypesto(problem, objective=None, spread=3.0, onset_window=60.0, onsets=None):
    """A `pypesto.Problem` for a `jaxspread.inference.FitProblem` (see the module docstring).

    **Arguments:**
    - `problem`: the `FitProblem`.
    - `objective`: an object with `.residuals(x)` and `.residuals_and_jacobian(x)` (numpy) over
      the packed x, by default `jaxspread.inference.objective.Objective` at the fit's automatic start.
    - `spread`: unbounded physical parameters range over start/spread … start·spread.
    - `onset_window`: each onset ranges over its starting value ± this (s).
    - `onsets`: starting onsets (s), which centre their bounds and make the initial guess
      `problem.pack(problem.start, onsets)`; default: the objective's automatic ones (computing
      them runs the starting simulations when `objective` is given without them).

    **Returns:** the `pypesto.Problem`; its objective (a `pypesto.objective.Objective`) keeps the
    `CachedEvaluator` as `.evaluator`.
    """
    pypesto = _import_pypesto()
    if objective is None:
        objective, auto = default_objective(problem)
        onsets = auto if onsets is None else onsets
    elif onsets is None:
        _, onsets = default_objective(problem)
    lb, ub = packed_bounds(problem, onsets, spread, onset_window)
    x0 = problem.pack(problem.start, onsets)
    evaluator = CachedEvaluator(objective)
    names = x_names(problem)
    pobj = _objective_class(pypesto)(evaluator, names)
    return pypesto.Problem(pobj, lb, ub, x_names=names, x_scales=x_scales(problem), x_guesses=[x0],
                           copy_objective=False)


def _import_pypesto():
    try:
        import pypesto
    except ImportError as e:
        raise ImportError("jaxspread.inference.pypesto_problem needs pyPESTO: pip install -e '.[pypesto]'") from e
    return pypesto


def _objective_class(pypesto):
    class FitObjective(pypesto.objective.Objective):
        """pyPESTO objective of a `CachedEvaluator`: one simulation per request.

        pyPESTO asks for fval and grad (or res and sres) through separate callables; before it
        does, the evaluation at x is made once with the Jacobian if any derivative is requested.
        """

        def __init__(self, evaluator, names):
            self.evaluator = evaluator
            super().__init__(fun=evaluator.fval, grad=evaluator.grad, hess=evaluator.hess,
                             res=evaluator.res, sres=evaluator.sres, x_names=names)

        def call_unprocessed(self, x, sensi_orders, mode, return_dict, **kwargs):
            if sensi_orders:
                self.evaluator.evaluate(x, jacobian=max(sensi_orders) > 0)
            return super().call_unprocessed(x, sensi_orders, mode, return_dict, **kwargs)

    return FitObjective
