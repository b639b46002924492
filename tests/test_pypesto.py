"""The pyPESTO adapter (`jaxspread.inference.pypesto_problem`) on a fake objective, no simulation.

pyPESTO is an optional extra (`.[pypesto]`), not in `.[test]`: the bounds, names, scales and the
cached evaluator are pyPESTO-free and always tested; the tests that wrap them in a
`pypesto.Problem` (and run its least-squares and gradient optimizers and its profiler) skip
when pyPESTO is not installed. The fake objective is linear, r = A x − b, so the answers are
known: f = ½‖r‖², ∇f = Aᵀr, JᵀJ = AᵀA, the optimum solves the normal equations and the 95 %
profile interval of x_i is x̂_i ± 1.96·√((AᵀA)⁻¹)_ii.
"""

import copy
import math
import sys

import numpy as np
import pytest

from jaxspread.inference import Curve, CurveSet, FitProblem
from jaxspread.inference.pypesto_problem import CachedEvaluator, packed_bounds, to_pypesto, x_names, x_scales
from jaxspread import Params

ONSETS = np.array([5.0, -3.0])


def _problem(bounds=None):
    t = np.arange(0.0, 40.0, 2.0)
    curves = CurveSet((Curve("a", 300.0, t, 2.0 * t), Curve("b", 3000.0, t[:12], 3.0 * t[:12])))
    return FitProblem(curves, "discrete", ("s0", "t0"), start=Params(s0=0.8, t0=50.0),
                      bounds=bounds or {})


class Linear:
    """r = A x − b with the fitter objective's interface, counting calls."""

    def __init__(self, n=4, m=12, seed=0, x_true=None):
        rng = np.random.default_rng(seed)
        self.A = rng.standard_normal((m, n))
        x_true = np.zeros(n) if x_true is None else np.asarray(x_true, float)
        self.b = self.A @ x_true + 0.1 * rng.standard_normal(m)
        self.n_res = self.n_jac = 0

    def residuals(self, x):
        self.n_res += 1
        return self.A @ np.asarray(x) - self.b

    def residuals_and_jacobian(self, x):
        self.n_jac += 1
        return self.A @ np.asarray(x) - self.b, self.A.copy()

    def optimum(self):
        return np.linalg.lstsq(self.A, self.b, rcond=None)[0]


def test_names_scales_and_bounds_of_the_packed_vector():
    problem = _problem()
    assert x_names(problem) == ["s0", "t0", "onset[a]", "onset[b]"]
    assert x_scales(problem) == ["log", "log", "lin", "lin"]
    lb, ub = packed_bounds(problem, ONSETS, spread=3.0, onset_window=60.0)
    np.testing.assert_allclose(np.exp(lb[:2]), [0.8 / 3, 50.0 / 3])
    np.testing.assert_allclose(np.exp(ub[:2]), [0.8 * 3, 50.0 * 3])
    np.testing.assert_allclose(lb[2:], ONSETS - 60.0)
    np.testing.assert_allclose(ub[2:], ONSETS + 60.0)
    x0 = problem.pack(problem.start, ONSETS)
    assert np.all(lb < x0) and np.all(x0 < ub)


def test_a_bounded_parameter_keeps_its_fitproblem_bounds_on_the_logistic_scale():
    problem = _problem(bounds={"t0": (10.0, 200.0)})
    assert x_scales(problem) == ["log", "lin", "lin", "lin"]
    lb, ub = packed_bounds(problem, ONSETS)
    lo, hi = (float(problem.from_u("t0", u)) for u in (lb[1], ub[1]))
    assert lo == pytest.approx(10.0 + 1e-3 * 190.0) and hi == pytest.approx(200.0 - 1e-3 * 190.0)
    assert lb[1] < problem.pack(problem.start, ONSETS)[1] < ub[1]


def test_bad_arguments_are_rejected():
    problem = _problem()
    with pytest.raises(ValueError, match="spread"):
        packed_bounds(problem, ONSETS, spread=1.0)
    with pytest.raises(ValueError, match="onset_window"):
        packed_bounds(problem, ONSETS, onset_window=0.0)
    with pytest.raises(ValueError, match="2 onsets"):
        packed_bounds(problem, [1.0, 2.0, 3.0])


