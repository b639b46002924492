"""`fit(problem)`: the model fitted to RICM curves: global search, local polish, intervals.

Steps:
1. global search (`jaxspread.inference.search.MultiStart`): starts over a box in log space, each simulated
   (in batches; at a coarser resolution with `MultiStart.screen_n_free`) and given its best
   onsets; the step budget is `Config.budget` of the grid's end,
   doubled (and recompiled) whenever a run exhausts it (under `vmap` every member pays every step);
2. the best few starts polished by a local solver strategy (`LevenbergMarquardt` by default,
   `OptaxSolver`); a stall is reported as such, never as convergence. The search and the
   polish weigh by σ at the observations; then σ is taken at the fitted model and the best
   start refitted with those weights held fixed until they settle
   (`jaxspread.inference.reweighting.Reweighting`; no round where σ has no relative part), and every later
   step uses the final weights;
3. Gauss–Newton uncertainty at the best optimum: covariance s²(JᵀJ)⁻¹ of all unknowns (J from
   the Jacobian strategy's covariance rule: central differences of ±10 % by default, the mean of
   the forward differences at +10 % and −10 %, so no extra compilation), with s² = Σr²/(n − p),
   mapped to interface units; the onsets are marginalised. Not reported (None, with the
   reason) where J is not finite or JᵀJ is ill-conditioned (`covariance_check`); the
   eigen-spectrum of JᵀJ names the poorly determined directions (`identifiability`);
4. 95 % profile-likelihood intervals (`jaxspread.inference.intervals.Profiles`), the default intervals,
   with the standard errors flagged where they disagree. Where a profile finds a lower loss,
   the local solver goes on from there and the intervals are redone (`fit`'s `restarts`), so
   a reported value lies inside its own interval. Before the intervals, how rough the loss is
   at the optimum (`jaxspread.inference.roughness.Roughness`): on a loss rougher than the intervals'
   resolution a profile's lower point within that roughness is reported, not restarted from,
   and where the roughness exceeds s² (`Profiles.max_roughness`) no profile runs: each interval
   is the Gauss–Newton one of the loss's trend.

A result that fails one of these checks lists it in `FitResult.checks`.

The objective it minimises is `jaxspread.inference.objective.Objective`, on which the profiles
(`jaxspread.inference.intervals`) build too.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time

import jax.numpy as jnp
import numpy as np

from .intervals import Profiles
from .objective import Objective
from .problem import FitProblem
from .reweighting import Reweighting
from .roughness import Roughness
from .search import MultiStart, Screening, data_half_rise, search_box
from .solvers import LevenbergMarquardt, predicted_chi2

__all__ = ["FitResult", "fit", "load_result", "prepare"]


@dataclasses.dataclass(frozen=True)
class FitResult:
    """A fitted model (interface units).

    **Fields:**
    - `names`: the free parameters; `values`, `std_errors`: {name: value} (std_errors from the
      Gauss–Newton covariance with the estimated residual variance; None for every name, with
      the reason in `std_error_reason`, where the covariance is not finite or JᵀJ is
      ill-conditioned, `covariance_check`); `one_sided`: {unknown: entries} of the covariance
      Jacobian that are one-sided differences (a perturbed run failed on the other side).
    - `covariance`, `correlation`: (p, p) arrays in the order of `names` (onsets marginalised).
    - `onsets`, `onset_errors`: {cell_id: s} time of first contact on each curve's own clock.
    - `loss`: final cost ½Σr² (σ at the fitted model); `loss_history`: the cost after each
      accepted iteration of the best start's local fit and of its reweighting rounds, each under
      its own weights.
    - `reweighting`: {"rounds": local solves run with σ at the fitted model after the first,
      "change_se": how far the last recomputation of σ moves the optimum, in standard errors,
      "weights_change": its largest relative change of σ} (`jaxspread.inference.reweighting.Reweighting`;
      rounds 0 and changes 0 where σ has no relative part). A change above
      `REWEIGHT_SETTLED` SE is a failed check ("reweighting").
    - `iterations`, `converged`, `outcome`, `message`: the best start's local solver report;
      `outcome` is "converged", "stalled", "max_iter" or "failed" (`LevenbergMarquardt`).
    - `residual_variance`: s² = Σr²/(n − p); `n_data`, `n_unknowns`: n and p.
    - `log_likelihood`: Gaussian log-likelihood with σ_i = s·σ_i of the final weights (σ at the
      fitted model; s² at its MLE);
      `aic`, `bic`: the information criteria with k = p + 1 (the noise scale).
    - `wall_time`: seconds; `method`: the solver's name; `max_steps`: the scan length used.
    - `starts`: every start of the global search, [{"values", "loss"}] in the order of the
      design (`loss`: after its onsets were fitted, before polishing); `optima`: the polished
      starts, [{"start", "values", "loss", "outcome", "iterations"}] sorted by loss.
    - `intervals`: {name: (lo, hi)} 95 % profile-likelihood intervals (`jaxspread.inference.intervals`),
      with `intervals_open`: {name: (lo open, hi open)} where the profile does not rise by
      3.84 within the search box; `combinations`: the same for identifiable combinations
      ({"s0*sigma_prot_max": {"value", "interval", "open", "unit"}}); `profiles`: {name:
      {"values", "delta_chi2"}}; `std_error_flags`: the names whose Gauss–Newton interval
      (±1.96 standard errors) differs from the profile interval by more than 2× in width.
    - `interval_ends`: {name: (lo, hi)} why each end is where it is: "closed" (Δχ² crossed the
      level), "bound" (open to the search box), "points" (the walk ran out of points before
      the level), "failed" (a re-fit's simulation failed), "unconverged" (the re-fit that
      crossed the level did not converge), "rough" (the Gauss–Newton interval of the loss's
      trend, on a loss too rough for a profile: `Profiles.max_roughness`): only the first two
      are established.
    - `restarts`: how often the fit went on from a lower point that a profile found (`fit`).
    - `identifiability`: the Gauss–Newton Fisher matrix F = JᵀJ of the free parameters (fit
      units, onsets marginalised) at the optimum: {"eigenvalues", "condition",
      "poorly_determined": [{"direction": {name: weight}, "eigenvalue", "se"}]} (`identifiability`).
    - `roughness`: {free parameter: rms deviation of χ² from a parabola at the optimum}
      (`jaxspread.inference.roughness.Roughness`; in fit.json as `loss_roughness`).
    - `predicted_chi2`: how much a Gauss–Newton step on the covariance Jacobian (central
      differences, `FiniteDifferences.covariance_step`) would lower χ² at the optimum: ≈ 0 at
      the optimum of the loss's trend; on a rough loss compared with what the roughness alone
      makes that Jacobian predict (`Roughness.prediction_noise`, in the check "loss_roughness").
    - `checks`: {check: message} of every check the result failed ("std_errors", "intervals",
      "optimum", "loss_roughness", "reweighting"); empty when it passed them all. The CLI's exit status is 4 when a converged
      fit fails one.
    - `x`, `covariance_x`: the optimum and its Gauss–Newton covariance in fit units (onsets included).
    - `compile_seconds`, `run_seconds`: of `wall_time`, the seconds spent compiling the
      simulator's programs and running them (`Objective.program`); the rest is the solvers,
      the onset searches and their small programs.
    - `model_time`, `model_curves`: the simulated save grid (s of model time) and the fitted
      observables on it at the optimum (rows as in `FitProblem.simulator`), for plots.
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
    outcome: str = "converged"
    starts: list = dataclasses.field(default_factory=list, repr=False)
    optima: list = dataclasses.field(default_factory=list)
    intervals: dict = dataclasses.field(default_factory=dict)
    intervals_open: dict = dataclasses.field(default_factory=dict)
    combinations: dict = dataclasses.field(default_factory=dict)
    profiles: dict = dataclasses.field(default_factory=dict, repr=False)
    std_error_flags: tuple = ()
    covariance_x: np.ndarray | None = dataclasses.field(default=None, repr=False)
    compile_seconds: float = 0.0
    run_seconds: float = 0.0
    model_time: np.ndarray | None = dataclasses.field(default=None, repr=False)
    model_curves: np.ndarray | None = dataclasses.field(default=None, repr=False)
    std_error_reason: str | None = None
    one_sided: dict = dataclasses.field(default_factory=dict)
    interval_ends: dict = dataclasses.field(default_factory=dict)
    restarts: int = 0
    identifiability: dict | None = None
    checks: dict = dataclasses.field(default_factory=dict)
    lower_point: dict | None = dataclasses.field(default=None, repr=False)
    roughness: dict = dataclasses.field(default_factory=dict)
    reweighting: dict = dataclasses.field(default_factory=dict)
    predicted_chi2: float | None = None

    def params(self, problem: FitProblem):
        """`Params` of the fit (the problem's fixed values plus the fitted ones)."""
        return problem.params(jnp.asarray(self.x))

    def to_json(self):
        """The fit as a JSON-ready dict (the keys of docs/fitting.md first)."""
        return {
            "values": self.values,
            "intervals": {k: [_json_float(v) for v in vs] for k, vs in self.intervals.items()},
            "intervals_open": {k: list(v) for k, v in self.intervals_open.items()},
            "interval_ends": {k: list(v) for k, v in self.interval_ends.items()}, "checks": self.checks,
            "combinations": self.combinations, "std_errors": _json_floats(self.std_errors),
            "std_error_reason": self.std_error_reason,
            "std_error_flags": list(self.std_error_flags),
            "covariance": np.asarray(self.covariance).tolist(), "loss": self.loss,
            "iterations": self.iterations, "converged": self.converged, "outcome": self.outcome,
            "names": list(self.names), "correlation": np.asarray(self.correlation).tolist(),
            "onsets_s": self.onsets, "onset_errors_s": _json_floats(self.onset_errors),
            "loss_history": self.loss_history, "message": self.message,
            "residual_variance": self.residual_variance, "n_data": self.n_data,
            "n_unknowns": self.n_unknowns, "log_likelihood": self.log_likelihood,
            "aic": self.aic, "bic": self.bic, "wall_time_s": self.wall_time, "method": self.method,
            "max_steps": self.max_steps, "optima": self.optima, "starts": self.starts,
            "profiles": self.profiles, "x": np.asarray(self.x).tolist(),
            "covariance_x": None if self.covariance_x is None else np.asarray(self.covariance_x).tolist(),
            "compile_s": self.compile_seconds, "run_s": self.run_seconds,
            "model_time_s": None if self.model_time is None else np.asarray(self.model_time).tolist(),
            "model_curves": None if self.model_curves is None else np.asarray(self.model_curves).tolist(),
            "covariance_one_sided": self.one_sided, "restarts": self.restarts,
            "identifiability": self.identifiability, "lower_point": self.lower_point,
            "loss_roughness": self.roughness, "reweighting": self.reweighting,
            "predicted_chi2": _json_float(self.predicted_chi2),
        }


