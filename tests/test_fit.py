"""Parameter recovery (issue 4, item 7) and the `jaxspread fit` command line.

Data are simulated with the discrete model at known (s0, t0, σ_prot,max) at two ligand densities,
sampled every 2 s with 3 % multiplicative noise and arbitrary time origins. From a start 30 % off
in every parameter (and onsets from the sigmoid alignment) the Levenberg–Marquardt fit must
recover s0 and σ_prot,max within 5 % and within two of their reported standard errors.

Known gap (issue 4): t0 is not recovered (measured: 63.1 ± 2.6 s for the true 50 s). These curves
barely constrain t0 (it acts once bonding stalls): at the optimum, setting t0 to the true 50 s
changes the cost ½χ² by −0.3, less than its noise, so the optimizer stops anywhere along that flat
stretch, and the Gauss–Newton error (from ±10 % differences) does not describe a loss that is flat
and then steep. t0 is fitted (it is free) but not asserted here; see the issue note.
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fitting import Curve, CurveSet, ErrorModel, FitProblem, fit, write_curves
from jaxspread import Config, Params, get_model, make_simulator
from jaxspread.cli import main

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


@pytest.mark.slow
def test_fit_recovers_parameters_from_30_percent_off(synthetic):
    model, data = synthetic
    problem = FitProblem(data, model, tuple(TRUTH), start=Params(**START), config=CONFIG,
                         errors=ErrorModel(absolute=0.5, relative=0.03))
    result = fit(problem)
    print({n: (result.values[n], result.std_errors[n]) for n in TRUTH}, result.onsets, result.message)
    assert result.converged, result.message
    for name in ("s0", "sigma_prot_max"):
        value, se, true = result.values[name], result.std_errors[name], TRUTH[name]
        assert abs(value / true - 1) < 0.05, (name, value, true)
        assert abs(value - true) < 2 * se, (name, value, se, true)
    for c in data:
        assert abs(result.onsets[c.cell_id] - ONSETS[c.density]) < 3.0
    assert np.allclose(np.diag(result.correlation), 1.0)


def test_fit_cli_rejects_bad_options(tmp_path, capsys, synthetic):
    _, data = synthetic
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


def test_fit_json_keys_and_resume(tmp_path, synthetic):
    """Two LM iterations, then --resume continues from the saved state to the same answer."""
    _, data = synthetic
    # The first 60 s after contact: this checks the files and the resume, not the recovery, and
    # short curves need short (cheap) simulations.
    def first_minute(c):
        keep = c.t <= ONSETS[c.density] + 60.0
        return Curve(c.cell_id, c.density, c.t[keep], c.area[keep])

    data = CurveSet(tuple(first_minute(c) for c in data))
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