def test_evaluator_values_match_the_linear_model_and_the_gradient_check():
    fake = Linear()
    ev = CachedEvaluator(fake)
    x = np.array([0.3, -0.2, 0.5, 0.1])
    r = fake.A @ x - fake.b
    assert ev.fval(x) == pytest.approx(0.5 * r @ r)
    np.testing.assert_allclose(ev.res(x), r)
    np.testing.assert_allclose(ev.grad(x), fake.A.T @ r)
    np.testing.assert_allclose(ev.sres(x), fake.A)
    np.testing.assert_allclose(ev.hess(x), fake.A.T @ fake.A)
    # the gradient against central differences of fval
    h = 1e-6
    fd = [(ev.fval(x + h * e) - ev.fval(x - h * e)) / (2 * h) for e in np.eye(x.size)]
    np.testing.assert_allclose(ev.grad(x), fd, rtol=1e-6, atol=1e-8)


def test_evaluator_runs_one_evaluation_per_point():
    fake = Linear()
    ev = CachedEvaluator(fake)
    x = np.array([0.3, -0.2, 0.5, 0.1])
    ev.grad(x), ev.fval(x), ev.res(x), ev.sres(x), ev.hess(x)
    assert (fake.n_res, fake.n_jac) == (0, 1)  # the Jacobian's call gave r too
    y = x + 0.1
    ev.fval(y), ev.res(y)
    assert (fake.n_res, fake.n_jac) == (1, 1)  # f and r alone: residuals only
    ev.grad(y), ev.sres(y)
    assert (fake.n_res, fake.n_jac) == (1, 2)
    assert ev.calls == {"residuals": 1, "residuals_and_jacobian": 2}
    # an optimizer changing its x in place does not hit a stale cache
    z = y.copy()
    ev.fval(z)
    z[0] += 1.0
    r = fake.A @ z - fake.b
    assert ev.fval(z) == pytest.approx(0.5 * r @ r)
    # returned arrays are copies: changing them does not change the cache
    ev.res(z)[:] = 0.0
    np.testing.assert_allclose(ev.res(z), r)


def test_failed_simulation_gives_infinite_cost_and_copies_share_the_objective():
    fake = Linear()
    fake.b[0] = np.nan
    ev = CachedEvaluator(fake)
    assert ev.fval(np.zeros(4)) == math.inf
    twin = copy.deepcopy(ev)
    assert twin.objective is fake
    twin.fval(np.ones(4))  # the copy keeps its own cache, and counts with the original
    assert ev.fval(np.zeros(4)) == math.inf
    assert ev.calls["residuals"] == twin.calls["residuals"] == 2


def test_missing_pypesto_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pypesto", None)  # makes `import pypesto` fail
    with pytest.raises(ImportError, match=r"pip install -e '\.\[pypesto\]'"):
        to_pypesto(_problem(), objective=Linear(), onsets=ONSETS)


# --- with pyPESTO ---------------------------------------------------------------------------


@pytest.fixture
def pypesto():
    return pytest.importorskip("pypesto")


def _linear_problem(pypesto, seed=0):
    problem = _problem()
    x0 = problem.pack(problem.start, ONSETS)
    fake = Linear(seed=seed, x_true=x0 + np.array([0.2, -0.3, 2.0, -1.0]))
    return problem, fake, to_pypesto(problem, objective=fake, onsets=ONSETS)


def test_to_pypesto_builds_the_problem_and_its_objective(pypesto):
    problem, fake, pp = _linear_problem(pypesto)
    assert isinstance(pp, pypesto.Problem)
    assert isinstance(pp.objective, pypesto.objective.Objective)
    assert pp.x_names == ["s0", "t0", "onset[a]", "onset[b]"]
    assert list(pp.x_scales) == ["log", "log", "lin", "lin"]
    lb, ub = packed_bounds(problem, ONSETS)
    np.testing.assert_allclose(pp.lb, lb)
    np.testing.assert_allclose(pp.ub, ub)
    np.testing.assert_allclose(pp.x_guesses[0], problem.pack(problem.start, ONSETS))
    obj = pp.objective
    assert obj.has_fun and obj.has_grad and obj.has_hess and obj.has_res and obj.has_sres
    x = pp.x_guesses[0] + 0.05
    r = fake.A @ x - fake.b
    fval, grad = obj(x, sensi_orders=(0, 1))
    assert fval == pytest.approx(0.5 * r @ r)
    np.testing.assert_allclose(grad, fake.A.T @ r)
    assert (fake.n_res, fake.n_jac) == (0, 1)  # f and ∇f together: one evaluation
    res, sres = obj(x, sensi_orders=(0, 1), mode="mode_res")
    np.testing.assert_allclose(res, r)
    np.testing.assert_allclose(sres, fake.A)
    np.testing.assert_allclose(obj(x, sensi_orders=(2,)), fake.A.T @ fake.A)
    assert (fake.n_res, fake.n_jac) == (0, 1)
    check = obj.check_grad(x, eps=1e-5, verbosity=0)
    assert np.max(np.abs(check["rel_err"])) < 1e-5


