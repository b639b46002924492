"""Tests of jaxspread.physics.laws (Eqs 1, 11, 12, 13) and jaxspread.physics.params, each against a named formula or number."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread.physics import laws
from jaxspread.physics.params import Params, names, params_from_strings, validate

A_CELL0 = math.pi * 8.5**2  # 226.98 µm²


def _printed_blend(x_ratio):
    """The printed quadratic blend of Eq 1, 0.7405x² − 0.0325x + 0.0225, x = X − 1 (docs/model.md)."""
    x = x_ratio - 1.0
    return 0.7405 * x**2 - 0.0325 * x + 0.0225


def _slope(fn, x):
    return float(jax.grad(lambda v: fn(v))(jnp.asarray(x)))


# --- Eq 1: tension ---------------------------------------------------------------------------


def test_tension_outer_branches_match_the_printed_lines():
    """X < 1.13: 0.01 + 0.16(X − 1); X ≥ 1.39: 0.0516 + 0.545(X − 1.26) (docs/model.md, Eq 1)."""
    low = np.array([0.9, 1.0, 1.05, 1.1, 1.129])
    high = np.array([1.39, 1.5, 2.0, 3.0])
    np.testing.assert_allclose(laws.tension(low), 0.01 + 0.16 * (low - 1.0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        laws.tension(high), 0.0516 + 0.545 * (high - 1.26), rtol=0, atol=1e-15
    )
    assert float(laws.tension(1.0)) == pytest.approx(0.01, abs=1e-16)


def test_tension_blend_is_the_printed_quadratic_to_its_digits():
    """On [1.13, 1.39] the derived C¹ quadratic is within 1.06e-5 mN/m of the printed blend (Eq 1).

    1.06e-5 is the printed formula's own mismatch with the line at X = 1.13
    (0.7405·0.13² − 0.0325·0.13 + 0.0225 = 0.03078945 vs 0.0308), i.e. its rounding.
    """
    x = np.linspace(1.13, 1.39, 201)[:-1]
    for slope in (0.545, 0.54506):
        diff = np.abs(np.asarray(laws.tension(x, upper_slope=slope)) - _printed_blend(x))
        assert diff.max() <= 1.0551e-5
    # The derived coefficients for the paper's slope 0.545.
    c = (0.545 - 0.16) / 0.52
    x0 = x - 1.0
    expected = c * x0**2 - 0.0325 * x0 + (0.01 + c * 0.0169)
    np.testing.assert_allclose(laws.tension(x), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("knot, slope_left, slope_right", [(1.13, 0.16, 0.16), (1.39, 0.545, 0.545)])
def test_tension_is_c1_at_the_knots(knot, slope_left, slope_right):
    """Value and slope (jax.grad) agree on both sides of each knot and equal the adjoining lines' slopes."""
    eps = 1e-9
    left, right = float(laws.tension(knot - eps)), float(laws.tension(knot + eps))
    assert abs(right - left - slope_left * 2 * eps) < 1e-13  # no jump beyond the slope's share
    g_left, g_right = _slope(laws.tension, knot - eps), _slope(laws.tension, knot + eps)
    assert g_left == pytest.approx(slope_left, abs=1e-8)
    assert g_right == pytest.approx(slope_right, abs=1e-8)


def test_tension_blend_lies_above_both_lines():
    """Both lines of Eq 1 give 0.0516 mN/m at X = 1.26; the convex blend is 0.0516 + c·0.13² there."""
    c = (0.545 - 0.16) / 0.52
    assert float(laws.tension(1.26)) == pytest.approx(0.0516 + c * 0.13**2, rel=1e-14)  # 0.064113
    x = np.linspace(1.131, 1.389, 50)
    tau = np.asarray(laws.tension(x))
    assert np.all(tau > 0.01 + 0.16 * (x - 1.0)) and np.all(tau > 0.0516 + 0.545 * (x - 1.26))


def test_tension_jit_vmap_grad():
    """jit and vmap give the eager values; gradients are finite everywhere."""
    x = jnp.linspace(0.95, 2.5, 97)
    np.testing.assert_allclose(jax.jit(laws.tension)(x), laws.tension(x), rtol=1e-15)
    np.testing.assert_allclose(jax.vmap(laws.tension)(x), laws.tension(x), rtol=1e-15)
    grads = jax.vmap(jax.grad(laws.tension))(x)
    assert np.all(np.isfinite(grads)) and np.all(np.asarray(grads) > 0)