def _json_float(v):
    return None if v is None or not np.isfinite(v) else float(v)


def _json_floats(d):
    return {k: _json_float(v) for k, v in d.items()}


def _from_json_float(v):
    return float("nan") if v is None else float(v)


def load_result(path) -> FitResult:
    """A `FitResult` from a `fit.json` written by `jaxspread.app.fit_output.save_fit` (the CLI or a
    script).

    A file without an `outcome` (written before outcomes, or edited) has outcome "unknown" and
    is not converged, whatever its `converged` says: convergence is never assumed.
    """
    with open(path) as f:
        d = json.load(f)
    outcome = d.get("outcome") or "unknown"
    d["converged"] = bool(d.get("converged")) and outcome == "converged"
    result = FitResult(
        tuple(d["names"]), d["values"], d["std_errors"], np.asarray(d["covariance"]),
        np.asarray(d["correlation"]), d["onsets_s"], d["onset_errors_s"], d["loss"],
        d["loss_history"], d["iterations"], d["converged"], d["message"], d["residual_variance"],
        d["n_data"], d["n_unknowns"], d["log_likelihood"], d["aic"], d["bic"], d["wall_time_s"],
        d["method"], d["max_steps"], np.asarray(d["x"]), outcome,
        d.get("starts", []), d.get("optima", []),
        {k: tuple(_from_json_float(v) for v in vs) for k, vs in d.get("intervals", {}).items()},
        {k: tuple(v) for k, v in d.get("intervals_open", {}).items()}, d.get("combinations", {}),
        d.get("profiles", {}), tuple(d.get("std_error_flags", ())),
        None if d.get("covariance_x") is None else np.asarray(d["covariance_x"]),
        float(d.get("compile_s", 0.0)), float(d.get("run_s", 0.0)),
        None if d.get("model_time_s") is None else np.asarray(d["model_time_s"]),
        None if d.get("model_curves") is None else np.asarray(d["model_curves"]),
    )
    return dataclasses.replace(
        result, std_error_reason=d.get("std_error_reason"), one_sided=d.get("covariance_one_sided", {}),
        interval_ends={k: tuple(v) for k, v in d.get("interval_ends", {}).items()},
        restarts=int(d.get("restarts", 0)), identifiability=d.get("identifiability"),
        checks=d.get("checks", {}), lower_point=d.get("lower_point"), roughness=d.get("loss_roughness", {}),
        reweighting=d.get("reweighting", {}), predicted_chi2=d.get("predicted_chi2"))


