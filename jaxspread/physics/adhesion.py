"""Continuum adhesion stress of the paper's Eq 6 at free-surface membrane points.

The stress on a membrane point x is (docs/model.md §5, "Adhesion")

    σ_adh(x) = σ_o ρ_l ∬_{ρ ≥ R_c} û(x → y) [(D0/D)⁴ − (D0/D)⁷] dA(y),   D = |y − x|,

over the whole ligand plane outside the contact disk (all azimuths, out to infinity), with û the
unit vector from the membrane point to the ligand point: attraction toward the substrate for D > D0. The
ligand plane lies D0 below the contact plane z = 0, so a membrane point at height z sits at
h = z + D0 above the ligands.

How it is computed (all closed forms checked in tests/test_adhesion.py):
- Azimuth in closed form. With a = r² + ρ² + h², b = 2rρ, p = a + b = (r + ρ)² + h²,
  q = a − b = (ρ − r)² + h², m = 4rρ/p and 1 − m = q/p, the ring integrals
  F_ν = ∫₀^{2π} (a − b cosθ)^(−ν) dθ and J_ν = ∫₀^{2π} cosθ (a − b cosθ)^(−ν) dθ are
    F_{5/2} = (4/3)[2(p + q)E − qK] / (p^{3/2} q²),
    J_{5/2} = (4/3)[2E(p² − pq + q²) − Kq(p + q)] / (p^{3/2} q² (p − q)),
    F_4 = πa(2a² + 3b²)/(pq)^{7/2},  J_4 = πb(4a² + b²)/(pq)^{7/2}  (elementary, exact on the axis).
  The D⁻⁵ forms lose digits like 1/m² as m → 0 (near the axis, or far from the point: the
  numerator of J_{5/2} is O(m²)), so below m = 0.1 they are replaced by their series in (b/a)²
  (8 terms), which also makes σ_r ∝ r explicit; the two agree to ~1e-14 at the switch.
- Radial quadrature in ρ ∈ [R_c, ∞) after the substitution ρ = r + h·sinh(u). It makes
  q = h² cosh²u exact (no cancellation in ρ − r) and maps the near-singular peak under the membrane
  point, of width ~h, to an integrand analytic in the strip |Im u| < π/2 that decays like e^(−2|u|)
  or faster away from its bulk. The range is
    u_edge = asinh((R_c − r)/h)           (the contact edge, excluded exactly: u_lo ≥ u_edge),
    u_bulk = smax(u_edge, 0),  u_lo = smax(u_edge, −M),  u_hi = u_bulk + M,  M = 12,
  (smax a softplus smooth maximum), and a second substitution u = u_bulk + sinh(v) thins the nodes
  out geometrically in the tails; one Gauss–Legendre rule in v then covers [u_lo, u_hi]. The nodes
  cluster at the contact edge and under the point and move smoothly with r, z and R_c, so the
  result is differentiable in all three. The truncations drop relative contributions ≲ e^(−2M)
  (u_lo > u_edge only when the contact edge is more than h·sinh(12) ≈ 8e4·h inside the point).
  With the default 32 nodes the error is ~1e-10 relative to |σ| (tests/test_adhesion.py compares
  with brute-force 2-D quadrature).

Units: lengths in µm, ρ_l in µm⁻², σ_o and the returned stresses in Pa.
"""

import math

import jax
import jax.numpy as jnp

from ..numerics.elliptic import ellipke, horner, pochhammer
from ..numerics.quadrature import gauss_legendre

_MARGIN = 12.0  # M: extent in u on either side of the bulk; drops ≲ e^(−2M) ≈ 4e-11
_SOFTMAX_SHARPNESS = 4.0  # smooth-max offset ln2/4 at a tie, e^(−4M) at the far end
_M_SERIES = 0.1  # below this elliptic parameter the D⁻⁵ ring integrals use their series
_N_SERIES = 8  # terms in (b/a)²: truncation ≲ 1e-17 at m = 0.1


def _series_coefficients(nu, n_terms):
    """Coefficients of F_ν/(2πa^−ν) and J_ν/(2πa^−ν) in powers of t = (b/a)²."""
    factorial = math.factorial
    cf = [pochhammer(nu, 2 * j) / (4**j * factorial(j) ** 2) for j in range(n_terms)]
    cj = [
        pochhammer(nu, 2 * j + 1)
        / factorial(2 * j + 1)
        * factorial(2 * j + 2)
        / (4 ** (j + 1) * factorial(j + 1) ** 2)
        for j in range(n_terms)
    ]
    return cf, cj


_CF52, _CJ52 = _series_coefficients(2.5, _N_SERIES)


