"""Tests of jaxspread.physics.adhesion (continuum adhesion, Eq 6), each against a named formula or quadrature."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

from jaxspread.physics import adhesion
from jaxspread.physics.adhesion import adhesion_energy_density, adhesion_stress, infinite_plane_stress

SIGMA_O = 368.5  # Pa
RHO_L = 1000.0  # µm⁻²
D0 = 0.05  # µm


def _stress(r, z, rc, n_radial=32):
    sr, sz = adhesion_stress(r, z, rc, RHO_L, SIGMA_O, D0, n_radial=n_radial)
    return float(sr), float(sz)


def _brute_force(r, z, rc):
    """Eq 6 by nested adaptive quadrature in (ρ, θ), straight from the vector integrand (no closed forms)."""
    h = z + D0

    def ring(rho, component):
        def integrand(theta):
            c = math.cos(theta)
            d = math.sqrt(r * r + rho * rho - 2 * r * rho * c + h * h)
            weight = (D0 / d) ** 4 - (D0 / d) ** 7
            unit = (rho * c - r) / d if component == 0 else -h / d
            return unit * weight

        # The θ → −θ symmetry halves the ring; the peak at θ = 0 sits at an end point.
        return 2.0 * rho * quad(integrand, 0.0, math.pi, epsabs=0, epsrel=1e-12, limit=400)[0]

    out = []
    for component in (0, 1):
        breaks = [rc] + sorted(
            x for x in {r - 20 * h, r - 3 * h, r - h, r, r + h, r + 3 * h, r + 20 * h} if x > rc
        )
        total = sum(
            quad(ring, lo, hi, args=(component,), epsabs=0, epsrel=1e-11, limit=400)[0]
            for lo, hi in zip(breaks[:-1], breaks[1:])
        )
        total += quad(ring, breaks[-1], np.inf, args=(component,), epsabs=0, epsrel=1e-11, limit=400)[0]
        out.append(SIGMA_O * RHO_L * total)
    return tuple(out)


# (r, z, R_c) in µm: outside, at and inside the contact edge, near and on the axis, far above.
CASES = [
    (3.1, 0.0, 3.0),  # 2 D0 outside the edge, membrane on the contact plane
    (4.0, 0.0, 3.0),
    (6.0, 0.0, 3.0),
    (5.0, 1.0, 3.0),
    (3.0, 0.0, 3.0),  # exactly at the contact line
    (3.0, 0.05, 3.0),
    (2.9, 0.1, 3.0),  # above the contact disk
    (1.0, 0.3, 3.0),
    (0.02, 0.0, 0.5),  # near the axis, inside the disk radius
    (1e-3, 0.5, 2.0),
    (0.5, 0.0, 0.1276),  # the reference's initial contact radius
    (2.0, 6.0, 4.0),  # far above the substrate
]


@pytest.fixture(scope="module")
def brute_force_values():
    import warnings

    with warnings.catch_warnings():
        # QUADPACK reports round-off at its 1e-12 target on the sharpest rings; the values agree
        # with the closed-form method to ~1e-10 (below), which bounds its error.
        warnings.simplefilter("ignore")
        return {case: _brute_force(*case) for case in CASES}


@pytest.mark.parametrize("case", CASES)
def test_matches_brute_force_2d_quadrature(case, brute_force_values):
    """Default rule (32 nodes) vs nested adaptive scipy quadrature: error < 1e-9 of |σ|."""
    reference = np.array(brute_force_values[case])
    value = np.array(_stress(*case))
    assert np.max(np.abs(value - reference)) < 1e-9 * np.hypot(*reference)


@pytest.mark.parametrize("case", CASES)
def test_coarse_rule_meets_1e6_target(case, brute_force_values):
    """Even 24 nodes stay below the 1e-6 relative target."""
    reference = np.array(brute_force_values[case])
    value = np.array(_stress(*case, n_radial=24))
    assert np.max(np.abs(value - reference)) < 1e-6 * np.hypot(*reference)


@pytest.mark.parametrize("r", [0.0, 1e-3, 0.3, 2.0, 8.0, 30.0])
def test_infinite_plane_without_contact_disk(r):
    """R_c = 0, flat membrane: σ_z = −2πσ_oρ_l[D0⁴/(3h²) − D0⁷/(6h⁵)] and σ_r = 0 at any r."""
    z = jnp.array([0.0, 0.01, 0.1, 1.0, 5.0])
    sr, sz = adhesion_stress(jnp.full(5, r), z, 0.0, RHO_L, SIGMA_O, D0)
    exact = infinite_plane_stress(z, RHO_L, SIGMA_O, D0)
    np.testing.assert_allclose(sz, exact, rtol=1e-9)
    assert np.all(np.abs(np.asarray(sr)) < 1e-9 * np.abs(np.asarray(exact)))


def test_infinite_plane_value_and_energy_units():
    """At h = D0: σ_z = −(π/3)σ_oρ_lD0² = −964.7 Pa (REFERENCE §2.3, §4.4); γ = (7π/12)σ_oρ_lD0³ = 84.41 µJ/m²."""
    assert float(infinite_plane_stress(0.0, RHO_L, SIGMA_O, D0)) == pytest.approx(
        -math.pi / 3 * SIGMA_O * RHO_L * D0**2, rel=1e-14
    )
    assert float(infinite_plane_stress(0.0, RHO_L, SIGMA_O, D0)) == pytest.approx(-964.7, abs=0.05)
    gamma = float(adhesion_energy_density(RHO_L, SIGMA_O, D0))  # Pa·µm = µJ/m²
    assert gamma == pytest.approx(0.08441 * RHO_L, rel=1e-4)
    # Work of the normal stress from h = ∞ to h = D0 (in z: from ∞ to 0).
    work = -quad(lambda z: float(infinite_plane_stress(z, RHO_L, SIGMA_O, D0)), 0.0, np.inf)[0]
    assert work == pytest.approx(gamma, rel=1e-9)


@pytest.mark.parametrize("z, rc", [(0.0, 0.5), (0.5, 2.0), (2.0, 3.0), (0.0, 8.0)])
def test_on_axis_closed_form(z, rc):
    """r = 0: σ_z = −2πσ_oρ_l·h[D0⁴/(3L³) − D0⁷/(6L⁶)], L² = R_c² + h², and σ_r = 0 exactly."""
    h = z + D0
    big_l = math.sqrt(rc * rc + h * h)
    exact = -2 * math.pi * SIGMA_O * RHO_L * h * (D0**4 / (3 * big_l**3) - D0**7 / (6 * big_l**6))
    sr, sz = _stress(0.0, z, rc)
    assert sz == pytest.approx(exact, rel=1e-10)
    assert sr == 0.0


def test_edge_derivative_is_the_excluded_ring():
    """d σ_z/dR_c on the axis = 2πσ_oρ_l·h·R_c[D0⁴/L⁵ − D0⁷/L⁸]: the ring at ρ = R_c, removed exactly."""
    z, rc = 0.2, 1.5
    h = z + D0
    big_l = math.sqrt(rc * rc + h * h)
    exact = 2 * math.pi * SIGMA_O * RHO_L * h * rc * (D0**4 / big_l**5 - D0**7 / big_l**8)
    grad = jax.grad(lambda c: adhesion_stress(0.0, z, c, RHO_L, SIGMA_O, D0)[1])(rc)
    assert float(grad) == pytest.approx(exact, rel=1e-9)


def test_agrees_with_reference_octave_numbers_near_the_edge():
    """REFERENCE §4.4 (its truncated, coarse quadrature): above the edge σ = (+421, −509), (+149, −232),
    (+24, −40) Pa at h = 1.05, 2, 5 D0; 2 D0 outside at h = D0: (+112, −945) Pa. We agree within its
    few-per-cent quadrature error (R_c = 3 µm; the reference's R_c is not stated)."""
    for h_over_d0, expected in [(1.05, (421, -509)), (2.0, (149, -232)), (5.0, (24, -40))]:
        sr, sz = _stress(3.0, (h_over_d0 - 1) * D0, 3.0)
        assert sr == pytest.approx(expected[0], rel=0.03) and sz == pytest.approx(expected[1], rel=0.03)
    sr, sz = _stress(3.0 + 2 * D0, 0.0, 3.0)
    assert sr == pytest.approx(112, rel=0.06) and sz == pytest.approx(-945, rel=0.03)


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
def test_ring_integrals_match_theta_quadrature():
    """Closed-form and series azimuthal integrals vs adaptive θ-quadrature, from m ≈ 0 to m ≈ 1."""
    for r, rho, h in [(1.0, 1.3, 0.2), (0.3, 2.0, 0.5), (2.0, 2.001, 0.05), (1e-3, 1.0, 0.3), (5.0, 400.0, 0.05)]:
        q = (rho - r) ** 2 + h**2
        (f52, f4), (rj52, rj4) = adhesion._ring_integrals(
            jnp.asarray(r), jnp.asarray(rho), jnp.asarray(h), jnp.asarray(q)
        )

        def theta_integral(power, radial):
            def integrand(t):
                d2 = r * r + rho * rho - 2 * r * rho * math.cos(t) + h * h
                return (rho * math.cos(t) - r if radial else 1.0) * d2 ** (-power / 2)

            return 2 * quad(integrand, 0, math.pi, epsabs=0, epsrel=1e-13, limit=400)[0]

        for value, power, radial in [(f52, 5, False), (f4, 8, False), (rj52, 5, True), (rj4, 8, True)]:
            expected = theta_integral(power, radial)
            scale = theta_integral(power, False) * max(r, rho)  # |ρcosθ − r| ≤ r + ρ
            assert abs(float(value) - expected) < 1e-11 * scale, (r, rho, h, power, radial)


def test_series_and_closed_form_agree_at_switch():
    """The D⁻⁵ integrals are continuous (to 1e-13 relative) across the m = 0.1 series switch."""
    h, r = 1.0, 0.5
    m_s = adhesion._M_SERIES
    # m = 4rρ/((r + ρ)² + h²) = m_s at the two roots of m_s·ρ² + (2m_s − 4)rρ + m_s(r² + h²).
    for rho0 in np.roots([m_s, (2 * m_s - 4) * r, m_s * (r * r + h * h)]):
        rho = jnp.linspace(rho0 * (1 - 1e-3), rho0 * (1 + 1e-3), 2001)
        q = (rho - r) ** 2 + h * h
        m = 4 * r * rho / ((r + rho) ** 2 + h * h)
        assert float(m.min()) < adhesion._M_SERIES < float(m.max())
        (f52, _), (rj52, _) = adhesion._ring_integrals(r, rho, h, q)
        # A smooth function is fitted to ~1e-16 by a quartic over this ±0.1% window; a jump
        # between the branches would show up as a residual.
        x = np.asarray((rho - rho0) / (rho0 * 1e-3))
        for values in (np.asarray(f52), np.asarray(rj52)):
            fit = np.polynomial.polynomial.Polynomial.fit(x, values, 4)
            assert np.max(np.abs(fit(x) - values)) < 1e-13 * np.max(np.abs(values))


CASES_GRAD = [(3.1, 0.0, 3.0), (3.0, 0.0, 3.0), (2.9, 0.02, 3.0), (0.0, 1.0, 3.0), (4.0, 0.3, 3.0), (0.3, 0.1, 0.1276)]


@pytest.mark.parametrize("case", CASES_GRAD)
def test_gradients_match_central_differences(case):
    """jax.jacfwd (and jacrev) of (σ_r, σ_z) wrt (r, z, R_c, D0) vs central differences: 1e-6 of the row scale."""
    def stress(x):
        sr, sz = adhesion_stress(x[0], x[1], x[2], RHO_L, SIGMA_O, x[3])
        return jnp.stack([sr, sz])

    x0 = jnp.array([*case, D0])
    jac = np.asarray(jax.jacfwd(stress)(x0))
    jac_rev = np.asarray(jax.jacrev(stress)(x0))
    np.testing.assert_allclose(jac_rev, jac, rtol=1e-10, atol=1e-10 * np.abs(jac).max())
    for k in range(4):
        step = 1e-7 if k in (1, 3) else 1e-6
        e = jnp.zeros(4).at[k].set(step)
        fd = np.asarray((stress(x0 + e) - stress(x0 - e)) / (2 * step))
        for i in range(2):
            scale = np.abs(jac[i]).max()
            assert abs(jac[i, k] - fd[i]) <= 1e-6 * scale, (case, i, k, jac[i, k], fd[i])


def test_gradients_finite_at_singular_places():
    """Finite derivatives on the axis, at R_c = 0, at the contact line and with the membrane on the contact plane."""
    grad = jax.jacfwd(lambda x: jnp.stack(adhesion_stress(x[0], x[1], x[2], RHO_L, SIGMA_O, D0)))
    for case in [(0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (1e-12, 0.0, 0.0), (2.0, 0.0, 0.0)]:
        assert np.all(np.isfinite(np.asarray(grad(jnp.array(case))))), case


def test_jit_vmap_and_shapes():
    """jit equals eager; vmap over R_c equals a loop; any point shape broadcasts."""
    r = jnp.linspace(0.0, 6.0, 12).reshape(3, 4)
    z = jnp.linspace(0.0, 2.0, 12).reshape(3, 4)
    eager = adhesion_stress(r, z, 2.5, RHO_L, SIGMA_O, D0)
    jitted = jax.jit(adhesion_stress, static_argnames="n_radial")(r, z, 2.5, RHO_L, SIGMA_O, D0)
    for a, b in zip(eager, jitted):
        assert a.shape == (3, 4)
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-12)
    radii = jnp.array([0.5, 2.5, 4.0])
    single = jax.jit(lambda c: adhesion_stress(r, z, c, RHO_L, SIGMA_O, D0))
    batched = jax.vmap(single)(radii)
    for j, c in enumerate(radii):
        np.testing.assert_allclose(batched[1][j], single(c)[1], rtol=1e-13)
        np.testing.assert_allclose(batched[0][j], single(c)[0], rtol=1e-13, atol=1e-12)
    sr, sz = adhesion_stress(1.0, jnp.array([0.0, 0.1]), 0.5, RHO_L, SIGMA_O, D0)
    assert sz.shape == (2,)


def test_linear_in_density_and_scale():
    """σ ∝ σ_oρ_l (Eq 6)."""
    base = np.array(_stress(3.2, 0.05, 3.0))
    doubled = np.array(adhesion_stress(3.2, 0.05, 3.0, 3 * RHO_L, 2 * SIGMA_O, D0))
    np.testing.assert_allclose(doubled, 6 * base, rtol=1e-14)


# --- the energy-consistent form (models.AdhesionEnergy) ------------------------------------------


def test_interaction_energy_is_the_potential_of_the_plane_stress():
    # −W′(h) is the infinite-plane stress of Eq 6 and W(D0) = −γ (closed forms of adhesion.py).
    z = jnp.linspace(0.0, 0.5, 11)
    w, dw = adhesion.interaction_energy(z, RHO_L, SIGMA_O, D0)
    assert np.allclose(-np.asarray(dw), np.asarray(infinite_plane_stress(z, RHO_L, SIGMA_O, D0)), rtol=1e-13)
    numeric = jax.vmap(jax.grad(lambda zz: adhesion.interaction_energy(zz, RHO_L, SIGMA_O, D0)[0]))(z)
    assert np.allclose(np.asarray(numeric), np.asarray(dw), rtol=1e-12)
    assert float(w[0]) == pytest.approx(-float(adhesion_energy_density(RHO_L, SIGMA_O, D0)), rel=1e-14)


@pytest.mark.parametrize("tension", [1.0, 0.01])
def test_energy_form_traction_is_the_variation_of_the_adhesion_energy(tension):
    # For a normal displacement ε·g·n vanishing at the contact line, dE/dε of E = ∫W(h) dA equals
    # −∫ f·n g dA: the traction is −δE/δx (W′n_z + W(κ_m + κ_a) along the normal). At τ = 1 mN/m
    # the potential is W itself (γ = 84 µJ/m² is far below the cap); at 0.01 mN/m it is capped
    # at −0.9τ near the contact line, and the traction is the variation of the capped energy.
    # The discretization error of this identity is 1e-4, 3e-6, 7e-8 at 12, 24, 48 elements for W,
    # and 4e-5, 3e-6, 2e-9 at 24, 48, 96 for the capped W (C¹ only): 1e-5 at 48 bounds both.
    from jaxspread import AdhesionEnergy, Params
    from jaxspread.numerics import geometry as geo
    from jaxspread.physics.models import Frozen
    from jaxspread.numerics.stokes import SubstrateBoundary

    seg = SubstrateBoundary(48, 24).segments[0]
    r, z = geo.cap_nodes(seg.basis, 4.5, 2.0)
    z = z + 0.02  # membrane 20 nm above the contact plane everywhere: all terms matter
    params = Params(rho_l=RHO_L, sigma_o=SIGMA_O, D0=D0)
    theta = jnp.asarray(seg.basis.theta)
    g = jnp.sin(theta) ** 2 * jnp.cos(theta)  # 0 at the contact line (θ = 0) and at the pole (π/2)
    nr, nz = geo.node_normals(seg, r, z)
    limit = 0.9 * 1000.0 * tension  # (1 − floor)·τ in Pa·µm

    def energy(eps):
        rr, zz = r + eps * g * nr, z + eps * g * nz
        w, dw = adhesion.interaction_energy(zz, RHO_L, SIGMA_O, D0)
        return geo.surface_integral(seg, rr, zz, adhesion.capped_energy(w, dw, limit)[0])

    fr, fz = AdhesionEnergy().traction(seg, r, z, params, Frozen(tension, 0.0, 2.0))
    work = geo.surface_integral(seg, r, z, (fr * nr + fz * nz) * g)
    de = float(jax.grad(energy)(0.0))
    assert de == pytest.approx(-float(work), rel=1e-5)
    assert abs(de) > 1e-3 * abs(float(energy(0.0)))  # the check is not trivially 0 = 0


def test_capped_energy_is_c1_exact_below_onset_and_floored():
    w = -jnp.linspace(0.0, 2.0, 2001)
    dw = jnp.ones_like(w)
    wc, dwc = adhesion.capped_energy(w, dw, 1.0)
    below = -w <= adhesion.CAP_ONSET
    assert np.array_equal(np.asarray(wc)[below], np.asarray(w)[below])
    assert np.all(np.asarray(wc) >= -1.0) and float(wc[-1]) == -1.0
    # W_c′ is the chain rule of the cap: d W_c/dW = slope, continuous (C¹).
    slope = jax.vmap(jax.grad(lambda x: adhesion.capped_energy(x, 1.0, 1.0)[0]))(w)
    assert np.allclose(np.asarray(slope), np.asarray(dwc), atol=1e-12)
    assert np.max(np.abs(np.diff(np.asarray(dwc)))) < 0.02
