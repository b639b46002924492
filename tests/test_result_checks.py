"""The fitting layer's results check themselves (issue 26): each case below once printed a
confident result that was wrong, and each test failed on the code before its fix.

Stand-ins keep them fast: objectives with analytic residuals (r = Mx − b: every profile an
exact parabola, whose interval is x̂ ± 1.96 SE from least squares), solver stubs that stop
early, the closed-form simulator `jaxspread.inference.example.ClosedForm`, and NUTS on a problem linear in
its unknowns.
"""

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.optimize import OptimizeResult, least_squares

import jaxspread.inference.problem as problem_module
from jaxspread.inference import (Curve, CurveSet, ErrorModel, FitProblem, LevenbergMarquardt, MultiStart, fit,
                                 write_curves)
from jaxspread.app.fit_cli import exit_status, format_result
from jaxspread.inference.fitter import _result, load_result
from jaxspread.inference.objective import Objective
from jaxspread.inference.intervals import Profiles
from jaxspread.inference.solvers import predicted_chi2
from jaxspread import Params
from linear_stand_in import Linear

Z95 = math.sqrt(3.84)


def _curves():
    t = np.arange(0.0, 40.0, 2.0)  # two curves of 20 points each: no padded residuals
    return CurveSet((Curve("a", 300.0, t, 2.0 * t), Curve("b", 3000.0, t, 3.0 * t)))


def _problem(free=("s0", "sigma_prot_max")):
    return FitProblem(_curves(), "discrete", free)


BOX = (np.full(2, -50.0), np.full(2, 50.0))


class Stalls:
    """A solver stub: one heavily damped Levenberg–Marquardt iteration, reported as a stall."""

    def run(self, objective, x0, state=None, callback=None, progress=True):
        x, info = LevenbergMarquardt(max_iter=1, damping=1e3).run(objective, x0, progress=False)
        return x, {**info, "outcome": "stalled", "converged": False, "message": "stalled (stub)"}


# --- 1. profile re-fits that did not converge ---------------------------------------------------

def test_unconverged_profile_refits_are_continued_to_the_exact_profile():
    """Re-fits of one heavily damped iteration stop far from the conditional optimum (too high a
    loss: Δχ² overstated, the interval 7 % SE too narrow); continued, they give x̂ ± 1.96 SE to
    within what convergence means (Δχ² within 0.1: an end within 0.1/(2·1.96) ≈ 2.6 % SE)."""
    problem = _problem()
    linear = Linear(problem)
    # Without a covariance the re-fits start from their neighbour (no conditional-mean guess,
    # which is exact for a linear problem and would leave the solver nothing to do).
    result = dataclasses.replace(linear.result(problem), covariance_x=None)
    slow = LevenbergMarquardt(max_iter=1, damping=1e3, ftol=0.0, xtol=0.0)  # runs out of iterations
    out = Profiles(solver=slow, combinations=False).attach(problem, result, linear, BOX)
    for i, name in enumerate(problem.free):
        se = linear.se(i)
        assert np.log(out.intervals[name]) == pytest.approx([result.x[i] - Z95 * se, result.x[i] + Z95 * se],
                                                           abs=0.03 * se)
        assert out.interval_ends[name] == ("closed", "closed")
    assert out.checks == {} and exit_status(out) == 0


def test_on_a_rough_loss_refits_are_not_continued():
    """Where the roughness check failed, a re-fit that ran out of iterations is not continued
    (its gate lies below the loss's jumps): the same re-fits as above then leave every end
    unconverged, and the check says why."""
    problem = _problem()
    linear = Linear(problem)
    result = dataclasses.replace(linear.result(problem), covariance_x=None,
                                 checks={"loss_roughness": "the loss is rough at the optimum (stand-in)"})
    slow = LevenbergMarquardt(max_iter=1, damping=1e3, ftol=0.0, xtol=0.0)
    out = Profiles(solver=slow, combinations=False).attach(problem, result, linear, BOX)
    for name in problem.free:
        assert out.interval_ends[name] == ("unconverged", "unconverged")
    assert "the re-fits are not continued" in out.checks["intervals"]
    assert "loss_roughness" in out.checks and exit_status(out) == 4


class Off:
    """A solver stub that stops beside the re-fit's optimum (`offset` off in fit units), as a stall."""

    def __init__(self, offset=0.05):
        self.calls, self.offset = 0, offset

    def run(self, objective, x0, state=None, callback=None, progress=True):
        self.calls += 1
        y = np.asarray(x0, float) + self.offset
        r, J = objective.residuals_and_jacobian(y)
        return y, {"outcome": "stalled", "converged": False, "message": "stalled (stub)", "residuals": r,
                   "jacobian": J, "iterations": 1, "history": []}


