"""A Bayesian posterior of a `FitProblem` by NUTS (blackjax), with ArviZ diagnostics.

The target density over the packed unknowns x = [u_1 … u_p, onset_1 … onset_n] (fit units:
log parameters, or logits of bounded ones, and the onsets in s) is the Gaussian likelihood of
the problem's error model with σ at the model's curve,

    log π(x) = −½ Σ r_i(x)² − Σ_data ln σ_i(x),

with r the residuals of `FitProblem.residuals`: the data residuals (A_model − A_obs)/σ, σ =
`FitProblem.model_sigma` at x (the `ErrorModel` at A_model(x), taken as known, times
`error_scale`; a frame's own σ as given), then one residual per prior, (u − u_prior)/sd, i.e. a
log-normal prior on θ. σ varies with x here (a full likelihood, not the fit's least squares with
weights held fixed), so its ln σ term is kept and its derivative enters the gradient; σ at the
observations would bias the posterior low as it biases a fit (`jaxspread.inference.reweighting`). A parameter without a
prior has a flat prior on its fit unit u: p(θ) ∝ 1/θ for a log parameter (scale invariant),
flat in the logit for a bounded one; the onsets are flat. Flat priors are improper: where the
data leave a direction unconstrained (t0 traded against s0 and σ_prot,max along a ridge, say)
the chains wander along it, so give such parameters a prior (`FitProblem.priors`) or bounds.

Every chain's gradient comes through the trajectories: forward-mode AD of the jitted simulator
(`FitProblem.simulator`; `jax.jacfwd`, one tangent per free parameter) or reverse mode (through
the checkpointed scan), and all chains run in one `vmap`, so one leapfrog step is one batched simulation of chains ×
densities runs. A simulation that fails (status ≠ 0, a step budget exhausted included) has
log π = −∞ and a zero gradient: the proposal is rejected (NUTS counts it as a divergence) and
no NaN enters the sampler.

Warm-up is Stan's window adaptation (`blackjax.adaptation.window_adaptation.build_schedule`),
pooled over the chains: one step size (dual averaging on the chains' mean acceptance rate) and
one mass matrix (dense by default; Welford over every chain's draws in each slow window),
started from the fit's Gauss–Newton covariance when a `FitResult` is given. The run goes in
chunks of `Posterior.chunk` iterations (one compiled program) with a progress line after each.

- `Posterior`: the sampler's settings (a strategy value).
- `sample_posterior(problem, result, posterior)`: the run; returns a `PosteriorResult`.
- `PosteriorResult`: draws, ArviZ `InferenceData`, summary, cost; `jaxspread.app.fit_output.save_posterior`
  writes posterior.nc, summary.json, trace.png and pair.png.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread import Status

from .problem import FitProblem

__all__ = ["Posterior", "PosteriorResult", "sample_posterior"]

# Columns of the run's schedule, one row per NUTS iteration: the adaptation stage (0 fast, 1
# slow), the end of a slow window, whether to adapt at all, and the last warm-up iteration.
_STAGE, _WINDOW_END, _ADAPT, _LAST = range(4)


@dataclasses.dataclass(frozen=True)
class Posterior:
    """Settings of the NUTS run.

    **Fields:**
    - `chains`: chains, all in one `vmap`.
    - `warmup`, `samples`: iterations per chain of window adaptation and of sampling (kept).
    - `seed`: the random key's seed (the run is reproducible).
    - `target_acceptance`: the dual averaging's target mean acceptance rate.
    - `max_doublings`: NUTS tree depth limit (at most 2^max_doublings − 1 leapfrog steps).
    - `dense_mass`: a dense mass matrix (the posterior of s0, t0, σ_prot,max is strongly
      correlated); False: diagonal.
    - `init_scale`: the chains start at the fit's optimum plus `init_scale` × a draw of its
      Gauss–Newton covariance (without a result: ±0.05 in fit units, ±1 s in the onsets).
    - `gradient`: "forward" (`jax.jacfwd` of the simulated grid, one tangent per free
      parameter; the onsets enter only the interpolation) or "reverse" (reverse mode through the
      checkpointed scan). Forward is the default: for 3 parameters it compiles and runs faster
      (docs/performance.md §2: 65 vs 103 s to compile, 0.36 vs 0.60 s to run at 8 + 4 elements).
    - `error_scale`: σ (at the model) is multiplied by this (1: the `ErrorModel` as given; the fit's
      √s² puts the posterior on the footing of the profile intervals, which rescale by s²).
    - `chunk`: iterations per compiled call (a progress line after each).
    - `max_rhat`, `min_ess`: the checks of the result (`PosteriorResult.checks`): every
      variable's rank-normalised R-hat at most `max_rhat` and bulk ESS at least `min_ess`.
    - `budget_doublings`: how often the step budget is doubled, and the sampling redone, when a
      run exhausted it (such a proposal is rejected, which truncates the posterior there).
    """

    chains: int = 4
    warmup: int = 500
    samples: int = 500
    seed: int = 0
    target_acceptance: float = 0.8
    max_doublings: int = 8
    dense_mass: bool = True
    init_scale: float = 1.0
    gradient: str = "forward"
    error_scale: float = 1.0
    chunk: int = 25
    max_rhat: float = 1.01
    min_ess: float = 400.0
    budget_doublings: int = 2

    def __post_init__(self):
        if self.chains < 1 or self.samples < 1 or self.warmup < 0 or self.chunk < 1:
            raise ValueError("Posterior needs chains >= 1, samples >= 1, warmup >= 0 and chunk >= 1")
        if self.gradient not in ("reverse", "forward"):
            raise ValueError(f"Posterior.gradient must be 'reverse' or 'forward', got {self.gradient!r}")
        if not (0 < self.target_acceptance < 1 and self.error_scale > 0 and self.init_scale >= 0):
            raise ValueError("Posterior needs 0 < target_acceptance < 1, error_scale > 0 and init_scale >= 0")

    def schedule(self):
        """The (warmup + samples, 4) schedule: stage, slow-window end, adapt, last warm-up step."""
        from blackjax.adaptation.window_adaptation import build_schedule

        rows = np.zeros((self.warmup + self.samples, 4), int)
        if self.warmup:
            rows[:self.warmup, :2] = np.asarray(build_schedule(self.warmup), int).reshape(self.warmup, 2)
            rows[:self.warmup, _ADAPT] = 1
            rows[self.warmup - 1, _LAST] = 1
        return rows


@dataclasses.dataclass(frozen=True)
class PosteriorResult:
    """A posterior sample and how it was obtained.

    **Fields:**
    - `names`: the free parameters; `cells`: the curves' ids (one onset each).
    - `x`: the kept draws in fit units, shape (chains, samples, p + n_curves).
    - `inference_data`: the ArviZ `InferenceData`: `posterior` in interface units (each free
      parameter, and `onset` (s) with dimension `cell`), `sample_stats` (lp, diverging,
      acceptance_rate, n_steps, tree_depth, energy, step_size).
    - `summary`: {variable: {mean, sd, q2.5, q97.5, ess_bulk, ess_tail, r_hat}} (ArviZ's
      rank-normalised R-hat and effective sample sizes; q2.5…q97.5 the 95 % equal-tailed
      credible interval); onsets as "onset[cell]".
    - `step_size`, `inverse_mass_matrix`: the adapted NUTS parameters (fit units).
    - `divergences`: divergent kept transitions (failed simulations among them).
    - `failures`: {status name: count} of failed simulations among all the sampler ran (under
      `vmap` a chain whose trajectory has ended is simulated along with the others, so a
      failure can be counted more than once).
    - `gradients`: gradient evaluations summed over chains, warm-up and each chunk's rebuilt
      start included; `batches`: batched gradient evaluations (one `vmap` over the chains each:
      the chains of one iteration wait for the longest trajectory), what sets the cost.
    - `wall_time`, `warmup_time`: s (compilation included); `max_steps`: the scan length.
    """

    names: tuple
    cells: tuple
    x: np.ndarray
    inference_data: object
    summary: dict
    step_size: float
    inverse_mass_matrix: np.ndarray
    divergences: int
    failures: dict
    gradients: int
    batches: int
    wall_time: float
    warmup_time: float
    max_steps: int
    posterior: Posterior = Posterior()

    @property
    def checks(self):
        """{check: message} of the diagnostics the sample fails: "r_hat" (> `Posterior.max_rhat`,
        or undefined), "ess" (bulk ESS < `Posterior.min_ess`), "divergences" (> 0), "budget"
        (runs still exhausted the step budget: the posterior is truncated there). Empty: passed."""
        settings, out = self.posterior, {}
        rhat = {k: v["r_hat"] for k, v in self.summary.items() if not (v["r_hat"] <= settings.max_rhat)}
        if rhat:
            out["r_hat"] = (f"R-hat above {settings.max_rhat:g} (or undefined): "
                            + ", ".join(f"{k} {v:.3g}" for k, v in rhat.items()))
        ess = {k: v["ess_bulk"] for k, v in self.summary.items() if not (v["ess_bulk"] >= settings.min_ess)}
        if ess:
            out["ess"] = f"bulk ESS below {settings.min_ess:g}: " + ", ".join(f"{k} {v:.0f}" for k, v in ess.items())
        if self.divergences > 0:
            out["divergences"] = f"{self.divergences} divergent transitions among the kept draws"
        if self.failures.get("MAX_STEPS", 0):
            out["budget"] = (f"{self.failures['MAX_STEPS']} runs exhausted the step budget of {self.max_steps}: "
                             "the posterior is truncated there (raise max_steps)")
        return out

    @property
    def seconds_per_batch(self):
        """Wall time per batched gradient evaluation (all chains at once), s."""
        return self.wall_time / max(self.batches, 1)

    @property
    def intervals(self):
        """{name: (lo, hi)} 95 % equal-tailed credible intervals of the free parameters."""
        return {n: (self.summary[n]["q2.5"], self.summary[n]["q97.5"]) for n in self.names}

    def to_json(self):
        return {"names": list(self.names), "cells": list(self.cells), "summary": self.summary,
                "intervals": {k: list(v) for k, v in self.intervals.items()},
                "step_size": self.step_size, "inverse_mass_matrix": np.asarray(self.inverse_mass_matrix).tolist(),
                "divergences": self.divergences, "failures": self.failures, "gradients": self.gradients,
                "batches": self.batches, "wall_time_s": self.wall_time, "warmup_time_s": self.warmup_time,
                "seconds_per_batch": self.seconds_per_batch, "max_steps": self.max_steps, "checks": self.checks,
                "settings": dataclasses.asdict(self.posterior)}


def _arviz():
    with warnings.catch_warnings():  # ArviZ 0.23 announces its 1.0 refactor on import
        warnings.simplefilter("ignore", FutureWarning)
        import arviz
    return arviz


def log_density(problem: FitProblem, simulator, t_grid, gradient="forward", error_scale=1.0, on_status=None):
    """x -> log π(x) = −½‖r‖² − Σ ln σ (module docstring: σ at the model's curve at x) for one
    unknown vector, with its own gradient rule.

    `simulator` is `FitProblem.simulator` at a fixed budget. The value and the gradient are
    computed together (a `jax.custom_vjp`), so a failed run (any status ≠ 0) or a non-finite
    value gives −∞ with gradient 0 rather than the NaN cotangents of the failed trajectory.
    `on_status(status)`, if given, is called on the host with the runs' statuses (once per batch).
    """
    p = problem.n_free
    measured = jnp.asarray(problem.data_mask()[:problem.data_mask().size - len(problem.priors)])  # the data entries

    def from_areas(x, a):
        sigma = error_scale * problem.model_sigma(x[p:], a, t_grid)  # differentiated: a full likelihood
        r = problem.residuals(x, a, t_grid, sigma)
        return -0.5 * jnp.sum(r * r) - jnp.sum(jnp.where(measured, jnp.log(sigma).ravel(), 0.0))

    def cost(x):
        a, (status, _) = simulator(x[None, :p], t_grid)
        return from_areas(x, a[0]), status

    def run(u):
        a, (status, _) = simulator(u[None], t_grid)
        return a[0], (a[0], status)

    def value_and_grad(x):
        if gradient == "reverse":
            (v, status), g = jax.value_and_grad(cost, has_aux=True)(x)
        else:  # p tangents through the simulator; the onsets' part is the interpolation's
            da, (a, status) = jax.jacfwd(run, has_aux=True)(x[:p])
            v, (g_x, g_a) = jax.value_and_grad(from_areas, argnums=(0, 1))(x, a)
            g = g_x.at[:p].add(jnp.tensordot(g_a, da, axes=g_a.ndim))
        if on_status is not None:  # a callback once per batch (not per chain), tied to the value
            v = v + jax.pure_callback(_counted(on_status, v.dtype), jax.ShapeDtypeStruct((), v.dtype), status,
                                      vmap_method="expand_dims")
        ok = jnp.all(status == Status.OK) & jnp.isfinite(v) & jnp.all(jnp.isfinite(g))
        return jnp.where(ok, v, -jnp.inf), jnp.where(ok, g, 0.0)

    @jax.custom_vjp
    def logp(x):
        return value_and_grad(x)[0]

    def bwd(g, ct):
        return (ct * g,)

    logp.defvjp(value_and_grad, bwd)  # the gradient is the forward pass's residual
    return logp


def _counted(on_status, dtype):
    """`on_status` as a callback returning 0 of the value's shape (a batch: one zero per run)."""
    def call(status):
        status = np.asarray(status)
        on_status(status)
        return np.zeros(status.shape[:-1], dtype)

    return call


class _Tally:
    """Counts of the simulations' statuses, fed by a host callback from inside the sampler."""

    def __init__(self):
        self.counts = {}

    def __call__(self, status):
        for code, n in zip(*np.unique(np.asarray(status), return_counts=True)):
            self.counts[int(code)] = self.counts.get(int(code), 0) + int(n)

    def failures(self):
        return {Status(code).name: n for code, n in sorted(self.counts.items()) if code != Status.OK}


def _start(problem, objective, result, posterior, progress):
    """(x0, covariance or None): the fit's optimum and posterior covariance (JᵀJ)⁻¹·error_scale²
    (the fit's s²(JᵀJ)⁻¹ / s²), or the problem's start with the onsets of a one-start screening."""
    if result is not None:
        x0 = np.asarray(result.x, float)
        cov = None
        if result.covariance_x is not None and result.residual_variance > 0:
            cov = np.asarray(result.covariance_x) / result.residual_variance * posterior.error_scale**2
            if not np.all(np.isfinite(cov)) or np.any(np.linalg.eigvalsh(0.5 * (cov + cov.T)) <= 0):
                cov = None
        return x0, cov
    from .search import MultiStart, data_half_rise

    search = MultiStart(starts=1)
    screening = search.screen(objective, search.design(problem), data_half_rise(problem), progress)
    if not np.isfinite(screening.loss[0]):
        raise RuntimeError("the problem's start does not simulate; fit it first (jaxspread.inference.fit) and pass the result")
    return screening.x[0], None


def _initial_points(x0, cov, problem, posterior, key):
    """The chains' starts: x0 plus init_scale × a draw of N(0, cov) (or of the default spread)."""
    n = x0.size
    if cov is None:
        cov = np.diag(np.concatenate([np.full(problem.n_free, 0.05**2), np.full(n - problem.n_free, 1.0)]))
    z = np.asarray(jax.random.normal(key, (posterior.chains, n)))
    return x0[None, :] + posterior.init_scale * z @ np.linalg.cholesky(cov).T, cov


def _iteration(logp, posterior, n_dims):
    """One NUTS iteration of every chain (one `vmap`), then the pooled window adaptation."""
    import blackjax
    from blackjax.adaptation.mass_matrix import mass_matrix_adaptation
    from blackjax.adaptation.step_size import dual_averaging_adaptation

    kernel = blackjax.nuts.build_kernel()
    _, mm_update, mm_final = mass_matrix_adaptation(not posterior.dense_mass)
    da_init, da_update, da_final = dual_averaging_adaptation(posterior.target_acceptance)

    def step(carry, row_key):
        states, da, mm, step_size, imm = carry
        row, key = row_key
        keys = jax.random.split(key, posterior.chains)
        new, info = jax.vmap(lambda k, s: kernel(k, s, logp, step_size, imm, max_num_doublings=posterior.max_doublings))(
            keys, states)
        acceptance = jnp.nan_to_num(info.acceptance_rate)
        da_new = da_update(da, jnp.mean(acceptance))
        mm_new = jax.lax.cond(row[_STAGE] == 1,
                              lambda m: jax.lax.fori_loop(0, posterior.chains, lambda c, m_: mm_update(m_, new.position[c]), m),
                              lambda m: m, mm)
        # The end of a slow window: the new mass matrix, and the step size's averaging restarted.
        da_new, mm_new = jax.lax.cond(row[_WINDOW_END] == 1, lambda d, m: (da_init(da_final(d)), mm_final(m)),
                                      lambda d, m: (d, m), da_new, mm_new)
        step_new = jnp.where(row[_LAST] == 1, da_final(da_new), jnp.exp(da_new.log_step_size))
        adapted = (da_new, mm_new, step_new, mm_new.inverse_mass_matrix)
        kept = jax.tree_util.tree_map(lambda a, b: jnp.where(row[_ADAPT] == 1, a, b), adapted, (da, mm, step_size, imm))
        stats = {"position": new.position, "lp": new.logdensity, "diverging": info.is_divergent,
                 "acceptance_rate": acceptance, "n_steps": info.num_integration_steps,
                 "tree_depth": info.num_trajectory_expansions, "energy": info.energy,
                 "step_size": jnp.broadcast_to(step_size, (posterior.chains,))}
        return (new, *kept), stats

    return step


def sample_posterior(problem: FitProblem, result=None, posterior: Posterior = Posterior(), progress=True,
                     max_steps=None) -> PosteriorResult:
    """Sample the posterior of `problem`'s unknowns by NUTS (see the module docstring).

    **Arguments:**
    - `problem`: the `FitProblem` (its likelihood, priors, bounds and numerical settings).
    - `result`: a `FitResult` of the same problem: the chains start around its optimum `x`,
      dispersed by its Gauss–Newton covariance, which is also the first mass matrix; its step
      budget is kept. Without it, the chains start at the problem's start (onsets from a
      one-start screening) with a diagonal first guess, and the warm-up must find the mode.
    - `posterior`: the `Posterior` settings.
    - `progress`: print a line per chunk of iterations.
    - `max_steps`: the simulator's scan length (default: the result's, or 1.5 × the default
      budget as in `jaxspread.inference.fit`). A run that exhausts it is a rejected proposal (a divergence,
      counted in `failures` as MAX_STEPS), which truncates the posterior there: the budget is
      then doubled and the sampling redone, at most `Posterior.budget_doublings` times; a
      budget still exhausted after them is a failed check (`PosteriorResult.checks`).

    **Returns:** a `PosteriorResult`.
    """
    import blackjax
    from blackjax.adaptation.mass_matrix import mass_matrix_adaptation
    from blackjax.adaptation.step_size import dual_averaging_adaptation

    from .fitter import prepare
    from .search import MultiStart

    t_start = time.perf_counter()
    say = print if progress else (lambda *a, **k: None)
    if max_steps is None and result is not None:
        max_steps = result.max_steps
    objective = prepare(problem, max_steps, scale=MultiStart().budget_scale)
    x0, cov = _start(problem, objective, result, posterior, progress)
    if result is not None and cov is None:
        say("  the fit's covariance is not finite and positive definite: the chains start with a diagonal "
            "guess (0.05 in fit units, 1 s in the onsets)", flush=True)
    key_init, key_run = jax.random.split(jax.random.PRNGKey(posterior.seed))
    X0, cov = _initial_points(x0, cov, problem, posterior, key_init)
    n = x0.size
    doublings = 0
    while True:  # until no run exhausts the step budget, or the doublings are spent
        tally = _Tally()
        config = dataclasses.replace(problem.config, max_steps=objective.max_steps)
        logp = log_density(problem, problem.simulator(config), objective.t_grid, posterior.gradient,
                           posterior.error_scale, tally)
        step = _iteration(logp, posterior, n)

        def chunk(positions, adaptation, rows, keys):
            # The chains' states are rebuilt from their positions (one batched gradient per chunk), so
            # one compiled program serves the start and every chunk.
            states = jax.vmap(lambda x: blackjax.nuts.init(x, logp))(positions)
            start = states.logdensity
            (states, *adaptation), stats = jax.lax.scan(step, (states, *adaptation), (rows, keys))
            return states.position, tuple(adaptation), stats, start

        run_chunk = jax.jit(chunk)
        say(f"posterior: {posterior.chains} chains over {n} unknowns ({', '.join(problem.free)} and "
            f"{problem.n_curves} onsets), {posterior.gradient}-mode gradients, scan of {objective.max_steps} "
            "steps; compiling ...", flush=True)
        mm_init = mass_matrix_adaptation(not posterior.dense_mass)[0]
        da_init = dual_averaging_adaptation(posterior.target_acceptance)[0]
        imm = jnp.asarray(cov if posterior.dense_mass else np.diag(cov))
        step_size = jnp.asarray(0.5)
        adaptation = (da_init(step_size), mm_init(n, imm), step_size, imm)
        positions = jnp.asarray(X0)

        schedule = posterior.schedule()
        total = schedule.shape[0]
        pad = (-total) % posterior.chunk  # extra sampling rows, discarded: one compiled chunk length
        rows = jnp.asarray(np.concatenate([schedule, np.zeros((pad, 4), int)]))
        keys = jax.random.split(key_run, rows.shape[0])
        stats, warmup_time, i, calls = [], 0.0, 0, 0
        while i < rows.shape[0]:
            out = run_chunk(positions, adaptation, rows[i:i + posterior.chunk], keys[i:i + posterior.chunk])
            calls += 1
            if i == 0:
                lp0 = np.asarray(out[3])
                if not np.isfinite(lp0).any():
                    raise RuntimeError(f"no chain's start simulates (failures: {tally.failures()})")
                if not np.isfinite(lp0).all():  # a dispersed start that fails begins at the best one
                    say(f"  {int(np.sum(~np.isfinite(lp0)))} starts do not simulate: moved to the best start", flush=True)
                    positions = jnp.where(jnp.isfinite(jnp.asarray(lp0))[:, None], positions,
                                          positions[int(np.argmax(lp0))][None, :])
                    continue
            positions, adaptation, s, _ = out
            s = jax.tree_util.tree_map(np.asarray, s)
            stats.append(s)
            i += posterior.chunk
            done = min(i, total)
            if i - posterior.chunk < posterior.warmup <= i:
                warmup_time = time.perf_counter() - t_start
            if done <= posterior.warmup:
                where = f"warm-up {done}/{posterior.warmup}"
            else:
                where = f"sampling {done - posterior.warmup}/{posterior.samples}"
            say(f"  {where}: step size {float(adaptation[2]):.3g}, acceptance {float(np.mean(s['acceptance_rate'])):.2f}, "
                f"leapfrog steps {float(np.mean(s['n_steps'])):.1f}/iteration, divergences "
                f"{int(np.sum(s['diverging']))}, {time.perf_counter() - t_start:.0f} s", flush=True)
        stats = {k: np.concatenate([s[k] for s in stats]) for k in stats[0]}
        exhausted = tally.counts.get(int(Status.MAX_STEPS), 0)
        if not exhausted or doublings >= posterior.budget_doublings:
            break
        doublings += 1
        objective.max_steps *= 2
        say(f"  {exhausted} runs exhausted the step budget (the posterior would be truncated there): "
            f"max_steps raised to {objective.max_steps}, sampling again", flush=True)
    wall = time.perf_counter() - t_start
    if posterior.warmup == 0:
        warmup_time = 0.0
    # Every call rebuilds the states (one batched gradient), the padding rows included in the cost.
    gradients = int(calls * posterior.chains + np.sum(stats["n_steps"]))
    batches = int(calls + np.sum(np.max(stats["n_steps"], axis=1)))
    kept = {k: np.swapaxes(v[posterior.warmup:total], 0, 1) for k, v in stats.items()}  # (chains, samples, …)
    cells = tuple(c.cell_id for c in problem.curves)
    idata = _inference_data(problem, kept, cells)
    return PosteriorResult(
        names=problem.free, cells=cells, x=kept["position"], inference_data=idata,
        summary=_summary(idata, problem.free, cells), step_size=float(adaptation[2]),
        inverse_mass_matrix=np.asarray(adaptation[3]), divergences=int(np.sum(kept["diverging"])),
        failures=tally.failures(), gradients=gradients, batches=batches, wall_time=wall,
        warmup_time=warmup_time, max_steps=int(objective.max_steps), posterior=posterior)


def _inference_data(problem, kept, cells):
    """ArviZ `InferenceData`: the draws in interface units, and the sampler's statistics."""
    az = _arviz()
    x = kept["position"]
    p = problem.n_free
    draws = {n: np.asarray(problem.from_u(n, jnp.asarray(x[..., i]))) for i, n in enumerate(problem.free)}
    draws["onset"] = x[..., p:]
    sample_stats = {k: v for k, v in kept.items() if k != "position"}
    return az.from_dict(posterior=draws, sample_stats=sample_stats, coords={"cell": list(cells)},
                        dims={"onset": ["cell"]}, attrs={"unknowns": "free parameters (interface units), onsets (s)"})


def _summary(idata, names, cells):
    """{variable: {mean, sd, q2.5, q97.5, ess_bulk, ess_tail, r_hat}} of the posterior draws."""
    az = _arviz()
    series = {n: np.asarray(idata.posterior[n]) for n in names}
    onsets = np.asarray(idata.posterior["onset"])
    series.update({f"onset[{c}]": onsets[..., k] for k, c in enumerate(cells)})
    out = {}
    for name, s in series.items():
        flat = s.ravel()
        with warnings.catch_warnings():  # R-hat of one chain is undefined (NaN) and says so
            warnings.simplefilter("ignore")
            out[name] = {"mean": float(np.mean(flat)), "sd": float(np.std(flat, ddof=1)) if flat.size > 1 else 0.0,
                         "q2.5": float(np.quantile(flat, 0.025)), "q97.5": float(np.quantile(flat, 0.975)),
                         "ess_bulk": float(az.ess(s, method="bulk")), "ess_tail": float(az.ess(s, method="tail")),
                         "r_hat": float(az.rhat(s))}
    return out
