"""Spreading trajectories against the paper (docs/numerics.md §4 items 5–7, 9–12).

Each model runs once per module (batched over parameters with `vmap`) and the tests read the
trajectories. Resolution: 32 free-surface elements (finer than the default 24).
"""

import numpy as np
import pytest

from jaxspread import Config, Params, get_model, simulate, stack_params
from jaxspread.physics import laws
from jaxspread.physics.analytic import young_dupre_contact_area

pytestmark = pytest.mark.slow

T_SAVE = np.arange(0.0, 201.0, 2.0)
T_BROWNIAN = np.arange(0.0, 401.0, 4.0)  # the paper's Brownian-zipper runs last 400 s


def run_batch(model, params_list, t_save):
    """Trajectories for several parameter sets in one batch (`jaxspread.simulate`)."""
    traj = simulate(stack_params(params_list), model, t_save, Config(n_free=32, n_disk=16))
    assert np.all(traj.status == 0), traj.message()
    return traj


def max_slope(t, area):
    return np.max(np.diff(area) / np.diff(t))


@pytest.fixture(scope="module")
def protrusive():
    # Default parameters, then Fig 5D's s0 series with σ_prot,max·s0 = 2.8 mN/m (2800 Pa·µm).
    base = Params(mu=1660.0)
    series = [base] + [base.replace(s0=s0, sigma_prot_max=2800.0 / s0) for s0 in (0.4, 2.0)]
    return run_batch(get_model("protrusive"), series, T_SAVE)


def test_volume_is_conserved_over_200_s(protrusive):
    v = np.asarray(protrusive.volume)
    v0 = Params().volume0
    assert np.max(np.abs(v / v0 - 1)) < 1e-3
    # The flow itself conserves volume: the largest correction in one step is tiny.
    assert np.max(np.asarray(protrusive.volume_correction)) < 1e-4


def test_protrusive_zipper_is_sigmoidal_and_slows_near_90_s(protrusive):
    # Fig 5B: slow start, steepest in mid-spreading, slowing around 90 s.
    t, a = T_SAVE, np.asarray(protrusive.contact_area[0])
    rate = np.diff(a) / np.diff(t)
    t_mid = 0.5 * (t[1:] + t[:-1])
    assert a[5] / t[5] < 0.6 * rate.max()  # slow start: the first 10 s well below the peak rate
    assert 30.0 < t_mid[np.argmax(rate)] < 90.0
    assert rate[t_mid > 120].max() < 0.25 * rate.max()
    assert 1.5 < rate.max() < 6.0  # "of order 3 µm²/s"


def test_reference_transition_areas(protrusive):
    # The reference's runs reach A_c ≈ 98.2 µm² at A_cell = 1.26 A_cell,0 and ≈ 119.8 µm² at
    # 1.39 A_cell,0 (docs/model.md §7, "Experimental facts"); within 10 %.
    ratio = np.asarray(protrusive.cell_area[0]) / Params().cell_area0
    a = np.asarray(protrusive.contact_area[0])
    for x, expected in ((1.26, 98.2), (1.39, 119.8)):
        assert abs(np.interp(x, ratio, a) / expected - 1) < 0.1


def lamella_thickness(r, z, behind=1.0):
    """Height of the upper free surface 1 µm behind the leading edge (µm)."""
    r, z = np.asarray(r), np.asarray(z)
    target = r[-1] - behind
    j = np.argmax(r >= target)  # first node from the pole past that radius
    return np.interp(target, r[j - 1 : j + 1], z[j - 1 : j + 1])


def test_smaller_s0_gives_thinner_lamella(protrusive):
    # Fig 5D at 120 s: s0 = 0.4 µm a thin pseudopod, s0 = 2.0 µm a thick one.
    k = np.argmin(np.abs(T_SAVE - 120.0))
    thin = lamella_thickness(protrusive.r[1, k], protrusive.z[1, k])
    thick = lamella_thickness(protrusive.r[2, k], protrusive.z[2, k])
    assert thin < 0.75 * thick


@pytest.fixture(scope="module")
def brownian():
    densities = (100.0, 300.0, 1000.0)
    params = [Params(mu=200.0, rho_l=rho) for rho in densities]
    return densities, run_batch(get_model("brownian"), params, T_BROWNIAN)


def test_brownian_zipper_fastest_at_first_contact(brownian):
    # Fig 3B–C: spreading rate decreases monotonically; early log-log slope near 0.5.
    _, traj = brownian
    for a in np.asarray(traj.contact_area):
        rate = np.diff(a) / np.diff(T_BROWNIAN)
        assert np.argmax(rate) == 0
        early = (T_BROWNIAN > 0) & (T_BROWNIAN <= 24)
        slope = np.polyfit(np.log(T_BROWNIAN[early]), np.log(a[early]), 1)[0]
        assert 0.3 < slope < 0.7, slope


