"""Random effects: the Laplace objective against the exact marginal likelihood of a linear mixed
model, and a population recovered by `fit_population` with a closed-form stand-in simulator
(`jaxspread.inference.example.ClosedForm`; its interval coverage is measured in benchmarks/population_coverage.py)."""

import numpy as np
import pytest

import jaxspread.inference.problem as problem_module
from jaxspread.app.fit_plots import plot_population
from jaxspread.inference import FitProblem, MultiStart, RandomEffects, fit, fit_population
from jaxspread.inference.example import ClosedForm, closed_form_population
from jaxspread.inference.population import Laplace, PopulationObjective


def test_laplace_objective_is_the_exact_marginal_likelihood_of_a_linear_mixed_model():
    rng = np.random.default_rng(1)
    n, m = 6, 8
    x = rng.uniform(0, 1, (n, m))
    y = 1.0 + 2.0 * x + 1.5 * rng.standard_normal((n, 1)) + rng.standard_normal((n, m))
    X = np.stack([np.ones(n * m), x.ravel()], axis=1)
    Z = np.kron(np.eye(n), np.ones((m, 1)))
    z = np.concatenate([[0.7, 1.5], 0.1 * rng.standard_normal(n)])  # any linearisation point
    for omega in (0.05, 0.3, 0.5, 2.0):
        r = np.concatenate([X @ z[:2] + Z @ z[2:] - y.ravel(), z[2:] / omega])
        J = np.block([[X, Z], [np.zeros((n, 2)), np.eye(n) / omega]])
        laplace = Laplace(z, r, J, n=n, p=2, q=1)
        V = np.eye(n * m) + omega**2 * Z @ Z.T
        Vi = np.linalg.inv(V)
        beta = np.linalg.solve(X.T @ Vi @ X, X.T @ Vi @ y.ravel())
        e = y.ravel() - X @ beta
        exact = e @ Vi @ e + np.linalg.slogdet(V)[1]
        assert laplace.value(omega) == pytest.approx(exact, rel=1e-10)
        # pinned: β0 held at 0.2, β1 re-optimised
        e0 = y.ravel() - 0.2
        b1 = (x.ravel() @ Vi @ e0) / (x.ravel() @ Vi @ x.ravel())
        e1 = e0 - b1 * x.ravel()
        assert laplace.value(omega, pinned=(0, 0.2)) == pytest.approx(e1 @ Vi @ e1 + np.linalg.slogdet(V)[1], rel=1e-10)
    # the ω step finds the maximum of the exact marginal likelihood
    w, _ = laplace.best_omega((1e-3, 3.0))
    grid = np.exp(np.linspace(np.log(0.05), np.log(3.0), 400))
    values = [Laplace(z, np.concatenate([X @ z[:2] + Z @ z[2:] - y.ravel(), z[2:] / g]),
                      np.block([[X, Z], [np.zeros((n, 2)), np.eye(n) / g]]), n, 2, 1).value(g) for g in grid]
    assert w[0] == pytest.approx(grid[int(np.argmin(values))], rel=0.02)


def test_population_median_spread_and_cells_are_recovered(monkeypatch, tmp_path):
    monkeypatch.setattr(problem_module, "make_simulator", lambda model, config, **options: ClosedForm)
    curves, truth = closed_form_population(seed=0)
    problem = FitProblem(curves, "protrusive", ("s0", "sigma_prot_max"),
                         start=problem_module.Params(s0=0.6, sigma_prot_max=3000.0), dt=1.0)
    pooled = fit(problem, search=MultiStart(starts=1, polish=1), intervals=None, progress=False)
    result = fit_population(problem, pooled, RandomEffects(("s0",), spread=0.4), progress=False)
    lo, hi = result.median_intervals["s0"]
    assert lo < 0.8 < hi and hi / lo < 1.5
    lo, hi = result.median_intervals["sigma_prot_max"]
    assert lo < 3529.0 < hi
    sample = np.std(np.log(list(truth.values())), ddof=1)  # the spread these 12 cells have
    lo, hi = result.spread_intervals["s0"]
    assert lo < sample < hi and lo < 0.2 < hi and 0.05 < lo and hi < 0.6
    for cid, s0 in truth.items():
        assert abs(np.log(result.cells[cid]["s0"] / s0)) < 0.05
    assert 0.8 < result.chi2_per_point < 1.25 and result.pooled_chi2_per_point > 3.0 * result.chi2_per_point
    assert result.converged and result.rounds[-1]["outcome"] == "converged"
    # σ at each cell's own model (a relative error), held fixed within a round: settled at the end
    assert len(result.rounds) >= 2 and result.rounds[-1]["weights_change"] < 0.02, result.rounds
    assert result.to_json()["spreads"]["s0"] == result.spreads["s0"]
    plot_population(problem, result, tmp_path / "population.png")
    assert (tmp_path / "population.png").stat().st_size > 10_000


def test_a_population_jacobian_runs_the_perturbed_sets_and_its_base_once(monkeypatch):
    """A central difference runs 2 batches of the p perturbed sets (every cell's set perturbed
    alike) and the base point once (single-set program; the second step finds it remembered);
    its columns match the difference of runs made here without the objective's batching."""
    monkeypatch.setattr(problem_module, "make_simulator", lambda model, config, **options: ClosedForm)
    curves, _ = closed_form_population(seed=0)
    problem = FitProblem(curves, "protrusive", ("s0", "sigma_prot_max"),
                         start=problem_module.Params(s0=0.6, sigma_prot_max=3000.0), dt=1.0)
    n, p = problem.n_curves, problem.n_free
    objective = PopulationObjective(problem, RandomEffects(("s0",)), np.zeros(n), 2000, 0.3)
    runs = []
    program = objective.program

    def counted(name, build, grow=True, reverse=False):
        call = program(name, build, grow, reverse)
        return lambda *args: (runs.append(np.shape(args[0])), call(*args))[1]

    objective.program = counted
    u = np.array([np.log(0.6), np.log(3000.0)])
    eta = np.linspace(-0.2, 0.2, n)[:, None]
    z = objective.pack(u, eta, np.full(n, 5.0))
    r, J = objective.residuals_and_jacobian(z)
    assert runs == [(1, n, p), (p, n, p), (p, n, p)], runs
    h = problem.jacobian.step
    cells = np.asarray(objective.cell_rows(z))
    for k in range(p):
        e = np.zeros(p)
        e[k] = h
        plus, minus = (np.asarray(objective.areas((cells + s * e)[None])[0]) for s in (1.0, -1.0))
        d = (plus - minus) / (2 * h)
        _, chained = objective._pnls_chain(z, objective.areas(cells[None])[0],
                                           np.stack([d if j == k else 0 * d for j in range(p)]),
                                           objective.omega, objective.sigma)
        column = np.asarray(chained)[:, k]
        assert np.allclose(J[:, k], column, rtol=1e-9, atol=1e-12 * np.max(np.abs(column)))


def test_random_effects_must_be_free_parameters(tmp_path, capsys):
    from jaxspread.app.main import main

    data = tmp_path / "d.csv"
    data.write_text("cell_id,ligand_density_per_um2,time_s,contact_area_um2\na,300,0,0\na,300,2,5\n")
    code = main(["fit", str(data), "--model", "discrete", "--free", "s0,t0", "--random-effects", "d0",
                 "--out", str(tmp_path / "out")])
    assert code == 2 and "--random-effects 'd0': not a free parameter" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
