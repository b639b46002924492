"""Contact rules: where the contact line sits after the free surface has been advected.

Both rules look at the advected free surface near the contact line, on a fine grid of the
curve's own spectral parameter θ (θ = 0 at the contact line, increasing toward the pole), and
return the parameter θ_c of the new contact line on that curve, the new contact radius R_c, the
rule's memory and a flag that is False if the rule could not be applied faithfully.
The free surface is then re-anchored (`geometry.redistribute(end_theta=θ_c)`) and its last
node placed at (R_c, 0). Contact is irreversible: θ_c ≥ 0 and R_c never decreases.

- `ContinuumContact` (Brownian and protrusive zippers): the free surface that was advected
  to z ≤ 0 joins the contact region (paper, Methods). The new contact line is the first
  crossing of the curve with z = 0 outward from the old one, found on the spectral curve
  (grid bracket, then Newton; the final Newton step carries the derivative by the implicit
  function rule). This is continuous in the shape (no node quantization), so it needs no sigmoid; its
  non-smoothness is the onset max(0, ·) of the advance and the jump of the contact line when a
  detached dip first touches z = 0.
- `DiscreteContact` (discrete adhesion sites, Eq 12): rings of ligand at radii
  r_k = (k + shift)·ρ^(−1/2). A site bonds when the free membrane comes within d_thresh
  (Eq 12) of it; bonds are soft, b_k = S((d_thresh − d_k)/w + ½) with S a C¹ cubic
  step of compact support (`bond_step`), averaged over the step (d_k varying linearly in time
  between its values on the curve before and after the step: `step_averaged_bond`), kept as a
  running maximum B_k (no compounding over steps, docs/numerics.md §3), and the contact radius is the
  soft outermost bound ring R_c = R_c0 + Σ_k Δr_k·(1 − Π_{j≥k}(1 − B_j)). The membrane between
  the old contact line and the new bond is zipped down (re-anchoring).

  The distance d_k is the paper's (and the reference code's): the Euclidean distance from the
  site (r_k, 0) to the closest point of the membrane (`closest_distance`; the height of the
  membrane over the ring, the earlier rule, is larger by 1/cos ψ for a membrane at angle ψ to
  the substrate and stays available as `DiscreteContact(distance="height")`). Only rings the
  membrane passes over are candidates, and where the membrane is at or below the ring (height
  ≤ 0) d_k is the height. The membrane within a chord d_thresh of the contact point does not
  count as advancing membrane. The contact point is membrane at distance δ from a ring δ
  ahead: counted, every ring closer than d_thresh to the contact line (ring spacing below
  d_thresh: ρ_l ≳ 5700 µm⁻² at rest) would bond in the step after the previous bond whatever
  the shape, so that spreading advanced one ring per step, i.e. depended on Δt. The exclusion
  is d_thresh itself because that is the largest chord that never changes the sharp decision
  d_k < d_thresh for a straight membrane at an angle ψ ≤ 45° to the substrate: a ring whose
  foot point (at δ cos ψ along the membrane) lies in the exclusion, δ < d_thresh/cos ψ, is
  within d_thresh of the membrane point at chord d_thresh (δ < 2 d_thresh cos ψ) just as of
  its foot (δ sin ψ < d_thresh). For 45° < ψ < 90° it is stricter only for
  2 d_thresh cos ψ < δ < d_thresh/sin ψ, and from ψ = 90° on (membrane rising from, or folding
  back over, the contact line) no ring ahead bonds through the contact point. Where the
  foot lies in the exclusion, d_k is the distance to the exclusion's edge, which joins the free
  minimum continuously, with a continuous derivative (there the free minimum is on the edge).
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..numerics import geometry as geo
from . import laws

_GRID = 256  # fine samples of the near-contact part of the curve
_REACH = 0.25  # fraction of the θ-range (contact line → pole) searched


def _near_contact_grid(seg: geo.Segment):
    theta_end = seg.basis.theta[0]  # the pole: π/2 for AxisBasis
    return np.linspace(0.0, _REACH * theta_end, _GRID)


def _deflated_height(seg, coeffs, theta, length):
    """z/(L(1 − cos θ)): the sine of the chord angle seen from the contact line (~θ-independent).

    Dividing out the trivial zero of z at the contact line (z ∝ θ² there) leaves a smooth
    function whose sign says whether the surface is above (+) or below (−) the substrate. With
    z = Σ a_k cos 2kθ and z(0) = Σ a_k = 0 it is −Σ a_k (sin kθ / sin(θ/2))²/L, evaluated
    without cancellation (and equal to −Σ 4k² a_k/L at θ = 0).
    """
    theta = jnp.asarray(theta)[..., None]
    k = (np.asarray(seg.basis.even_k(), dtype=float) / 2.0).reshape((1,) * (theta.ndim - 1) + (-1,))
    half = jnp.sin(0.5 * theta)
    at_zero = half == 0.0
    ratio = jnp.where(at_zero, 2.0 * k, jnp.sin(k * theta) / jnp.where(at_zero, 1.0, half))
    return -(ratio**2 @ coeffs[1]) / length


def _refine_root(f, lo, hi, steps=30):
    """Root of a scalar function with f(lo) < 0 ≤ f(hi): bisection, then one Newton step."""

    def body(_, bracket):
        a, b = bracket
        mid = 0.5 * (a + b)
        neg = f(mid) < 0
        return jnp.where(neg, mid, a), jnp.where(neg, b, mid)

    a, b = jax.lax.fori_loop(0, steps, body, (lo, hi))
    x = jax.lax.stop_gradient(0.5 * (a + b))
    # Implicit-function derivative: x* = x − f(x)/f'(x) with x held fixed.
    slope = jax.grad(f)(x)
    return x - f(x) / jnp.where(jnp.abs(slope) > 1e-300, slope, 1.0)


def _radius_root(seg, coeffs, radii, start, steps=4):
    """θ where the curve passes radius r_k (Newton from a grid estimate), without gradient.

    Converging first makes the final, differentiated Newton step exact (implicit function
    rule): at the root the derivative of the result with respect to the start point vanishes.
    """
    coeffs = jax.lax.stop_gradient(coeffs)
    radii = jax.lax.stop_gradient(radii)

    def body(_, t):
        rt, _ = geo.evaluate(seg, coeffs, t)
        drt, _ = geo.evaluate(seg, coeffs, t, deriv=1)
        return t - (rt - radii) / jnp.where(jnp.abs(drt) > 1e-12, drt, 1.0)

    return jax.lax.stop_gradient(jax.lax.fori_loop(0, steps, body, jax.lax.stop_gradient(start)))


def _exclusion_theta(seg, coeffs, exclusion):
    """θ_ex where the chord from the curve's end (θ = 0, the contact point) first reaches `exclusion` (µm).

    First crossing on the near-contact grid, then bisection and one differentiated Newton step
    (`_refine_root`: θ_ex carries the derivative by the implicit function rule).
    """
    theta = jnp.asarray(_near_contact_grid(seg))
    r0, z0 = geo.evaluate(seg, coeffs, jnp.zeros((1,)))

    def chord2(t):
        rt, zt = geo.evaluate(seg, coeffs, t)
        return (rt - r0) ** 2 + (zt - z0) ** 2

    def f(t):
        return chord2(jnp.reshape(t, (1,)))[0] - exclusion**2

    past = jax.lax.stop_gradient(chord2(theta) - exclusion**2) >= 0.0
    i = jnp.clip(jnp.argmax(past), 1, _GRID - 1)  # the first grid point past it (θ = 0 never is)
    return _refine_root(f, theta[i - 1], theta[i])


def closest_distance(seg, coeffs, radii, exclusion, steps=6):
    """Euclidean distance (µm) from each ring point (r_k, 0) to the membrane curve, off the contact point.

    Minimizes D²(θ) = (r(θ) − r_k)² + z(θ)² over θ ∈ [θ_ex, θ_max], the near-contact part of the
    curve (`coeffs`; θ = 0 at the contact line) without the membrane within a chord `exclusion`
    of the contact point (`_exclusion_theta`): start at the grid minimum, then projected Newton
    on g(θ) = (r − r_k)r′ + z z′ (g′ = r′² + z′² + (r − r_k)r″ + z z″), all without gradient.
    The derivative then needs no differentiated Newton step: at an interior minimum (g = 0) the
    derivative of the minimum is D²'s partial derivative at the fixed θ* (envelope theorem: the
    implicit function rule's term in dθ*/dp is multiplied by g = 0); on the boundary it is the
    total derivative through θ_ex. The square root is double-where guarded (a membrane through
    the ring gives 0 with a finite gradient).

    Why an exclusion, and why `DiscreteContact` makes it d_thresh: the module docstring. θ = 0 is
    also a critical point of D² for any ring (r′ = z′ = 0 at the contact line, where the arc
    length goes as θ²), which the search must not converge to.
    """
    grid = _near_contact_grid(seg)
    theta = jnp.asarray(grid)
    t_ex = _exclusion_theta(seg, coeffs, exclusion)
    fixed_c = jax.lax.stop_gradient(coeffs)
    fixed_r = jax.lax.stop_gradient(radii)
    lo = jax.lax.stop_gradient(t_ex)
    rf, zf = geo.evaluate(seg, fixed_c, theta)
    grid_d2 = jnp.where(theta[None, :] >= lo, (rf[None, :] - fixed_r[:, None]) ** 2 + (zf**2)[None, :], jnp.inf)
    start = jnp.maximum(theta[jnp.argmin(grid_d2, axis=1)], lo)
    # Steps of at most two grid spacings: Newton refines the grid minimum, it does not search.
    reach = 2.0 * float(grid[1] - grid[0])

    def body(_, t):
        rt, zt = geo.evaluate(seg, fixed_c, t)
        r1, z1 = geo.evaluate(seg, fixed_c, t, deriv=1)
        r2, z2 = geo.evaluate(seg, fixed_c, t, deriv=2)
        g = (rt - fixed_r) * r1 + zt * z1
        gp = r1 * r1 + z1 * z1 + (rt - fixed_r) * r2 + zt * z2
        step = jnp.where(gp > 0.0, g / jnp.where(gp > 0.0, gp, 1.0), 0.0)
        return jnp.clip(t - jnp.clip(step, -reach, reach), lo, float(grid[-1]))

    t = jax.lax.stop_gradient(jax.lax.fori_loop(0, steps, body, start))
    t = jnp.where(t <= lo, t_ex, t)  # on the boundary θ_ex carries the derivative
    rt, zt = geo.evaluate(seg, coeffs, t)
    d2 = (rt - radii) ** 2 + zt**2
    positive = d2 > 1e-30
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, d2, 1.0)), 0.0)


bond_step = laws.smoothstep  # the soft bond rule's step (compact support: see its docstring)


def _bond_step_integral(x):
    """∫_0^x of `bond_step`: x³ − x⁴/2 on [0, 1], 0 below, x − 1/2 above."""
    c = jnp.clip(x, 0.0, 1.0)
    return c**3 - 0.5 * c**4 + jnp.maximum(x - 1.0, 0.0)


def step_averaged_bond(x0, x1):
    """Mean of `bond_step` over a time step in which its argument moves linearly from x0 to x1.

    (I(x1) − I(x0))/(x1 − x0) with I the step's integral; for |x1 − x0| < 1e-3, where that
    quotient cancels, S(m) + S''(m)(x1 − x0)²/24 about the midpoint m, which is exact for a cubic
    (double-where: finite value and gradient). For a width far below the height change in
    one step it is the fraction of the step spent past the threshold, so the time of a bond varies
    continuously within a step instead of snapping to a step boundary.
    """
    dx = x1 - x0
    close = jnp.abs(dx) < 1e-3
    safe = jnp.where(close, 1.0, dx)
    chord = (_bond_step_integral(jnp.where(close, 1.0, x1)) - _bond_step_integral(jnp.where(close, 0.0, x0))) / safe
    m = 0.5 * (x0 + x1)
    curvature = jnp.where((m > 0.0) & (m < 1.0), 6.0 - 12.0 * m, 0.0)  # S''(m)
    return jnp.where(close, bond_step(m) + curvature * dx * dx / 24.0, chord)


class ContactRule(eqx.Module):
    """How the contact line moves: the interface the time loop uses.

    A rule owns its memory (a pytree, e.g. bond weights) and the protrusion activity of Eq 13
    (1 for rules without that clock). `discrete` says whether ligand sits on discrete rings.
    """

    discrete: ClassVar[bool] = False

    @abc.abstractmethod
    def init(self, params, contact_radius):
        """The memory at rest, with contact radius `contact_radius` (µm)."""

    @abc.abstractmethod
    def update(self, seg, before, after, memory, params, diag, dt):
        """One step: (θ_c, R_c, memory, ok) for the advected free surface `after` = (r, z).

        `before` is the free surface at the start of the step, `diag` its diagnostics
        (`tension` mN/m, `cell_area` µm², ...), `dt` the step (s). θ_c is the parameter of
        the new contact line on the advected curve, R_c ≥ the old radius, `ok` False if the
        rule could not be applied faithfully (status `RING_WINDOW`).
        """

    def activity(self, memory):
        """The protrusion's activity factor (Eq 13): 1 unless the rule keeps its clock."""
        return jnp.ones(())

    def bound_count(self, memory, params):
        """The (soft) number of bound sites; 0 for rules without sites."""
        return jnp.zeros(())

    def check(self, params):
        """Concrete checks of `params` for this rule (`ValueError` naming the range)."""


