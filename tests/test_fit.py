"""Parameter recovery by `jaxspread.inference.fit`, and the `jaxspread fit` command line.

Data are simulated with the discrete model at known (s0, t0, σ_prot,max) at two ligand densities,
sampled every 2 s with 3 % multiplicative noise and arbitrary time origins. From a start 40 % off
in every parameter the default fit (global search, local polish, profile intervals) runs once
(module fixture, `slow`); then:

- the global search did its job: its loss is within 0.5 % of the loss of a local fit started at
  the truth, the onsets are recovered within 3 s and the product s0·σ_prot,max (the protrusive
  force per unit length of contact line, which the curves fix: notebook 03) within 5 %;
- every 95 % interval (and that of the product) holds its fitted value, profiled where the
  loss's roughness allows it; the intervals of s0 and σ_prot,max hold the truth and are
  informative (half-width under 10 %). Not "within 5 % of the truth": on these data s0's
  standard error is ≈ 2.8 %, so 5 % is under 2 SE, and along the t0 ridge (s0 and σ_prot,max
  make up for t0) the loss has near-equal basins: the search's optimum at t0 ≈ 38 s has
  s0 = 0.664 (5.1 % off, interval 0.629–0.702), the fit from the truth t0 ≈ 47 s, s0 = 0.697,
  within 0.6 χ² of each other. t0 to 5 % is not met (strict xfail) for that reason.

The command line: bad options exit with status 2 before any simulation; a fit writes fit.json and
`--resume` continues it (`slow`).
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread.inference import Curve, CurveSet, ErrorModel, FitProblem, MultiStart, Profiles, fit, write_curves
from jaxspread import Config, Params, get_model, make_simulator
from jaxspread.app.main import main

TRUTH = {"s0": 0.7, "t0": 50.0, "sigma_prot_max": 3200.0}
START = {"s0": 0.7 * 1.4, "t0": 50.0 * 0.6, "sigma_prot_max": 3200.0 * 1.4}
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


def _problem(data, model, start):
    return FitProblem(data, model, tuple(TRUTH), start=Params(**start), config=CONFIG,
                      errors=ErrorModel(absolute=0.5, relative=0.03))


@pytest.fixture(scope="module")
def recovery(synthetic):
    model, data = synthetic
    problem = _problem(data, model, START)
    result = fit(problem)
    print({n: (result.values[n], result.std_errors.get(n), result.intervals.get(n)) for n in TRUTH}, result.onsets,
          result.message)
    return problem, data, result


@pytest.mark.slow
def test_global_search_reaches_the_loss_of_the_fit_from_the_truth(recovery, synthetic):
    problem, data, result = recovery
    from_truth = fit(_problem(data, synthetic[0], TRUTH), search=MultiStart(starts=1, polish=1), intervals=None)
    print(f"loss: global search from 40 % off {result.loss:.3f}, local fit from the truth {from_truth.loss:.3f}",
          {n: from_truth.values[n] for n in TRUTH})
    assert result.loss <= 1.005 * from_truth.loss
    assert len(result.starts) == MultiStart().starts and len(result.optima) == MultiStart().polish
    for c in data:
        assert abs(result.onsets[c.cell_id] - ONSETS[c.density]) < 3.0
    force = result.values["s0"] * result.values["sigma_prot_max"]
    assert abs(force / (TRUTH["s0"] * TRUTH["sigma_prot_max"]) - 1) < 0.05, force


@pytest.mark.slow
def test_intervals_hold_the_fit_and_those_of_s0_sigma_the_truth(recovery):
    _, _, result = recovery
    assert result.outcome in ("converged", "stalled"), result.message
    # Profiles where the loss's roughness allows them (`Profiles.max_roughness`), else each
    # interval is the Gauss–Newton one of the loss's trend, and the check says why.
    trend = max(result.roughness.values()) / result.residual_variance > Profiles().max_roughness
    for name in TRUTH:
        lo, hi = result.intervals[name]
        assert lo < result.values[name] < hi, (name, lo, hi)
        if trend:
            assert result.interval_ends[name] == ("rough", "rough") and "too rough" in result.checks["intervals"]
        else:
            assert name in result.profiles and len(result.profiles[name]["values"]) >= 3
    combo = result.combinations["s0*sigma_prot_max"]
    assert combo["interval"][0] < combo["value"] < combo["interval"][1]
    for name in ("s0", "sigma_prot_max"):
        lo, hi = result.intervals[name]
        assert lo < TRUTH[name] < hi, (name, result.values[name], lo, hi)
        assert hi - lo < 0.2 * result.values[name], (name, lo, hi)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="t0 is not recovered to 5 %: s0 and σ_prot,max make up for it; its "
                   "profile interval is wide (see the module docstring)")
def test_fit_recovers_t0(recovery):
    assert abs(recovery[2].values["t0"] / TRUTH["t0"] - 1) < 0.05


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
              "--starts", "3", "--polish", "1", "--no-intervals", "--out", str(out)]
    main(common + ["--max-iter", "1"])
    first = json.loads((out / "fit.json").read_text())
    for key in ("values", "intervals", "std_errors", "covariance", "loss", "iterations", "converged", "outcome",
                "optima", "starts"):
        assert key in first
    # --max-iter bounds the polish; `iterations` also counts the reweighting rounds' iterations.
    assert first["optima"][0]["iterations"] == 1 and (out / "fit.png").stat().st_size > 0
    assert (out / "waterfall.png").stat().st_size > 0 and len(first["starts"]) == 3
    main(common + ["--max-iter", "2", "--resume"])
    resumed = json.loads((out / "fit.json").read_text())
    assert resumed["optima"][0]["iterations"] == 2
    assert resumed["loss_history"][:2] == first["loss_history"][:2]
    assert resumed["loss"] <= first["loss"]
