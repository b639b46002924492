"""The objective of a fit: residuals, Jacobian, cost and gradient of a `FitProblem`.

`Objective` is what the solvers (`jaxspread.inference.solvers`), the global search, the profile
intervals (`jaxspread.inference.intervals`) and the fit (`jaxspread.inference.fitter`) minimise;
it sits below all of them, so none of them imports another to reach it.
"""

from __future__ import annotations

import collections
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread import Status

from .problem import FitProblem

__all__ = ["Objective"]

MEMORY = 16  # batches of simulated areas an `Objective` remembers (`Objective.areas`)


class Objective:
    """Residuals, Jacobian, cost and gradient of a `FitProblem` (jit-compiled, budget managed).

    `onsets` fixes the simulated time grid (`FitProblem.grid`: it covers every curve for these
    onsets; pass the earliest onsets of several starts to cover them all); `max_steps` is the
    scan length of the batched simulator, doubled (and recompiled) whenever a call exhausts it.
    `areas(U)` simulates m parameter sets at once (in batches of p, the free parameters: one
    compiled program that the finite-difference Jacobian's p perturbed sets per step, the global
    search's starts and the roughness scan share; a single set has its own). It remembers the
    last `MEMORY` batches it ran (identical inputs at the same budget give identical outputs):
    the Jacobian's base point is the solver's last accepted trial, and the covariance Jacobian
    at the optimum is the solver's last Jacobian.

    `sigma` holds the weights: the σ of every data entry (`FitProblem.curve_residuals`' shape),
    data to every residual, Jacobian, cost and gradient, passed to the compiled programs as an
    argument (setting it recompiles nothing). It starts at σ at the observations
    (`FitProblem.observed_sigma`, the pilot weights of the search); `fit` sets it to σ at the
    fitted model (`model_sigma`, `jaxspread.inference.reweighting.Reweighting`), and the covariance, χ²,
    the checks and the profiles (`Pinned` shares the objective) use what it holds.
    """

    def __init__(self, problem: FitProblem, onsets, max_steps):
        self.problem = problem
        self.t_grid = jnp.asarray(problem.grid(onsets))
        self.max_steps = int(max_steps)
        self.max_step = np.concatenate([np.full(problem.n_free, 0.3), np.full(problem.n_curves, 10.0)])
        self.batch = problem.n_free
        self._programs, self._compiled = {}, {}
        self._memory = collections.OrderedDict()  # (budget, shape, bytes) → (areas, status, steps)
        self.compile_seconds = self.run_seconds = 0.0  # of the simulator programs (`program`)
        self.one_sided = {}  # of the last covariance Jacobian (`residuals_and_jacobian`)
        self.sigma = jnp.asarray(problem.observed_sigma())
        t_grid, p = self.t_grid, problem.n_free

        def chain(x, a, da, sigma):
            """Residuals and their Jacobian from the simulated grid and its sensitivities ∂A/∂u."""
            r = problem.residuals(x, a, t_grid, sigma)

            def column(da_k, e_k):  # chain rule through the simulated grid (and the priors)
                return jax.jvp(lambda a_, x_: problem.residuals(x_, a_, t_grid, sigma), (a, x), (da_k, e_k))[1]

            j_phys = jax.vmap(column, in_axes=(-1, 0), out_axes=1)(da, jnp.eye(x.shape[0])[:p])
            # The onsets only enter the interpolation: exact and cheap.
            j_onset = jax.jacfwd(lambda o: problem.residuals(jnp.concatenate([x[:p], o]), a, t_grid, sigma))(x[p:])
            return r, jnp.concatenate([j_phys, j_onset], axis=1)

        self._residuals = jax.jit(lambda x, a, sigma: problem.residuals(x, a, t_grid, sigma))
        self._chain = jax.jit(chain)

    def program(self, name, build, grow=True, reverse=False):
        """`build(areas)` jit-compiled at the current budget, as a budget-managed callable.

        `areas(U, …)` is the traced simulator `FitProblem.simulator` on this grid (a
        `lax.while_loop` that ends with the runs, or with `reverse` the `lax.scan` of the whole
        budget that `jax.grad` needs); the built function returns (out, (status, steps)); calling
        the result returns `out`, rerun with a doubled budget (and rebuilt) while a run exhausts
        it; with `grow=False` it returns (out, status, steps) as they are. Each argument shape is
        compiled once, ahead of its first call (`compile_seconds`, then `run_seconds`).
        """
        def call(*args):
            while True:
                key = (name, self.max_steps)
                if key not in self._programs:
                    config = dataclasses.replace(self.problem.config, max_steps=self.max_steps)
                    raw = self._simulator(config, reverse=reverse)
                    self._programs[key] = build(lambda U: raw(U, self.t_grid))
                shape = key + tuple(np.shape(a) for a in args)
                if shape not in self._compiled:
                    t = time.perf_counter()
                    self._compiled[shape] = self._programs[key].lower(*args).compile()
                    seconds = time.perf_counter() - t
                    self.compile_seconds += seconds
                    print(f"  ({_describe(name, args)}: compiled in {seconds:.0f} s)", flush=True)
                t = time.perf_counter()
                out, (status, steps) = self._compiled[shape](*args)
                status = np.asarray(status)  # waits for the run
                self.run_seconds += time.perf_counter() - t
                if not grow:
                    return out, status, np.asarray(steps)
                if not np.any(status == Status.MAX_STEPS):
                    self.status, self.steps = status, np.asarray(steps)
                    return out
                self.max_steps = 2 * self.max_steps
                self._programs, self._compiled = {}, {}
                print(f"  step budget exhausted: max_steps raised to {self.max_steps} (recompiling)", flush=True)

        return call

    def _simulator(self, config, reverse=False):
        """The traced simulator behind `program` (`FitProblem.simulator`)."""
        return self.problem.simulator(config, reverse=reverse)

    def areas(self, U, grow=True):
        """Simulated grids (m, n_series·n_densities, n_grid) of m sets of the free parameters (fit
        units; rows as in `FitProblem.simulator`).

        Several sets run in batches of `batch` (= p, the finite-difference Jacobian's perturbed
        sets of one step, the last batch padded), so one compiled program serves the search and
        the Jacobians; a single set (a trial step, a Jacobian's base point) has its own. A batch
        run in the last `MEMORY` calls at the same budget is not run again. With `grow=False`:
        (areas, status, steps), the last two per set and run (m, n_densities·shifts), at this
        budget whatever the runs needed (not remembered).
        """
        U = np.atleast_2d(np.asarray(U, float))
        m = U.shape[0]
        b = 1 if m == 1 else self.batch  # one set alone: its own (cheaper) program
        padded = np.concatenate([U, np.repeat(U[-1:], (-m) % b, axis=0)])
        run = self.program("areas", jax.jit, grow)
        if not grow:
            outs = [run(jnp.asarray(padded[k:k + b])) for k in range(0, padded.shape[0], b)]
            per_set = [np.concatenate([np.asarray(o[j]).reshape(b, -1) for o in outs])[:m] for j in (1, 2)]
            return (np.concatenate([np.asarray(o[0]) for o in outs])[:m], *per_set)
        outs, status = [], []
        for k in range(0, padded.shape[0], b):
            out = self._remembered(run, np.ascontiguousarray(padded[k:k + b]))
            outs.append(out)
            status.append(self.status)
        self.status = np.concatenate([np.ravel(s_) for s_ in status])
        return jnp.concatenate(outs)[:m]

    def _remembered(self, run, chunk):
        """`run(chunk)` (a grown `program`), or its result if the same chunk ran at this budget
        among the last `MEMORY`; sets `status` and `steps` to that run's."""
        key = (self.max_steps, chunk.shape, chunk.tobytes())
        hit = self._memory.get(key)
        if hit is None:
            out = run(jnp.asarray(chunk))
            hit = (out, self.status, self.steps)
            self._memory[(self.max_steps,) + key[1:]] = hit  # the budget it ran at (it may have grown)
            while len(self._memory) > MEMORY:
                self._memory.popitem(last=False)
        else:
            self._memory.move_to_end(key)
        self.status, self.steps = hit[1], hit[2]
        return hit[0]

    def residuals_many(self, X):
        """Residuals of several unknown vectors (k, n) at once: one batched simulation per `batch`."""
        X = jnp.atleast_2d(jnp.asarray(X, float))
        a = self.areas(X[:, :self.problem.n_free])
        return np.asarray(jax.vmap(self._residuals, in_axes=(0, 0, None))(X, a, self.sigma))

    def residuals(self, x):
        return self.residuals_many(jnp.asarray(x, float)[None])[0]

    def model_sigma(self, x):
        """σ at the model curve of the unknowns x (`FitProblem.model_sigma`): one simulation."""
        x = jnp.asarray(x, float)
        p = self.problem.n_free
        return self.problem.model_sigma(x[p:], self.areas(x[None, :p])[0], self.t_grid)

    def _cost_program(self, areas):
        problem, t_grid = self.problem, self.t_grid

        def cost(x, sigma):
            a, aux = areas(x[None, :problem.n_free])
            return 0.5 * jnp.sum(problem.residuals(x, a[0], t_grid, sigma) ** 2), aux

        return cost

    def jacobian_at(self, x, step):
        """(r, J) at x with the Jacobian strategy's step `step` (one simulated batch)."""
        x = jnp.asarray(x, float)
        a, da = self.problem.jacobian.grid_jacobian(self, x[:self.problem.n_free], jnp.asarray(step, float))
        return self._chain(x, a, da, self.sigma)

    def residuals_and_jacobian(self, x, covariance=False):
        """Residuals and Jacobian: the mean of the strategy's Jacobians over its steps.

        A simulation that fails at a perturbed point (an invalid contour, say: status 1, 2 or 4)
        leaves NaN in the entries of its density; those are averaged over the steps that did not
        fail, and a one-sided difference that failed is replaced by the difference on the other
        side (−h), so one failing neighbour does not blind the fit. Entries that fail on both
        sides stay NaN. For the covariance (central differences, +h and −h), an entry whose one
        side failed is the other side's one-sided difference: that is said (printed) and
        recorded in `one_sided`, {column: entries}, which `fit` hands to `FitResult.one_sided`.
        """
        jacobian = self.jacobian_at
        steps = self.problem.jacobian.steps(covariance)
        outs = [jacobian(x, h) for h in steps]
        Js = [np.asarray(J) for _, J in outs]
        J = _finite_mean(Js)
        if covariance:
            n_ok = np.sum(np.isfinite(np.stack(Js)), axis=0)
            columns = np.sum((n_ok > 0) & (n_ok < len(Js)), axis=0)
            self.one_sided = {int(k): int(c) for k, c in enumerate(columns) if c > 0}
            if self.one_sided:
                print(f"  a perturbed simulation failed (status {int(np.max(self.status))}): "
                      f"{int(columns.sum())} covariance Jacobian entries are one-sided differences "
                      f"(columns {sorted(self.one_sided)})", flush=True)
        mirrored = [-h for h in steps if -h not in steps]
        if mirrored and not np.all(np.isfinite(J)):
            n_bad, failed = int(np.sum(~np.isfinite(J))), int(np.max(self.status))
            other = _finite_mean([np.asarray(jacobian(x, h)[1]) for h in mirrored])
            J = np.where(np.isfinite(J), J, other)
            print(f"  a perturbed simulation failed (status {failed}): {n_bad} Jacobian entries "
                  f"from the other side, {int(np.sum(~np.isfinite(J)))} still missing", flush=True)
        return np.asarray(outs[0][0]), J

    def cost_and_gradient(self, x):
        def build(areas):
            cost = self._cost_program(areas)
            return jax.jit(lambda x_, sigma: _value_and_grad_aux(lambda v: cost(v, sigma), x_))

        return self.program("gradient", build, reverse=True)(jnp.asarray(x, float), self.sigma)

    def covariance_jacobian(self, x):
        """Residuals and the Jacobian used for the covariance (the strategy's wider difference)."""
        return self.residuals_and_jacobian(x, covariance=True)

    def cost(self, x):
        r = self.residuals(x)
        return 0.5 * float(r @ r)

    def traceable_cost(self):
        """A pure x -> ½‖r‖² at the current step budget (for line searches that trace it)."""
        raw = self._simulator(dataclasses.replace(self.problem.config, max_steps=self.max_steps), reverse=True)
        cost = self._cost_program(lambda U: raw(U, self.t_grid))
        f, sigma = jax.jit(lambda x, s: cost(x, s)[0]), self.sigma  # the weights of now, held fixed
        return lambda x: f(x, sigma)


def _value_and_grad_aux(cost, x):
    (c, aux), g = jax.value_and_grad(cost, has_aux=True)(x)
    return (c, g), aux


def _describe(name, args):
    if name == "areas" and args and np.shape(args[0])[0] > 1:
        return f"batch of {np.shape(args[0])[0]}"
    return "residuals" if name == "areas" else name


def _finite_mean(arrays):
    """Entry-wise mean of the finite values of `arrays` (NaN where none is finite)."""
    a = np.stack(arrays)
    ok = np.isfinite(a)
    n = ok.sum(axis=0)
    return np.where(n > 0, np.where(ok, a, 0.0).sum(axis=0) / np.maximum(n, 1), np.nan)
