"""Optimizers for `jaxspread.inference.fit`, as strategy objects with one method, `run`.

Both minimise the cost ½‖r(x)‖² of a `jaxspread.inference.objective.Objective` (residuals r, optionally with their
Jacobian J):

- `LevenbergMarquardt` (default): Gauss–Newton steps (JᵀJ + λ·diag JᵀJ)δ = −Jᵀr with adaptive
  damping. J comes from the problem's Jacobian strategy (`FitProblem.jacobian`: finite
  differences of the simulated curves by default, or one forward-mode pass with p tangents); the
  onset columns are exact and cheap (they only enter the interpolation).
- `OptaxSolver`: any optax gradient transformation (default Adam, then L-BFGS) on the scalar cost,
  with gradients by reverse mode through the checkpointed scan.

`run(objective, x0, state=None, callback=None)` returns `(x, info)`; `state` is a dict written by
a previous run's callback (resume), `callback(state)` is called after every iteration, before its line is printed.
"""

from __future__ import annotations

import dataclasses
import jax.numpy as jnp
import numpy as np
import optax

__all__ = ["LevenbergMarquardt", "OptaxSolver", "predicted_chi2"]


def _print(iteration, cost, extra=""):
    print(f"  iteration {iteration:3d}  loss {cost:.6e}{extra}", flush=True)


def _resume(state, x0):
    """(state, x, history, iteration) to go on from a callback's `state`; from x0 when it is None."""
    state = dict(state or {})
    x = np.asarray(state.get("x", x0), float)
    return state, x, list(state.get("history", [])), int(state.get("iteration", 0))


def predicted_chi2(r, J):
    """What an undamped Gauss–Newton step would lower χ² = ‖r‖² by, in χ² units.

    Δχ² = −gᵀδ with g = Jᵀr and δ the Gauss–Newton step (JᵀJ δ = −g): the decrease of ‖r‖² that
    the linear model predicts, 2 × that of the cost ½‖r‖². The residuals are already weighted
    by the error model's σ, so this is on an absolute scale: below a fraction of one, the
    optimum lies well inside one standard error of the current point whatever χ²/n is. It is not
    divided by s² = ‖r‖²/dof: that would loosen the gate where χ²/n is large, where the fit is
    worst.
    """
    g = J.T @ r
    step = np.linalg.lstsq(J, -r, rcond=None)[0]
    return max(float(-g @ step), 0.0)


def _residuals(objective, X):
    """Residuals at the rows of X: one batched call where the objective has one."""
    many = getattr(objective, "residuals_many", None)
    if many is not None:
        return list(many(X))
    return [objective.residuals(x) for x in X]


