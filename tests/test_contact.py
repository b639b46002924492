"""The discrete contact rule (`jaxspread.physics.contact`): the soft bond step and its average over a time
step; the bond distance (Euclidean closest distance of the membrane, the membrane within d_thresh
of the contact point left out) and its derivatives; and the independence of the bonds from the step
at a ring spacing below d_thresh (10⁴ µm⁻²): the rule alone (fast) and the plateau of whole runs
(slow)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread.physics.contact import bond_step, step_averaged_bond


def test_bond_step_is_a_c1_step_of_compact_support():
    x = jnp.array([-1.0, 0.0, 0.25, 0.5, 0.75, 1.0, 2.0])
    np.testing.assert_allclose(bond_step(x), [0.0, 0.0, 0.15625, 0.5, 0.84375, 1.0, 1.0], atol=1e-15)
    slope = jax.vmap(jax.grad(bond_step))(x)
    np.testing.assert_allclose(slope, [0.0, 0.0, 1.125, 1.5, 1.125, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("x0, x1", [(-0.3, 1.7), (0.2, 0.6), (1.4, -0.5), (-2.0, -1.0), (0.1, 0.10005), (3.0, 5.0)])
def test_step_average_equals_the_time_average(x0, x1):
    """The mean of the step over a linear path x0 → x1, against a fine midpoint rule."""
    n = 200_000
    s = (np.arange(n) + 0.5) / n
    expected = np.mean(np.asarray(bond_step(jnp.asarray(x0 + (x1 - x0) * s))))
    assert float(step_averaged_bond(x0, x1)) == pytest.approx(expected, abs=1e-9)


def test_step_average_is_the_fraction_of_the_step_past_a_sharp_threshold():
    """Far sharper than the step's motion: the weight is the time fraction spent past the threshold
    (so a bond's time moves continuously inside a step)."""
    width = 1e-4  # in units of the step's height change
    for crossing in (0.1, 0.5, 0.8):
        # x passes the centre of the step (x = 1/2) at the given fraction of the step.
        x0, x1 = 0.5 - crossing / width, 0.5 + (1 - crossing) / width
        assert float(step_averaged_bond(x0, x1)) == pytest.approx(1 - crossing, abs=2 * width)


def test_step_average_gradients_are_finite_and_match_differences():
    f = jax.grad(lambda p: step_averaged_bond(p[0], p[1]))
    for x0, x1 in [(0.3, 0.3), (0.3, 0.30001), (-0.5, 1.5), (0.2, 0.9)]:
        g = np.asarray(f(jnp.array([x0, x1])))
        assert np.all(np.isfinite(g))
        h = 1e-6
        fd = [(step_averaged_bond(x0 + h * (i == 0), x1 + h * (i == 1))
               - step_averaged_bond(x0 - h * (i == 0), x1 - h * (i == 1))) / (2 * h) for i in range(2)]
        np.testing.assert_allclose(g, np.asarray(fd, float), rtol=1e-5, atol=1e-7)


# --- The bond distance: Euclidean closest distance of the membrane, off the contact point ------
# Everything is jit-compiled: run eagerly, the fixed-count loops of the distance are slow.

PSI = np.deg2rad(25.0)  # angle between the membrane and the substrate ahead of the contact line
RC = 2.0  # contact radius (µm)
RADIUS = RC / np.sin(PSI)  # a resting-like cap, contact line on its lower half: the membrane overhangs the rings
D_REST = 0.0133  # d_thresh at rest (µm), the exclusion


@functools.lru_cache(maxsize=None)
def _segment():
    from jaxspread.simulation.timeloop import _boundary

    return _boundary(24, 12, 0.0).segments[0]


def _cap(radius, psi, upper=False):
    """(contact radius, nodes r, z, series coefficients) of a spherical cap meeting z = 0 at angle ψ."""
    from jaxspread.numerics import geometry as geo

    seg = _segment()
    rc = radius * jnp.sin(psi)
    r, z = geo.cap_nodes(seg.basis, radius, rc, upper=upper)
    return rc, r, z, geo.coefficients(seg, r, z)


@functools.partial(jax.jit, static_argnames="upper")
def _cap_distance(radius, psi, offsets, exclusion, upper=False):
    """`closest_distance` from the rings at rc + offsets to the cap."""
    from jaxspread.physics.contact import closest_distance

    rc, _, _, coeffs = _cap(radius, psi, upper)
    return closest_distance(_segment(), coeffs, rc + offsets, exclusion)


def _exact(delta, radius=RADIUS, psi=PSI):
    """Exact distance from (rc + δ, 0) to the cap's circle, and the cap's height over that point."""
    rc, zc = radius * np.sin(psi), radius * np.cos(psi)  # zc: centre above the substrate
    return np.hypot(rc + delta, zc) - radius, zc - np.sqrt(radius**2 - (rc + delta) ** 2)


def test_bond_distance_is_the_perpendicular_distance_not_the_height():
    """Rings ahead of a cap meeting the substrate at ψ = 25°: the distance is the exact distance to the
    circle (δ·sin ψ for a straight membrane), and the height over the ring is 1/cos ψ = 1.10 times larger."""
    from jaxspread.physics.contact import DiscreteContact

    delta = np.array([0.02, 0.0316, 0.05, 0.1, 0.3])  # µm; foot points beyond the exclusion
    dist = np.asarray(_cap_distance(RADIUS, PSI, jnp.asarray(delta), D_REST))
    exact, height = _exact(delta)
    np.testing.assert_allclose(dist, exact, rtol=1e-10)
    near = delta <= 0.05  # where the cap is straight to 1 % (curvature: δ²/2R)
    np.testing.assert_allclose(dist[near], delta[near] * np.sin(PSI), rtol=1.5e-2)

    @functools.partial(jax.jit, static_argnums=0)
    def rule_distances(rule, offsets):
        rc, r, z, _ = _cap(RADIUS, PSI)
        return rule.distances(_segment(), r, z, rc + offsets, D_REST)[:3]

    d, reached, h = (np.asarray(a) for a in rule_distances(DiscreteContact(), jnp.asarray(delta)))
    assert np.all(reached)
    np.testing.assert_allclose(d, exact, rtol=1e-10)
    np.testing.assert_allclose(h, height, rtol=1e-10)
    np.testing.assert_allclose(h[near] / d[near], 1 / np.cos(PSI), rtol=1.5e-2)
    d_old = np.asarray(rule_distances(DiscreteContact(distance="height"), jnp.asarray(delta))[0])
    np.testing.assert_allclose(d_old, height, rtol=1e-10)
    with pytest.raises(ValueError, match="euclidean"):
        DiscreteContact(distance="vertical")


def test_membrane_near_the_contact_point_is_excluded():
    """Rings whose foot point lies within the exclusion get the distance to the exclusion's edge (the
    membrane point at chord ε from the contact point): still below ε = d_thresh at ψ = 25° (the sharp
    decision is unchanged for ψ ≤ 45°). Where the contact point itself is the closest membrane (a cap
    meeting the substrate at 60°, rising inward), no ring just ahead comes within ε."""
    delta = np.array([0.001, 0.005, 0.01])
    beta = 2 * np.arcsin(D_REST / (2 * RADIUS))  # the edge: chord ε along the circle from the contact point
    edge_r, edge_z = RADIUS * np.sin(PSI + beta), RADIUS * np.cos(PSI) - RADIUS * np.cos(PSI + beta)
    expected = np.hypot(RC + delta - edge_r, edge_z)
    dist = np.asarray(_cap_distance(RADIUS, PSI, jnp.asarray(delta), D_REST))
    np.testing.assert_allclose(dist, expected, rtol=1e-9)
    assert np.all(dist < D_REST) and np.all(dist > _exact(delta)[0])
    # Contact angle 60° (a spread cap): the contact point is the closest membrane to a ring just ahead.
    steep = np.deg2rad(60.0)
    assert np.all(np.asarray(_cap_distance(3.0, steep, jnp.asarray(delta), D_REST, upper=True)) >= D_REST)
    np.testing.assert_allclose(np.asarray(_cap_distance(3.0, steep, jnp.asarray(delta), 1e-7, upper=True)), delta,
                               atol=2e-7)  # without the exclusion: the distance to the contact point


def test_bond_distance_gradients_match_finite_differences():
    """d(distance)/d(cap radius, angle, exclusion) in float64 on interior and edge minima, forward and
    reverse mode."""
    offsets = jnp.asarray([0.002, 0.008, 0.03, 0.1])  # the first two on the exclusion's edge

    def dist(p):
        return _cap_distance(p[0], p[1], offsets, p[2])

    p = jnp.array([RADIUS, PSI, D_REST])
    fwd, rev = np.asarray(jax.jit(jax.jacfwd(dist))(p)), np.asarray(jax.jit(jax.jacrev(dist))(p))
    h = 1e-6
    fd = np.stack([(dist(p + h * e) - dist(p - h * e)) / (2 * h) for e in jnp.eye(3)], axis=1)
    assert np.all(np.isfinite(fwd))
    # Forward and reverse mode add the same terms in a different order: they agree to rounding, a
    # few hundred ulps of the largest entry after the ~100 operations of the distance (not to a
    # fraction of each small entry's own size: entries of 1e-7 carry the rounding of entries of 1).
    ulps = 256 * np.finfo(float).eps * np.max(np.abs(fwd))
    np.testing.assert_allclose(fwd, rev, rtol=1e-10, atol=ulps)
    np.testing.assert_allclose(fwd, fd, rtol=1e-5, atol=1e-8)


@pytest.mark.slow  # compiling the rule's forward and reverse derivatives: ~1 min on 2 busy cores
def test_bond_weight_gradients_through_one_step_match_finite_differences():
    """d(R_c, bond weight)/d(d_thresh, membrane height) of one step of `DiscreteContact.update` at
    1000 µm⁻², the membrane lowered by 1 % during the step and d_thresh (∝ √kBT at fixed τ, A) set
    so that the first ring ahead (31.6 nm) ends the step inside the soft step: finite in both modes
    and equal to central differences."""
    from jaxspread import Params
    from jaxspread.numerics import geometry as geo
    from jaxspread.physics.contact import DiscreteContact

    rule = DiscreteContact(max_density=2000.0, max_radius=3.0)
    rho = 1000.0
    diag = {"tension": jnp.asarray(0.01), "cell_area": jnp.asarray(226.98)}
    d_rest = 0.01332648  # laws.bond_threshold(0.01, 226.98)
    ring = int(np.floor(RC * np.sqrt(rho))) + 1
    target = 0.99 * _exact(ring / np.sqrt(rho) - RC)[0] + 0.2 * rule.bond_width

    @jax.jit
    def bond(q):
        seg = _segment()
        r, z = geo.cap_nodes(seg.basis, RADIUS, RC)
        params = Params(rho_l=rho, contact_radius0=RC, kBT=4.11e-21 * (q[0] / d_rest) ** 2)
        _, r_c, (bonds, _), _ = rule.update(seg, (r, z), (r, z * q[1]), rule.init(params, RC), params, diag, 1.0)
        return jnp.stack([r_c, bonds[ring]])

    q = jnp.array([target, 0.99])
    out = np.asarray(bond(q))
    assert 0.05 < out[1] < 0.95, out  # soft
    g = np.asarray(jax.jit(jax.jacfwd(bond))(q))
    assert np.all(np.isfinite(g)) and np.all(np.isfinite(np.asarray(jax.jit(jax.jacrev(bond))(q))))
    # A step relative to each input: d_thresh (0.01 µm) is curved on the bond width's scale, so
    # its step must be small, and the membrane height (0.99) is rounded at steps that small (at
    # 1e-9 by 1.5e-4 relative; at 1e-6 of each input both columns agree to < 1e-6).
    h = 1e-6 * np.abs(np.asarray(q))
    fd = np.stack([(bond(q + hi * e) - bond(q - hi * e)) / (2 * hi) for hi, e in zip(h, jnp.eye(2))], axis=1)
    np.testing.assert_allclose(g, fd, rtol=1e-4, atol=1e-6)


# --- Δt-independence at a ring spacing below d_thresh (ρ_l ≥ 5000 µm⁻²) -------------------------


def test_prescribed_approach_plateau_does_not_depend_on_the_step():
    """The rule alone (no flow, no re-anchoring) at 10⁴ µm⁻² (10 nm rings, d_thresh 13.3 nm): a cap
    lowered onto the substrate (heights × e^(−Λ(t)), ψ from 40° to 4°, then at rest) bonds several
    rings per coarse step. The contact radius after the approach is the same with 8 and 16 steps and
    is the outermost ring within d_thresh of the final shape. On the way the coarse run lags by at most
    half of its step's advance (the step-averaged weight is the bond's mean over the step): the
    first-order lag of a continuous bond time, not a quantization to steps."""
    from jaxspread import Params
    from jaxspread.numerics import geometry as geo
    from jaxspread.physics.contact import DiscreteContact, closest_distance

    rho, t_end = 10000.0, 10.0
    rule = DiscreteContact(max_density=rho, max_radius=3.0)
    psi0 = np.deg2rad(40.0)
    radius = RC / np.sin(psi0)
    params = Params(rho_l=rho, contact_radius0=RC)
    diag = {"tension": jnp.asarray(0.01), "cell_area": jnp.asarray(226.98)}
    seg = _segment()
    r, z0 = geo.cap_nodes(seg.basis, radius, RC)

    def squash(t):  # Λ(t) = 2.5·(1 − e^(−t/2)): tan ψ × e^(−2.5) at rest
        return 2.5 * (1.0 - jnp.exp(-t / 2.0))

    @jax.jit
    def step(memory, t, dt):
        before, after = z0 * jnp.exp(-squash(t)), z0 * jnp.exp(-squash(t + dt))
        _, r_c, memory, _ = rule.update(seg, (r, before), (r, after), memory, params, diag, dt)
        return memory, r_c

    def history(n):
        memory, out = rule.init(params, RC), []
        for i in range(n):
            memory, r_c = step(memory, i * t_end / n, t_end / n)
            out.append(float(r_c))
        return np.array(out)

    coarse, fine = history(8), history(16)
    spacing = 1 / np.sqrt(rho)
    assert (coarse[-1] - RC) / spacing > 10  # many rings, several in one coarse step
    assert np.max(np.diff(coarse)) > 3 * spacing
    assert coarse[-1] == pytest.approx(fine[-1], abs=1e-9)
    advance = np.diff(np.concatenate([[RC], coarse]))
    np.testing.assert_array_less(np.abs(coarse - fine[1::2]), 0.5 * advance + 1e-9)
    # The sharp answer on the final shape: the outermost ring within d_thresh (0.2 nm soft width aside).
    rings = (np.arange(1, 60) + np.floor(RC / spacing)) * spacing
    d_thresh = 0.01332648
    final = z0 * jnp.exp(-squash(t_end))
    dist = np.asarray(jax.jit(lambda c: closest_distance(seg, c, jnp.asarray(rings), d_thresh))(
        geo.coefficients(seg, r, final)))
    assert fine[-1] == pytest.approx(rings[dist < d_thresh].max(), abs=1e-9)


PLATEAU_SHIFTS = 4
# Measured (mean of 4 shifts, plateau): halving the step lowers the plateau by 0.82 % (263.39 →
# 261.23 µm²; single shifts 0.65–1.3 %; 0.93 % with Eq 11's fixed lower reference). The tolerance
# is 1.8× that, for the single shifts' scatter. It bounds the default step against half of it
# only: halving again lowers the plateau by another 0.87 % (258.95 µm²), so it is not converged in
# the step. Nor is it at 1000 µm⁻², rings farther apart than d_thresh (−0.71 %, then −0.73 %), or
# with the height rule (−0.92 % at 10⁴ µm⁻²): an error per step rather than per time, not the
# bond distance's.
PLATEAU_TOLERANCE = 0.015


@pytest.mark.slow
def test_plateau_with_half_the_step_agrees_within_tolerance():
    """Δt-halving at 10⁴ µm⁻² (ring spacing 10 nm, below d_thresh): the discrete model's plateau
    contact area (220 s, mean over 4 ring shifts, the paper's observable) with the default step limits
    and with half of each (Courant number, Δt_max, contact advance) agree within PLATEAU_TOLERANCE."""
    import dataclasses

    import jaxspread
    from jaxspread import Config, Params, SemiImplicit, stack_params

    default = Config()
    half = dataclasses.replace(default, step=SemiImplicit(courant=default.step.courant / 2), dt_max=default.dt_max / 2,
                               contact_advance=default.contact_advance / 2)
    params = stack_params([Params(rho_l=10000.0, site_shift=k / PLATEAU_SHIFTS) for k in range(PLATEAU_SHIFTS)])
    t_save = np.array([0.0, 200.0, 220.0])
    plateau = []
    for config in (default, half):
        traj = jaxspread.simulate(params, "discrete", t_save, config)
        assert np.all(np.asarray(traj.status) == 0), traj.message()
        area = np.asarray(traj.contact_area)
        assert np.all(area[:, 2] - area[:, 1] < 1e-3 * area[:, 2])  # on the plateau (reached by ~180 s)
        plateau.append(area[:, 2].mean())
    assert abs(plateau[0] / plateau[1] - 1) < PLATEAU_TOLERANCE, plateau
