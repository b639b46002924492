"""Fitting machinery without simulations: interpolation, transforms, problem checks, solvers.

The solvers are checked on a nonlinear least-squares problem with a known answer (an
exponential rise fitted to noisy samples) against scipy's trust-region least squares.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import least_squares

from jaxspread.inference import Curve, CurveSet, ErrorModel, FitProblem, LevenbergMarquardt, OptaxSolver
from jaxspread.inference.problem import hermite_interpolate
from jaxspread import Params
from linear_stand_in import Linear


def test_hermite_interpolation_is_exact_for_quadratics_and_smooth():
    t = np.arange(0.0, 10.01, 0.5)
    y = 3.0 + 2.0 * t - 0.25 * t**2
    q = jnp.linspace(0.3, 9.2, 37)
    got = hermite_interpolate(0.0, 0.5, jnp.asarray(y), q)
    # Central-difference slopes are exact for quadratics, so the interior is exact.
    assert np.max(np.abs(np.asarray(got) - (3.0 + 2.0 * q - 0.25 * q**2))) < 1e-12
    # Outside the grid the end values are held; the derivative is finite everywhere.
    assert float(hermite_interpolate(0.0, 0.5, jnp.asarray(y), jnp.asarray(-3.0))) == pytest.approx(y[0])
    d = jax.vmap(jax.grad(lambda s: hermite_interpolate(0.0, 0.5, jnp.asarray(y), s)))(q)
    assert np.max(np.abs(np.asarray(d) - (2.0 - 0.5 * q))) < 1e-12


def _curves():
    t = np.arange(0.0, 40.0, 2.0)
    return CurveSet((Curve("a", 300.0, t, 2.0 * t), Curve("b", 3000.0, t[:12], 3.0 * t[:12])))


def test_transforms_round_trip_and_packing():
    problem = FitProblem(_curves(), "discrete", ("s0", "t0", "sigma_prot_max"),
                         bounds={"t0": (10.0, 200.0)})
    x = problem.pack(problem.start, [5.0, -3.0])
    assert x[0] == pytest.approx(np.log(0.8))
    assert problem.values(jnp.asarray(x)) == pytest.approx({"s0": 0.8, "t0": 66.0, "sigma_prot_max": 3529.0})
    assert np.allclose(problem.onsets(x), [5.0, -3.0])
    d = problem.value_jacobian(jnp.asarray(x))
    assert d[0] == pytest.approx(0.8) and d[2] == pytest.approx(3529.0)
    assert d[1] == pytest.approx((66.0 - 10.0) * (200.0 - 66.0) / 190.0)


def test_receptor_density_is_fittable_in_the_receptor_limited_variant():
    # ρ_R is the project's own parameter of that variant (docs/model.md §5): free like any other.
    problem = FitProblem(_curves(), "discrete-receptor", ("receptor_density", "s0"))
    x = problem.pack(problem.start, [0.0, 0.0])
    assert problem.values(jnp.asarray(x)) == pytest.approx({"receptor_density": 1000.0, "s0": 0.8})


@pytest.mark.parametrize("kwargs, message", [
    (dict(free=("rho_l",)), "ligand density"),
    (dict(free=("nope",)), "unknown parameter 'nope'"),
    (dict(free=()), "nothing to fit"),
    (dict(free=("s0", "s0")), "repeated"),
    (dict(free=("s0",), bounds={"t0": (1.0, 2.0)}), "not free"),
    (dict(free=("s0",), bounds={"s0": (1.0, 2.0)}), "outside its bounds"),
    (dict(free=("s0",), priors={"s0": (-1.0, 0.1)}), "positive value"),
    (dict(free=("sigma_o",), start=Params(sigma_o=0.0)), "must be > 0"),
])
def test_problem_rejects_bad_settings(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FitProblem(_curves(), "discrete", **kwargs)


def test_site_shifts_only_for_discrete_models():
    with pytest.raises(ValueError, match="shifts applies to the discrete models"):
        FitProblem(_curves(), "protrusive", ("s0",), shifts=4)
    assert FitProblem(_curves(), "discrete", ("s0",), shifts=4).shifts == 4


def test_residuals_mask_padding_and_append_priors():
    problem = FitProblem(_curves(), "protrusive", ("s0",), priors={"s0": (0.5, 0.2)})
    t_grid = jnp.asarray(problem.grid([0.0, 0.0]))
    a = jnp.stack([2.0 * t_grid, 3.0 * t_grid])  # the data exactly, at zero onsets
    x = jnp.asarray(problem.pack(problem.start, [0.0, 0.0]))
    r = np.asarray(problem.residuals(x, a, t_grid))
    mask = problem.data_mask()
    assert r.size == mask.size == 2 * 20 + 1
    assert np.max(np.abs(r[mask])) < 1e-12 and np.all(r[:-1][~mask[:-1]] == 0.0)
    assert r[-1] == pytest.approx(np.log(0.8 / 0.5) / 0.2)
    # A 2 s onset shifts the model: residuals of the linear curves become −slope·2/σ, σ at the
    # model's curve (the data less 4 µm²).
    r2 = np.asarray(problem.residuals(x.at[1].set(2.0), a, t_grid))
    sigma = np.asarray(problem.errors.sigma(jnp.asarray(_curves().curves[0].area - 4.0)))
    assert np.allclose(r2[1:20], (-4.0 / sigma)[1:], atol=1e-12)


class Rise:
    """Residuals of A(1 − exp(−t/T)) against noisy samples, weighted by the noise's σ as the
    fit's residuals are (the solvers' convergence gate is in χ² units), x = (ln A, ln T)."""

    def __init__(self, noise=0.05, n=40):
        rng = np.random.default_rng(0)
        self.t = np.linspace(0.0, 10.0, n)
        self.y = 5.0 * (1 - np.exp(-self.t / 2.0)) + noise * rng.standard_normal(self.t.size)
        self.f = jax.jit(lambda x: (jnp.exp(x[0]) * (1 - jnp.exp(-self.t / jnp.exp(x[1]))) - self.y) / noise)

    def residuals(self, x):
        return np.asarray(self.f(jnp.asarray(x)))

    def residuals_and_jacobian(self, x):
        return self.residuals(x), np.asarray(jax.jacfwd(self.f)(jnp.asarray(x)))

    def cost(self, x):
        r = self.residuals(x)
        return 0.5 * float(r @ r)

    def traceable_cost(self):
        return lambda x: 0.5 * jnp.sum(self.f(x) ** 2)

    def cost_and_gradient(self, x):
        return jax.value_and_grad(lambda y: 0.5 * jnp.sum(self.f(y) ** 2))(jnp.asarray(x))


@pytest.mark.parametrize("solver", [LevenbergMarquardt(), OptaxSolver(learning_rate=0.05, max_iter=400)],
                         ids=["lm", "optax"])
def test_solvers_match_scipy_least_squares(solver):
    problem = Rise()
    x0 = np.log([2.0, 5.0])
    ref = least_squares(problem.residuals, x0, jac=lambda x: problem.residuals_and_jacobian(x)[1],
                        xtol=1e-14, ftol=1e-14, gtol=1e-14)
    x, info = solver.run(problem, x0, progress=False)
    assert info["converged"], info["message"]
    # Converged means within a small fraction of a standard error of the optimum.
    r, J = problem.residuals_and_jacobian(ref.x)
    se = np.sqrt(np.diag(float(r @ r) / (r.size - 2) * np.linalg.inv(J.T @ J)))
    assert np.max(np.abs(x - ref.x) / se) < 0.01


def test_levenberg_marquardt_reports_a_stall_not_convergence():
    """A kink at the start (|x| − style loss) stops every damped step while the Gauss–Newton model,
    fed a gradient that is not small, predicts a large decrease: "stalled", never "converged"."""

    class Kinked:
        def residuals(self, x):
            return np.array([1.0 + 3.0 * abs(x[0])] * 2 + [0.0] * 10)

        def residuals_and_jacobian(self, x):
            return self.residuals(x), np.array([[3.0], [3.0]] + [[0.0]] * 10)

    x, info = LevenbergMarquardt().run(Kinked(), np.zeros(1), progress=False)
    assert info["outcome"] == "stalled" and not info["converged"]
    assert info["message"].startswith("stalled: no step lowers the loss")


def test_levenberg_marquardt_does_not_simulate_steps_damped_below_ftol():
    """At the kink every step is rejected; after the first, a step whose linear-model decrease is
    below ftol·cost would end the run by `ftol` even if accepted, so it is not evaluated. With
    r = (1 + 3|x|)·(1, 1), g = 6, H = 18 and Marquardt's scale 18, the step at damping λ is
    −1/(3(1 + λ)) and its model decrease 2/(1 + λ) − 1/(1 + λ)²; ftol = 0.1 of the cost 1."""

    class Kinked:
        calls = 0

        def residuals(self, x):
            self.calls += 1
            return np.array([1.0 + 3.0 * abs(x[0])] * 2)

        def residuals_and_jacobian(self, x):
            return np.array([1.0 + 3.0 * abs(x[0])] * 2), np.array([[3.0], [3.0]])

    lams = 1e-3 * 4.0 ** np.arange(12)
    model = 2.0 / (1 + lams) - 1.0 / (1 + lams) ** 2
    expected = 1 + int(np.sum(model[1:] > 0.1))  # the first step always, then those above ftol·cost
    assert 1 < expected < 12
    objective = Kinked()
    x, info = LevenbergMarquardt(ftol=0.1).run(objective, np.zeros(1), progress=False)
    assert objective.calls == expected and info["outcome"] == "stalled"
    assert "damped further" in info["message"]


def test_levenberg_marquardt_resumes_exactly():
    problem = Rise()
    x0 = np.log([2.0, 5.0])
    states = []
    full, _ = LevenbergMarquardt().run(problem, x0, callback=states.append, progress=False)
    resumed, info = LevenbergMarquardt().run(problem, x0, state=states[1], progress=False)
    assert np.array_equal(full, resumed)
    assert info["iterations"] == len(states)


def test_jacobian_entries_of_a_failed_perturbed_run_come_from_the_other_side(capsys):
    """A simulation that fails at x + h (NaN in its entries) is replaced by the difference at x − h
    (forward differences; central ones average the sides that did not fail, as the covariance's)."""
    from jaxspread.inference.objective import Objective
    from jaxspread.inference.problem import FiniteDifferences

    problem = FitProblem(_curves(), "discrete", ("s0", "t0"), jacobian=FiniteDifferences(step=0.03, central=False))
    objective = Objective(problem, [0.0] * problem.n_curves, 100)
    n, p = 6, problem.n_free + problem.n_curves
    forward, backward = np.arange(n * p, dtype=float).reshape(n, p), -np.ones((n, p))
    forward[2:4, 0] = np.nan  # the run at s0 + h failed for the points of one density
    steps = []

    def fake_jacobian(x, h):
        steps.append(float(h))
        objective.status = np.array([0, 2]) if float(h) > 0 else np.array([0, 0])
        return np.zeros(n), (forward if float(h) > 0 else backward)

    objective.jacobian_at = fake_jacobian
    _, J = objective.residuals_and_jacobian(np.zeros(p))
    assert steps == [0.03, -0.03]
    assert np.array_equal(J[2:4, 0], [-1.0, -1.0])
    assert np.array_equal(np.delete(J, [2, 3], axis=0), np.delete(forward, [2, 3], axis=0))
    assert "(status 2): 2 Jacobian entries from the other side, 0 still missing" in capsys.readouterr().out
    # The covariance averages ±h; where one side failed, the other side's difference is used.
    steps.clear()
    _, J = objective.residuals_and_jacobian(np.zeros(p), covariance=True)
    assert steps == [0.1, -0.1]
    assert np.array_equal(J[2:4, 0], [-1.0, -1.0]) and J[0, 1] == 0.5 * (forward[0, 1] - 1.0)
    # Failing on both sides leaves NaN, and Levenberg–Marquardt stops and says why.
    backward[2, 0] = np.nan
    _, J = objective.residuals_and_jacobian(np.zeros(p))
    assert np.isnan(J[2, 0]) and np.isfinite(np.delete(J, 2, axis=0)).all()
    x, info = LevenbergMarquardt().run(objective, np.zeros(p), progress=False)
    assert info["iterations"] == 0 and "non-finite Jacobian" in info["message"]


def test_profile_path_is_the_minimum_over_the_other_unknowns():
    """Profile of ln T in the exponential rise: each point is a 1-parameter least-squares fit."""
    from jaxspread.inference.intervals import Pinned, crossing, profile_path

    problem = Rise()
    best, _ = LevenbergMarquardt().run(problem, np.log([2.0, 5.0]), progress=False)
    r, J = problem.residuals_and_jacobian(best)
    s2 = float(r @ r) / (r.size - 2)
    se = np.sqrt(s2 * np.linalg.inv(J.T @ J)[1, 1])
    grid = best[1] + se * np.linspace(-3.0, 3.0, 25)
    reported = []
    # A tight tolerance: this checks the path, to the precision of scipy's reference fits.
    costs, optima = profile_path(problem, best, 1, grid, LevenbergMarquardt(chi2_tol=1e-10),
                                 report=lambda i, c: reported.append(i))
    assert reported == list(range(12, 25)) + list(range(11, -1, -1))  # outwards from the best
    for g, c, x in zip(grid, costs, optima):
        ref = least_squares(lambda a: problem.residuals([a[0], g]), [best[0]], xtol=1e-14, ftol=1e-14)
        assert x[1] == g and x[0] == pytest.approx(ref.x[0], abs=1e-6)
        assert c == pytest.approx(ref.cost, rel=1e-9)
    # The pinned objective also serves the gradient solver (its gradient and traced cost).
    y, _ = OptaxSolver(learning_rate=0.05, max_iter=400).run(Pinned(problem, 1, grid[20]), best[:1], progress=False)
    assert y[0] == pytest.approx(optima[20][0], abs=1e-5)
    assert int(np.argmin(costs)) == 12 and np.all(np.diff(costs[12:]) > 0) and np.all(np.diff(costs[:13]) < 0)
    # Near a quadratic minimum the Δχ² = 3.84 interval is ±1.96 Gauss–Newton standard errors.
    lo, hi = crossing(grid, 2.0 * (costs - costs.min()) / s2, 3.84)
    assert lo == pytest.approx(best[1] - 1.96 * se, abs=0.05 * se)
    assert hi == pytest.approx(best[1] + 1.96 * se, abs=0.05 * se)


@pytest.mark.parametrize("index", [0, 1])
def test_located_profile_ends_match_a_dense_profile_of_a_nonlinear_problem(index):
    """`locate_end` (secant steps on √Δχ² from the Gauss–Newton prediction) against the crossing of
    a dense profile (61 re-fits over ±3 SE) of a noisy exponential rise of 12 points, whose
    profiles are not parabolas (ends 0.1–0.5 SE from the Gauss–Newton ±1.96 SE): the same ends
    to 2 % of a standard error, from at most 3 re-fits per end."""
    from jaxspread.inference.intervals import crossing, locate_end, profile_path

    problem = Rise(noise=1.0, n=12)
    solver = LevenbergMarquardt(chi2_tol=1e-10)
    best, _ = solver.run(problem, np.log([2.0, 5.0]), progress=False)
    r, J = problem.residuals_and_jacobian(best)
    s2, loss = float(r @ r) / (r.size - 2), 0.5 * float(r @ r)
    cov = s2 * np.linalg.inv(J.T @ J)
    se = float(np.sqrt(cov[index, index]))
    grid = best[index] + se * np.linspace(-3.0, 3.0, 61)
    costs, _ = profile_path(problem, best, index, grid, solver)
    dense = crossing(grid, 2.0 * (costs - loss) / s2, 3.84)
    direction = cov[:, index] / cov[index, index]
    for side, expected in ((-1.0, dense[0]), (1.0, dense[1])):
        points, end, reason = locate_end(problem, best, loss, s2, {index: 1.0}, side, best[index] + side * 50.0,
                                         se, solver, direction)
        assert reason == "closed" and len(points) <= 3
        assert end == pytest.approx(expected, abs=0.02 * se)


Z95 = np.sqrt(3.84)  # Δχ² = 3.84 on an exact parabola


def test_profile_intervals_of_a_linear_problem_are_the_gauss_newton_ones():
    """The adaptive profiles on exact parabolas: ±1.96 standard errors, for a parameter and for a
    combination aᵀu (its variance aᵀΣa); each point is the conditional least-squares optimum."""
    from jaxspread.inference.intervals import Profiles

    problem = FitProblem(_curves(), "discrete", ("s0", "sigma_prot_max"))
    linear = Linear(problem)
    result = linear.result(problem)
    box = (np.full(2, -50.0), np.full(2, 50.0))
    out = Profiles().attach(problem, result, linear, box)
    cov_u = result.covariance_x[:2, :2]
    for i, name in enumerate(problem.free):
        se_u = np.sqrt(cov_u[i, i])
        lo, hi = np.log(out.intervals[name])
        assert lo == pytest.approx(result.x[i] - Z95 * se_u, abs=1e-6 * se_u)
        assert hi == pytest.approx(result.x[i] + Z95 * se_u, abs=1e-6 * se_u)
        assert out.intervals_open[name] == (False, False)
        prof = out.profiles[name]
        z = (np.log(prof["values"]) - result.x[i]) / se_u
        assert np.allclose(prof["delta_chi2"], z**2, atol=1e-6) and len(z) >= 3  # the optimum and both ends
    assert out.std_error_flags == ()  # on a parabola the two agree
    combo = out.combinations["s0*sigma_prot_max"]
    se_c = np.sqrt(cov_u.sum())
    c_best = result.x[0] + result.x[1]
    assert combo["value"] == pytest.approx(np.exp(c_best))
    assert np.log(combo["interval"]) == pytest.approx([c_best - Z95 * se_c, c_best + Z95 * se_c], abs=1e-6 * se_c)
    # The re-fits are the conditional optima: with s0 pinned, the rest solve the reduced problem.
    prof = Profiles().profile(problem, result, linear, box, "s0")
    A, B = np.delete(linear.M, 0, axis=1), linear.M[:, 0]
    for v, fitted in zip(prof.values, prof.fits):
        y = np.linalg.lstsq(A, linear.b - B * np.log(v), rcond=None)[0]
        assert fitted["s0"] == pytest.approx(v) and fitted["sigma_prot_max"] == pytest.approx(np.exp(y[0]), rel=1e-6)


def test_profile_ends_open_at_the_search_box_and_where_the_simulation_fails():
    from jaxspread.inference.intervals import Profiles

    problem = FitProblem(_curves(), "discrete", ("s0", "t0"))
    linear = Linear(problem)
    result = linear.result(problem)
    se_u = np.sqrt(result.covariance_x[1, 1])
    x1 = result.x[1]
    # A box that ends 1 SE above the optimum: the upper end is open, at the box.
    box = (np.full(2, -50.0), np.array([50.0, x1 + 1.0 * se_u]))
    prof = Profiles().profile(problem, result, linear, box, "t0")
    assert prof.open == (False, True) and np.log(prof.interval[1]) == pytest.approx(x1 + se_u)
    assert np.log(prof.interval[0]) == pytest.approx(x1 - Z95 * se_u, abs=1e-6 * se_u)
    out = Profiles(combinations=False).attach(problem, result, linear, box)
    assert out.intervals_open["t0"] == (False, True) and "t0" in out.std_error_flags
    # Runs fail beyond +1.2 SE: that side ends open at the last point that ran.
    linear.fail_above = (1, x1 + 1.2 * se_u)
    prof = Profiles().profile(problem, result, linear, (np.full(2, -50.0), np.full(2, 50.0)), "t0")
    assert prof.open == (False, True) and np.log(prof.interval[1]) <= x1 + 1.2 * se_u
    with pytest.raises(ValueError, match="not a fitted parameter"):
        from jaxspread.inference import profile_likelihood

        profile_likelihood(problem, result, "sigma_prot_max")


def test_frames_with_their_own_sigma_are_weighted_by_it():
    # Curve a gives σ for its first two frames (the rest, and curve b, use the error model).
    t = np.arange(0.0, 40.0, 2.0)
    own = np.full(t.size, np.nan)
    own[:2] = [0.5, 7.0]
    curves = CurveSet((Curve("a", 300.0, t, 2.0 * t, sigma=own), Curve("b", 3000.0, t[:12], 3.0 * t[:12])))
    problem = FitProblem(curves, "protrusive", ("s0",), errors=ErrorModel(absolute=1.5, relative=0.1))
    t_grid = jnp.asarray(problem.grid([0.0, 0.0]))
    a = jnp.stack([2.0 * t_grid + 1.0, 3.0 * t_grid + 1.0])  # 1 µm² above the data
    x = jnp.asarray(problem.pack(problem.start, [0.0, 0.0]))
    r = np.asarray(problem.residuals(x, a, t_grid))[problem.data_mask()]
    # the error model at the model's curve, the frames' own σ as given (absolute: not reweighted)
    modelled = np.sqrt(1.5**2 + (0.1 * (curves.curves[0].area + 1.0)) ** 2)
    expected = np.where(np.isnan(own), modelled, own)
    assert np.allclose(problem.area_sigma(curves.curves[0], curves.curves[0].area + 1.0), expected, rtol=1e-14)
    assert np.allclose(r[:20], 1.0 / expected, rtol=1e-12)
    sigma = problem.model_sigma(jnp.zeros(2), a, t_grid)
    assert np.allclose(problem.data_sigma(sigma)[:20], expected, rtol=1e-12)
    assert np.allclose(r[20:], 1.0 / np.sqrt(1.5**2 + (0.1 * (3.0 * t[:12] + 1.0)) ** 2), rtol=1e-12)
    # at the observations (the pilot weights of a fit's search): the error model at the data
    observed = np.where(np.isnan(own), np.sqrt(1.5**2 + (0.1 * curves.curves[0].area) ** 2), own)
    assert np.allclose(problem.area_sigma(curves.curves[0]), observed, rtol=1e-14)
    assert np.allclose(problem.data_sigma()[:20], observed, rtol=1e-14)


def test_the_weights_are_sigma_at_the_model_held_fixed():
    """σ = a ⊕ b·A is evaluated at the model's curve, not at the observed A (σ at the data gives
    an observation below the curve more weight than one above it: a fit biased low by ≈ 2b²),
    and it enters as data: the residuals' derivative is that of A_model alone."""
    errors = ErrorModel(absolute=1.5, relative=0.1)
    problem = FitProblem(_curves(), "protrusive", ("s0",), errors=errors)
    t_grid = jnp.asarray(problem.grid([0.0, 0.0]))
    a = jnp.stack([2.0 * t_grid + 5.0, 3.0 * t_grid + 5.0])  # 5 µm² above the data
    x = jnp.asarray(problem.pack(problem.start, [0.0, 0.0]))
    mask = problem.data_mask()
    area = np.concatenate([c.area for c in _curves()])
    at_model = np.sqrt(1.5**2 + (0.1 * (area + 5.0)) ** 2)
    r = np.asarray(problem.residuals(x, a, t_grid))[mask]
    assert np.allclose(r, 5.0 / at_model, rtol=1e-12)
    assert not np.allclose(r, 5.0 / np.sqrt(1.5**2 + (0.1 * area) ** 2), rtol=1e-3)
    sigma = problem.model_sigma(jnp.zeros(2), a, t_grid)
    assert sigma.shape == problem.curve_residuals(jnp.zeros(2), a, t_grid).shape
    assert np.allclose(np.asarray(sigma).ravel()[mask], at_model, rtol=1e-12)
    assert np.all(np.asarray(sigma).ravel()[~mask] == 1.0)  # padding: finite, unused
    # weights given are used as they are; their derivative is not taken
    pilot = problem.observed_sigma()
    r_pilot = np.asarray(problem.residuals(x, a, t_grid, jnp.asarray(pilot)))[mask]
    assert np.allclose(r_pilot, 5.0 / np.sqrt(1.5**2 + (0.1 * area) ** 2), rtol=1e-12)
    for weights in (None, sigma):
        tangent = jax.jvp(lambda a_: problem.residuals(x, a_, t_grid, weights), (a,), (jnp.ones_like(a),))[1]
        assert np.allclose(np.asarray(tangent)[mask], 1.0 / at_model, rtol=1e-12)
    # reweighting is needed only where σ has a relative part on a frame without its own σ
    assert problem.reweighted
    assert not FitProblem(_curves(), "protrusive", ("s0",), errors=ErrorModel(1.5, 0.0)).reweighted
    own = CurveSet(tuple(Curve(c.cell_id, c.density, c.t, c.area, sigma=np.full(c.t.size, 2.0)) for c in _curves()))
    assert not FitProblem(own, "protrusive", ("s0",), errors=errors).reweighted


def test_a_central_jacobian_runs_its_perturbed_sets_only_and_the_covariance_reuses_the_last(monkeypatch):
    """Each central-difference Jacobian runs 2 batches of the p perturbed sets (the base point
    cancels from the difference; it is the solver's last accepted trial, remembered), and the
    covariance Jacobian at the solver's optimum (the same ±10 % steps) runs nothing: every
    simulated set is counted at the compiled program's call."""
    import jaxspread.inference.problem as problem_module
    from jaxspread.inference.example import ClosedForm, closed_form_area
    from jaxspread.inference.fitter import prepare

    monkeypatch.setattr(problem_module, "make_simulator", lambda model, config, **options: ClosedForm)
    t = np.arange(0.0, 80.0, 2.0)
    data = CurveSet(tuple(Curve(f"c{int(rho)}", rho, t + 5.0, np.asarray(closed_form_area(0.7, 3200.0, rho, t)))
                          for rho in (300.0, 3000.0)))
    problem = FitProblem(data, "protrusive", ("s0", "sigma_prot_max"), start=Params(s0=0.8, sigma_prot_max=3500.0))
    objective = prepare(problem)
    runs = []
    program = objective.program

    def counted(name, build, grow=True, reverse=False):
        call = program(name, build, grow, reverse)
        return lambda *args: (runs.append(int(np.shape(args[0])[0])), call(*args))[1]

    objective.program = counted
    x0 = problem.pack(problem.start, [4.0, 4.0])
    trials = []
    many = objective.residuals_many
    objective.residuals_many = lambda X: (trials.append(len(np.atleast_2d(X))), many(X))[1]
    x, info = LevenbergMarquardt().run(objective, x0, progress=False)
    assert info["outcome"] == "converged", info["message"]
    p = problem.n_free
    jacobians = info["iterations"] + 1
    assert objective.batch == p and runs.count(p) == 2 * jacobians
    assert runs.count(1) == 1 + sum(trials)  # the start's base point, then one run per trial step
    n_runs = len(runs)
    r, J = objective.covariance_jacobian(x)
    assert len(runs) == n_runs and np.array_equal(J, info["jacobian"]) and np.array_equal(r, info["residuals"])


def test_a_coarse_screen_runs_at_its_resolution_and_the_polish_at_the_fit_s(monkeypatch):
    """`MultiStart.screen_n_free`: the screen's simulators are built at that many elements (the
    disk at half, at least 4), every later one at the problem's own `Config`; the fit's compile
    and run seconds count both objectives' programs. Bad values are refused."""
    import jaxspread.inference.problem as problem_module
    from jaxspread import Config
    from jaxspread.inference import MultiStart, fit
    from jaxspread.inference.example import ClosedForm, closed_form_area

    built = []

    def simulator(model, config, **options):
        built.append((config.n_free, config.n_disk))
        return ClosedForm

    monkeypatch.setattr(problem_module, "make_simulator", simulator)
    t = np.arange(0.0, 80.0, 2.0)
    data = CurveSet(tuple(Curve(f"c{int(rho)}", rho, t + 5.0, np.asarray(closed_form_area(0.7, 3200.0, rho, t)))
                          for rho in (300.0, 3000.0)))
    problem = FitProblem(data, "protrusive", ("s0", "sigma_prot_max"), start=Params(s0=0.8, sigma_prot_max=3500.0),
                         config=Config(n_free=16, n_disk=8))
    result = fit(problem, search=MultiStart(starts=4, polish=1, screen_n_free=9), intervals=None, progress=False)
    assert built[0] == (9, 4) and len(built) > 1 and set(built[1:]) == {(16, 8)}, built
    assert result.values["s0"] == pytest.approx(0.7, rel=1e-3)
    assert result.compile_seconds > 0 and result.run_seconds > 0
    for bad in (3, 129, 8.5):
        with pytest.raises(ValueError, match="screen_n_free"):
            MultiStart(screen_n_free=bad)
