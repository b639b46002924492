"""The NUTS posterior (`jaxspread.inference.posterior`): a known Gaussian, a truncation by failed runs, a smoke run.

A `FitProblem` whose simulator is replaced by contact areas linear in the parameters and in
time has residuals exactly linear in the unknowns (the Hermite interpolant reproduces a linear
curve, so the onsets enter linearly too): its posterior −½‖r‖² is the Gaussian N(x̂, (JᵀJ)⁻¹),
which the sampler must recover through the same code path as a real problem. Where that
simulator reports a failure (status 2, NaN areas) the posterior is the Gaussian truncated
there: no draw may cross, and the marginal is a truncated normal. The smoke run (`slow`: the
real simulator's gradient compiles for minutes) samples a coarse discrete-model problem and
writes the ArviZ outputs.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import truncnorm

from jaxspread.app.fit_output import save_posterior
from jaxspread.inference import Curve, CurveSet, ErrorModel, FitProblem, FitResult, Posterior, sample_posterior
from jaxspread import Config, Params

pytest.importorskip("blackjax")
pytest.importorskip("arviz")

DENSITIES = (300.0, 3000.0)
TRUE_X = np.array([0.1, -0.2, 1.5, -1.0])  # u0, u1, onset_1, onset_2


class LinearProblem(FitProblem):
    """Areas a_k(t) = 5 + 3·u1 + (1 + 0.5·u0 + 0.2·u1)·(k + 1)·t: linear in u and t. The runs
    fail (status 2, NaN areas) where u0 > `fail_above`."""

    fail_above = math.inf

    def simulator(self, config):
        fail_above = self.fail_above

        def areas(U, t_grid):
            m, n_d = U.shape[0], len(self.densities)
            slope = (1.0 + 0.5 * U[:, 0] + 0.2 * U[:, 1])[:, None, None] * jnp.arange(1.0, n_d + 1.0)[None, :, None]
            a = (5.0 + 3.0 * U[:, 1])[:, None, None] + slope * t_grid[None, None, :]
            failed = U[:, 0] > fail_above
            a = jnp.where(failed[:, None, None], jnp.nan, a)
            status = jnp.repeat(jnp.where(failed, 2, 0), n_d)
            return a, (status, jnp.zeros(m * n_d, int))

        return areas


def _linear_problem(fail_above=math.inf):
    t = np.arange(10.0, 40.0, 2.0)
    rng = np.random.default_rng(3)
    errors = ErrorModel(absolute=1.0, relative=0.0)
    u0, u1, *onsets = TRUE_X
    curves = []
    for k, (rho, onset) in enumerate(zip(DENSITIES, onsets)):
        area = 5.0 + 3.0 * u1 + (1.0 + 0.5 * u0 + 0.2 * u1) * (k + 1) * (t - onset)
        curves.append(Curve(f"c{k}", rho, t, area + rng.standard_normal(t.size)))
    # The data fix the slope and each curve's intercept: three numbers for four unknowns, so a
    # prior on t0 (u1 = ln t0) makes the posterior proper.
    problem = LinearProblem(CurveSet(tuple(curves)), "protrusive", ("s0", "t0"),
                            start=Params(s0=math.exp(u0), t0=math.exp(u1)), errors=errors,
                            priors={"t0": (1.0, 0.5)}, t_end=60.0, dt=2.0)
    object.__setattr__(problem, "fail_above", fail_above)
    return problem


def _gaussian(problem):
    """(x̂, Σ) of the linear problem: the least-squares solution and (JᵀJ)⁻¹ (J exact by AD)."""
    t_grid = jnp.asarray(problem.grid(TRUE_X[2:]))
    run = problem.simulator(problem.config)

    def residuals(x):
        return problem.residuals(x, run(x[None, :2], t_grid)[0][0], t_grid)

    x = jnp.asarray(TRUE_X)
    J = np.asarray(jax.jacfwd(residuals)(x))
    r = np.asarray(residuals(x))
    x_hat = TRUE_X - np.linalg.lstsq(J, r, rcond=None)[0]
    return x_hat, np.linalg.inv(J.T @ J)


def _fit_result(problem, x, cov):
    """A `FitResult` holding only what the sampler reads: optimum, covariance, s², budget."""
    fields = {f.name: None for f in dataclasses.fields(FitResult)}
    return FitResult(**{**fields, "x": np.asarray(x), "covariance_x": np.asarray(cov), "residual_variance": 1.0,
                        "max_steps": 100})


def test_nuts_recovers_the_gaussian_posterior_of_a_linear_problem():
    problem = _linear_problem()
    x_hat, cov = _gaussian(problem)
    # The chains start at a deliberately wrong mass matrix and spread: the warm-up must adapt.
    result = _fit_result(problem, x_hat, 4.0 * cov)
    post = sample_posterior(problem, result, Posterior(chains=4, warmup=150, samples=250, chunk=200, seed=1),
                            progress=False)
    x = post.x.reshape(-1, 4)
    assert post.x.shape == (4, 250, 4) and np.all(np.isfinite(x))
    # Whitened draws z = L⁻¹(x − x̂) are N(0, I): mean within 0.15 and covariance within 0.2
    # (several Monte Carlo standard errors at ≥ 400 effective draws of the 1000).
    z = np.linalg.solve(np.linalg.cholesky(cov), (x - x_hat).T).T
    assert np.max(np.abs(z.mean(axis=0))) < 0.15
    assert np.max(np.abs(np.cov(z.T) - np.eye(4))) < 0.2
    for name in ("s0", "t0", "onset[c0]", "onset[c1]"):
        assert post.summary[name]["r_hat"] < 1.05 and post.summary[name]["ess_bulk"] > 400
    # The credible interval of s0 (a log-normal marginal) is exp(x̂0 ± 1.96 σ0), within MC error.
    lo, hi = post.intervals["s0"]
    sd = math.sqrt(cov[0, 0])
    assert abs(math.log(lo) - (x_hat[0] - 1.96 * sd)) < 0.25 * sd
    assert abs(math.log(hi) - (x_hat[0] + 1.96 * sd)) < 0.25 * sd
    assert post.divergences == 0 and post.failures == {}
    # Each batch is one vmapped gradient of the 4 chains; a chain's own count is at most one per batch.
    assert post.batches <= post.gradients <= 4 * post.batches and post.batches > 400


def test_failed_simulations_truncate_the_posterior_without_nan():
    # Runs fail (status 2, NaN areas) above the posterior mean of u0: half the mass is cut off.
    x_hat, cov = _gaussian(_linear_problem())
    problem = _linear_problem(fail_above=x_hat[0])
    start = x_hat.copy()
    start[0] -= math.sqrt(cov[0, 0])
    post = sample_posterior(problem, _fit_result(problem, start, cov),
                            Posterior(chains=4, warmup=100, samples=200, chunk=150, init_scale=0.3),
                            progress=False)
    u0 = post.x[..., 0]
    assert np.all(np.isfinite(post.x)) and np.all(u0 <= x_hat[0])
    assert sum(post.failures.values()) > 0
    # The marginal of u0 is N(x̂0, Σ00) truncated at x̂0 (the cut is on u0 alone).
    sd = math.sqrt(cov[0, 0])
    mean = truncnorm.mean(-np.inf, 0.0, loc=x_hat[0], scale=sd)
    assert abs(u0.mean() - mean) < 0.15 * sd


@pytest.mark.slow  # compiling the batched forward-mode gradient inside NUTS takes minutes on 2 cores
def test_smoke_run_on_a_coarse_discrete_problem_writes_arviz_outputs(tmp_path):
    import arviz as az

    t = np.arange(16.0, 50.0, 2.0)
    curve = Curve("c300", 300.0, t, np.clip(6.0 * (t - 20.0), 0.0, None))
    problem = FitProblem(CurveSet((curve,)), "discrete", ("s0",), config=Config(n_free=4, n_disk=4),
                         errors=ErrorModel(absolute=3.0, relative=0.05), t_end=40.0, dt=4.0)
    start = _fit_result(problem, problem.pack(problem.start, [20.0]), np.diag([0.05**2, 1.0]))
    post = sample_posterior(problem, dataclasses.replace(start, max_steps=None),
                            Posterior(chains=2, warmup=6, samples=4, chunk=5), progress=True)
    assert post.x.shape == (2, 4, 2) and np.all(np.isfinite(post.x))
    assert post.gradients > 0 and post.wall_time > 0 and post.seconds_per_batch > 0
    assert set(post.summary) == {"s0", "onset[c300]"}
    paths = save_posterior(post, tmp_path)
    data = az.from_netcdf(paths["netcdf"])
    assert data.posterior["s0"].shape == (2, 4) and data.posterior["onset"].shape == (2, 4, 1)
    assert np.all(np.asarray(data.posterior["s0"]) > 0)
    assert np.allclose(np.log(np.asarray(data.posterior["s0"])), post.x[..., 0])
    assert "diverging" in data.sample_stats and "lp" in data.sample_stats
    for k in ("trace", "pair", "summary"):
        assert (tmp_path / paths[k].split("/")[-1]).stat().st_size > 0


@pytest.mark.parametrize("gradient", ["forward", "reverse"])
def test_the_log_density_takes_sigma_at_the_model_with_its_log_term(gradient):
    """With a relative error the target is the error model's Gaussian likelihood with σ at the
    model's curve, −½Σ((A_model − A)/σ(A_model))² − Σ ln σ(A_model), and its gradient includes
    σ's dependence on x; not σ at the observations (which would bias the posterior low)."""
    from jaxspread.inference.posterior import log_density

    base = _linear_problem()
    errors = ErrorModel(absolute=1.0, relative=0.1)
    problem = LinearProblem(base.curves, "protrusive", ("s0", "t0"), start=base.start, errors=errors,
                            priors=base.priors, t_end=60.0, dt=2.0)
    t_grid = jnp.asarray(problem.grid(TRUE_X[2:]))
    logp = log_density(problem, problem.simulator(problem.config), t_grid, gradient)

    def reference(x, at_model=True):  # the linear model of `LinearProblem`, at the frames
        total = -0.5 * (x[1] / 0.5) ** 2  # the prior on t0: (ln t0 − ln 1)/0.5
        for k, c in enumerate(problem.curves):
            model = 5.0 + 3.0 * x[1] + (1.0 + 0.5 * x[0] + 0.2 * x[1]) * (k + 1) * (c.t - x[2 + k])
            sigma = errors.sigma(model if at_model else jnp.asarray(c.area))
            total = total - 0.5 * jnp.sum(((model - c.area) / sigma) ** 2) - jnp.sum(jnp.log(sigma))
        return total

    x = jnp.asarray(TRUE_X + np.array([0.05, -0.03, 0.4, -0.3]))
    assert float(logp(x)) == pytest.approx(float(reference(x)), rel=1e-10)
    assert abs(float(logp(x)) - float(reference(x, at_model=False))) > 1e-3
    assert np.allclose(np.asarray(jax.grad(logp)(x)), np.asarray(jax.grad(reference)(x)), rtol=1e-8, atol=1e-10)