@pytest.mark.parametrize("method", ["ls_trf", "L-BFGS-B"])
def test_pypesto_optimizers_reach_the_least_squares_optimum(pypesto, method):
    import pypesto.optimize

    _, fake, pp = _linear_problem(pypesto)
    result = pypesto.optimize.minimize(pp, pypesto.optimize.ScipyOptimizer(method=method), n_starts=2,
                                       progress_bar=False)
    best = result.optimize_result.list[0]
    np.testing.assert_allclose(best.x, fake.optimum(), atol=1e-4)
    r = fake.A @ fake.optimum() - fake.b
    assert best.fval == pytest.approx(0.5 * r @ r, rel=1e-6)


def test_pypesto_profile_gives_the_linear_models_interval(pypesto):
    import pypesto.optimize
    import pypesto.profile

    _, fake, pp = _linear_problem(pypesto, seed=1)
    opt = pypesto.optimize.ScipyOptimizer(method="ls_trf")
    result = pypesto.optimize.minimize(pp, opt, n_starts=1, progress_bar=False)
    result = pypesto.profile.parameter_profile(pp, result, opt, profile_index=[0], progress_bar=False)
    lo, hi = pypesto.profile.calculate_approximate_ci(
        result.profile_result.list[0][0].x_path[0], result.profile_result.list[0][0].ratio_path,
        math.exp(-0.5 * 3.841458820694124))
    half = 1.959963984540054 * math.sqrt(np.linalg.inv(fake.A.T @ fake.A)[0, 0])
    assert lo == pytest.approx(fake.optimum()[0] - half, abs=0.02 * half)
    assert hi == pytest.approx(fake.optimum()[0] + half, abs=0.02 * half)


def test_save_pypesto_writes_pypestos_hdf5_and_the_best_loss_reads_back(pypesto, tmp_path):
    import pypesto.optimize
    import pypesto.profile
    import pypesto.store

    from jaxspread.app.fit_output import save_pypesto

    _, fake, pp = _linear_problem(pypesto)
    opt = pypesto.optimize.ScipyOptimizer(method="ls_trf")
    result = pypesto.optimize.minimize(pp, opt, n_starts=2, progress_bar=False)
    result = pypesto.profile.parameter_profile(pp, result, opt, profile_index=[0], progress_bar=False)
    path = tmp_path / "pypesto.hdf5"
    path.write_bytes(b"stale")  # replaced, not appended to
    assert save_pypesto(result, path) == path
    back = pypesto.store.read_result(path, optimize=True, profile=True)
    assert back.optimize_result.list[0].fval == result.optimize_result.list[0].fval
    np.testing.assert_array_equal(back.optimize_result.list[0].x, result.optimize_result.list[0].x)
    assert list(back.problem.x_names) == ["s0", "t0", "onset[a]", "onset[b]"]
    np.testing.assert_array_equal(back.profile_result.list[0][0].fval_path, result.profile_result.list[0][0].fval_path)


def test_the_comparison_benchmark_fails_in_one_line_without_pypesto():
    import pathlib
    import subprocess

    script = pathlib.Path(__file__).resolve().parent.parent / "benchmarks" / "pypesto_compare.py"
    # `import pypesto` fails in the child as if pyPESTO were not installed.
    code = ("import runpy, sys; sys.modules['pypesto'] = None; sys.argv = [sys.argv[1], '--quick']; "
            "runpy.run_path(sys.argv[0], run_name='__main__')")
    proc = subprocess.run([sys.executable, "-c", code, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stdout == ""
    assert proc.stderr == "pypesto_compare.py: error: pyPESTO is not installed: pip install -e '.[pypesto]'\n"
