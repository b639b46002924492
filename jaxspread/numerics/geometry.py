"""Geometry of axisymmetric contours built from `spectral` segments.

A segment is a meridian curve with nodes at fixed parameters θ_j of a trigonometric basis
(`AxisBasis` or `PolesBasis`). Its outward normal follows from the traversal sense: the
closed contour is traversed clockwise in the (r, z) half-plane (pole → contact line →
disk centre), so n = (−t_z, t_r) with t the traversal tangent; `orientation` = +1 when the
traversal goes with increasing θ, −1 against it.

Everything is a pure function of nodal coordinates, jit/vmap/grad-safe: the axis nodes are
fixed by parity (r = 0 exactly) and the degenerate contact-line node of an `AxisBasis`
segment (where dx/dθ = 0) is handled by static slicing, never by a division by zero.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .quadrature import gauss_legendre
from .spectral import AxisBasis, PolesBasis, TrigBasis


class PointMatrices:
    """Constant matrices mapping nodal (r, z) to (r, z, r_θ, z_θ) at fixed parameters."""

    def __init__(self, basis: TrigBasis, theta):
        self.odd = basis.matrix(theta, "odd")
        self.even = basis.matrix(theta, "even")
        self.d_odd = basis.matrix(theta, "odd", 1)
        self.d_even = basis.matrix(theta, "even", 1)


class Segment:
    """Static description of one meridian segment: basis, orientation, constant matrices."""

    def __init__(self, basis: TrigBasis, orientation: float):
        self.basis = basis
        self.orientation = float(orientation)
        th = basis.theta
        self.node_d = {
            k: (basis.matrix(th, "odd", k), basis.matrix(th, "even", k)) for k in (1, 2, 4)
        }
        self.fine = basis.oversampled()
        self.fine_d = {
            k: (basis.matrix(self.fine.theta, "odd", k), basis.matrix(self.fine.theta, "even", k))
            for k in (1, 2)
        }
        self.fine_coeff = self.fine.coefficients("even")
        axis = np.zeros(basis.n + 1, dtype=bool)
        axis[list(basis.axis_nodes)] = True
        self.off_axis = np.flatnonzero(~axis)
        t, w = gauss_legendre(12)
        pts = (th[:-1, None] + t[None, :] * (th[1:] - th[:-1])[:, None]).ravel()
        self.integration_weights = (w[None, :] * np.abs(th[1:] - th[:-1])[:, None]).ravel()
        self.integration_points = PointMatrices(basis, pts)

    @property
    def n(self):
        return self.basis.n


class Frame(eqx.Module):
    """Position, outward unit normal and line element |dx/dθ| at a set of points."""

    r: jax.Array
    z: jax.Array
    nr: jax.Array
    nz: jax.Array
    jac: jax.Array


def frame(seg: Segment, mats: PointMatrices, r, z):
    """Points, outward unit normals and Jacobians ds/dθ of a segment at fixed parameters
    (which must not include a degenerate end)."""
    dr = mats.d_odd @ r
    dz = mats.d_even @ z
    jac = jnp.sqrt(dr * dr + dz * dz)
    s = seg.orientation
    return Frame(mats.odd @ r, mats.even @ z, -s * dz / jac, s * dr / jac, jac)


def _node_derivatives(seg: Segment, r, z, k):
    odd, even = seg.node_d[k]
    return odd @ r, even @ z


def _cross(ar, az, br, bz):
    return az * br - ar * bz


def node_normals(seg: Segment, r, z):
    """Outward unit normals (n_r, n_z) at the nodes.

    At a degenerate end (the contact line of an `AxisBasis` segment, where dx/dθ = 0) the
    tangent is the direction of d²x/dθ².
    """
    dr, dz = _node_derivatives(seg, r, z, 1)
    if seg.basis.degenerate_end:
        d2r, d2z = _node_derivatives(seg, r, z, 2)
        dr, dz = dr.at[-1].set(d2r[-1]), dz.at[-1].set(d2z[-1])
    jac = jnp.sqrt(dr * dr + dz * dz)
    return -seg.orientation * dz / jac, seg.orientation * dr / jac


def curvatures(seg: Segment, r, z):
    """Principal curvatures (κ_meridional, κ_azimuthal) at the nodes, 1/length.

    Positive for a convex surface (a sphere of radius a has both equal to 1/a). The
    azimuthal curvature sin φ / r = n_r / r takes its limit κ_meridional on the axis
    (docs/numerics.md §3), by static slicing so that no 0/0 enters values or gradients. At a
    degenerate end, κ = (x₂ × x₄)/(3|x₂|³) with x_k = d^k x/dθ^k (the limit θ → 0 of the
    usual formula, since x₁ and x₃ vanish there).
    """
    d1 = _node_derivatives(seg, r, z, 1)
    d2 = _node_derivatives(seg, r, z, 2)
    idx = np.arange(seg.n + 1)
    if seg.basis.degenerate_end:
        idx = idx[:-1]
    num = _cross(d1[0][idx], d1[1][idx], d2[0][idx], d2[1][idx])
    den = (d1[0][idx] ** 2 + d1[1][idx] ** 2) ** 1.5
    kappa_m = jnp.zeros_like(r).at[idx].set(seg.orientation * num / den)
    if seg.basis.degenerate_end:
        d4 = _node_derivatives(seg, r, z, 4)
        end = _cross(d2[0][-1], d2[1][-1], d4[0][-1], d4[1][-1])
        end = end / (3.0 * (d2[0][-1] ** 2 + d2[1][-1] ** 2) ** 1.5)
        kappa_m = kappa_m.at[-1].set(seg.orientation * end)
    nr, _ = node_normals(seg, r, z)
    off = seg.off_axis
    kappa_a = kappa_m.at[off].set(nr[off] / r[off])
    return kappa_m, kappa_a


def _speed_coefficients(seg: Segment, r, z):
    """Even-series coefficients of q = |dx/dθ| / w(θ), sampled on a 2× finer grid."""
    odd, even = seg.fine_d[1]
    dr, dz = odd @ r, even @ z
    w = seg.fine.speed_weight(seg.fine.theta)
    if seg.basis.degenerate_end:
        # At the degenerate end w = sin θ vanishes and q = |d²x/dθ²|.
        odd2, even2 = seg.fine_d[2]
        dr = dr.at[-1].set(odd2[-1] @ r)
        dz = dz.at[-1].set(even2[-1] @ z)
        w = w.copy()
        w[-1] = 1.0
    return seg.fine_coeff @ (jnp.sqrt(dr * dr + dz * dz) / w)


def arc_length(seg: Segment, r, z, theta=None):
    """Arc length from the segment's axis node to the parameters θ (default: the nodes)."""
    theta = seg.basis.theta if theta is None else theta
    c = _speed_coefficients(seg, r, z)
    anti = seg.fine.weighted_antiderivative_from_axis(theta, xp=jnp)
    return seg.basis.direction * (anti @ c)