def test_brownian_equilibrium_rises_with_density(brownian):
    # Fig 3B/4: equilibrium areas rise several-fold with ligand density; plateau reached.
    densities, traj = brownian
    final = np.asarray(traj.contact_area[:, -1])
    assert np.all(np.diff(final) > 0)
    assert final[-1] > 1.8 * final[0]
    late = np.asarray(traj.contact_area[:, -1] - traj.contact_area[:, -13])  # last 48 s
    assert np.all(late < 0.01 * final)


def young_dupre(rho):
    p = Params()
    gamma = 7 * np.pi / 12 * p.sigma_o * rho * p.D0**3
    return young_dupre_contact_area(gamma, p.volume0, laws.tension, p.cell_area0)


def test_force_form_equilibrium_lies_in_the_band_of_the_resolution_study(brownian):
    # Eq 6 as a force sum is not an energy variation: benchmarks/adhesion_resolution.py finds its
    # 400-s areas at 0.879–0.880 (100 µm⁻²), 0.876–0.879 (300) and 0.895–0.904 (1000) of
    # Young–Dupré at 32–64 elements (contact-line spacing 11 → 2.5 nm), with a corner flow of
    # 8, 20, 57 nm/s that does not decay (docs/validation.md §3). Here: that band, ±1 %.
    densities, traj = brownian
    band = {100.0: (0.869, 0.890), 300.0: (0.866, 0.889), 1000.0: (0.885, 0.914)}
    for rho, a in zip(densities, np.asarray(traj.contact_area[:, -1])):
        lo, hi = band[rho]
        assert lo < a / young_dupre(rho) < hi, (rho, a, young_dupre(rho))


@pytest.fixture(scope="module")
def brownian_energy():
    densities = (100.0, 300.0)
    params = [Params(mu=200.0, rho_l=rho) for rho in densities]
    t_save = np.arange(0.0, 601.0, 4.0)  # to equilibrium: at 400 s A_c still rises by 2e-3 µm²/s
    return densities, run_batch(get_model("brownian", adhesion="energy"), params, t_save)


def test_energy_form_equilibrium_matches_young_dupre(brownian_energy):
    # The energy-consistent traction satisfies Young–Dupré up to the finite range of the
    # potential (D0 = 50 nm): within 2 % at 100 and 300 µm⁻² (numerics.md §4 item 7), at rest.
    densities, traj = brownian_energy
    for rho, a in zip(densities, np.asarray(traj.contact_area)):
        assert abs(a[-1] / young_dupre(rho) - 1) < 0.02, (rho, a[-1], young_dupre(rho))
        assert abs(a[-1] - a[-26]) < 0.005 * a[-1]  # the last 100 s: at rest


def test_continuum_adhesion_matters_less_with_protrusion(brownian):
    # Fig 6A vs Fig 3B: with protrusion, adhesion speeds spreading somewhat, far less than it
    # changes the Brownian zipper.
    params = [Params(rho_l=rho) for rho in (100.0, 1000.0)]
    traj = run_batch(get_model("protrusive-adhesion"), params, T_SAVE[:51])
    a = np.asarray(traj.contact_area)
    pa_gain = a[1, -1] / a[0, -1] - 1
    densities, bz = brownian
    bz_gain = float(bz.contact_area[2, -1] / bz.contact_area[0, -1]) - 1
    assert pa_gain >= 0
    assert pa_gain < 0.25 * bz_gain


@pytest.fixture(scope="module")
def discrete():
    densities = (30.0, 100.0, 1000.0, 10000.0)
    params = [Params(rho_l=rho) for rho in densities]
    return densities, run_batch(get_model("discrete"), params, T_SAVE)


def test_discrete_speeds_nearly_independent_of_density(discrete):
    # Figs 7B, 8A: maximal slopes over 30–10,000 µm⁻² within ±25 % of their mean.
    _, traj = discrete
    slopes = np.array([max_slope(T_SAVE, a) for a in np.asarray(traj.contact_area)])
    assert np.all(np.abs(slopes / slopes.mean() - 1) < 0.25), slopes


def test_discrete_plateau_increases_with_density(discrete):
    # Fig 8B: maximal contact area increases with ligand density.
    _, traj = discrete
    final = np.asarray(traj.contact_area[:, -1])
    assert np.all(np.diff(final) > 0), final


def test_receptor_limited_variant_lowers_highest_density_plateau(discrete):
    # Fig 8B (dashed): receptors (1000 µm⁻²) limit bonds at the highest ligand density.
    densities, traj = discrete
    limited = run_batch(get_model("discrete-receptor"), [Params(rho_l=densities[-1])], T_SAVE)
    assert float(limited.contact_area[0, -1]) < float(traj.contact_area[-1, -1])