class ContinuumContact(ContactRule):
    """Irreversible contact where the advected surface crossed the substrate (continuum models)."""

    def init(self, params, contact_radius):
        return ()

    def update(self, seg, before, after, memory, params, diag, dt):
        r, z = after
        coeffs = geo.coefficients(seg, r, z)
        theta = jnp.asarray(_near_contact_grid(seg))
        length = geo.arc_length(seg, r, z)[-1]
        g = jax.lax.stop_gradient(_deflated_height(seg, coeffs, theta, length))
        below = g < 0.0
        dipped = jnp.any(below)
        # The outermost dip: membrane that dipped below the substrate ahead of a part still above
        # it zips down with everything in between (the reference rule; a trapped bubble would
        # otherwise sink on through the ligand plane).
        last = jnp.max(jnp.where(below, jnp.arange(theta.shape[0]), 0))
        lo = theta[last]
        hi = theta[jnp.minimum(last + 1, theta.shape[0] - 1)]

        def height(t):
            return _deflated_height(seg, coeffs, jnp.reshape(t, (1,)), length)[0]

        root = _refine_root(height, jnp.where(dipped, lo, 0.0), jnp.where(dipped, hi, theta[1]))
        theta_c = jnp.where(dipped, root, 0.0)
        r_c, _ = geo.evaluate(seg, coeffs, jnp.reshape(theta_c, (1,)))
        return theta_c, jnp.maximum(r_c[0], r[-1]), memory, jnp.asarray(True)