def prepare(problem: FitProblem, max_steps=None, scale=1.0):
    """The `Objective` of a fit: its grid covers every curve from 10 s before its first frame;
    its budget is `scale` × `Config.budget` of the grid's end (or `max_steps`), doubled when a
    run needs more."""
    onsets = np.asarray([float(c.t[0]) - 10.0 for c in problem.curves])
    t_end = float(problem.grid(onsets)[-1])
    budget = int(scale * problem.config.budget(t_end)) if max_steps is None else int(max_steps)
    return Objective(problem, onsets, budget)


def fit(problem: FitProblem, solver=LevenbergMarquardt(), search=MultiStart(), intervals=Profiles(), *,
        state=None, callback=None, progress=True, max_steps=None, restarts=3,
        roughness=Roughness(), reweighting=Reweighting()) -> FitResult:
    """Fit the free parameters and the curve onsets of `problem`: global search, polish, intervals.

    **Arguments:**
    - `problem`: the `FitProblem`.
    - `solver`: the local solver, `LevenbergMarquardt()` (default) or `OptaxSolver()`.
    - `search`: `MultiStart()` (default: 16 starts over start·3^±1 in log space, the best 3
      polished); `MultiStart(starts=1, polish=1)` is a local fit from the problem's start.
    - `intervals`: `Profiles()` (default: 95 % profile-likelihood intervals of every free
      parameter and of s0·σ_prot,max), or None (then only the Gauss–Newton errors).
    - `state`, `callback`: resume from / report the search's state after every solver iteration
      (a JSON-ready dict: the screening, the polished starts, the running solver's state).
    - `progress`: print the stages and iterations.
    - `max_steps`: override the automatic step budget.
    - `restarts`: where a profile finds a loss lower than the fit's by more than 0.1 in χ²
      (`jaxspread.inference.intervals.RESTART_CHI2`), the local solver goes on from that point with every
      unknown free and the intervals are redone, at most this often (`FitResult.restarts`);
      a lower point still found after the last is a failed check (`FitResult.checks`).
    - `roughness`: `Roughness()` (default) measures how rough the loss is at the optimum,
      before the intervals, and fails its check where it exceeds what the fit's claims need;
      on such a loss a profile point lower by less than the roughness is reported (check
      "optimum") but not restarted from: it is within the loss's resolution. None: not measured.
    - `reweighting`: `Reweighting()` (default): σ at the fitted model, the best start refitted
      with the weights held fixed until they settle (after a restart too); the covariance, χ²,
      the checks and the profiles use the final weights (`FitResult.reweighting`).

    **Returns:** a `FitResult`; its `outcome` is that of the best polished start (or of the
    last restart).
    """
    t0 = time.perf_counter()
    state = dict(state or {})
    say = print if progress else (lambda *a, **k: None)
    objective = prepare(problem, state.get("max_steps", max_steps), scale=search.budget_scale)
    coarse = search.screen_problem(problem)
    screener = objective if coarse is problem else prepare(coarse, scale=search.budget_scale)
    if "screening" in state:
        screening = Screening(np.asarray(state["screening"]["x"], float),
                              np.asarray([_from_json_float(v) for v in state["screening"]["loss"]]),
                              np.asarray(state["screening"]["steps"], int))
    else:
        say(f"global search: {search.starts} starts for {', '.join(problem.free)} and {problem.n_curves} "
            f"onsets, {problem.n_data} points at {len(problem.densities)} densities "
            f"(scan of {screener.max_steps} steps"
            + ("" if coarse is problem else f", screened at {coarse.config.n_free} + {coarse.config.n_disk} elements")
            + ")", flush=True)
        screening = search.screen(screener, search.design(problem), data_half_rise(problem), progress)
    picks = _distinct_best(screening, search.polish)
    if not picks:
        raise RuntimeError("every start of the global search failed to simulate (or needed more than "
                           f"{search.budget_scale:g}× the default step budget); check the parameters and bounds")
    polished = [dict(o) for o in state.get("polished", [])]
    base = {"screening": {"x": screening.x.tolist(), "loss": [_json_float(v) for v in screening.loss],
                          "steps": screening.steps.tolist()}}

    def report(s):
        if callback is not None:
            callback({**base, **s, "max_steps": objective.max_steps})

    for rank, i in enumerate(picks):
        done = next((o for o in polished if o["start"] == i), None)
        if done is not None and done["outcome"] != "max_iter":
            continue  # finished; one that ran out of iterations goes on (a resume with more)
        current = done["state"] if done is not None else (
            state.get("current") if state.get("current_start") == i else None)
        say(f"local fit {rank + 1}/{len(picks)} from start {i} (screened loss {screening.loss[i]:.6g}, "
            f"{type(solver).__name__})", flush=True)
        latest = {"state": current}

        def step(s, i=i):
            latest["state"] = s
            report({"polished": polished, "current_start": i, "current": s})

        x, info = solver.run(objective, screening.x[i], state=current, progress=progress, callback=step)
        r = np.asarray(info["residuals"])
        polished = [o for o in polished if o["start"] != i] + [{
            "start": i, "x": np.asarray(x).tolist(), "loss": 0.5 * float(r @ r), "outcome": info["outcome"],
            "message": info["message"], "iterations": int(info["iterations"]),
            "history": [float(h) for h in info["history"]], "state": latest["state"]}]
        report({"polished": polished})
    polished.sort(key=lambda o: o["loss"] if np.isfinite(o["loss"]) else np.inf)
    best = polished[0]
    x = np.asarray(best["x"])
    info = {"history": best["history"], "iterations": best["iterations"], "outcome": best["outcome"],
            "converged": best["outcome"] == "converged", "message": best["message"]}
    starts = [{"values": problem.values(jnp.asarray(xi)), "loss": _json_float(li)}
              for xi, li in zip(screening.x, screening.loss)]
    optima = [{"start": o["start"], "values": problem.values(jnp.asarray(o["x"])), "loss": o["loss"],
               "outcome": o["outcome"], "iterations": o["iterations"]} for o in polished]
    x, info, weights = reweighting.run(objective, solver, x, info, progress)
    box = search_box(problem, search.spread)
    for restart in range(restarts + 1):
        result = _finish(problem, objective, x, info, type(solver).__name__, starts, optima)
        if roughness is not None:
            result = _with_roughness(problem, objective, result, roughness, say)
        if intervals is not None:
            result = intervals.attach(problem, result, objective, box, progress)
        lower = result.lower_point
        if lower is None:
            break
        gain = 2.0 * (result.loss - lower["loss"])
        rough = roughness.worst(result.roughness) if "loss_roughness" in result.checks else 0.0
        if gain <= rough:
            result = dataclasses.replace(result, checks={**result.checks, "optimum": (
                f"{result.checks['optimum']}, lower by {gain:.3g} in χ²: within the loss's roughness "
                f"({rough:.3g}), so not restarted from")})
            break
        if restart == restarts:  # the bound: say so rather than go on
            result = dataclasses.replace(result, checks={**result.checks, "optimum": (
                f"after {restarts} restarts a profile still finds a lower loss ({lower['loss']:.6g} < "
                f"{result.loss:.6g}): the values are not at the optimum")})
            break
        # A profile met a lower loss: the local solver goes on from there, every unknown free,
        # and the intervals are redone around the new optimum.
        say(f"a profile found a lower loss ({lower['loss']:.6g} < {result.loss:.6g}): local fit from that "
            f"point (restart {restart + 1}/{restarts})", flush=True)
        x, info = solver.run(objective, np.asarray(lower["x"], float), progress=progress)
        x, info, again = reweighting.run(objective, solver, np.asarray(x), info, progress)
        weights = {**again, "rounds": weights["rounds"] + again["rounds"]}
        info = {**info, "converged": info["outcome"] == "converged",
                "message": info["message"] + f" (restart {restart + 1} from a lower profile point)"}
        x = np.asarray(x)
    checks = dict(result.checks)
    used = (objective,) if screener is objective else (objective, screener)
    if problem.reweighted and reweighting.rounds and not weights["change_se"] <= REWEIGHT_SETTLED:
        checks["reweighting"] = (f"the weights did not settle: σ at the fitted model moves the optimum by "
                                 f"{weights['change_se']:.3g} standard errors after {weights['rounds']} "
                                 "reweighting rounds")
    return dataclasses.replace(result, wall_time=float(time.perf_counter() - t0), restarts=restart,
                               compile_seconds=sum(o.compile_seconds for o in used),
                               run_seconds=sum(o.run_seconds for o in used),
                               reweighting=weights, checks=checks)