def coefficients(seg: Segment, r, z):
    """Series coefficients (c_r, c_z) of the segment's curve: r = modes_odd @ c_r, etc."""
    b = seg.basis
    return b.coefficients("odd") @ r, b.coefficients("even") @ z


def evaluate(seg: Segment, coeffs, theta, deriv=0):
    """Curve point (or its θ-derivative) at arbitrary parameters θ (jax arrays allowed).

    Equal (to rounding) to `modes(θ, parity, deriv) @ c`, summed by Clenshaw's recurrence:
    three cos/sin per point instead of one per mode (the contact rules evaluate the curve at
    hundreds of points in every step).
    """
    b = seg.basis
    c_r, c_z = coeffs
    theta = jnp.asarray(theta)
    return (_trig_sum(c_r, b.odd_k(), b.odd_is_sine(), deriv, theta),
            _trig_sum(c_z, b.even_k(), False, deriv, theta))


def _trig_sum(coeffs, k, sine, deriv, theta):
    """Σ_j coeffs[j] d^deriv/dθ^deriv [cos or sin](k_j θ), for wavenumbers k_j in arithmetic progression."""
    k = np.asarray(k, dtype=float)
    # d/dθ cycles cos → −sin → −cos → sin (sin is the cycle's fourth member).
    phase = (deriv + (3 if sine else 0)) % 4
    fn, sign = ((jnp.cos, 1.0), (jnp.sin, -1.0), (jnp.cos, -1.0), (jnp.sin, 1.0))[phase]
    weighted = coeffs * (sign * k**deriv)
    step = k[1] - k[0] if k.size > 1 else 1.0
    return _clenshaw(weighted, fn(k[0] * theta), fn((k[0] + step) * theta), 2.0 * jnp.cos(step * theta))