@pytest.mark.parametrize("rough", [False, True])
def test_on_a_rough_loss_an_end_located_at_an_unconverged_refit_is_not_walked_again(rough):
    """With the Gauss–Newton covariance each end is first located (`locate_end`); its re-fit
    stalls above the level. On a smooth loss the side is then walked (more re-fits); on a rough
    one the side ends there, unconverged, one re-fit per end."""
    problem = _problem()
    linear = Linear(problem)
    result = linear.result(problem)
    if rough:
        result = dataclasses.replace(result, checks={"loss_roughness": "rough (stand-in)"})
    solver = Off()
    out = Profiles(solver=solver, combinations=False).attach(problem, result, linear, BOX)
    for i, name in enumerate(problem.free):
        assert out.interval_ends[name] == ("unconverged", "unconverged")
        lo, hi = np.log(out.intervals[name])
        assert lo < result.x[i] < hi
    assert (solver.calls == 2 * problem.n_free) if rough else (solver.calls > 2 * problem.n_free)


def test_on_a_rough_loss_the_secant_goes_on_from_an_unconverged_point_below_the_level():
    """A covariance 4× too small puts the first point at 0.98 SE, below the level: its loss bounds
    the profile from above, so the end lies further out, and the secant goes on from it. The
    re-fits stop 0.01 off their optimum (unconverged; their Δχ² too high, the ends a little
    inside x̂ ± 1.96 SE): each end is found beyond the first point, from at most three re-fits,
    and marked unconverged."""
    problem = _problem()
    linear = Linear(problem)
    result = linear.result(problem)
    result = dataclasses.replace(result, covariance_x=result.covariance_x / 4.0,
                                 checks={"loss_roughness": "rough (stand-in)"})
    solver = Off(0.01)
    out = Profiles(solver=solver, combinations=False).attach(problem, result, linear, BOX)
    for i, name in enumerate(problem.free):
        se = linear.se(i)
        lo, hi = np.log(out.intervals[name])
        assert 1.2 * se < result.x[i] - lo <= Z95 * se and 1.2 * se < hi - result.x[i] <= Z95 * se, (lo, hi, se)
        assert out.interval_ends[name] == ("unconverged", "unconverged")
    assert solver.calls <= 3 * 2 * problem.n_free


class Counts:
    """A solver stub that counts its runs and stops where it starts."""

    def __init__(self):
        self.calls = 0

    def run(self, objective, x0, state=None, callback=None, progress=True):
        self.calls += 1
        r, J = objective.residuals_and_jacobian(np.asarray(x0, float))
        return np.asarray(x0, float), {"outcome": "stalled", "converged": False, "message": "stub",
                                       "residuals": r, "jacobian": J, "iterations": 0, "history": []}


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_on_a_loss_rougher_than_the_level_the_intervals_are_the_trend_s_gauss_newton_ones(scale, tmp_path):
    """A roughness of `scale`·s² (Δχ² units): at 0.5 the profiles run (re-fits), at 2.0, above
    `Profiles.max_roughness` = 1, none runs and each interval is x̂ ± 1.96 SE of least squares
    (computed here from M, not by the code under test), its ends "rough", the check saying why;
    the combination's SE is √(aᵀΣa) with a = (1, 1)."""
    problem = _problem()
    linear = Linear(problem)
    result = linear.result(problem)
    s2 = result.residual_variance
    result = dataclasses.replace(result, roughness={"s0": scale * s2, "sigma_prot_max": 0.1},
                                 checks={"loss_roughness": "rough (stand-in)"})
    solver = Counts()
    out = Profiles(solver=solver).attach(problem, result, linear, BOX)
    if scale < 1.0:
        assert solver.calls > 0 and out.profiles and "rough" not in out.interval_ends["s0"]
        return
    assert solver.calls == 0 and out.profiles == {} and out.lower_point is None
    for i, name in enumerate(problem.free):
        se = linear.se(i)
        assert np.log(out.intervals[name]) == pytest.approx([result.x[i] - Z95 * se, result.x[i] + Z95 * se],
                                                           rel=1e-9)
        assert out.interval_ends[name] == ("rough", "rough")
    cov = s2 * np.linalg.inv(linear.M.T @ linear.M)
    se_c = math.sqrt(cov[0, 0] + 2 * cov[0, 1] + cov[1, 1])
    combo = out.combinations["s0*sigma_prot_max"]
    assert np.log(combo["interval"]) == pytest.approx(result.x[0] + result.x[1] + Z95 * np.array([-se_c, se_c]),
                                                      rel=1e-9)
    assert combo["ends"] == ["rough", "rough"]
    assert "too rough for profiles" in out.checks["intervals"] and "loss_roughness" in out.checks
    table = format_result(out)
    assert "Gauss–Newton" in table and "(g)" in table and exit_status(out) == 4
    (tmp_path / "fit.json").write_text(json.dumps(out.to_json()))
    saved = load_result(tmp_path / "fit.json")
    assert saved.interval_ends["s0"] == ("rough", "rough") and saved.profiles == {}


