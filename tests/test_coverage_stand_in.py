"""The calibration of the profile intervals over replicates of the closed-form stand-in
`jaxspread.inference.example.ClosedForm` (the loop of `benchmarks/coverage.py --stand-in`, at a few
replicates; the measured coverage is in docs/fitting.md, "Checked end to end on a closed-form
stand-in").

With a few replicates a coverage fraction says little, so what is checked is the error of each
estimate in units of its interval's own standard error, z = ln(θ̂/θ)/(half-width of the log
interval/1.96): over replicates, mean 0 and sd 1 where the intervals are right. Intervals 2×
too narrow or too wide, or a bias of more than about 1.2 standard errors, fail the first test
(fixed seeds, so it is deterministic); the second checks that a relative error brings no bias
(σ at the fitted model, `jaxspread.inference.reweighting.Reweighting`: σ at the observed area biased s0 low
by about 2r², 10 standard errors there), the third that the reweighting reaches its fixed
point. About 20 s each on 2 cores.
"""

import math

import numpy as np
import pytest

import jaxspread.inference.problem as problem_module
from jaxspread.inference import ErrorModel, FitProblem, MultiStart, Profiles, fit, load_result
from jaxspread.app.fit_cli import format_result
from jaxspread.app.fit_output import save_fit
from jaxspread.inference.data import Curve, CurveSet
from jaxspread.inference.example import ClosedForm, closed_form_area, noisy_curves
from jaxspread import Params

TRUTH = {"s0": 0.7, "sigma_prot_max": 3200.0}


def _stand_in(monkeypatch, densities=(300.0, 3000.0), t_end=120.0):
    monkeypatch.setattr(problem_module, "make_simulator", lambda model, config, **options: ClosedForm)
    t = np.arange(0.0, t_end + 0.05, 0.1)  # fine: noisy_curves interpolates linearly
    return t, {rho: np.asarray(closed_form_area(TRUTH["s0"], TRUTH["sigma_prot_max"], rho, t)) for rho in densities}


def _fit(data, errors):
    """A local fit from 10 % off the truth, with the profile intervals; {name: z} and the result."""
    start = Params(**{n: 1.1 * v for n, v in TRUTH.items()})
    problem = FitProblem(data, "protrusive", tuple(TRUTH), start=start, errors=errors, dt=1.0)
    result = fit(problem, search=MultiStart(starts=1, polish=1), intervals=Profiles(combinations=False),
                 progress=False)
    z = {}
    for n in TRUTH:
        lo, hi = result.intervals[n]
        z[n] = math.log(result.values[n] / TRUTH[n]) / (math.log(hi / lo) / (2 * 1.96))
    return z, result


def test_profile_intervals_are_calibrated_on_the_stand_in(monkeypatch):
    """Noise of constant σ (no relative part), 6 replicates: the intervals' widths match the
    estimates' scatter, and the estimates are unbiased."""
    t, areas = _stand_in(monkeypatch)
    errors = ErrorModel(absolute=0.5, relative=0.0)
    z = {n: [] for n in TRUTH}
    for seed in range(6):
        zs, result = _fit(noisy_curves(t, areas, errors, seed, 110.0)[0], errors)
        assert result.outcome == "converged" and result.checks == {} and result.restarts == 0
        assert result.reweighting == {"rounds": 0, "change_se": 0.0, "weights_change": 0.0}  # σ constant
        assert all(ends == ("closed", "closed") for ends in result.interval_ends.values()), result.interval_ends
        for n in TRUTH:
            z[n].append(zs[n])
    for n, values in z.items():
        # sd 1 (0.37–1.6 for 95 % of draws of 6); intervals 2× too narrow double it, 2× too
        # wide halve it (at these seeds: sd 0.64 and 0.97, mean 0.12 and −0.58 for s0 and
        # σ_prot,max); mean 0 ± 0.41
        assert 0.45 < np.std(values, ddof=1) < 1.8, (n, values)
        assert abs(np.mean(values)) < 3.0 / math.sqrt(len(values)), (n, values)


def test_a_relative_error_does_not_bias_the_fit(monkeypatch):
    """r = 0.2 and 20 curves (four densities, five cells each) in one fit make the bias of σ at
    the observed area (≈ −2r² ≈ −8 % in s0) several of its standard errors; σ at the model has
    none."""
    t, areas = _stand_in(monkeypatch, densities=(100.0, 300.0, 1000.0, 3000.0))
    errors = ErrorModel(absolute=0.5, relative=0.2)
    curves = [Curve(f"{c.cell_id}_{seed}", c.density, c.t, c.area)
              for seed in range(5) for c in noisy_curves(t, areas, errors, seed, 110.0)[0]]
    z, result = _fit(CurveSet(tuple(curves)), errors)
    assert result.outcome == "converged"
    for n in TRUTH:
        assert abs(z[n]) < 3.0, (n, z[n], result.values[n])
    assert result.reweighting["rounds"] >= 1 and result.reweighting["change_se"] <= 1e-3, result.reweighting


def test_the_reweighting_reaches_its_fixed_point(monkeypatch, tmp_path):
    """With r = 0.2 the weights are recomputed at the fitted model until they no longer move the
    optimum (≤ 1e-3 standard errors), and the reported loss is the one under σ at the reported
    model: recomputed here from the closed form, without the fit's residual code."""
    t, areas = _stand_in(monkeypatch, densities=(100.0, 300.0, 1000.0, 3000.0))
    errors = ErrorModel(absolute=0.5, relative=0.2)
    data, _ = noisy_curves(t, areas, errors, 0, 110.0)
    problem = FitProblem(data, "protrusive", tuple(TRUTH), start=Params(**{n: 1.1 * v for n, v in TRUTH.items()}),
                         errors=errors, dt=1.0)
    result = fit(problem, search=MultiStart(starts=1, polish=1), intervals=None, progress=False)
    assert result.outcome == "converged" and "reweighting" not in result.checks, result.checks
    assert 1 <= result.reweighting["rounds"] <= 5 and result.reweighting["change_se"] <= 1e-3, result.reweighting
    loss = {"model": 0.0, "observed": 0.0}
    for c in data:
        model = np.asarray(closed_form_area(result.values["s0"], result.values["sigma_prot_max"], c.density,
                                            np.maximum(c.t - result.onsets[c.cell_id], 0.0)))
        for at, where in ((model, "model"), (c.area, "observed")):
            loss[where] += 0.5 * float(np.sum(((model - c.area) / errors.sigma(at)) ** 2))
    assert result.loss == pytest.approx(loss["model"], rel=1e-5)
    assert abs(result.loss - loss["observed"]) > 1e-2 * result.loss  # not σ at the observations
    # fit.json and the table report the rounds and the last change
    save_fit(result, tmp_path / "fit.json")
    back = load_result(tmp_path / "fit.json")
    assert back.reweighting == result.reweighting
    assert result.predicted_chi2 >= 0.0 and back.predicted_chi2 == pytest.approx(result.predicted_chi2)
    assert f"σ at the fitted model after {result.reweighting['rounds']} reweighting rounds" in format_result(result)