def _smooth_max(x, y):
    k = _SOFTMAX_SHARPNESS
    return y + jax.nn.softplus(k * (x - y)) / k


def _ring_integrals(r, rho, h, q):
    """θ-integrated kernels at one membrane point and substrate radii ρ.

    **Arguments:**
    - `r`, `h`: membrane point radius and height above the ligand plane (µm), scalars.
    - `rho`: substrate radii (µm), any shape.
    - `q`: (ρ − r)² + h², computed by the caller without cancellation.

    **Returns:** `((F_{5/2}, F_4), (ρJ_{5/2} − rF_{5/2}, ρJ_4 − rF_4))`, i.e. ∫dθ D⁻⁵, ∫dθ D⁻⁸ and
    ∫dθ (ρcosθ − r) D⁻⁵, ∫dθ (ρcosθ − r) D⁻⁸ over the full ring (µm^−5, µm^−8, µm^−4, µm^−7).
    """
    a = r * r + rho * rho + h * h
    b = 2.0 * r * rho
    p = a + b
    m = 2.0 * b / p
    use_series = m < _M_SERIES

    # Closed forms (double-where: harmless inputs where the series is used, so that neither
    # the value nor the gradient of the discarded branch can be NaN).
    p_c = jnp.where(use_series, 2.0, p)
    q_c = jnp.where(use_series, 1.0, q)
    b_c = jnp.where(use_series, 0.5, b)
    k, e = ellipke(2.0 * b_c / p_c, q_c / p_c)
    norm = 4.0 / (3.0 * p_c * jnp.sqrt(p_c) * q_c * q_c)
    f52_c = norm * (2.0 * (p_c + q_c) * e - q_c * k)
    j52_c = norm * (2.0 * e * (p_c * p_c - p_c * q_c + q_c * q_c) - k * q_c * (p_c + q_c)) / (
        2.0 * b_c
    )
    rj52_c = rho * j52_c - r * f52_c

    # Series in t = (b/a)², with the factor r of ρJ − rF explicit (exact zero on the axis).
    t = (b / a) ** 2
    base = 2.0 * jnp.pi * a ** (-2.5)
    f52_s = base * horner(_CF52, t)
    rj52_s = base * r * (2.0 * rho * rho / a * horner(_CJ52, t) - horner(_CF52, t))

    f52 = jnp.where(use_series, f52_s, f52_c)
    rj52 = jnp.where(use_series, rj52_s, rj52_c)

    # D⁻⁸ terms: elementary. ρJ_4 − rF_4 = πr·g/(pq)^{7/2} with g written in δ = ρ − r and q so
    # that the near-point cancellation of 2ρ²(4a² + b²) − a(2a² + 3b²) is done analytically.
    delta = rho - r
    s72 = (p * q) ** (-3.5)
    f4 = jnp.pi * a * (2.0 * a * a + 3.0 * b * b) * s72
    g = (
        10.0 * b * b * rho * delta
        + 2.0 * b * rho * (8.0 * rho - 9.0 * r) * q
        + 4.0 * rho * (2.0 * rho - 3.0 * r) * q * q
        - 2.0 * q * q * q
    )
    rj4 = jnp.pi * r * g * s72
    return (f52, f4), (rj52, rj4)


def _point_integrals(r, h, contact_radius, D0, nodes, weights):
    """Radial integrals (I_z, I_r) at one membrane point; σ_z = −σ_oρ_l·h·I_z, σ_r = σ_oρ_l·I_r."""
    u_edge = jnp.arcsinh((contact_radius - r) / h)
    u_bulk = _smooth_max(u_edge, 0.0)
    # Second substitution u = u_bulk + sinh(v): nodes thin out geometrically away from the bulk,
    # where the integrand has decayed like e^(−2|u|), so the wide margins cost few nodes.
    v_lo = jnp.arcsinh(_smooth_max(u_edge, -_MARGIN) - u_bulk)
    v_hi = jnp.arcsinh(_MARGIN)
    v = v_lo + (v_hi - v_lo) * nodes
    u = u_bulk + jnp.sinh(v)
    sinh_u = jnp.sinh(u)
    cosh_u = jnp.cosh(u)
    rho = r + h * sinh_u
    q = (h * cosh_u) ** 2
    (f52, f4), (rj52, rj4) = _ring_integrals(r, rho, h, q)
    # dv → du → dρ, times the area element ρ dρ of the ring.
    jac = (v_hi - v_lo) * weights * jnp.cosh(v) * h * cosh_u * rho
    i_z = jnp.sum(jac * (D0**4 * f52 - D0**7 * f4))
    i_r = jnp.sum(jac * (D0**4 * rj52 - D0**7 * rj4))
    return i_z, i_r