def _clenshaw(coeffs, phi0, phi1, alpha):
    """Σ_j coeffs[j] φ_j for any sequence with φ_{j+1} = α φ_j − φ_{j−1}, by Clenshaw's
    recurrence (b_j = c_j + α b_{j+1} − b_{j+2}, sum = φ_0 (c_0 − b_2) + φ_1 b_1).

    cos and sin of an arithmetic progression of angles jh·θ + β satisfy it with α = 2 cos hθ,
    so a trigonometric sum costs two multiply-adds per term and no table of cosines.
    """
    alpha = jnp.asarray(alpha)
    zero = jnp.zeros(jnp.broadcast_shapes(alpha.shape, coeffs.shape[1:]), alpha.dtype)

    def step(carry, c):
        b1, b2 = carry
        return (c + alpha * b1 - b2, b1), None

    # A rolled loop (partly unrolled): one copy of the recurrence in the compiled program.
    (b1, b2), _ = jax.lax.scan(step, (zero, zero), coeffs[1:][::-1], unroll=4)
    return phi0 * (coeffs[0] - b2) + phi1 * b1


def _arc_series(basis: TrigBasis, c_speed):
    """Coefficients of the arc-length function s(θ) for `_arc_length_and_speed`.

    s(θ) = direction · weighted_antiderivative_from_axis(θ) @ c_speed, rewritten on the
    sequence that `_arc_length_and_speed` sums: cos((2j + 1)θ) for an `AxisBasis`
    (∫ cos 2jθ sin θ = −½[cos(2j+1)θ/(2j+1) − cos(2j−1)θ/(2j−1)], telescoped; it vanishes on
    the axis θ = π/2), sin jθ plus c_0 θ for a `PolesBasis` (θ_axis = 0).
    """
    j = np.arange(c_speed.shape[0])
    if isinstance(basis, AxisBasis):
        nxt = jnp.concatenate([c_speed[1:], jnp.zeros(1)])
        return ((nxt - c_speed) / (2.0 * (2 * j + 1))).at[0].add(-0.5 * c_speed[0])
    if isinstance(basis, PolesBasis):
        return c_speed * np.where(j == 0, 0.0, 1.0 / np.maximum(j, 1))
    raise TypeError(f"no arc-length series for {type(basis).__name__}")


def _arc_length_and_speed(basis: TrigBasis, c_speed, c_arc, th):
    """(s(θ), ds/dθ) from the speed coefficients and `_arc_series`, without trig tables.

    Equal (to rounding) to direction · (weighted_antiderivative_from_axis(θ) @ c_speed) and
    direction · speed_weight(θ) · (modes(θ, "even") @ c_speed); one cos/sin per point.
    """
    d = basis.direction
    if isinstance(basis, AxisBasis):
        cos1, sin1, cos2 = jnp.cos(th), jnp.sin(th), jnp.cos(2.0 * th)
        alpha = 2.0 * cos2
        s = _clenshaw(c_arc, cos1, cos1 * (alpha - 1.0), alpha)  # cos 3θ = cos θ (2 cos 2θ − 1)
        speed = _clenshaw(c_speed, jnp.ones_like(th), cos2, alpha)
        return d * s, d * sin1 * speed
    cos1, sin1 = jnp.cos(th), jnp.sin(th)
    alpha = 2.0 * cos1
    s = c_speed[0] * (th - basis.theta_axis) + _clenshaw(c_arc, jnp.zeros_like(th), sin1, alpha)
    speed = _clenshaw(c_speed, jnp.ones_like(th), cos1, alpha)
    return d * s, d * speed