class DiscreteContact(ContactRule):
    """Bonds to discrete ligand rings (Eq 12), soft with width `bond_width` (µm).

    The memory is (bond weights B_k, protrusion clocks a_k): with `transient` (the paper's
    discrete model) the protrusion decays after the latest new bond (Eq 13,
    `laws.protrusion_activity`); without it the protrusion follows Eq 11 alone. The ring array
    covers radii up to `max_radius` (µm) at densities up to `max_density` (µm⁻²); `check`
    rejects densities outside (0, max_density].

    Only the rings in a window of radial length `window` (µm) from the current contact line are
    tested in a step (a site farther out lies higher than d_thresh under any realistic contact
    angle: 1 µm at 1.5° is 26 nm). If the outermost ring of the window starts to bond, the step
    reports it (`update`'s flag; the trajectory's status 4) instead of silently missing sites.

    `distance` is the bond distance: "euclidean" (default; the closest distance of the
    membrane off the contact point, module docstring) or "height" (the height of the membrane
    over the ring, the earlier rule, kept for comparison: `benchmarks/bond_distance.py`).
    """

    bond_width: float = 2e-4
    max_radius: float = eqx.field(static=True, default=14.0)
    max_density: float = eqx.field(static=True, default=25000.0)
    receptor_limited: bool = eqx.field(static=True, default=False)
    window: float = eqx.field(static=True, default=1.0)
    transient: bool = eqx.field(static=True, default=True)
    distance: str = eqx.field(static=True, default="euclidean")

    discrete: ClassVar[bool] = True

    def __check_init__(self):
        if self.distance not in ("euclidean", "height"):
            raise ValueError(f'DiscreteContact.distance must be "euclidean" or "height", got {self.distance!r}')
        # A traced width (a model built inside a jitted function, to sweep widths in one compile)
        # has no value to check here.
        if not isinstance(self.bond_width, jax.core.Tracer) and not np.all(np.asarray(self.bond_width) > 0):
            raise ValueError(f"bond_width must be > 0 µm, got {self.bond_width}")
        if not (self.max_density > 0 and self.max_radius > 0 and self.window > 0):
            raise ValueError("max_density, max_radius and window must be > 0")

    @property
    def n_sites(self):
        return int(np.ceil(self.max_radius * np.sqrt(self.max_density))) + 2

    @property
    def n_window(self):
        return min(self.n_sites, int(np.ceil(self.window * np.sqrt(self.max_density))) + 2)

    def site_density(self, params):
        """Density of the rings' sites (µm⁻²): ρ_l, or its soft minimum with the receptors."""
        if self.receptor_limited:
            return laws.effective_site_density(params.rho_l, params.receptor_density, params.receptor_sharpness)
        return params.rho_l

    def spacing(self, params):
        return 1.0 / jnp.sqrt(self.site_density(params))

    def check(self, params):
        rho = np.asarray(self.site_density(params), dtype=float)
        if np.any(~(rho > 0)) or np.any(rho > self.max_density):
            bad = float(np.ravel(rho[~((rho > 0) & (rho <= self.max_density))])[0])
            raise ValueError(
                f"ligand site density {bad:g} µm⁻² is outside the discrete model's range "
                f"(0, {self.max_density:g}] µm⁻² (rho_l; its ring array is sized for max_density)"
            )

    def radii(self, params):
        return (jnp.arange(self.n_sites) + params.site_shift) * self.spacing(params)

    def init(self, params, contact_radius):
        # Rings under the initial contact count as bound; their clocks are just reset.
        bonds = (self.radii(params) <= contact_radius).astype(float)
        return bonds, bonds

    def activity(self, memory):
        return jnp.max(memory[1]) if self.transient else jnp.ones(())

    def contact_radius(self, bonds, radii, r_c0):
        outside = jnp.maximum(radii, r_c0)
        dr = outside - jnp.concatenate([jnp.reshape(r_c0, (1,)), outside[:-1]])
        # χ_k = 1 − Π_{j≥k}(1 − B_j): "the contact reaches at least ring k".
        reach = 1.0 - jnp.flip(jnp.cumprod(jnp.flip(1.0 - bonds)))
        return r_c0 + jnp.sum(dr * reach)

    def _heights(self, seg, r, z, radii):
        """Height (µm) of the membrane (r, z) over each ring radius, and whether it passes over it.

        Inverts r(θ) on the monotone (overhanging) part of the near-contact curve (grid, then
        Newton); a last Newton step at the converged root carries the derivatives (implicit
        function rule). Also returns the curve's monotone radii on the grid and its coefficients.
        """
        coeffs = geo.coefficients(seg, r, z)
        theta = jnp.asarray(_near_contact_grid(seg))
        rf, _ = geo.evaluate(seg, coeffs, theta)
        rmono = jax.lax.cummax(jax.lax.stop_gradient(rf))
        fixed = jax.lax.stop_gradient(radii)
        idx = jnp.clip(jnp.searchsorted(rmono, fixed), 1, _GRID - 1)
        t_lo, t_hi = theta[idx - 1], theta[idx]
        r_lo, r_hi = rmono[idx - 1], rmono[idx]
        frac = jnp.clip((fixed - r_lo) / jnp.maximum(r_hi - r_lo, 1e-300), 0.0, 1.0)
        t0 = _radius_root(seg, coeffs, radii, t_lo + frac * (t_hi - t_lo))
        rt, zt = geo.evaluate(seg, coeffs, t0)
        drt, dzt = geo.evaluate(seg, coeffs, t0, deriv=1)
        safe = jnp.where(jnp.abs(drt) > 1e-12, drt, 1.0)
        height = zt - dzt * (rt - radii) / safe
        return height, fixed <= rmono[-1], rmono, coeffs

    def distances(self, seg, r, z, radii, exclusion):
        """Bond distance (µm) of each ring to the membrane (r, z), and whether the membrane passes over it.

        `distance = "euclidean"`: `closest_distance` with the membrane within a chord `exclusion`
        of the contact point left out; where the membrane is at or below the ring (height ≤ 0)
        the distance is the height. `"height"`: the height over the ring (`_heights`). Also
        returns the heights, the curve's monotone radii on the near-contact grid and its coefficients.
        """
        height, reached, rmono, coeffs = self._heights(seg, r, z, radii)
        if self.distance == "height":
            return height, reached, height, rmono, coeffs
        closest = closest_distance(seg, coeffs, radii, exclusion)
        return jnp.where(height > 0.0, closest, height), reached, height, rmono, coeffs

    def update(self, seg, before, after, memory, params, diag, dt):
        r, z = after
        bonds, clocks = memory
        theta = jnp.asarray(_near_contact_grid(seg))
        all_radii = self.radii(params)
        spacing = self.spacing(params)
        # The window of rings tested in this step starts just inside the contact line.
        first = jnp.floor(jax.lax.stop_gradient(r[-1] / spacing - params.site_shift)).astype(int) - 1
        first = jnp.clip(first, 0, self.n_sites - self.n_window)
        radii = jax.lax.dynamic_slice(all_radii, (first,), (self.n_window,))
        old = jax.lax.dynamic_slice(bonds, (first,), (self.n_window,))
        d_thresh = laws.bond_threshold(diag["tension"], diag["cell_area"], params.kBT, params.kappa_b)
        # The exclusion around the contact point is d_thresh itself (module docstring).
        dist, reached, _, rmono, coeffs = self.distances(seg, r, z, radii, d_thresh)
        dist_start, reached_start, _, _, _ = self.distances(seg, *before, radii, d_thresh)
        candidate = reached & (radii > r[-1])
        # The membrane near a ring moves during the step: the new bond weight is the step's
        # time average of the soft rule, the distance varying linearly from start to end.
        x1 = (d_thresh - jnp.where(candidate, dist, 0.0)) / self.bond_width + 0.5
        x0 = jnp.where(reached_start, (d_thresh - dist_start) / self.bond_width + 0.5, x1)
        b = jnp.where(candidate, step_averaged_bond(jnp.where(candidate, x0, 0.0), x1), 0.0)
        new_bonds = jax.lax.dynamic_update_slice(bonds, jnp.maximum(old, b), (first,))
        clocks = laws.protrusion_activity(clocks, new_bonds - bonds, dt, params.t0) if self.transient else clocks
        bonds = new_bonds
        inside = (b[-1] < 1e-3) | (first + self.n_window >= self.n_sites)
        r_c = self.contact_radius(bonds, all_radii, params.contact_radius0)
        r_c = jnp.maximum(r_c, r[-1])
        # Parameter of the new contact line on the curve: where the membrane passes over R_c.
        i_c = jnp.clip(jnp.searchsorted(rmono, jax.lax.stop_gradient(r_c)), 1, _GRID - 1)
        f_c = jnp.clip((jax.lax.stop_gradient(r_c) - rmono[i_c - 1]) / jnp.maximum(rmono[i_c] - rmono[i_c - 1], 1e-300), 0.0, 1.0)
        tc0 = _radius_root(seg, coeffs, jnp.reshape(r_c, (1,)), jnp.reshape(theta[i_c - 1] + f_c * (theta[i_c] - theta[i_c - 1]), (1,)))[0]
        rc_t, _ = geo.evaluate(seg, coeffs, jnp.reshape(tc0, (1,)))
        drc_t, _ = geo.evaluate(seg, coeffs, jnp.reshape(tc0, (1,)), deriv=1)
        theta_c = tc0 - (rc_t[0] - r_c) / jnp.where(jnp.abs(drc_t[0]) > 1e-12, drc_t[0], 1.0)
        theta_c = jnp.where(r_c > r[-1] + 1e-12, jnp.maximum(theta_c, 0.0), 0.0)
        return theta_c, r_c, (bonds, clocks), inside

    def bound_count(self, memory, params):
        return jnp.sum(memory[0] * (self.radii(params) > 0))