@dataclasses.dataclass(frozen=True)
class LevenbergMarquardt:
    """Levenberg–Marquardt with Marquardt's diagonal scaling.

    Outcomes (`info["outcome"]`):
    - `"converged"`: the Gauss–Newton model predicts that no step lowers χ² = ‖r‖² by more
      than `chi2_tol` (absolute χ² units of the σ-weighted residuals, `predicted_chi2`): the
      gradient is small in the metric of the parameters' uncertainty.
    - `"stalled"`: no damped step lowers the loss (or steps stop making progress: an accepted
      step lowers the cost by less than `ftol`·cost, or moves every component by less than
      `xtol`) while the gradient is not small: a local minimum of a rough loss, a ridge, or a
      kink. Never reported as converged. After a rejected step, one damped so far that the
      linear model predicts a decrease below `ftol`·cost is not tried (accepted, it would stop
      the run by that rule): on a rough loss each stall would otherwise cost up to 12
      simulations of ever smaller steps.
    - `"max_iter"`: `max_iter` Jacobians evaluated without either.
    - `"failed"`: the simulation fails at the current point or at its perturbations.

    Steps are shortened (uniformly) so that no component exceeds `objective.max_step` (a trust
    region: 0.3 in log units, i.e. ±35 % per iteration, and 10 s for the onsets), so that one
    optimistic Gauss–Newton step cannot throw the model into a region where it no longer spreads
    and every sensitivity vanishes. `damping` is the initial λ. `trials` damped steps, λ·4^j,
    are tried in one batched evaluation (`objective.residuals_many`), the lowest cost kept: on
    an accelerator p + 1 cost as much as one; on a CPU every run costs, and one at a time (the
    default) is cheaper.
    """

    max_iter: int = 30
    ftol: float = 1e-4
    xtol: float = 1e-4
    chi2_tol: float = 0.1
    damping: float = 1e-3
    trials: int = 1

    def _step(self, H, g, scale, lam, limit):
        try:
            step = -np.linalg.solve(H + lam * np.diag(scale), g)
        except np.linalg.LinAlgError:
            return np.full(g.shape, np.nan)
        if limit is not None:
            step = step * min(1.0, float(np.min(np.asarray(limit) / np.maximum(np.abs(step), 1e-300))))
        return step

    def run(self, objective, x0, state=None, callback=None, progress=True):
        state, x, history, iteration = _resume(state, x0)
        lam = float(state.get("damping", self.damping))
        width = self.trials if hasattr(objective, "residuals_many") else 1  # damped steps per evaluation
        r, J = objective.residuals_and_jacobian(x)
        cost = 0.5 * float(r @ r)
        if not history:
            history.append(cost)
            if progress:
                _print(iteration, cost, "  (start)")
        outcome, message = "max_iter", "maximum number of iterations reached"
        while True:
            if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r))):
                outcome = "failed"
                message = "stopped: the simulation fails at or on both sides of the current point (non-finite Jacobian)"
                break
            predicted = predicted_chi2(r, J)
            if predicted <= self.chi2_tol:
                outcome, message = "converged", f"converged (a Gauss–Newton step would lower χ² by {predicted:.2g})"
                break
            if iteration >= self.max_iter:
                break
            iteration += 1
            g, H = J.T @ r, J.T @ J
            scale = np.maximum(np.diag(H), 1e-12 * max(np.max(np.diag(H)), 1e-300))
            accepted, futile = False, False
            for attempt in range(max(12 // width, 3)):
                lams = lam * 4.0 ** np.arange(width)
                trials = [self._step(H, g, scale, lam_j, getattr(objective, "max_step", None)) for lam_j in lams]
                # After a rejected step: one damped so far that its model decrease is below ftol·cost
                # would, if accepted, end the run by `ftol` anyway; it is not simulated.
                if attempt and max(-(g @ d) - 0.5 * (d @ H @ d) for d in trials) <= self.ftol * cost:
                    futile = True
                    break
                costs = [0.5 * float(r_j @ r_j) if np.all(np.isfinite(r_j)) else np.inf
                         for r_j in _residuals(objective, x + np.stack(trials))]
                j = int(np.argmin(costs))
                if costs[j] < cost:
                    accepted, step, cost_new, lam = True, trials[j], costs[j], float(lams[j])
                    break
                lam = min(float(lams[-1]) * 4.0, 1e12)
            if not accepted:
                outcome = "stalled"
                message = (f"stalled: no step lowers the loss, but a Gauss–Newton step would lower χ² by "
                           f"{predicted:.3g} (a local minimum or a rough loss)")
                if futile:
                    message += "; steps damped further would lower the cost by less than ftol·cost"
                break
            decrease = float(cost - cost_new)
            x = x + step
            lam = max(lam / 3.0, 1e-12)
            cost = cost_new
            history.append(cost)
            if callback is not None:  # before the line is printed: what is shown can be resumed
                callback({"x": x.tolist(), "damping": lam, "history": history, "iteration": iteration})
            if progress:
                _print(iteration, cost, f"  λ {lam:.1e}  max|step| {np.max(np.abs(step)):.2e}")
            r, J = objective.residuals_and_jacobian(x)
            if decrease <= self.ftol * cost or np.max(np.abs(step)) <= self.xtol:
                predicted = predicted_chi2(r, J) if np.all(np.isfinite(J)) else np.inf
                if predicted > self.chi2_tol:
                    outcome = "stalled"
                    message = (f"stalled: the last step lowered the loss by {decrease:.3g} only, but a "
                               f"Gauss–Newton step would lower χ² by {predicted:.3g}")
                    break
        return x, {"history": history, "iterations": iteration, "converged": outcome == "converged",
                   "outcome": outcome, "message": message, "residuals": r, "jacobian": J, "damping": lam}


@dataclasses.dataclass(frozen=True)
class OptaxSolver:
    """Adam warm-up, then L-BFGS, on ½‖r‖² with reverse-mode gradients.

    - `learning_rate`, `adam_steps`: the Adam phase.
    - `max_iter`: total iterations (Adam + L-BFGS).
    - `gtol`: stop when the gradient's largest component is below gtol·(1 + cost).
    """

    learning_rate: float = 0.02
    adam_steps: int = 30
    max_iter: int = 150
    gtol: float = 1e-5

    def run(self, objective, x0, state=None, callback=None, progress=True):
        state, x, history, start = _resume(state, x0)
        x = jnp.asarray(x, float)
        adam, lbfgs = optax.adam(self.learning_rate), optax.lbfgs()
        adam_state, lbfgs_state = adam.init(x), lbfgs.init(x)
        value_and_grad = objective.cost_and_gradient
        value_fn = objective.traceable_cost()  # the line search traces it
        converged, message = False, "maximum number of iterations reached"
        cost, g = value_and_grad(x)
        if not history:
            history.append(float(cost))
            if progress:
                _print(start, float(cost), "  (start)")
        iteration = start
        while iteration < self.max_iter:
            iteration += 1
            if iteration <= self.adam_steps:
                updates, adam_state = adam.update(g, adam_state, x)
            else:
                updates, lbfgs_state = lbfgs.update(
                    g, lbfgs_state, x, value=cost, grad=g, value_fn=value_fn
                )
            x = optax.apply_updates(x, updates)
            cost, g = value_and_grad(x)
            history.append(float(cost))
            if callback is not None:
                callback({"x": np.asarray(x).tolist(), "history": history, "iteration": iteration})
            if progress:
                _print(iteration, float(cost), f"  max|grad| {float(jnp.max(jnp.abs(g))):.2e}")
            if iteration > self.adam_steps and float(jnp.max(jnp.abs(g))) <= self.gtol * (1 + float(cost)):
                converged, message = True, "converged"
                break
        x = np.asarray(x)
        r, J = objective.residuals_and_jacobian(x)
        return x, {"history": history, "iterations": iteration, "converged": converged,
                   "outcome": "converged" if converged else "max_iter", "message": message,
                   "residuals": r, "jacobian": J}