def test_an_end_that_rests_on_an_unconverged_refit_is_not_established():
    problem = _problem()
    linear = Linear(problem)
    result = dataclasses.replace(linear.result(problem), covariance_x=None)  # re-fits start off their optimum
    out = Profiles(solver=Stalls(), combinations=False).attach(problem, result, linear, BOX)
    for name in problem.free:
        assert out.interval_ends[name] == ("unconverged", "unconverged")
        assert out.to_json()["interval_ends"][name] == ["unconverged", "unconverged"]
    assert "intervals" in out.checks and "not established" in out.checks["intervals"]
    table = format_result(out)
    assert "not established" in table and "(u)" in table
    assert exit_status(out) == 4


def test_a_parameter_left_out_of_the_profiles_is_tabled_without_an_interval():
    problem = _problem()
    linear = Linear(problem)
    out = Profiles(names=("s0",), combinations=False).attach(problem, linear.result(problem), linear, BOX)
    assert set(out.intervals) == {"s0"}
    rows = format_result(out).splitlines()
    row = next(r for r in rows if r.split()[0] == "sigma_prot_max")
    assert "not computed" in row and "[" in next(r for r in rows if r.split()[0] == "s0")


# --- 2. why an end is open ----------------------------------------------------------------------

def test_open_ends_say_why_they_are_open():
    problem = _problem()
    linear = Linear(problem)
    result = linear.result(problem)
    x1, se = result.x[1], linear.se(1)
    # The box 1 SE above the optimum: open to the bound, a legitimate (one-sided) result.
    box = (np.full(2, -50.0), np.array([50.0, x1 + se]))
    out = Profiles(combinations=False).attach(problem, result, linear, box)
    assert out.interval_ends["sigma_prot_max"] == ("closed", "bound")
    assert out.intervals_open["sigma_prot_max"] == (False, True) and "intervals" not in out.checks
    assert ">" in format_result(out).splitlines()[2]
    # Runs fail beyond +1.2 SE: the re-fits failed there.
    linear.fail_above = (1, x1 + 1.2 * se)
    out = Profiles(combinations=False).attach(problem, result, linear, BOX)
    assert out.interval_ends["sigma_prot_max"] == ("closed", "failed") and "intervals" in out.checks
    assert "(f)" in format_result(out)
    # One point per side on a profile that has not risen to 3.84: the points ran out.
    linear.fail_above = None
    assert 0.01 < se < 0.25  # the walk's first step is one SE: Δχ² = 1 there
    out = Profiles(combinations=False, locate=False, max_points=1).attach(problem, result, linear, BOX)
    assert out.interval_ends["sigma_prot_max"] == ("points", "points")
    saved = json.loads(json.dumps(out.to_json()))
    assert saved["interval_ends"]["sigma_prot_max"] == ["points", "points"]
    assert "(p)" in format_result(out) and exit_status(out) == 4


# --- 3. a profile that finds a lower loss: the fit goes on from there ---------------------------

class StopsEarlyOnce:
    """A solver stub whose first run stops after one heavily damped iteration and claims
    convergence; later runs are Levenberg–Marquardt's."""

    def __init__(self):
        self.calls = 0

    def run(self, objective, x0, state=None, callback=None, progress=True):
        self.calls += 1
        if self.calls == 1:
            x, info = LevenbergMarquardt(max_iter=1, damping=1e3).run(objective, x0, progress=False)
            return x, {**info, "outcome": "converged", "converged": True, "message": "converged (stub)"}
        return LevenbergMarquardt().run(objective, x0, state=state, callback=callback, progress=progress)


