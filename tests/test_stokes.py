"""Boundary-integral Stokes solver against analytic solutions (docs/numerics.md §4 items 1–3)."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread.numerics import geometry as geo
from jaxspread.numerics import stokes
from jaxspread.physics.analytic import point_force_flow


def rel(got, exact):
    got, exact = np.concatenate([np.asarray(g) for g in got]), np.concatenate([np.asarray(e) for e in exact])
    return np.max(np.abs(got - exact)) / np.max(np.abs(exact))


def prolate_drop(n):
    b = stokes.DropBoundary(n)
    seg = b.segments[0]
    r, z = geo.drop_nodes(seg.basis, lambda p: 1.0 + 0.3 * np.cos(p) ** 2 + 0.1 * np.cos(p))
    r, z = geo.redistribute(seg, r, z)
    return b, seg, r, z


def test_rigid_translation_and_pressure_give_no_flow():
    # Operator identities: a rigid axial translation has zero double-layer density
    # (rigid-body identity), and a uniform normal traction produces no velocity
    # (∫ G·n dS = 0).
    b, seg, r, z = prolate_drop(32)
    ops = stokes.operators(b, [(r, z)])
    P = b.n_points
    assert np.max(np.abs(ops.double @ jnp.concatenate([jnp.zeros(P), jnp.ones(P)]))) < 1e-13
    nr, nz = geo.node_normals(seg, r, z)
    assert np.max(np.abs((ops.single[0] @ jnp.concatenate([nr, nz]))[b.rows])) < 1e-9


def test_double_layer_identity():
    # At a smooth point the direct value of the double layer of a constant field is
    # (1/8π) ∫ T·n dS = −I/2 (docs/numerics.md §4 item 1), for both velocity components.
    b, seg, r, z = prolate_drop(32)
    rigid = np.asarray(stokes.operators(b, [(r, z)]).rigid)
    inner = np.arange(1, b.n_points - 1)  # off the axis
    assert np.max(np.abs(rigid[0, inner] + 0.5)) < 1e-9
    assert np.max(np.abs(rigid[1, inner])) < 1e-9
    assert np.max(np.abs(rigid[2] + 0.5)) < 1e-9


@pytest.mark.parametrize("n", [32, 64])
def test_exterior_sphere_drag(n):
    # Rigid sphere translating at U in unbounded fluid: traction −3µU/(2a) ẑ, drag 6πµaU.
    a, mu, U = 1.3, 2.0, 0.7
    b = stokes.DropBoundary(n)
    seg = b.segments[0]
    r, z = geo.drop_nodes(seg.basis, lambda p: a + 0 * p)
    P = b.n_points
    fr, fz = stokes.solve_velocity(b, r, z, (jnp.zeros(P), U * jnp.ones(P)), mu, exterior=True)
    assert np.max(np.abs(np.asarray(fz) + 1.5 * mu * U / a)) / (1.5 * mu * U / a) < 1e-3
    assert np.max(np.abs(np.asarray(fr))) / (1.5 * mu * U / a) < 1e-3
    drag = -float(geo.surface_integral(seg, r, z, fz))
    assert abs(drag / (6 * np.pi * mu * a * U) - 1) < 1e-3


@pytest.mark.parametrize("z_force", [2.5, -2.0])
def test_exact_interior_flow_velocity_given(z_force):
    b, seg, r, z = prolate_drop(48)
    nr, nz = geo.node_normals(seg, r, z)
    u, f = point_force_flow(np.asarray(r), np.asarray(z), np.asarray(nr), np.asarray(nz), z_force)
    fn = float(geo.surface_integral(seg, r, z, f[0] * nr + f[1] * nz))
    got = stokes.solve_velocity(b, r, z, u, 1.0, normal_force=fn)
    assert rel(got, f) < 1e-4


@pytest.mark.parametrize("z_force", [2.5, -2.0])
def test_exact_interior_flow_traction_given(z_force):
    b, seg, r, z = prolate_drop(48)
    nr, nz = geo.node_normals(seg, r, z)
    (ur, uz), f = point_force_flow(np.asarray(r), np.asarray(z), np.asarray(nr), np.asarray(nz), z_force)
    got = stokes.solve_traction(b, r, z, f, 1.0)
    # The traction condition leaves the axial translation free; the solver fixes ∫u_z dS = 0.
    shift = float(geo.surface_integral(seg, r, z, uz) / geo.surface_area(seg, r, z))
    assert rel(got, (ur, uz - shift)) < 1e-4


@pytest.mark.parametrize("upper", [False, True])
@pytest.mark.parametrize("z_force", [-1.5, 9.0])
def test_exact_flow_mixed_conditions(upper, z_force):
    # Mixed problem on a cap resting on the disk: traction given on the free surface,
    # velocity given on the disk (here the exact, nonzero one), corner at the contact line.
    b = stokes.SubstrateBoundary(48, 24)
    seg = b.segments[0]
    r, z = geo.cap_nodes(seg.basis, 4.25, 3.0, upper=upper)
    nr, nz = geo.node_normals(seg, r, z)
    u_ex, f_ex = point_force_flow(np.asarray(r), np.asarray(z), np.asarray(nr), np.asarray(nz), z_force)
    rd, zd = b.disk_nodes(r[-1])
    ud, fd = point_force_flow(np.asarray(rd), np.zeros_like(rd), np.zeros_like(rd), -np.ones_like(rd), z_force)
    u, f_disk = stokes.solve_mixed(b, r, z, f_ex, 1.0, disk_velocity=ud)
    assert rel(u, u_ex) < 1e-4
    assert rel(f_disk, fd) < 1e-4


@pytest.mark.parametrize("n", [32, 64])
def test_sphere_with_uniform_tension_is_at_rest(n):
    tau, mu, a = 0.03, 5.0, 2.0
    b = stokes.DropBoundary(n)
    seg = b.segments[0]
    r, z = geo.drop_nodes(seg.basis, lambda p: a + 0 * p)
    km, ka = geo.curvatures(seg, r, z)
    nr, nz = geo.node_normals(seg, r, z)
    ur, uz = stokes.solve_traction(b, r, z, (-tau * (km + ka) * nr, -tau * (km + ka) * nz), mu)
    assert max(np.max(np.abs(ur)), np.max(np.abs(uz))) < 1e-6 * tau / mu


@pytest.mark.parametrize("contact_radius, upper", [(0.3, False), (2.0, False), (4.0, False), (4.0, True), (2.0, True)])
def test_cap_on_no_slip_disk_is_at_rest(contact_radius, upper):
    # Any spherical cap with uniform tension is an equilibrium on the substrate; the disk
    # carries the Laplace pressure 2τ/a.
    tau, mu, a = 0.02, 3.0, 4.25
    b = stokes.SubstrateBoundary(64, 32)
    seg = b.segments[0]
    r, z = geo.cap_nodes(seg.basis, a, contact_radius, upper=upper)
    km, ka = geo.curvatures(seg, r, z)
    nr, nz = geo.node_normals(seg, r, z)
    (ur, uz), (fr, fz) = stokes.solve_mixed(b, r, z, (-tau * (km + ka) * nr, -tau * (km + ka) * nz), mu)
    assert max(np.max(np.abs(ur)), np.max(np.abs(uz))) < 1e-6 * tau / mu
    assert np.max(np.abs(np.asarray(fz) - 2 * tau / a)) < 1e-6 * 2 * tau / a