def _with_roughness(problem, objective, result, roughness, say):
    """`result` with its `roughness` measured at the optimum and the check "loss_roughness"."""
    rough = roughness.measure(problem, objective, result.x)
    say("loss roughness at the optimum (χ², rms about a parabola): "
        + ", ".join(f"{n} {'—' if v is None else f'{v:.3g}'}" for n, v in rough.items()), flush=True)
    checks = {k: v for k, v in result.checks.items() if k != "loss_roughness"}
    message = roughness.check(rough, result.residual_variance, result.predicted_chi2,
                              roughness.prediction_noise(rough, problem, result))
    if message is not None:
        checks["loss_roughness"] = message
    return dataclasses.replace(result, roughness=rough, checks=checks)


def _finish(problem, objective, x, info, method, starts, optima):
    """The `FitResult` at the optimum x: the covariance Jacobian (and which of its entries are
    one-sided), the Gauss–Newton errors, the identifiability spectrum and the fitted curves."""
    info = dict(info)
    info["residuals"], info["jacobian"] = objective.covariance_jacobian(x)
    info["one_sided"] = dict(objective.one_sided)
    curves = np.asarray(objective.areas(np.asarray(x)[None, :problem.n_free])[0])
    return dataclasses.replace(_result(problem, x, info, method, objective.max_steps, 0.0, objective.sigma),
                               model_time=np.asarray(objective.t_grid), model_curves=curves, starts=starts,
                               optima=optima)