def test_a_lower_profile_point_restarts_the_fit_and_values_lie_in_their_intervals(monkeypatch):
    from jaxspread.inference.example import ClosedForm, closed_form_population
    from jaxspread.inference.fitter import prepare

    monkeypatch.setattr(problem_module, "make_simulator", lambda model, config, **options: ClosedForm)
    curves, _ = closed_form_population(seed=0, spread=0.0, cells=1, densities=(300.0, 3000.0))
    # σ without a relative part: no reweighting round, which would refit before the profiles
    problem = FitProblem(curves, "protrusive", ("s0", "sigma_prot_max"),
                         start=Params(s0=0.6, sigma_prot_max=2500.0), dt=1.0, errors=ErrorModel(2.0, 0.0))
    solver = StopsEarlyOnce()
    result = fit(problem, solver=solver, search=MultiStart(starts=1, polish=1), intervals=Profiles(),
                 progress=False)
    # The least-squares optimum by scipy from the values the data were made with.
    objective = prepare(problem)
    x_true = problem.pack(Params(s0=0.8, sigma_prot_max=3529.0), list(result.onsets.values()))
    ref = least_squares(objective.residuals, x_true, xtol=1e-12, ftol=1e-12)
    assert result.restarts >= 1 and solver.calls >= 2
    assert ref.cost - 1e-6 <= result.loss <= ref.cost + 0.05  # converged: Δχ² < 0.1 predicted
    for name in problem.free:
        lo, hi = result.intervals[name]
        assert lo <= result.values[name] <= hi, (name, result.values[name], (lo, hi))
    value = result.combinations["s0*sigma_prot_max"]
    assert value["interval"][0] <= value["value"] <= value["interval"][1]
    assert result.to_json()["restarts"] == result.restarts and exit_status(result) == 0


# --- 4. a failed perturbed run in the covariance's central difference ---------------------------

def test_a_one_sided_covariance_difference_is_reported(capsys):
    problem = _problem(("s0", "t0"))
    objective = Objective(problem, [0.0] * problem.n_curves, 100)
    n, p = 6, problem.n_free + problem.n_curves
    forward, backward = np.arange(n * p, dtype=float).reshape(n, p), -np.ones((n, p))
    forward[2:4, 0] = np.nan  # the run at s0 + 10 % failed for the points of one density

    def fake_jacobian(x, h):
        objective.status = np.array([0, 2]) if float(h) > 0 else np.array([0, 0])
        return np.zeros(n), (forward if float(h) > 0 else backward)

    objective.jacobian_at = fake_jacobian
    _, J = objective.residuals_and_jacobian(np.zeros(p), covariance=True)
    assert np.array_equal(J[2:4, 0], [-1.0, -1.0])  # the −10 % side alone
    assert objective.one_sided == {0: 2}
    assert "one-sided" in capsys.readouterr().out
    # The fit hands the record to the result, which names the unknowns.
    linear = Linear(_problem())
    x = linear.optimum()
    r = linear.residuals(x)
    info = {"residuals": r, "jacobian": linear.M, "history": [0.5 * r @ r], "iterations": 1, "converged": True,
            "outcome": "converged", "message": "converged", "one_sided": {0: 2}}
    result = _result(_problem(), x, info, "test", 100, 0.0)
    assert result.one_sided == {"s0": 2} and result.to_json()["covariance_one_sided"] == {"s0": 2}
    assert "one-sided" in format_result(result)


# --- 5. NaN or singular covariances ---------------------------------------------------------------

@pytest.mark.parametrize("case", ["nan", "singular"])
def test_standard_errors_are_unavailable_for_a_nan_or_singular_jacobian(case):
    problem = _problem()
    linear = Linear(problem)
    x = linear.optimum()
    J = linear.M.copy()
    if case == "nan":
        J[3, 1] = np.nan
    else:
        J[:, 1] = 2.0 * J[:, 0]  # s0 and σ_prot,max move the curves alike: JᵀJ singular
    r = linear.residuals(x)
    info = {"residuals": r, "jacobian": J, "history": [0.5 * r @ r], "iterations": 1, "converged": True,
            "outcome": "converged", "message": "converged"}
    result = _result(problem, x, info, "test", 100, 0.0)
    assert result.std_errors == {"s0": None, "sigma_prot_max": None}
    assert ("not finite" if case == "nan" else "ill-conditioned") in result.std_error_reason
    saved = json.loads(json.dumps(result.to_json()))
    assert saved["std_errors"] == {"s0": None, "sigma_prot_max": None} and saved["std_error_reason"]
    assert "std_errors" in result.checks and exit_status(result) == 4
    assert "n/a" in format_result(result)
    back = load_result_from(saved)
    assert back.std_errors == {"s0": None, "sigma_prot_max": None}


