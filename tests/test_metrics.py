"""Sigmoid fits, per-density statistics, alignment and the summary plot (jaxspread/inference/sigmoids.py,
metrics.py; the plot: jaxspread/app/fit_plots.py)."""

import math

import numpy as np
import pytest

from jaxspread.inference.data import Curve, CurveSet
from jaxspread.app.fit_plots import plot_summary
from jaxspread.inference.metrics import aligned_curves, aligned_mean_curves, format_table, mean_sd_sem, summarize
from jaxspread.inference.sigmoids import SigmoidFit, fit_sigmoids

NOISE_UM2 = 4.0  # Gaussian noise on the synthetic areas, µm²: a few % of a ~250 µm² plateau


def _sigmoid(t, a_max, t_half, w):
    return a_max / (1.0 + np.exp(-(t - t_half) / w))


def _standard_errors(t, a_max, t_half, w, sigma):
    """Asymptotic standard errors of (A_max, t_half, w): sqrt(diag(sigma² (JᵀJ)⁻¹)) at the truth."""
    s = _sigmoid(t, 1.0, t_half, w)
    ds = s * (1.0 - s)
    jac = np.stack([s, -a_max * ds / w, -a_max * ds * (t - t_half) / w**2], axis=1)
    return np.sqrt(np.diag(sigma**2 * np.linalg.inv(jac.T @ jac)))


# (density, A_max µm², t_half s, w s, sampling interval s, duration s): different lengths exercise
# the padding and the mask; the last cell starts part-way up its rise.
TRUTH = [
    (30.0, 250.0, 80.0, 12.0, 2.0, 240.0),
    (30.0, 180.0, 110.0, 20.0, 3.0, 300.0),
    (300.0, 300.0, 60.0, 8.0, 1.0, 150.0),
    (300.0, 220.0, 15.0, 15.0, 2.0, 200.0),
]


@pytest.fixture(scope="module")
def noisy():
    rng = np.random.default_rng(20240611)
    curves = []
    for i, (rho, a_max, t_half, w, step, duration) in enumerate(TRUTH):
        t = np.arange(0.0, duration + step / 2, step)
        area = _sigmoid(t, a_max, t_half, w) + rng.normal(0.0, NOISE_UM2, t.size)
        curves.append(Curve(f"cell{i}", rho, t, area))
    cs = CurveSet(tuple(curves))
    return cs, fit_sigmoids(cs)


def test_fit_recovers_parameters_within_four_standard_errors(noisy):
    """Tolerance: 4 asymptotic standard errors (σ²(JᵀJ)⁻¹ at the truth, σ = NOISE_UM2).

    Least squares with Gaussian noise is unbiased to first order with exactly these errors, so a
    correct fitter misses by more than 4 SE with probability ~6e-5 per parameter; the seed is
    fixed, so the test is deterministic. The SEs here are 0.2-2 % of the values. (Over 200 seeds
    the errors in SE units had mean |·| < 0.16, SD 0.91-1.05 and maximum 3.6.)
    """
    cs, fits = noisy
    for curve, fit, (_, a_max, t_half, w, _, _) in zip(cs, fits, TRUTH):
        assert fit.converged
        assert fit.cell_id == curve.cell_id and fit.n_points == curve.t.size
        se = _standard_errors(curve.t, a_max, t_half, w, NOISE_UM2)
        error = np.array([fit.a_max - a_max, fit.t_half - t_half, fit.w - w])
        assert np.all(np.abs(error) < 4.0 * se), (curve.cell_id, error / se)
        # RMS residual ≈ σ: the sample SD of n normals has relative spread 1/sqrt(2n)
        assert abs(fit.rms / NOISE_UM2 - 1.0) < 4.0 / math.sqrt(2 * curve.t.size)


def test_fit_is_exact_on_noise_free_data_and_independent_of_padding():
    """Without noise the optimum is the truth: the solver itself must reach it to 1e-8 relative,
    whether a cell is fitted alone or padded next to a longer one."""
    t_short, t_long = np.arange(0.0, 150.0, 2.0), np.arange(0.0, 400.0, 1.0)
    short = Curve("short", 30.0, t_short, _sigmoid(t_short, 200.0, 70.0, 10.0))
    long_ = Curve("long", 30.0, t_long, _sigmoid(t_long, 280.0, 150.0, 25.0))
    (alone,) = fit_sigmoids(CurveSet((short,)))
    padded_short, fit_long = fit_sigmoids(CurveSet((short, long_)))
    for fit, truth in ((alone, (200.0, 70.0, 10.0)), (padded_short, (200.0, 70.0, 10.0)),
                       (fit_long, (280.0, 150.0, 25.0))):
        assert fit.converged
        np.testing.assert_allclose([fit.a_max, fit.t_half, fit.w], truth, rtol=1e-8)
        assert fit.rms < 1e-6


def test_max_slope_is_a_max_over_4w_and_matches_finite_differences(noisy):
    _, fits = noisy
    for fit in fits:
        assert fit.max_slope == fit.a_max / (4.0 * fit.w)
        # central difference of the fitted curve at t_half: O(h²) error ~ A_max h²/w³, < 1e-7 here
        h = 1e-3 * fit.w
        slope_fd = (fit.area(fit.t_half + h) - fit.area(fit.t_half - h)) / (2.0 * h)
        assert slope_fd == pytest.approx(fit.max_slope, rel=1e-6)
        # and it is the maximum slope: no larger finite-difference slope on a fine grid
        t = np.linspace(fit.t_half - 10 * fit.w, fit.t_half + 10 * fit.w, 4001)
        slopes = np.diff(fit.area(t)) / np.diff(t)
        assert slopes.max() <= fit.max_slope * (1 + 1e-9)
        assert slopes.max() == pytest.approx(fit.max_slope, rel=1e-4)