# --- Eq 11: protrusion strength --------------------------------------------------------------

A_TRANS = 98.1575


def test_protrusion_lower_branch_below_1_13():
    """X ≤ 1.13: P = 0.05 + 0.3·A_c/A_c,trans exactly (Eq 11, first case)."""
    a_c = np.array([0.05, 10.0, 50.0, 98.0, 150.0])
    for x in (1.0, 1.05, 1.13):
        np.testing.assert_allclose(
            laws.protrusion_fraction(x, a_c, A_TRANS), 0.05 + 0.3 * a_c / A_TRANS, rtol=1e-15
        )


def test_protrusion_lower_branch_uses_reference_area_when_given():
    """With lower_reference_area, the lower branch divides by it, not by A_c,trans."""
    p = laws.protrusion_fraction(1.05, 40.0, 0.3, lower_reference_area=100.0)
    assert float(p) == pytest.approx(0.05 + 0.3 * 0.4, rel=1e-15)


def test_protrusion_middle_branch_above_1_39():
    """X ≥ 1.39 and A_c,trans ≤ A_c < A_c,trans + 100: P = 0.35 + 0.65((A_c − A_c,trans)/120)^½."""
    a_c = A_TRANS + np.array([0.0, 1e-6, 1.0, 21.66, 60.0, 99.999])
    excess = a_c - A_TRANS  # as rounded in float64
    for x in (1.39, 1.5, 2.0):
        np.testing.assert_allclose(
            laws.protrusion_fraction(x, a_c, A_TRANS),
            0.35 + 0.65 * np.sqrt(excess / 120.0),
            rtol=1e-14,
        )


def test_protrusion_saturates_at_exactly_one():
    """X ≥ 1.39 and A_c ≥ A_c,trans + 140: P = 1 exactly; never above 1 anywhere."""
    p = laws.protrusion_fraction(1.5, A_TRANS + np.array([140.0, 141.0, 500.0]), A_TRANS)
    np.testing.assert_array_equal(p, 1.0)
    x = np.linspace(0.9, 2.0, 45)[:, None]
    a_c = np.linspace(0.0, 1000.0, 101)[None, :]
    p = np.asarray(laws.protrusion_fraction(x, a_c, A_TRANS))
    assert p.max() <= 1.0 and p.min() >= 0.05


def test_protrusion_saturation_blend_matches_reference_numbers():
    """At A_c,trans + 100: value 0.94337, slope 0.0029668 µm⁻² (REFERENCE §3.2); at +140: 1, slope 0."""
    fn = lambda a: laws.protrusion_fraction(1.5, a, A_TRANS)
    assert float(fn(A_TRANS + 100.0)) == pytest.approx(0.35 + 0.65 * math.sqrt(100 / 120), rel=1e-15)
    assert float(fn(A_TRANS + 100.0)) == pytest.approx(0.94337, abs=5e-6)
    assert _slope(fn, A_TRANS + 100.0 + 1e-9) == pytest.approx(0.0029668, abs=5e-8)
    assert _slope(fn, A_TRANS + 140.0 - 1e-9) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("excess", [100.0, 140.0])
def test_protrusion_is_c1_in_contact_area_at_blend_ends(excess):
    """Value and dP/dA_c continuous at A_c,trans + 100 and + 140 (for X in and above the X-blend)."""
    for x in (1.3, 1.5):
        fn = lambda a: laws.protrusion_fraction(x, a, A_TRANS)
        a0 = A_TRANS + excess
        assert abs(float(fn(a0 + 1e-9)) - float(fn(a0 - 1e-9))) < 1e-10
        assert _slope(fn, a0 + 1e-9) == pytest.approx(_slope(fn, a0 - 1e-9), abs=1e-9)


@pytest.mark.parametrize("knot", [1.13, 1.39])
def test_protrusion_is_c1_in_area_ratio_at_blend_ends(knot):
    """Value and dP/dX continuous at X = 1.13 and 1.39 (the C¹ cubic blend in X)."""
    for a_c in (50.0, A_TRANS + 30.0, A_TRANS + 120.0):
        fn = lambda x: laws.protrusion_fraction(x, a_c, A_TRANS)
        assert abs(float(fn(knot + 1e-9)) - float(fn(knot - 1e-9))) < 1e-9
        assert _slope(fn, knot + 1e-9) == pytest.approx(_slope(fn, knot - 1e-9), abs=1e-7)