def _distinct_best(screening, k):
    """Indices of the k lowest finite screened losses whose parameters differ (1e-6 in fit units)."""
    picks = []
    for i in screening.order():
        if not np.isfinite(screening.loss[i]):
            break
        if all(np.max(np.abs(screening.x[i] - screening.x[j])) > 1e-6 for j in picks):
            picks.append(int(i))
        if len(picks) == k:
            break
    return picks


REWEIGHT_SETTLED = 0.1  # standard errors: a larger last shift of the optimum by the weights fails a check
RCOND_MIN = 1e-12  # below it (of the equilibrated JᵀJ) the Gauss–Newton covariance is not reported
CONDITION_MAX = 1e8  # a Fisher eigenvalue this far below the largest is a poorly determined direction
SE_MAX = 1.0  # so is one whose standard error exceeds 1 fit unit (a factor e in a log parameter)


def covariance_check(J):
    """None if (JᵀJ)⁻¹ can be trusted, else the reason it cannot: a non-finite Jacobian, a
    column that does not move the residuals, or a reciprocal condition number of JᵀJ below
    `RCOND_MIN` (after scaling its diagonal to 1, so that the units of the unknowns, log units
    or seconds, do not matter)."""
    if not np.all(np.isfinite(J)):
        return (f"the covariance Jacobian is not finite ({int(np.sum(~np.isfinite(J)))} entries: simulations "
                "failed on both sides of the optimum)")
    H = J.T @ J
    d = np.diag(H)
    if np.any(d <= 0):
        return f"unknowns {np.flatnonzero(d <= 0).tolist()} do not move the residuals (JᵀJ singular)"
    scaled = H / np.sqrt(d[:, None] * d[None, :])
    w = np.linalg.eigvalsh(scaled)
    rcond = max(float(w[0]), 0.0) / float(w[-1])
    if rcond < RCOND_MIN:
        return (f"JᵀJ is ill-conditioned (reciprocal condition number {rcond:.1e} < {RCOND_MIN:g}): some "
                "combination of the unknowns is not determined by the data")
    return None