def test_mean_sd_sem_against_hand_formula():
    x = [2.0, 3.5, 4.0, 7.5]
    mean = (2.0 + 3.5 + 4.0 + 7.5) / 4
    sd = math.sqrt(sum((v - mean) ** 2 for v in x) / (4 - 1))
    assert mean_sd_sem(x) == pytest.approx((4.25, sd, sd / 2.0), rel=1e-14)
    assert sd == pytest.approx(math.sqrt(16.25 / 3), rel=1e-14)
    m1, sd1, sem1 = mean_sd_sem([5.0])
    assert m1 == 5.0 and math.isnan(sd1) and math.isnan(sem1)
    assert all(math.isnan(v) for v in mean_sd_sem([]))


def _fit(cell_id, density, a_max, w, converged=True):
    return SigmoidFit(cell_id, density, a_max, 50.0, w, 1.0, 20, converged)


def test_summarize_groups_by_density_and_skips_failed_fits():
    t = np.array([0.0, 1.0])
    cs = CurveSet(tuple(Curve(f"c{i}", rho, t, t) for i, rho in enumerate([300, 30, 30, 30, 300])))
    fits = [
        _fit("c0", 300, 200.0, 10.0),
        _fit("c1", 30, 100.0, 10.0),
        _fit("c2", 30, 160.0, 20.0),
        _fit("c3", 30, 999.0, 1.0, converged=False),
        _fit("c4", 300, 240.0, 15.0),
    ]
    low, high = summarize(cs, fits)
    assert (low.density, low.n_cells, low.n_failed) == (30.0, 2, 1)
    assert (high.density, high.n_cells, high.n_failed) == (300.0, 2, 0)
    # speeds at 30: 100/40 = 2.5 and 160/80 = 2.0 -> mean 2.25, SD |2.5-2.0|/sqrt(2), SEM SD/sqrt(2)
    assert low.speed_mean == pytest.approx(2.25)
    assert low.speed_sd == pytest.approx(0.5 / math.sqrt(2))
    assert low.speed_sem == pytest.approx(0.25)
    assert low.plateau_mean == pytest.approx(130.0)
    assert low.plateau_sem == pytest.approx(30.0)
    assert high.speed_mean == pytest.approx((5.0 + 4.0) / 2)
    table = format_table([low, high])
    assert len(table.splitlines()) == 4 and "2.25 ± 0.25" in table
    with pytest.raises(ValueError, match="do not match"):
        summarize(cs, fits[::-1])


def _shifted_sigmoids():
    """Noise-free cells with one shape, different half-rise times and unrelated sampling grids."""
    curves = []
    cells = [(40.0, 0.0, 0.7), (95.3, 3.1, 1.3), (61.7, 1.0, 0.9)]  # (t_half, first time, step), s
    for i, (t_half, start, step) in enumerate(cells):
        t = np.arange(start, t_half + 100.0, step)
        curves.append(Curve(f"s{i}", 100.0, t, _sigmoid(t, 200.0, t_half, 10.0)))
    return CurveSet(tuple(curves))


def test_alignment_puts_every_half_rise_at_zero():
    cs = _shifted_sigmoids()
    fits = fit_sigmoids(cs)
    aligned = aligned_curves(cs, fits)
    for fit in fit_sigmoids(aligned):
        assert abs(fit.t_half) < 1e-6
    (mean,) = aligned_mean_curves(cs, fits, dt=0.5).values()
    i0 = int(np.flatnonzero(mean.t == 0.0)[0])
    # linear interpolation error of the sigmoid is ≤ step²/8·max|A''| ≈ 1.3²/8·200·0.096/10² ≈ 0.04
    # µm² (and vanishes at t_half, where A'' = 0); identical shapes give SEM ≈ that error
    assert mean.mean[i0] == pytest.approx(100.0, abs=0.05)
    assert np.all(mean.sem < 0.05)
    np.testing.assert_allclose(mean.mean, _sigmoid(mean.t, 200.0, 0.0, 10.0), atol=0.05)
    assert np.all(np.diff(mean.t) == pytest.approx(0.5))


def test_aligned_mean_only_where_two_cells_have_data():
    cs = _shifted_sigmoids()
    fits = fit_sigmoids(cs)
    (mean,) = aligned_mean_curves(cs, fits, dt=1.0).values()
    ranges = sorted((c.t[0], c.t[-1]) for c in aligned_curves(cs, fits))
    starts = sorted(r[0] for r in ranges)
    ends = sorted(r[1] for r in ranges)
    # ≥ 2 of 3 cells observed: from the second-earliest start to the second-latest end
    assert mean.t[0] == math.ceil(starts[1])
    assert mean.t[-1] == math.floor(ends[1])
    assert set(mean.n.tolist()) <= {2, 3} and 3 in mean.n
    # SEM against the hand formula at one grid time
    j = len(mean.t) // 3
    values = [np.interp(mean.t[j], c.t, c.area) for c in aligned_curves(cs, fits)
              if c.t[0] <= mean.t[j] <= c.t[-1]]
    assert len(values) == mean.n[j]
    assert mean.sem[j] == pytest.approx(np.std(values, ddof=1) / math.sqrt(len(values)))
    assert mean.mean[j] == pytest.approx(np.mean(values))


def test_plot_summary_writes_a_png(noisy, tmp_path):
    cs, fits = noisy
    path = tmp_path / "summary.png"
    plot_summary(cs, fits, path)
    data = path.read_bytes()
    assert len(data) > 10_000 and data[:8] == b"\x89PNG\r\n\x1a\n"