def redistribute(seg: Segment, r, z, end_theta=None, newton_steps=6):
    """Move the nodes along the current curve to the basis's fixed arc-length grading.

    Node j goes to arc length L·G(θ_j) (G = cos θ for `AxisBasis`: Chebyshev clustering at
    the contact line; G = θ/π for `PolesBasis`: uniform), where L is the arc length from the
    axis node to the parameter `end_theta` (default: the last node, so the curve keeps its
    ends). A smaller segment [axis, end_theta] of the current curve is how a contact line
    that advanced along the curve is re-anchored. The parameter of each target arc length is
    found by a fixed number of Newton steps on the spectral arc-length function (summed by
    Clenshaw's recurrence: no trig tables per step) and the curve's own series is evaluated
    there: the shape is unchanged to spectral accuracy and the map is smooth
    (differentiable) in r, z and `end_theta`. Six steps: Newton's quadratic convergence reaches
    rounding within five from the warm start, also when the contact line has moved by a few
    per cent of the parameter range and for cold-started drops, and the sixth is the one
    differentiated. Derivatives are those of the last step alone (the earlier ones are constants
    to it): at the root this is the implicit-function derivative, to rounding what the
    unrolled loop gives, at a fraction of the reverse-mode cost.
    """
    b = seg.basis
    c_speed = _speed_coefficients(seg, r, z)
    c_arc = _arc_series(seg.fine, c_speed)
    end = b.theta[-1] if end_theta is None else end_theta
    end = jnp.reshape(jnp.asarray(end, dtype=float), (1,))
    total = _arc_length_and_speed(seg.fine, c_speed, c_arc, end)[0][0]
    target = total * b.grading(b.theta[1:-1])

    def newton(th, c_speed, c_arc, target):
        s, ds = _arc_length_and_speed(seg.fine, c_speed, c_arc, th)
        return th - (s - target) / ds

    # Start from where the node would sit on the current parametrization.
    start = jnp.asarray(b.theta[1:-1])
    if end_theta is not None:
        start = b.theta[0] + (start - b.theta[0]) * (end[0] - b.theta[0]) / (b.theta[-1] - b.theta[0])
    frozen = jax.lax.stop_gradient((start, c_speed, c_arc, target))
    approx = jax.lax.fori_loop(0, newton_steps - 1, lambda _, th: newton(th, *frozen[1:]), frozen[0])
    inner = newton(approx, c_speed, c_arc, target)
    theta = jnp.concatenate([jnp.asarray(b.theta[:1]), inner, end])
    r_new, z_new = evaluate(seg, coefficients(seg, r, z), theta)
    for j in b.axis_nodes:
        r_new = r_new.at[j].set(0.0)
    return r_new, z_new


def _integrate(seg: Segment, r, z, integrand):
    """∫ integrand(r, z, dr/dθ, dz/dθ) dθ over the segment (12-point Gauss per element)."""
    m = seg.integration_points
    vals = integrand(m.odd @ r, m.even @ z, m.d_odd @ r, m.d_even @ z)
    return jnp.sum(seg.integration_weights * vals)


def surface_integral(seg: Segment, r, z, values):
    """∫ g dS over the surface of revolution, for even-parity nodal data g (length² × g)."""
    m = seg.integration_points
    rr, dr, dz = m.odd @ r, m.d_odd @ r, m.d_even @ z
    return jnp.sum(seg.integration_weights * 2 * jnp.pi * rr * jnp.sqrt(dr**2 + dz**2) * (m.even @ values))


def surface_area(seg: Segment, r, z):
    """Area ∫ 2πr ds of the surface of revolution swept by the segment (length²)."""
    return _integrate(seg, r, z, lambda rr, zz, dr, dz: 2 * jnp.pi * rr * jnp.sqrt(dr**2 + dz**2))


def volume_under(seg: Segment, r, z):
    """Volume contribution ∫ π r² (−dz) of the segment, traversed clockwise (length³).

    For a contour traversed clockwise from the top pole, the contributions add up to the
    enclosed volume; a flat disk (z = 0) contributes nothing.
    """
    s = seg.orientation
    return _integrate(seg, r, z, lambda rr, zz, dr, dz: -s * jnp.pi * rr * rr * dz)


def cap_nodes(basis: AxisBasis, radius, contact_radius, upper=False):
    """Nodes of a spherical cap of `radius` meeting z = 0 at `contact_radius`.

    Node j sits at arc-length fraction cos θ_j from the top pole. By default the contact
    line is on the lower hemisphere (contact angle above 90°, a resting cell); `upper=True`
    puts it on the upper hemisphere (a flat, spread cap).
    """
    radius = jnp.asarray(radius, dtype=float)
    half_angle = jnp.arcsin(contact_radius / radius)
    polar_end = jnp.where(upper, half_angle, jnp.pi - half_angle)  # from the top pole
    centre = -radius * jnp.cos(polar_end)  # height of the sphere's centre above the plane
    polar = polar_end * basis.grading(basis.theta)
    r = (radius * jnp.sin(polar)).at[0].set(0.0)
    z = (centre + radius * jnp.cos(polar)).at[-1].set(0.0)
    return r, z


def drop_nodes(basis: PolesBasis, radius_fn):
    """Nodes of a closed drop r = R(ψ) sin ψ, z = R(ψ) cos ψ at uniform polar angle ψ.

    Call `redistribute` to move them to uniform arc length.
    """
    psi = basis.theta
    rad = radius_fn(psi)
    r = rad * np.sin(psi)
    r[[0, -1]] = 0.0
    return jnp.asarray(r), jnp.asarray(rad * np.cos(psi))