def adhesion_stress(r, z, contact_radius, rho_l, sigma_o, D0, n_radial=32):
    """Continuum adhesion stress (Eq 6) at membrane points, from the substrate outside the contact disk.

    **Arguments:**
    - `r`, `z`: membrane point coordinates (µm), broadcastable arrays; z is the height above the
      contact plane. Valid for z > −D0 (the ligand plane is at z = −D0; at or below it the result
      is NaN).
    - `contact_radius`: R_c (µm), scalar; the disk ρ < R_c is excluded exactly.
    - `rho_l`: ligand density (µm⁻²); `sigma_o`: adhesion stress scale (Pa); `D0`: range (µm).
    - `n_radial`: Gauss–Legendre nodes of the radial quadrature (static).

    **Returns:** `(sigma_r, sigma_z)` in Pa, the shape of the broadcast points. σ_z < 0 pulls toward
    the substrate; over an infinite plane σ_z = −2πσ_oρ_l[D0⁴/(3h²) − D0⁷/(6h⁵)], h = z + D0,
    and σ_r = 0.
    """
    dtype = jnp.result_type(float)  # float64 under jax_enable_x64
    r, z = jnp.broadcast_arrays(jnp.asarray(r, dtype=dtype), jnp.asarray(z, dtype=dtype))
    nodes, weights = (jnp.asarray(a) for a in gauss_legendre(n_radial))
    h = z + D0

    def one_point(r_i, h_i):
        return _point_integrals(r_i, h_i, contact_radius, D0, nodes, weights)

    i_z, i_r = jnp.vectorize(one_point)(r, h)
    scale = sigma_o * rho_l
    return scale * i_r, -scale * h * i_z


def infinite_plane_stress(z, rho_l, sigma_o, D0):
    """Normal adhesion stress (Pa) on a flat membrane at height h = z + D0 over an infinite ligand plane.

    σ_z = −2πσ_oρ_l[D0⁴/(3h²) − D0⁷/(6h⁵)] (Eq 6 over the whole plane; negative = attraction).
    """
    h = jnp.asarray(z) + D0
    return -2.0 * jnp.pi * sigma_o * rho_l * (D0**4 / (3.0 * h**2) - D0**7 / (6.0 * h**5))


def interaction_energy(z, rho_l, sigma_o, D0):
    """Interaction energy per membrane area with the whole ligand plane, W(h) and W′(h) (Pa·µm, Pa).

    W(h) = 2πσ_oρ_l[D0⁷/(24h⁴) − D0⁴/(3h)] at h = z + D0 above the ligand plane: the potential
    whose gradient is the infinite-plane stress, −W′(h) = `infinite_plane_stress`, with its
    minimum W(D0) = −γ at contact (`adhesion_energy_density`). Used by the energy-consistent
    adhesion traction (`models.AdhesionEnergy`).

    **Returns:** `(W, dW/dh)` in Pa·µm and Pa, the shape of `z`.
    """
    h = jnp.asarray(z) + D0
    scale = 2.0 * jnp.pi * sigma_o * rho_l
    w = scale * (D0**7 / (24.0 * h**4) - D0**4 / (3.0 * h))
    dw = scale * (D0**4 / (3.0 * h**2) - D0**7 / (6.0 * h**5))
    return w, dw


CAP_ONSET = 0.95  # `capped_energy` leaves W unchanged down to this fraction of its limit


def capped_energy(w, dw, limit):
    """W and W′ with −W capped smoothly at `limit` (> 0, Pa·µm): the potential of `AdhesionEnergy`.

    −W_c = f(−W/L)·L with f(x) = x for x ≤ 1 − β, the C¹ quadratic x − (x − 1 + β)²/(4β) up to
    1 + β, and 1 above (β = 1 − `CAP_ONSET` = 0.05): W is exact where −W ≤ 0.95L, and W_c′ is
    f′·W′ (the chain rule), so the traction stays the exact variation of the capped energy.
    """
    beta = 1.0 - CAP_ONSET
    x = -w / limit
    u = jnp.clip(x - (1.0 - beta), 0.0, 2.0 * beta)
    value = jnp.where(x < 1.0 + beta, x - u * u / (4.0 * beta), 1.0)
    slope = jnp.where(x < 1.0 + beta, 1.0 - u / (2.0 * beta), 0.0)
    return -value * limit, slope * dw


def adhesion_energy_density(rho_l, sigma_o, D0):
    """Adhesion energy γ = (7π/12)σ_oρ_lD0³ in µJ/m² (Pa·µm): the work of Eq 6 from h = ∞ to D0."""
    return 7.0 * jnp.pi / 12.0 * sigma_o * rho_l * D0**3