def test_protrusion_branches_meet_at_transition():
    """At X = 1.26 and A_c = A_c,trans both Eq 11 branches give 0.35, so the blend does too."""
    assert float(laws.protrusion_fraction(1.26, A_TRANS, A_TRANS)) == pytest.approx(0.35, abs=1e-15)


def test_protrusion_monotonic_in_contact_area():
    """P is non-decreasing in A_c for every X (dense grid, including A_c < A_c,trans)."""
    a_c = np.linspace(0.0, 400.0, 4001)
    for x in (1.0, 1.13, 1.2, 1.26, 1.3, 1.39, 1.6):
        p = np.asarray(laws.protrusion_fraction(x, a_c, A_TRANS))
        assert np.all(np.diff(p) >= -1e-15)


def test_protrusion_gradients_finite_everywhere():
    """grad wrt (X, A_c, A_c,trans) is finite on a grid including A_c = A_c,trans, A_c < A_c,trans, A_c,trans = 0."""
    grad = jax.grad(lambda x, a, t: laws.protrusion_fraction(x, a, t), argnums=(0, 1, 2))
    for x in (1.0, 1.13, 1.2, 1.26, 1.39, 1.5):
        for a_trans in (0.0, 0.05, A_TRANS):
            for a_c in (0.0, a_trans, a_trans - 1.0, a_trans + 1e-12, a_trans + 100.0, a_trans + 140.0):
                g = grad(jnp.asarray(x), jnp.asarray(a_c), jnp.asarray(a_trans))
                assert all(np.isfinite(float(v)) for v in g), (x, a_c, a_trans, g)


def test_protrusion_jit_vmap():
    """jit and vmap agree with the eager broadcast evaluation."""
    x = jnp.linspace(1.0, 1.6, 13)
    a_c = jnp.linspace(10.0, 260.0, 13)
    eager = laws.protrusion_fraction(x, a_c, A_TRANS)
    np.testing.assert_allclose(jax.jit(laws.protrusion_fraction)(x, a_c, A_TRANS), eager)
    np.testing.assert_allclose(
        jax.vmap(laws.protrusion_fraction, in_axes=(0, 0, None))(x, a_c, A_TRANS), eager
    )


# --- A_c,trans latch ---------------------------------------------------------------------------


def _run_latch(area_of_x, n_steps, x_end=1.5, width=0.005):
    """March X from 1 to x_end in n_steps with lax.scan; return X grid, A_c and the latched A_c,trans."""
    x = jnp.linspace(1.0, x_end, n_steps + 1)
    a = area_of_x(x)

    def step(latched, k):
        new = laws.latch_transition_area(latched, a[k], 0.5 * (x[k] + x[k - 1]), a[k - 1], width)
        return new, new

    _, history = jax.lax.scan(step, a[0], jnp.arange(1, n_steps + 1))
    return x, a, jnp.concatenate([a[:1], history])


@pytest.mark.parametrize("n_steps", [300, 3000, 30000])
def test_latch_freezes_at_area_of_transition_independent_of_step(n_steps):
    """Linear A_c(X): the frozen value is A_c(X = 1.26) (sigmoid symmetry) for any step count."""
    _, _, latched = _run_latch(lambda x: 100.0 * (x - 1.0) / 0.26, n_steps)
    assert float(latched[-1]) == pytest.approx(100.0, rel=1e-9)


def test_latch_second_order_correction_matches_analysis():
    """Curved A_c(X): frozen value = A_c(1.26) + A_c''·π²w²/6 (∫ξ(1 − s) dξ for a logistic of width w)."""
    curvature = 2.0 * 100.0 / 0.26**2
    _, _, latched = _run_latch(lambda x: 100.0 * ((x - 1.0) / 0.26) ** 2, 20000)
    expected = 100.0 + curvature * math.pi**2 * 0.005**2 / 6.0  # 100.1217
    assert float(latched[-1]) == pytest.approx(expected, abs=1e-6)