def identifiability(problem, J, s2):
    """The eigen-spectrum of the Gauss–Newton Fisher matrix of the free parameters at the optimum.

    F = JᵀJ (the residuals are σ-weighted), in fit units, with the onsets marginalised (the
    Schur complement F_pp − F_po F_oo⁺ F_op, whose inverse is the parameters' block of
    (JᵀJ)⁻¹). A direction v (unit eigenvector, eigenvalue λ) is poorly determined where
    λ < λ_max/`CONDITION_MAX` or its standard error √(s²/λ) exceeds `SE_MAX` (as `std_errors`,
    with the residual variance s²). **Returns** {"eigenvalues" (ascending), "condition",
    "poorly_determined": [{"direction": {name: weight}, "eigenvalue", "se"}]}, or None for a
    non-finite J.
    """
    if not np.all(np.isfinite(J)):
        return None
    q = problem.n_free
    H = J.T @ J
    F = H[:q, :q] - H[:q, q:] @ np.linalg.pinv(H[q:, q:]) @ H[q:, :q] if H.shape[0] > q else H
    lam, V = np.linalg.eigh(0.5 * (F + F.T))
    top = float(lam[-1])
    condition = top / float(lam[0]) if lam[0] > 0 else math.inf
    poor = []
    for k in range(q):
        se = math.sqrt(s2 / lam[k]) if lam[k] > 0 else math.inf
        if lam[k] <= top / CONDITION_MAX or se > SE_MAX:
            v = V[:, k] * np.sign(V[np.argmax(np.abs(V[:, k])), k])  # largest weight positive
            poor.append({"direction": {n: float(w) for n, w in zip(problem.free, v)},
                         "eigenvalue": float(lam[k]), "se": _json_float(se)})
    return {"eigenvalues": lam.tolist(), "condition": _json_float(condition), "poorly_determined": poor}


