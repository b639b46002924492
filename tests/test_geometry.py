"""Contour geometry against closed forms: curvatures, areas, volume, redistribution, transforms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread.numerics import geometry as geo
from jaxspread.numerics.spectral import AxisBasis, PolesBasis

A = 4.25


@pytest.mark.parametrize("stretch", [0.0, 1.2])
@pytest.mark.parametrize("contact_radius, upper", [(0.2, False), (3.0, False), (3.0, True)])
def test_cap_geometry_matches_closed_forms(stretch, contact_radius, upper):
    seg = geo.Segment(AxisBasis(32, stretch), -1.0)
    r, z = geo.cap_nodes(seg.basis, A, contact_radius, upper=upper)
    km, ka = geo.curvatures(seg, r, z)
    # Both principal curvatures of a sphere are 1/a, including the pole (axis limit) and
    # the contact line (degenerate end of the parametrization).
    assert np.max(np.abs(np.asarray(km) - 1 / A)) < 1e-9
    assert np.max(np.abs(np.asarray(ka) - 1 / A)) < 1e-9
    h = A + np.sqrt(A * A - contact_radius**2) if not upper else A - np.sqrt(A * A - contact_radius**2)
    assert abs(float(geo.volume_under(seg, r, z)) / (np.pi * h * h * (3 * A - h) / 3) - 1) < 1e-12
    assert abs(float(geo.surface_area(seg, r, z)) / (2 * np.pi * A * h) - 1) < 1e-12
    polar = np.arcsin(contact_radius / A)
    length = A * (polar if upper else np.pi - polar)
    assert abs(float(geo.arc_length(seg, r, z)[-1]) / length - 1) < 1e-12
    nr, nz = geo.node_normals(seg, r, z)
    # Outward normal at the contact line points away from the sphere's centre.
    centre = -A * np.cos(polar if upper else np.pi - polar)
    assert np.allclose([float(nr[-1]), float(nz[-1])], [contact_radius / A, -centre / A], atol=1e-10)


def test_redistribution_keeps_shape_and_grades_nodes():
    seg = geo.Segment(AxisBasis(32, 1.0), -1.0)
    r, z = geo.cap_nodes(seg.basis, A, 3.0)
    # Move the nodes along the sphere by a smooth tangential perturbation that keeps the
    # parity at the pole and the contact line in place, then redistribute.
    polar_end = np.pi - np.arcsin(3.0 / A)
    centre = -A * np.cos(polar_end)
    theta = seg.basis.theta
    grading = seg.basis.grading(theta)
    shifted = polar_end * grading * (1.0 + 0.05 * np.sin(theta) ** 2)
    r2 = jnp.asarray(A * np.sin(shifted)).at[0].set(0.0)
    z2 = jnp.asarray(centre + A * np.cos(shifted)).at[-1].set(0.0)
    rn, zn = geo.redistribute(seg, r2, z2)
    assert np.max(np.abs(np.hypot(np.asarray(rn), np.asarray(zn) - centre) - A)) < 1e-8  # still on the sphere
    s = np.asarray(geo.arc_length(seg, rn, zn))
    assert np.max(np.abs(s / s[-1] - seg.basis.grading(seg.basis.theta))) < 1e-8


def test_redistribute_to_a_shorter_arc():
    seg = geo.Segment(AxisBasis(24), -1.0)
    r, z = geo.cap_nodes(seg.basis, A, 3.0)
    s = np.asarray(geo.arc_length(seg, r, z))
    end = float(seg.basis.theta[-3])
    rn, zn = geo.redistribute(seg, r, z, end_theta=end)
    assert abs(float(geo.arc_length(seg, rn, zn)[-1]) - s[-3]) < 1e-9
    assert abs(float(rn[-1]) - float(r[-3])) < 1e-9


def test_drop_geometry_and_uniform_grading():
    seg = geo.Segment(PolesBasis(32), 1.0)
    r, z = geo.drop_nodes(seg.basis, lambda p: 1.0 + 0.2 * np.cos(p) ** 2)
    r, z = geo.redistribute(seg, r, z)
    s = np.asarray(geo.arc_length(seg, r, z))
    assert np.max(np.abs(np.diff(s) / np.mean(np.diff(s)) - 1)) < 1e-8
    km, ka = geo.curvatures(seg, r, z)
    assert abs(float(km[0]) - float(ka[0])) < 1e-12  # axis limit


def test_transforms_are_nan_free_on_the_axis():
    seg = geo.Segment(AxisBasis(16, 1.2), -1.0)

    def scalar(scale):
        r, z = geo.cap_nodes(seg.basis, A * scale, 2.0)
        km, ka = geo.curvatures(seg, r, z)
        rr, zz = geo.redistribute(seg, r * 1.001, z)
        return jnp.sum(km + ka) + geo.surface_area(seg, rr, zz) + geo.volume_under(seg, r, z)

    for f in (jax.grad(scalar), jax.jacfwd(scalar)):
        assert np.isfinite(float(jax.jit(f)(1.0)))
    batch = jax.vmap(scalar)(jnp.linspace(0.9, 1.1, 3))
    assert np.all(np.isfinite(np.asarray(batch)))