def test_latch_tracks_before_and_holds_after():
    """Tracks A_c for X ≤ 1.15 (to 1e-6 µm²) and stays put for X ≥ 1.36 while A_c grows by ~50 µm²."""
    x, a, latched = _run_latch(lambda x: 100.0 * (x - 1.0) / 0.26, 5000)
    before = np.asarray(x) <= 1.15
    np.testing.assert_allclose(latched[before], a[before], rtol=0, atol=1e-6)
    after = np.asarray(x) >= 1.36
    held = np.asarray(latched[after])
    assert held.max() - held.min() < 1e-6
    assert float(a[-1] - a[after][0]) > 50.0


def test_latch_differentiable_through_scan():
    """d(frozen A_c,trans)/d(slope) = 0.26 for A_c = slope·(X − 1) (jax.grad through lax.scan)."""
    def frozen(slope):
        return _run_latch(lambda x: slope * (x - 1.0), 2000)[2][-1]

    assert float(jax.grad(frozen)(385.0)) == pytest.approx(0.26, rel=1e-8)


# --- Eq 13: protrusion activity ------------------------------------------------------------------


@pytest.mark.parametrize("dt", [0.01, 0.5])
def test_activity_decays_exponentially_without_bonds(dt):
    """No new bond in any step: every clock, and so their max, is exp(−t/t0) at any step (Eq 13)."""
    n = int(round(30.0 / dt))
    step = jax.jit(lambda a: laws.protrusion_activity(a, jnp.zeros(3), dt, 66.0))
    a = jax.lax.fori_loop(0, n, lambda i, a: step(a), jnp.array([1.0, 0.5, 0.0]))
    assert float(jnp.max(a)) == pytest.approx(math.exp(-30.0 / 66.0), rel=1e-12)


def test_activity_resets_on_a_bond_in_one_or_two_steps():
    """A new bond resets the applied activity to 1 (Eq 13), whether its weight rises in one step
    or over two (a soft bond crossing its threshold in mid-step: f, then 1 − f), to O(Δt/t0)."""
    dt, t0 = 0.1, 66.0
    old = jnp.array([0.2, 0.0])  # a decayed clock of an old bond, a free site
    one = laws.protrusion_activity(old, jnp.array([0.0, 1.0]), dt, t0)
    assert float(jnp.max(one)) == pytest.approx(1.0, rel=1e-14)
    for f in (0.1, 0.5, 0.9):
        a = laws.protrusion_activity(old, jnp.array([0.0, f]), dt, t0)
        a = laws.protrusion_activity(a, jnp.array([0.0, 1.0 - f]), dt, t0)
        assert float(jnp.max(a)) == pytest.approx(1.0 - f * dt / t0, rel=1e-4)
        assert float(jnp.max(a)) <= 1.0
    # Negative increments (none occur: bonds are a running max) count as no bond.
    assert float(jnp.max(laws.protrusion_activity(old, jnp.array([-1.0, -1.0]), dt, t0))) == pytest.approx(
        0.2 * math.exp(-dt / t0), rel=1e-14)


def test_activity_is_continuous_in_a_bond_weight():
    """The applied activity depends continuously on a soft bond's weight: no jump as a site's
    weight completes (the failure of resets keyed to completion)."""
    dt, t0 = 0.2, 66.0
    prior = jnp.array([0.9, 0.0])  # the clock of the previous bond, and a bond that is forming
    weights = jnp.linspace(0.98, 1.0, 201)

    def applied(w):  # the new site reaches weight w in one step, then completes in the next
        a = laws.protrusion_activity(prior, jnp.array([0.0, w]), dt, t0)
        return jnp.max(laws.protrusion_activity(a, jnp.array([0.0, 1.0 - w]), dt, t0))

    values = np.asarray(jax.vmap(applied)(weights))
    assert np.max(np.abs(np.diff(values))) < 1e-5


# --- Eq 12: bond threshold -----------------------------------------------------------------------


def test_bond_threshold_units_by_hand():
    """13.3 nm at rest: τ = 0.01 mN/m = 1e-5 N/m, A = 226.98 µm² = 2.2698e-10 m², energies in J."""
    tau_si = 0.01e-3  # N/m
    area_si = A_CELL0 * 1e-12  # m²
    kbt, kappa = 4.11e-21, 1e-18  # J
    d_m = math.sqrt(kbt / (4 * math.pi * tau_si) * math.log(1 + tau_si * area_si / (math.pi**2 * kappa)))
    assert d_m == pytest.approx(13.3e-9, abs=0.05e-9)
    assert float(laws.bond_threshold(0.01, A_CELL0)) == pytest.approx(d_m * 1e6, rel=1e-13)