def _result(problem, x, info, method, max_steps, wall, sigma=None):
    """The `FitResult` at x from the solver report `info` (its residuals and Jacobian) under the
    weights `sigma` (`Objective.sigma`; None: σ at the observations)."""
    r, J = np.asarray(info["residuals"]), np.asarray(info["jacobian"])
    mask = problem.data_mask()
    n, p = int(mask.sum()), x.size
    rss = float(np.sum(r[mask] ** 2))
    dof = max(n - p, 1)
    s2 = rss / dof
    q = problem.n_free
    reason = covariance_check(J)
    cov_x = None
    if reason is None:
        cov_x = s2 * np.linalg.inv(J.T @ J)
        if not (np.all(np.isfinite(cov_x)) and np.all(np.diag(cov_x) > 0)):
            reason, cov_x = "the Gauss–Newton covariance has non-finite or non-positive variances", None
    checks = {}
    if reason is None:
        d = problem.value_jacobian(x)
        cov = d[:, None] * cov_x[:q, :q] * d[None, :]
        se = np.sqrt(np.diag(cov))
        corr = cov / (se[:, None] * se[None, :])
        std_errors = dict(zip(problem.free, se.tolist()))
        onset_se = np.sqrt(np.diag(cov_x)[q:]).tolist()
    else:  # not numbers: unavailable, and why
        cov = corr = np.full((q, q), np.nan)
        std_errors = dict.fromkeys(problem.free)
        onset_se = [None] * (p - q)
        checks["std_errors"] = f"standard errors unavailable: {reason}"
    # Gaussian likelihood with σ_i = s·σ_i (the weights `sigma`) and s² at its maximum-likelihood value RSS/n.
    log_sigma = float(np.sum(np.log(problem.data_sigma(sigma))))
    loglik = -0.5 * n * (math.log(2 * math.pi * rss / n) + 1.0) - log_sigma
    k = p + 1
    ids = [c.cell_id for c in problem.curves]
    names = list(problem.free) + ids
    return FitResult(
        names=problem.free, values=problem.values(x), std_errors=std_errors,
        covariance=cov, correlation=corr, onsets=dict(zip(ids, x[q:].tolist())),
        onset_errors=dict(zip(ids, onset_se)), loss=float(0.5 * r @ r),
        loss_history=[float(h) for h in info["history"]], iterations=int(info["iterations"]),
        converged=bool(info["converged"]), message=info["message"], residual_variance=s2, n_data=n,
        n_unknowns=p, log_likelihood=float(loglik), aic=float(2 * k - 2 * loglik),
        bic=float(k * math.log(n) - 2 * loglik), wall_time=float(wall), method=method,
        max_steps=int(max_steps), x=np.asarray(x), outcome=info["outcome"], covariance_x=cov_x,
        std_error_reason=reason, one_sided={names[c]: m for c, m in info.get("one_sided", {}).items()},
        identifiability=identifiability(problem, J, s2), checks=checks,
        predicted_chi2=predicted_chi2(r, J) if np.all(np.isfinite(J)) and np.all(np.isfinite(r)) else None,
    )