def load_result_from(payload):
    import os
    import tempfile

    fd, path = tempfile.mkstemp(suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(payload, f)
    try:
        return load_result(path)
    finally:
        os.remove(path)


# --- 6. the convergence gate in χ² units -----------------------------------------------------------

@pytest.mark.parametrize("noise", [1.0, 3.0])
def test_predicted_decrease_is_the_exact_chi2_decrease_of_a_linear_problem(noise):
    """For r = Mx − b the Gauss–Newton prediction is exact: ‖r(x)‖² − ‖r(x̂)‖², whatever χ²/n."""
    linear = Linear(_problem(), noise=noise)
    x_hat = linear.optimum()
    x = x_hat + np.array([0.01, -0.02, 0.1, 0.05])
    r, r_hat = linear.residuals(x), linear.residuals(x_hat)
    assert predicted_chi2(r, linear.M) == pytest.approx(float(r @ r - r_hat @ r_hat), rel=1e-9)


def test_levenberg_marquardt_does_not_call_a_point_converged_at_a_high_chi2_per_point():
    """At χ²/n ≈ 9 a point 0.5 away in χ² from the optimum was "converged" (0.5/9 < 0.1)."""
    linear = Linear(_problem(), noise=3.0)
    x_hat = linear.optimum()
    r_hat = linear.residuals(x_hat)
    assert float(r_hat @ r_hat) / r_hat.size > 7.0
    # A point whose χ² exceeds the optimum's by 0.5 (along the first unknown).
    a = float(linear.M[:, 0] @ linear.M[:, 0])
    x = x_hat + np.array([math.sqrt(0.5 / a), 0.0, 0.0, 0.0])
    r = linear.residuals(x)
    assert float(r @ r - r_hat @ r_hat) == pytest.approx(0.5)
    x_end, info = LevenbergMarquardt().run(linear, x, progress=False)
    assert info["iterations"] >= 1 and info["outcome"] == "converged"
    r_end = linear.residuals(x_end)
    assert float(r_end @ r_end - r_hat @ r_hat) < 0.1


# --- 7. the population fit ------------------------------------------------------------------------

def test_population_profile_is_relative_to_its_minimum_not_clipped():
    """An objective whose minimum (at 1) is not the centre (0): Δ = f − f(centre) < 0 near the
    minimum was clipped at 0, which widened the interval; relative to the minimum it is
    (v − 1)² ≤ 3.84: [1 − 1.96, 1 + 1.96], and the lower value is reported."""
    from jaxspread.inference.population import _profile_interval

    lo, hi, open_lo, open_hi, lowest = _profile_interval(lambda v: (v - 1.0) ** 2, 0.0, 1.0)
    assert (lo, hi) == pytest.approx((1.0 - 1.96, 1.0 + 1.96), abs=0.01)
    assert not open_lo and not open_hi and lowest < -0.9


def _population_problem(monkeypatch):
    from jaxspread.inference.example import ClosedForm, closed_form_population

    monkeypatch.setattr(problem_module, "make_simulator", lambda model, config, **options: ClosedForm)
    curves, _ = closed_form_population(seed=0, cells=2, densities=(300.0, 3000.0))
    return FitProblem(curves, "protrusive", ("s0", "sigma_prot_max"),
                      start=Params(s0=0.8, sigma_prot_max=3529.0), dt=1.0)


def test_a_failed_omega_step_is_not_converged(monkeypatch):
    import jaxspread.inference.population as population
    from jaxspread.inference import RandomEffects, fit_population

    problem = _population_problem(monkeypatch)
    pooled = fit(problem, search=MultiStart(starts=1, polish=1), intervals=None, progress=False)
    real = population.minimize_scalar

    def failing(*args, **kwargs):
        out = real(*args, **kwargs)
        return OptimizeResult(x=out.x, fun=out.fun, success=False, message="Maximum number of function calls")

    monkeypatch.setattr(population, "minimize_scalar", failing)
    result = fit_population(problem, pooled, RandomEffects(("s0",), rounds=2), progress=False)
    assert not result.converged and "Maximum number of function calls" in result.message


def _fake_fit_result(problem):
    """A converged `FitResult` of `problem` that passes its checks (random residuals and Jacobian)."""
    x = np.asarray(problem.pack(problem.start, [0.0] * problem.n_curves))
    n = problem.data_mask().size
    r = np.random.default_rng(1).standard_normal(n)
    info = {"residuals": r, "jacobian": np.random.default_rng(0).standard_normal((n, x.size)),
            "history": [0.5 * r @ r], "iterations": 1, "converged": True, "outcome": "converged",
            "message": "converged"}
    return _result(problem, x, info, "test", 100, 0.0)


@pytest.fixture
def cli_data(tmp_path):
    t = np.arange(0.0, 40.0, 2.0)
    path = tmp_path / "data.csv"
    write_curves(path, CurveSet((Curve("cell_1", 1000.0, t, 60.0 * (1.0 - np.exp(-t / 15.0)) + 0.05),)))
    return path


def _argv(data, out, *extra):
    return ["fit", str(data), "--model", "protrusive", "--free", "s0", "--n-free", "8", "--out", str(out), *extra]


def test_a_stalled_population_fit_sets_the_exit_status(cli_data, tmp_path, monkeypatch, capsys):
    import jaxspread.app.fit_cli as cli
    from jaxspread.app.main import main

    monkeypatch.setattr(cli, "run_fit", lambda args, problem, state, out: _fake_fit_result(problem))
    stalled = type("P", (), {"outcome": "stalled", "converged": False, "message": "stalled: (stub)"})()
    monkeypatch.setattr(cli, "run_population", lambda args, problem, result, out: stalled)
    assert main(_argv(cli_data, tmp_path / "o", "--random-effects", "s0")) == 3
    rounds_out = type("P", (), {"outcome": "converged", "converged": False, "message": "6 rounds"})()
    monkeypatch.setattr(cli, "run_population", lambda args, problem, result, out: rounds_out)
    assert main(_argv(cli_data, tmp_path / "o2", "--random-effects", "s0")) == 1
    assert "population" in capsys.readouterr().out


# --- 8. the posterior's diagnostics and step budget -----------------------------------------------

def _posterior(summary, divergences=0, failures=None):
    from jaxspread.inference.posterior import PosteriorResult

    return PosteriorResult(names=("s0",), cells=("cell_1",), x=np.zeros((2, 4, 2)), inference_data=None,
                           summary=summary, step_size=0.1, inverse_mass_matrix=np.eye(2), divergences=divergences,
                           failures=failures or {}, gradients=10, batches=5, wall_time=1.0, warmup_time=0.5,
                           max_steps=100)


def test_posterior_diagnostics_set_the_exit_status(cli_data, tmp_path, monkeypatch, capsys):
    import jaxspread.app.fit_cli as cli
    from jaxspread.app.main import main

    good = {"s0": {"r_hat": 1.001, "ess_bulk": 900.0}, "onset[cell_1]": {"r_hat": 1.0, "ess_bulk": 800.0}}
    assert _posterior(good).checks == {}
    monkeypatch.setattr(cli, "run_fit", lambda args, problem, state, out: _fake_fit_result(problem))
    for summary, divergences, word in (({**good, "s0": {"r_hat": 1.05, "ess_bulk": 900.0}}, 0, "R-hat"),
                                       ({**good, "s0": {"r_hat": 1.0, "ess_bulk": 50.0}}, 0, "ESS"),
                                       (good, 3, "divergen")):
        post = _posterior(summary, divergences)
        assert word in " ".join(post.checks.values())
        monkeypatch.setattr(cli, "run_posterior", lambda args, problem, result, out, post=post: post)
        assert main(_argv(cli_data, tmp_path / word, "--posterior")) == 4
        assert word in capsys.readouterr().out


def test_posterior_raises_the_step_budget_instead_of_truncating():
    """Runs need 200 steps above the posterior mean of u0 and are given 100: they exhaust the
    budget (status MAX_STEPS), which truncated the posterior there; with the budget raised
    the draws cross x̂0 and the marginal mean is x̂0 (N(x̂0, Σ00), not truncated)."""
    import jax.numpy as jnp

    from jaxspread.inference import Posterior, sample_posterior

    from test_posterior import LinearProblem, _fit_result, _gaussian, _linear_problem

    class NeedsSteps(LinearProblem):
        def simulator(self, config):
            inner = super().simulator(config)
            short = config.max_steps < 200

            def areas(U, t_grid):
                a, (status, steps) = inner(U, t_grid)
                exhausted = jnp.repeat((U[:, 0] > x_hat[0]) & short, len(self.densities))
                return a, (jnp.where(exhausted, 3, status), steps)

            return areas

    base = _linear_problem()
    x_hat, cov = _gaussian(base)
    problem = NeedsSteps(base.curves, "protrusive", ("s0", "t0"), start=base.start, errors=base.errors,
                         priors=base.priors, t_end=60.0, dt=2.0)
    post = sample_posterior(problem, _fit_result(problem, x_hat, cov),
                            Posterior(chains=2, warmup=40, samples=60, chunk=100, init_scale=0.3), progress=False)
    u0 = post.x[..., 0]
    assert post.max_steps >= 200 and "MAX_STEPS" not in post.failures
    assert np.mean(u0 > x_hat[0]) > 0.25
    assert "budget" not in " ".join(post.checks.values())


# --- 9. a fit.json without an outcome -------------------------------------------------------------

def test_load_result_does_not_take_a_missing_outcome_for_convergence(tmp_path):
    problem = _problem()
    result = Linear(problem).result(problem)
    payload = result.to_json()
    del payload["outcome"]
    back = load_result_from(payload)
    assert back.outcome != "converged" and not back.converged and exit_status(back) != 0
    # With the outcome, a round trip keeps it.
    assert load_result_from(result.to_json()).outcome == "converged"


# --- 10. identifiability before profiling ---------------------------------------------------------

def test_identifiability_names_the_poorly_determined_direction():
    """A Jacobian whose parameter block is U·diag(10, 1e-5)·Vᵀ, V the 45° rotation, and onset
    columns orthogonal to it: the Fisher matrix of the parameters (onsets marginalised) has
    eigenvalues 100 and 1e-8 and the poor direction (1, −1)/√2, with SE s/1e-4."""
    problem = _problem()
    n = problem.data_mask().size
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.standard_normal((n, 4)))
    V = np.array([[1.0, 1.0], [1.0, -1.0]]) / math.sqrt(2.0)
    J = np.concatenate([Q[:, :2] @ np.diag([10.0, 1e-4]) @ V.T, 3.0 * Q[:, 2:]], axis=1)
    r = rng.standard_normal(n)
    x = problem.pack(problem.start, [0.0, 0.0])
    info = {"residuals": r, "jacobian": J, "history": [0.5 * r @ r], "iterations": 1, "converged": True,
            "outcome": "converged", "message": "converged"}
    result = _result(problem, x, info, "test", 100, 0.0)
    ident = result.identifiability
    assert ident["eigenvalues"] == pytest.approx([1e-8, 100.0], rel=1e-4)
    assert ident["condition"] == pytest.approx(1e10, rel=1e-4)
    (poor,) = ident["poorly_determined"]
    w = poor["direction"]
    assert abs(w["s0"]) == pytest.approx(1 / math.sqrt(2.0), rel=1e-6) and w["sigma_prot_max"] == pytest.approx(-w["s0"])
    s = math.sqrt(result.residual_variance)
    assert poor["se"] == pytest.approx(s / 1e-4, rel=1e-4)
    assert json.loads(json.dumps(result.to_json()))["identifiability"]["poorly_determined"][0]["se"] > 1e3
    assert "poorly determined" in format_result(result)
    # A well-conditioned fit names none.
    assert Linear(problem).result(problem).identifiability["poorly_determined"] == []