@pytest.mark.parametrize(
    "tau, x_ratio, nm",
    # The reference implementation's numbers, quoted in docs/model.md §5 (tension, the area ratio
    # at that tension from Eq 1, rounded d_thresh).
    [(0.01, 1.0, 13.3), (0.0308, 1.13, 8.4), (0.0516, 1.26, 6.8), (0.5, 2.0828, 2.6)],
)
def test_bond_threshold_reference_numbers(tau, x_ratio, nm):
    """d_thresh (nm) matches the reference implementation's numbers to their printed digit."""
    d = float(laws.bond_threshold(tau, x_ratio * A_CELL0)) * 1e3
    assert d == pytest.approx(nm, abs=0.05)


def test_bond_threshold_zero_tension_limit_and_gradients():
    """τ → 0: d² → k_BT·A/(4π³κ_b), with finite gradients at and near τ = 0."""
    limit = math.sqrt(4.11e-21 * A_CELL0 * 1e-12 / (4 * math.pi**3 * 1e-18)) * 1e6
    assert float(laws.bond_threshold(0.0, A_CELL0)) == pytest.approx(limit, rel=1e-14)
    assert float(laws.bond_threshold(1e-9, A_CELL0)) == pytest.approx(limit, rel=1e-3)
    g = jax.grad(laws.bond_threshold, argnums=(0, 1))
    for tau in (0.0, 1e-12, 1e-6, 0.01, 0.5):
        assert all(np.isfinite(float(v)) for v in g(tau, A_CELL0))
    # Finite difference across the series switch of ln(1 + y)/y.
    tau = 4.0e-5  # y = τA/(π²κ) ≈ 0.9e-4, just inside the series branch
    fd = (laws.bond_threshold(tau + 1e-8, A_CELL0) - laws.bond_threshold(tau - 1e-8, A_CELL0)) / 2e-8
    assert float(g(tau, A_CELL0)[0]) == pytest.approx(float(fd), rel=1e-5)


def test_bond_threshold_bending_modulus_is_a_parameter():
    """κ_b = 1e-18 J gives 13.3 nm; a smaller κ_b gives a larger threshold (paper's 18 nm needs κ_b < 1e-18)."""
    assert float(laws.bond_threshold(0.01, A_CELL0, kappa_b=1e-19)) > float(
        laws.bond_threshold(0.01, A_CELL0)
    )


# --- receptor-limited site density ---------------------------------------------------------------


def test_effective_site_density_soft_minimum():
    """(ρ_l^−p + ρ_R^−p)^(−1/p): ≤ min, symmetric, 2^(−1/p)ρ at equality, → min for distinct densities."""
    rho_r = 1000.0
    rho_l = np.array([30.0, 100.0, 1000.0, 1e4, 2.5e4])
    eff = np.asarray(laws.effective_site_density(rho_l, rho_r, 4.0))
    np.testing.assert_allclose(eff, (rho_l**-4.0 + rho_r**-4.0) ** -0.25, rtol=1e-14)
    assert np.all(eff <= np.minimum(rho_l, rho_r))
    assert eff[2] == pytest.approx(1000.0 * 2**-0.25)
    assert eff[-1] == pytest.approx(1000.0, rel=1e-5)
    np.testing.assert_allclose(laws.effective_site_density(rho_r, rho_l, 4.0), eff, rtol=1e-15)
    assert float(laws.effective_site_density(1e4, 1e3, 64.0)) == pytest.approx(1e3, rel=1e-15)


def test_effective_site_density_zero_density_has_finite_gradients():
    """ρ_l = 0 gives 0 with dρ_eff/dρ_l = 1 and finite derivatives in ρ_R and p."""
    g = jax.grad(laws.effective_site_density, argnums=(0, 1, 2))(0.0, 1000.0, 4.0)
    assert float(laws.effective_site_density(0.0, 1000.0)) == 0.0
    assert float(g[0]) == pytest.approx(1.0) and all(np.isfinite(float(v)) for v in g)


