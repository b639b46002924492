"""Gradients of the solved velocity against central finite differences (float64)."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread.numerics import geometry as geo
from jaxspread.numerics import stokes

BOUNDARY = stokes.SubstrateBoundary(24, 12)
SEG = BOUNDARY.segments[0]
MU = 2.0


def shape(contact_radius, bump):
    """A non-equilibrium cell: cap plus a bump near the contact line (so the flow is not zero)."""
    r, z = geo.cap_nodes(SEG.basis, 4.25, contact_radius)
    frac = jnp.asarray(SEG.basis.grading(SEG.basis.theta))
    return r, z + bump * frac**6 * (1 - frac) * 4.0


def objective(r, z, tension):
    km, ka = geo.curvatures(SEG, r, z)
    nr, nz = geo.node_normals(SEG, r, z)
    s = geo.arc_length(SEG, r, z)
    push = 0.5 * jnp.exp(-(s[-1] - s) / 0.8)  # a protrusion-like normal stress (Eq 8 shape)
    normal = -tension * (km + ka) + push
    (ur, uz), (fr, fz) = stokes.solve_mixed(BOUNDARY, r, z, (normal * nr, normal * nz), MU)
    return jnp.sum(ur * uz) + jnp.sum(uz**2) + 1e-3 * jnp.sum(fz * fr)


def as_params(contact_radius, bump, tension):
    r, z = shape(contact_radius, bump)
    return objective(r, z, tension)


J = jax.jit(as_params)


def central(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


X0 = (3.0, 0.2, 0.05)  # contact radius, bump amplitude, tension


def test_grad_and_jacfwd_match_finite_differences():
    # Contact radius (moves the contact line and the disk), a shape parameter, the tension. One
    # test for the three, so that each pytest-xdist worker does not compile both derivatives.
    grad = jax.jit(jax.grad(as_params, argnums=(0, 1, 2)))(*X0)
    fwd = jax.jit(jax.jacfwd(as_params, argnums=(0, 1, 2)))(*X0)
    for arg, h in [(0, 1e-5), (1, 1e-5), (2, 1e-6)]:

        def f(v):
            x = list(X0)
            x[arg] = v
            return float(J(*x))

        fd = central(f, X0[arg], h)
        assert np.isfinite(grad[arg]) and np.isfinite(fwd[arg]), arg
        assert abs(float(grad[arg]) / fd - 1) < 1e-5, (arg, float(grad[arg]), fd)
        assert abs(float(fwd[arg]) / fd - 1) < 1e-5, (arg, float(fwd[arg]), fd)


def test_gradient_wrt_node_positions():
    r, z = shape(3.0, 0.2)
    rng = np.random.default_rng(0)
    dr = rng.normal(size=r.shape) * 1e-2
    dz = rng.normal(size=z.shape) * 1e-2
    dr[0] = 0.0  # the pole stays on the axis
    dz[-1] = 0.0  # the contact line stays on the substrate
    obj = jax.jit(objective)
    gr, gz = jax.jit(jax.grad(objective, argnums=(0, 1)))(r, z, 0.05)
    assert np.all(np.isfinite(gr)) and np.all(np.isfinite(gz))
    directional = float(jnp.sum(gr * dr) + jnp.sum(gz * dz))
    h = 1e-4
    fd = (float(obj(r + h * dr, z + h * dz, 0.05)) - float(obj(r - h * dr, z - h * dz, 0.05))) / (2 * h)
    assert abs(directional / fd - 1) < 1e-5
    jvp = jax.jit(lambda r, z: jax.jvp(lambda a, b: objective(a, b, 0.05), (r, z), (jnp.asarray(dr), jnp.asarray(dz)))[1])(r, z)
    assert abs(float(jvp) / fd - 1) < 1e-5