# --- 11. a loss too rough for the fit's claims ----------------------------------------------------

class RoughClosedForm:
    """`ClosedForm` with a staircase in s0 about it: a sawtooth of ±1.5 µm² in contact area that
    jumps by 3 µm² every 1e-3 µm of s0, on every frame (as one ring more or less moves a plateau)."""

    def __init__(self, params, t):
        import jax.numpy as jnp

        from jaxspread.inference.example import ClosedForm

        base = ClosedForm(params, t)
        u = params.s0 / 1e-3
        self.contact_area = base.contact_area + 3.0 * (jnp.floor(u) - u + 0.5)[:, None] * (t[None, :] > 0)
        self.status, self.steps = base.status, base.steps


def _closed_form_problem(monkeypatch, simulator):
    from jaxspread.inference.example import closed_form_population

    monkeypatch.setattr(problem_module, "make_simulator", lambda model, config, **options: simulator)
    curves, _ = closed_form_population(seed=0, spread=0.0, cells=1, densities=(300.0, 3000.0))
    return FitProblem(curves, "protrusive", ("s0", "sigma_prot_max"), start=Params(s0=0.8, sigma_prot_max=3529.0),
                      dt=1.0)


def test_roughness_is_rounding_on_a_quadratic_loss_and_large_on_a_staircase(monkeypatch):
    from jaxspread.inference import Roughness
    from jaxspread.inference.fitter import prepare

    problem = _problem()
    linear = Linear(problem)
    rough = Roughness().measure(problem, linear, linear.optimum())
    chi2 = float(np.sum(linear.residuals(linear.optimum()) ** 2))
    assert all(v < 1e-9 * chi2 for v in rough.values()), rough  # an exact parabola: rounding only
    assert Roughness().check(rough) is None

    problem = _closed_form_problem(monkeypatch, RoughClosedForm)
    objective = prepare(problem)
    x = problem.pack(problem.start, [float(c.t[0]) + 6.0 for c in problem.curves])
    rough = Roughness().measure(problem, objective, x)
    # ±0.15 % of s0 = 0.8 spans two steps of 3 µm² on some 120 frames of σ ≈ 1.5–5 µm².
    assert rough["s0"] > 1.0 and rough["sigma_prot_max"] < 1e-6 * float(np.sum(objective.residuals(x) ** 2))
    message = Roughness().check(rough)
    assert message is not None and "s0" in message and "sigma_prot_max" not in message


