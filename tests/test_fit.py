"""Parameter recovery by `fitting.fit`, and the `jaxspread fit` command line.

Data are simulated with the discrete model at known (s0, t0, σ_prot,max) at two ligand densities,
sampled every 2 s with 3 % multiplicative noise and arbitrary time origins. From a start 30 % off
in every parameter (and onsets from the sigmoid alignment) the Levenberg–Marquardt fit runs once
(module fixture, `slow`); then:

- the fitter did its job: its cost is no higher than the cost at the true parameters and
  onsets, the onsets are recovered within 3 s, and the product s0·σ_prot,max (the protrusive
  force per unit length of contact line, which the curves fix: notebook 03) within 5 %
  (strict xfail: the fit stops in a local minimum);
- s0 and σ_prot,max: the fit converges and each lies within 5 % and within two of its reported
  standard errors of the truth;
- t0 to the same 5 %: not met (strict xfail). Data of this kind do not fix t0 to 5 %: s0 and
  σ_prot,max make up for it, so its profile likelihood is nearly flat over ±30 %
  (`benchmarks/recovery_design.py --profile` computes it).

The command line: bad options exit with status 2 before any simulation; a fit writes fit.json and
`--resume` continues it (`slow`: two Levenberg–Marquardt runs, each compiling the Jacobian).
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fitting import Curve, CurveSet, ErrorModel, FitProblem, fit, write_curves
from fitting.fitter import Objective
from jaxspread import Config, Params, get_model, make_simulator
from jaxspread_cli import main

TRUTH = {"s0": 0.7, "t0": 50.0, "sigma_prot_max": 3200.0}
START = {"s0": 0.7 * 1.3, "t0": 50.0 * 0.7, "sigma_prot_max": 3200.0 * 1.3}
CONFIG = Config(n_free=12, n_disk=6, max_steps=2000)
ONSETS = {300.0: 20.0, 3000.0: 35.0}


def make_synthetic():
    """The discrete model and its simulated noisy curves at the two densities."""
    model = get_model("discrete")
    run = jax.jit(make_simulator(model, CONFIG))
    rng = np.random.default_rng(1)
    t_model = np.arange(0.0, 191.0, 1.0)
    curves = []
    for rho, onset in ONSETS.items():
        traj = run(Params(rho_l=rho, **TRUTH), jnp.asarray(t_model))
        assert int(traj.status) == 0, traj.message()
        tau = np.arange(-6.0, 180.0, 2.0)
        true = np.where(tau < 0, 0.0, np.interp(tau, t_model, np.asarray(traj.contact_area)))
        area = np.maximum(true * (1 + 0.03 * rng.standard_normal(tau.size)), 0.0)
        curves.append(Curve(f"cell_{int(rho)}", rho, tau + onset, area))
    return model, CurveSet(tuple(curves))


@pytest.fixture(scope="module")
def synthetic():
    return make_synthetic()


@pytest.fixture(scope="module")
def recovery(synthetic):
    model, data = synthetic
    problem = FitProblem(data, model, tuple(TRUTH), start=Params(**START), config=CONFIG,
                         errors=ErrorModel(absolute=0.5, relative=0.03))
    result = fit(problem)
    print({n: (result.values[n], result.std_errors[n]) for n in TRUTH}, result.onsets, result.message)
    return problem, data, result


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="Levenberg–Marquardt from 30 % off stops in a local minimum above the "
                   "truth's cost (t0 far from its true value): it needs a global search over starts")
def test_fit_reaches_the_cost_of_the_truth_and_recovers_onsets_and_force(recovery):
    problem, data, result = recovery
    truth = problem.pack(Params(**TRUTH), [ONSETS[c.density] for c in data])
    objective = Objective(problem, truth[problem.n_free:], result.max_steps)
    cost_at_truth = objective.cost(truth)
    print(f"cost: fit {result.loss:.2f}, truth {cost_at_truth:.2f}")
    assert result.loss <= cost_at_truth + 1.0
    for c in data:
        assert abs(result.onsets[c.cell_id] - ONSETS[c.density]) < 3.0
    force = result.values["s0"] * result.values["sigma_prot_max"]
    assert abs(force / (TRUTH["s0"] * TRUTH["sigma_prot_max"]) - 1) < 0.05, force
    assert np.allclose(np.diag(result.correlation), 1.0)


def _recovered(result, name):
    value, se, true = result.values[name], result.std_errors[name], TRUTH[name]
    assert 0 < se < 0.3 * true, (name, se)
    assert abs(value / true - 1) < 0.05, (name, value, true)
    assert abs(value - true) < 2 * se, (name, value, se, true)


@pytest.mark.slow
def test_fit_converges_and_recovers_s0_and_sigma_prot_max(recovery):
    _, _, result = recovery
    assert result.converged, result.message
    _recovered(result, "s0")
    _recovered(result, "sigma_prot_max")


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="t0 is not recovered to 5 %: its profile likelihood on these data is "
                   "nearly flat over ±30 % (s0 and σ_prot,max make up for it); see the module docstring")
def test_fit_recovers_t0(recovery):
    _recovered(recovery[2], "t0")


def test_fit_cli_rejects_bad_options(tmp_path, capsys):
    # The options are checked before anything is simulated, so any valid data file will do.
    t = np.arange(20.0, 81.0, 2.0)
    data = CurveSet((Curve("cell_300", 300.0, t, 2.0 * (t - 20.0)),))
    path = tmp_path / "data.csv"
    write_curves(path, data)
    for argv, message in [
        (["--free", "rho_l"], "ligand density of each curve"),
        (["--free", "s0,bogus"], "unknown parameter 'bogus'"),
        (["--set", "s0=-1"], "s0"),
        (["--bounds", "s0=1"], "expected name=A:B"),
        (["--resume"], "no "),
    ]:
        status = main(["fit", str(path), "--model", "discrete", "--out", str(tmp_path / "o")] + argv)
        assert status == 2, argv
        assert message in capsys.readouterr().err, argv
    status = main(["fit", str(tmp_path / "missing.csv"), "--model", "discrete", "--out", str(tmp_path / "o")])
    assert status == 2


@pytest.mark.slow
def test_fit_json_keys_and_resume(tmp_path, synthetic):
    """Two LM iterations, then --resume continues from the saved state to the same answer."""
    _, data = synthetic
    # One curve, its first 60 s after contact: this checks the files and the resume, not the
    # recovery, and a short curve at one density needs a short (cheap) simulation.
    def first_minute(c):
        keep = c.t <= ONSETS[c.density] + 60.0
        return Curve(c.cell_id, c.density, c.t[keep], c.area[keep])

    data = CurveSet((first_minute(data.curves[0]),))
    path = tmp_path / "data.csv"
    write_curves(path, data)
    out = tmp_path / "fit"
    common = ["fit", str(path), "--model", "discrete", "--free", "s0,sigma_prot_max", "--n-free", "12",
              "--out", str(out)]
    main(common + ["--max-iter", "1"])
    first = json.loads((out / "fit.json").read_text())
    for key in ("values", "std_errors", "covariance", "loss", "iterations", "converged"):
        assert key in first
    assert first["iterations"] == 1 and (out / "fit.png").stat().st_size > 0
    main(common + ["--max-iter", "2", "--resume"])
    resumed = json.loads((out / "fit.json").read_text())
    assert resumed["iterations"] == 2
    assert resumed["loss_history"][:2] == first["loss_history"][:2]
    assert resumed["loss"] <= first["loss"]
