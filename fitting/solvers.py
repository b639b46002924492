"""Optimizers for `fitting.fit`, as strategy objects with one method, `run`.

Both minimise the cost ½‖r(x)‖² of a `fitting.fitter.Objective` (residuals r, optionally with their
Jacobian J):

- `LevenbergMarquardt` (default): Gauss–Newton steps (JᵀJ + λ·diag JᵀJ)δ = −Jᵀr with adaptive
  damping. J comes from the problem's Jacobian strategy (`FitProblem.jacobian`: finite
  differences of the simulated curves by default, or one forward-mode pass with p tangents); the
  onset columns are exact and cheap (they only enter the interpolation).
- `OptaxSolver`: any optax gradient transformation (default Adam, then L-BFGS) on the scalar cost,
  with gradients by reverse mode through the checkpointed scan.

`run(objective, x0, state=None, callback=None)` returns `(x, info)`; `state` is a dict written by
a previous run's callback (resume), `callback(state)` is called after every iteration.
"""

from __future__ import annotations

import dataclasses
import jax.numpy as jnp
import numpy as np
import optax

__all__ = ["LevenbergMarquardt", "OptaxSolver"]


def _print(iteration, cost, extra=""):
    print(f"  iteration {iteration:3d}  loss {cost:.6e}{extra}", flush=True)


def _resume(state, x0):
    """(state, x, history, iteration) to go on from a callback's `state`; from x0 when it is None."""
    state = dict(state or {})
    x = np.asarray(state.get("x", x0), float)
    return state, x, list(state.get("history", [])), int(state.get("iteration", 0))


@dataclasses.dataclass(frozen=True)
class LevenbergMarquardt:
    """Levenberg–Marquardt with Marquardt's diagonal scaling.

    - `max_iter`: largest number of Jacobian evaluations.
    - `ftol`: stop when an accepted step lowers the cost by less than ftol·cost (a change of
      χ² far below 1 at any realistic cost).
    - If no damped step lowers the cost any more, the fit has reached the floor set by the
      roughness of the simulated curves (a ring more or less at the end of spreading moves
      the plateau by one ring); that counts as converged when the previous accepted step had
      already stalled (decrease below 100·ftol·cost), and as a failure otherwise.
    - `xtol`: stop when every component of the step is below xtol (log units for the physical
      parameters, s for the onsets).
    - `damping`: initial λ.
    - Steps are shortened (uniformly) so that no component exceeds `objective.max_step`
      (a trust region: 0.3 in log units, i.e. ±35% per iteration, and 10 s for the onsets),
      so that one optimistic Gauss–Newton step cannot throw the model into a region where it
      no longer spreads and every sensitivity vanishes.
    """

    max_iter: int = 30
    ftol: float = 1e-4
    xtol: float = 1e-4
    damping: float = 1e-3

    def run(self, objective, x0, state=None, callback=None, progress=True):
        state, x, history, iteration = _resume(state, x0)
        lam = float(state.get("damping", self.damping))
        converged = bool(state.get("converged", False))
        r, J = objective.residuals_and_jacobian(x)
        cost = 0.5 * float(r @ r)
        if not history:
            history.append(cost)
            if progress:
                _print(iteration, cost, "  (start)")
        message = "converged" if converged else "maximum number of iterations reached"
        last_decrease = float(state.get("last_decrease", np.inf))
        while not converged and iteration < self.max_iter:
            if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r))):
                message = "stopped: the simulation fails at or on both sides of the current point (non-finite Jacobian)"
                break
            iteration += 1
            g, H = J.T @ r, J.T @ J
            scale = np.maximum(np.diag(H), 1e-12 * max(np.max(np.diag(H)), 1e-300))
            accepted = False
            for _ in range(12):
                try:
                    step = -np.linalg.solve(H + lam * np.diag(scale), g)
                except np.linalg.LinAlgError:
                    lam *= 10.0
                    continue
                limit = getattr(objective, "max_step", None)
                if limit is not None:
                    step = step * min(1.0, float(np.min(np.asarray(limit) / np.maximum(np.abs(step), 1e-300))))
                r_new = objective.residuals(x + step)
                cost_new = 0.5 * float(r_new @ r_new) if np.all(np.isfinite(r_new)) else np.inf
                if cost_new < cost:
                    accepted = True
                    break
                lam = min(lam * 4.0, 1e12)
            if not accepted:
                converged = bool(last_decrease <= 100 * self.ftol * cost)
                message = ("converged (no step lowers the loss further)" if converged
                           else "no step lowers the loss (damping exhausted)")
                break
            decrease = last_decrease = float(cost - cost_new)
            x = x + step
            lam = max(lam / 3.0, 1e-12)
            cost = cost_new
            history.append(cost)
            if progress:
                _print(iteration, cost, f"  λ {lam:.1e}  max|step| {np.max(np.abs(step)):.2e}")
            converged = bool(decrease <= self.ftol * cost or np.max(np.abs(step)) <= self.xtol)
            if converged:
                message = "converged"
            r, J = objective.residuals_and_jacobian(x)
            if callback is not None:
                callback({"x": x.tolist(), "damping": lam, "history": history, "iteration": iteration,
                          "converged": converged, "last_decrease": last_decrease})
        return x, {"history": history, "iterations": iteration, "converged": converged,
                   "message": message, "residuals": r, "jacobian": J}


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
            if progress:
                _print(iteration, float(cost), f"  max|grad| {float(jnp.max(jnp.abs(g))):.2e}")
            if callback is not None:
                callback({"x": np.asarray(x).tolist(), "history": history, "iteration": iteration,
                          "converged": False})
            if iteration > self.adam_steps and float(jnp.max(jnp.abs(g))) <= self.gtol * (1 + float(cost)):
                converged, message = True, "converged"
                break
        x = np.asarray(x)
        r, J = objective.residuals_and_jacobian(x)
        return x, {"history": history, "iterations": iteration, "converged": converged,
                   "message": message, "residuals": r, "jacobian": J}

