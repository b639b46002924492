"""The calibration of the profile intervals over replicates of the closed-form stand-in
`jaxspread.inference.example.ClosedForm` (the loop of `benchmarks/coverage.py --stand-in`, at a few
replicates; the measured coverage is in docs/fitting.md, "Checked end to end on a closed-form
stand-in").

With a few replicates a coverage fraction says little, so what is checked is the error of each
estimate in units of its interval's own standard error, z = ln(θ̂/θ)/(half-width of the log
interval/1.96): over replicates, mean 0 and sd 1 where the intervals are right. Intervals 2×
too narrow or too wide, or a bias of more than about 1.2 standard errors, fail the first test
(fixed seeds, so it is deterministic); the second shows the bias that a relative error brings
(strict xfail: it fails once the bias is gone, and then the marker goes). About 20 s each on
2 cores.
"""

import math

import numpy as np
import pytest

import jaxspread.inference.problem as problem_module
from jaxspread.inference import ErrorModel, FitProblem, MultiStart, Profiles, fit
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
        assert all(ends == ("closed", "closed") for ends in result.interval_ends.values()), result.interval_ends
        for n in TRUTH:
            z[n].append(zs[n])
    for n, values in z.items():
        # sd 1 (0.37–1.6 for 95 % of draws of 6); intervals 2× too narrow double it, 2× too
        # wide halve it (at these seeds: sd 0.64 and 0.97, mean 0.12 and −0.58 for s0 and
        # σ_prot,max); mean 0 ± 0.41
        assert 0.45 < np.std(values, ddof=1) < 1.8, (n, values)
        assert abs(np.mean(values)) < 3.0 / math.sqrt(len(values)), (n, values)


@pytest.mark.xfail(strict=True, reason=(
    "ErrorModel.sigma is taken at the observed area (FitProblem.curve_residuals), so an observation "
    "below the truth weighs more than one above it: the fit is biased low by about 2r² of the "
    "relative error r (docs/fitting.md, 'Checked end to end on a closed-form stand-in')"))
def test_a_relative_error_does_not_bias_the_fit(monkeypatch):
    """r = 0.2 and 20 curves (four densities, five cells each) in one fit make the bias (≈ −2r²
    ≈ −8 % in s0) several of its standard errors."""
    t, areas = _stand_in(monkeypatch, densities=(100.0, 300.0, 1000.0, 3000.0))
    errors = ErrorModel(absolute=0.5, relative=0.2)
    curves = [Curve(f"{c.cell_id}_{seed}", c.density, c.t, c.area)
              for seed in range(5) for c in noisy_curves(t, areas, errors, seed, 110.0)[0]]
    z, result = _fit(CurveSet(tuple(curves)), errors)
    assert result.outcome == "converged"
    for n in TRUTH:
        assert abs(z[n]) < 3.0, (n, z[n], result.values[n])