class ProfileMeetsLower:
    """An `intervals` stub: every profile meets a point lower than the fit by `gain` in χ²."""

    def __init__(self, gain):
        self.gain, self.calls = gain, 0

    def attach(self, problem, result, objective, box, progress=False):
        self.calls += 1
        lower = {"loss": result.loss - 0.5 * self.gain, "x": np.asarray(result.x).tolist()}
        return dataclasses.replace(result, lower_point=lower, checks={
            **result.checks, "optimum": f"a profile found a lower loss ({lower['loss']:.6g} < {result.loss:.6g})"})


class Stays:
    """A solver stub that stays at its start and calls it converged."""

    def run(self, objective, x0, state=None, callback=None, progress=True):
        r = objective.residuals(x0)
        return x0, {"history": [0.5 * float(r @ r)], "iterations": 0, "converged": True, "outcome": "converged",
                    "message": "converged (stub)", "residuals": r, "jacobian": objective.residuals_and_jacobian(x0)[1]}


@pytest.mark.parametrize("simulator", ["smooth", "rough"])
def test_a_lower_point_within_the_roughness_is_reported_not_restarted_from(monkeypatch, simulator):
    from jaxspread.inference.example import ClosedForm

    problem = _closed_form_problem(monkeypatch, ClosedForm if simulator == "smooth" else RoughClosedForm)
    stub = ProfileMeetsLower(gain=0.5)  # lower by 0.5 in χ²: above the 0.1 of a smooth loss
    result = fit(problem, solver=Stays(), search=MultiStart(starts=1, polish=1), intervals=stub, progress=False,
                 restarts=2)
    if simulator == "smooth":  # below the limit: every lower point is chased, up to the bound
        assert "loss_roughness" not in result.checks and result.restarts == 2 and stub.calls == 3
        assert "after 2 restarts" in result.checks["optimum"]
    else:
        assert result.roughness["s0"] > 0.5 and "loss_roughness" in result.checks
        assert result.restarts == 0 and stub.calls == 1
        assert "within the loss's roughness" in result.checks["optimum"]
        assert exit_status(result) != 0
    saved = json.loads(json.dumps(result.to_json()))
    assert set(saved["loss_roughness"]) == {"s0", "sigma_prot_max"}


