"""Weights from the model: iteratively reweighted least squares for an error model with a relative part.

The measurement error σ² = a² + (b·A)² (`jaxspread.inference.ErrorModel`) depends on the curve A. Taken at
the observed area, it gives an observation that the noise put below the curve a smaller σ, so
a larger weight, than one above it, and the least-squares estimate is biased low by about 2b².
Taken at the model's curve A_model(θ), the estimating equation

    Σ_i (A_obs,i − A_model,i)·∂A_model,i/∂θ / σ(A_model,i)² = 0

has expectation zero at the truth (the quasi-likelihood estimator): unbiased. It is reached by
solving ordinary weighted least-squares problems whose weights are data: σ at the model of the
current estimate, held fixed during each solve, recomputed at the fitted model after it, until
they stop changing. The loss stays a sum of squares, so the solvers, the Jacobians and the
compiled programs are those of any fit: the weights are an array argument (`Objective.sigma`).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

__all__ = ["Reweighting", "reweighting_shift"]


def reweighting_shift(problem, r, J, old, new):
    """How far a change of the weights from `old` to `new` moves the optimum, in standard errors.

    `r`, `J`: residuals and Jacobian at x under the weights `old` (σ of every data entry, shaped
    as `FitProblem.curve_residuals`). The weights being data, the residuals and Jacobian under
    `new` are those rows times old/new; the shift is the difference of the two Gauss–Newton
    optima from x (what the reweighting moves, apart from how far x is from either), each
    unknown's in units of its standard error under `new` (s²(JᵀJ)⁻¹, s² = Σr²/(n − p)).
    **Returns** (largest |shift|/SE over the unknowns, onsets included, or NaN where J is not
    finite; the Gauss–Newton step under `new`, for a start).
    """
    r, J = np.asarray(r, float), np.asarray(J, float)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
        return float("nan"), None
    data = np.asarray(old, float).ravel() / np.asarray(new, float).ravel()
    ratio = np.concatenate([data, np.ones(r.size - data.size)])
    r_new, J_new = r * ratio, J * ratio[:, None]
    step_old = np.linalg.lstsq(J, -r, rcond=None)[0]
    step_new = np.linalg.lstsq(J_new, -r_new, rcond=None)[0]
    mask = problem.data_mask()
    s2 = float(np.sum(r_new[mask] ** 2)) / max(int(mask.sum()) - J.shape[1], 1)
    var = s2 * np.diag(np.linalg.pinv(J_new.T @ J_new))
    se = np.sqrt(np.where(var > 0, var, np.nan))
    shift = np.abs(step_new - step_old) / se
    return (float(np.nanmax(shift)) if np.any(np.isfinite(shift)) else float("nan")), step_new


@dataclasses.dataclass(frozen=True)
class Reweighting:
    """σ at the fitted model, by rounds of least squares with the weights held fixed (module docstring).

    After a local solve at weights σ_k, σ_{k+1} is σ at the fitted model (`Objective.model_sigma`);
    if that moves the optimum by at most `tol` standard errors (`reweighting_shift`), the
    weights are kept and the fit is done; else the solver runs again from the Gauss–Newton step
    under σ_{k+1} (where it lowers the loss: a shift below the solver's own convergence gate
    would not move it), at most `rounds` times. The covariance, χ², the checks and the profiles
    then use the last weights, held fixed: σ at the model of the reported estimate.

    Where σ has no relative part (`FitProblem.reweighted` is False) σ at the model is σ at the
    data and no round runs. `rounds=0` keeps σ at the observations (the biased estimator; for
    comparisons only).
    """

    rounds: int = 5
    tol: float = 1e-3

    def __post_init__(self):
        if self.rounds < 0 or not self.tol > 0:
            raise ValueError(f"Reweighting needs rounds >= 0 and tol > 0, got {self.rounds}, {self.tol}")

    def run(self, objective, solver, x, info, progress=True):
        """Reweight from the local solve (x, info) under `objective.sigma`, which it leaves at the
        final weights (its residuals and Jacobian are computed where `info` lacks them).
        **Returns** (x, info, record): the last solve's optimum and report (its `history` and
        `iterations` those of `info` and of every round, each under its own weights), and
        {"rounds": solves run, "change_se": the last weights' shift of the optimum in standard
        errors (NaN where it could not be computed), "weights_change": the last largest relative
        change of σ}."""
        problem = objective.problem
        record = {"rounds": 0, "change_se": 0.0, "weights_change": 0.0}
        if self.rounds == 0 or not problem.reweighted:
            return x, info, record
        say = print if progress else (lambda *a, **k: None)
        mask = problem.data_mask()[:np.asarray(objective.sigma).size]
        first = info
        if "residuals" not in info or "jacobian" not in info:
            r, J = objective.residuals_and_jacobian(x)
            info = {**info, "residuals": r, "jacobian": J}
        history, iterations = list(info.get("history", [])), int(info.get("iterations", 0))
        while True:
            old, new = np.asarray(objective.sigma), np.asarray(objective.model_sigma(x))
            if not np.all(np.isfinite(new)):  # the fitted model does not simulate: nothing to reweight by
                record["change_se"] = float("nan")
                break
            change = float(np.max(np.abs(new.ravel()[mask] / old.ravel()[mask] - 1.0), initial=0.0))
            shift, step = reweighting_shift(problem, info["residuals"], info["jacobian"], old, new)
            objective.sigma = jnp.asarray(new)
            record.update(change_se=shift, weights_change=change)
            if not shift > self.tol or record["rounds"] == self.rounds:  # NaN: J not finite, stop
                break
            record["rounds"] += 1
            say(f"reweighting {record['rounds']}/{self.rounds}: σ at the fitted model (σ changed by up to "
                f"{100 * change:.2g} %, the optimum moves by {shift:.2g} SE)", flush=True)
            start = np.asarray(x, float)
            limit = getattr(objective, "max_step", None)
            if step is not None and limit is not None:
                step = step * min(1.0, float(np.min(np.asarray(limit) / np.maximum(np.abs(step), 1e-300))))
            if step is not None:
                r0, r1 = objective.residuals_many(np.stack([start, start + step]))
                if np.all(np.isfinite(r1)) and float(r1 @ r1) < float(r0 @ r0):
                    start = start + step
            x, info = solver.run(objective, start, progress=progress)
            x = np.asarray(x)
            history += list(info.get("history", []))
            iterations += int(info.get("iterations", 0))
        if not record["rounds"]:
            return x, first, record
        say(f"reweighting: {record['rounds']} rounds, the last weights move the optimum by "
            f"{record['change_se']:.2g} SE", flush=True)
        return x, {**info, "history": history, "iterations": iterations}, record
