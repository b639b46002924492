"""A free viscous drop relaxing under uniform tension: the solver's time-integration check.

Lamb's decay rates of Legendre modes (`analytic.lamb_rate`) are reproduced by integrating the
shape in time with these helpers (tests, convergence table, `jaxspread demo`).
"""

import jax
import numpy as np
from numpy.polynomial import legendre

from ..numerics import geometry as geo
from ..numerics import stokes
from ..physics import stresses


def tension_traction(seg, r, z, tension):
    """Laplace traction −τ(κ_m + κ_a)·n at the nodes (`stresses.laplace_stress`; τ in stress × length)."""
    km, ka = geo.curvatures(seg, r, z)
    nr, nz = geo.node_normals(seg, r, z)
    return stresses.laplace_stress(tension, km, ka, nr, nz)


def relaxation_stepper(boundary: stokes.DropBoundary, tension, mu, dt):
    """A jitted classical RK4 step of the drop's shape, followed by redistribution."""
    seg = boundary.segments[0]

    def velocity(r, z):
        return stokes.solve_traction(boundary, r, z, tension_traction(seg, r, z, tension), mu)

    @jax.jit
    def step(r, z):
        k1 = velocity(r, z)
        k2 = velocity(r + 0.5 * dt * k1[0], z + 0.5 * dt * k1[1])
        k3 = velocity(r + 0.5 * dt * k2[0], z + 0.5 * dt * k2[1])
        k4 = velocity(r + dt * k3[0], z + dt * k3[1])
        r = r + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        z = z + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        return geo.redistribute(seg, r, z)

    return step


def mode_amplitude(r, z, n, degree=8):
    """Coefficient of P_n in a least-squares Legendre fit of R(ψ) about the origin.

    The P_1 term of the fit absorbs a small drift of the drop's centre.
    """
    r, z = np.asarray(r), np.asarray(z)
    radius = np.hypot(r, z)
    return legendre.legfit(z / radius, radius, degree)[n]


def perturbed_drop(boundary: stokes.DropBoundary, radius, n, eps):
    """Nodes of a drop R(ψ) = a(1 + ε P_n(cos ψ)), redistributed to uniform arc length."""
    seg = boundary.segments[0]
    coeffs = [0] * n + [1]
    r, z = geo.drop_nodes(seg.basis, lambda p: radius * (1.0 + eps * legendre.legval(np.cos(p), coeffs)))
    return geo.redistribute(seg, r, z)


def relaxation_rate(n_mode, eps, n_nodes, dt, steps):
    """Decay rate of P_n measured by integrating a drop of radius 1 (τ = µ = 1) in time.

    The rate is the slope of ln|amplitude| against time over `steps` RK4 steps of `dt`.
    """
    b = stokes.DropBoundary(n_nodes)
    step = relaxation_stepper(b, 1.0, 1.0, dt)
    r, z = perturbed_drop(b, 1.0, n_mode, eps)
    amps = [mode_amplitude(r, z, n_mode)]
    for _ in range(steps):
        r, z = step(r, z)
        amps.append(mode_amplitude(r, z, n_mode))
    t = dt * np.arange(steps + 1)
    return float(-np.polyfit(t, np.log(np.abs(amps)), 1)[0])