def test_prediction_noise_is_what_a_noisy_loss_makes_the_covariance_jacobian_predict():
    """At the optimum of a linear problem the Gauss–Newton prediction is 0; with independent noise
    in every evaluation (rms ε in χ², measured here from the evaluations) the prediction from
    ±h central differences averages `Roughness.prediction_noise`: Monte Carlo over 4000 draws,
    to 10 % (its sampling error is ≈ 3 %)."""
    from types import SimpleNamespace

    from jaxspread.inference.problem import FiniteDifferences
    from jaxspread.inference.roughness import Roughness

    rng = np.random.default_rng(11)
    n, h, sigma_n = 200, 0.1, 0.02
    M = rng.standard_normal((n, 2)) * np.array([5.0, 0.5])  # one well, one poorly determined unknown
    b = M @ np.array([0.3, -0.2]) + rng.standard_normal(n)
    x = np.linalg.lstsq(M, b, rcond=None)[0]

    def noisy(y):
        return M @ y - b + sigma_n * rng.standard_normal(n)

    predicted, chi2 = [], []
    for _ in range(4000):
        r = noisy(x)
        J = np.stack([(noisy(x + h * e) - noisy(x - h * e)) / (2 * h) for e in np.eye(2)], axis=1)
        predicted.append(predicted_chi2(r, J))
        chi2.append(r @ r)
    eps = float(np.std(chi2))
    r0 = M @ x - b
    s2 = float(r0 @ r0) / (n - 2)
    problem = SimpleNamespace(jacobian=FiniteDifferences(covariance_step=h), free=("a", "b"), n_free=2)
    result = SimpleNamespace(covariance_x=s2 * np.linalg.inv(M.T @ M), residual_variance=s2)
    expected = Roughness().prediction_noise({"a": eps, "b": eps}, problem, result)
    assert np.mean(predicted) == pytest.approx(expected, rel=0.1)


def test_the_roughness_check_says_whether_the_prediction_is_within_the_noise():
    rough = {"s0": 50.0}
    from jaxspread.inference.roughness import Roughness

    within = Roughness().check(rough, 9.0, predicted=20.0, noise=10.0)
    above = Roughness().check(rough, 9.0, predicted=60.0, noise=10.0)
    assert "within it" in within and "38.4" in within
    assert "above it" in above and "did not reach" in above
    assert "Gauss–Newton" not in Roughness().check(rough, 9.0)