# --- Params ----------------------------------------------------------------------------------------


def test_params_defaults_match_the_model_description():
    """Defaults are those of docs/model.md: d0 8.5 µm, µ 1660 Pa·s, s0 0.8 µm, 3529 Pa, 66 s, 368.5 Pa, 0.05 µm, ..."""
    p = Params()
    expected = dict(
        d0=8.5, mu=1660.0, s0=0.8, sigma_prot_max=3529.0, t0=66.0, sigma_o=368.5, D0=0.05,
        rho_l=1000.0, kBT=4.11e-21, kappa_b=1e-18, receptor_density=1000.0, A_trans_dA=120.0,
    )
    for name, value in expected.items():
        assert getattr(p, name) == value
    assert p.cell_area0 == pytest.approx(226.98, abs=0.005)
    assert p.volume0 == pytest.approx(321.56, abs=0.005)
    assert validate(p) is p


def test_params_is_a_differentiable_vmappable_pytree():
    """jax.grad through a Params field; vmap over a batch of Params (array fields)."""
    def threshold(p):
        return laws.bond_threshold(0.01, p.cell_area0, p.kBT, p.kappa_b)

    g = jax.grad(threshold)(Params())
    assert isinstance(g, Params) and np.isfinite(g.d0) and g.d0 > 0
    batch = Params().replace(s0=jnp.array([0.4, 0.8, 2.0]))
    out = eqx.filter_vmap(lambda p: p.s0 * 2.0)(batch)
    np.testing.assert_allclose(out, [0.8, 1.6, 4.0])


def test_params_replace_and_unknown_name():
    """replace() copies; an unknown field name raises ValueError listing the valid names."""
    p = Params()
    q = p.replace(s0=0.4)
    assert q.s0 == 0.4 and p.s0 == 0.8
    with pytest.raises(ValueError, match="valid names: d0, mu"):
        p.replace(bogus=1.0)


@pytest.mark.parametrize(
    "name, value, fragment",
    [
        ("d0", 0.0, "d0 = 0.0"),
        ("mu", -1.0, "mu = -1.0"),
        ("s0", float("nan"), "finite"),
        ("t0", float("inf"), "finite"),
        ("sigma_o", -0.1, r"\[0, ∞\) Pa"),
        ("D0", 0.0, r"\(0, ∞\) µm"),
        ("rho_l", -5.0, "rho_l"),
        ("kBT", 0.0, "kBT"),
        ("kappa_b", -1e-18, "kappa_b"),
        ("A_trans_dA", 10.0, r"\(20, ∞\)"),
        ("receptor_sharpness", 0.5, r"\[1, ∞\)"),
        ("contact_radius0", 5.0, "d0/2"),
    ],
)
def test_validate_rejects_out_of_range(name, value, fragment):
    """validate() names the parameter, its value and the allowed range."""
    with pytest.raises(ValueError, match=fragment):
        validate(Params().replace(**{name: value}))


def test_validate_accepts_zero_where_physics_allows_and_checks_batches():
    """σ_o = ρ_l = σ_prot,max = 0 are valid (adhesion/protrusion off); a bad batch element is caught."""
    validate(Params().replace(sigma_o=0.0, rho_l=0.0, sigma_prot_max=0.0))
    with pytest.raises(ValueError, match="s0 = -0.1"):
        validate(Params().replace(s0=np.array([0.4, -0.1])))


def test_params_from_strings():
    """CLI --set parsing: values parsed, last wins; unknown names and non-numbers give clear errors."""
    p = params_from_strings(Params(), ["s0=0.4", " t0 = 50 ", "s0=1.2", "rho_l=1e4"])
    assert (p.s0, p.t0, p.rho_l) == (1.2, 50.0, 1e4)
    with pytest.raises(ValueError, match="unknown parameter 'sO'.*valid names: " + ", ".join(names())):
        params_from_strings(Params(), ["sO=1"])
    with pytest.raises(ValueError, match="not a number"):
        params_from_strings(Params(), ["s0=fast"])
    with pytest.raises(ValueError, match="expected name=value"):
        params_from_strings(Params(), ["s0"])
    with pytest.raises(ValueError, match="allowed range"):
        params_from_strings(Params(), ["mu=-3"])
