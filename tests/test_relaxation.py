"""Free viscous drop relaxing from a P_n perturbation, integrated in time (DESIGN.md §4.4)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpy.polynomial import legendre

from jaxspread import geometry as geo
from jaxspread import stokes
from jaxspread.analytic import lamb_rate


def mode_amplitude(r, z, n, degree=8):
    """Coefficient of P_n in a least-squares Legendre fit of R(ψ) (P_1 absorbs a drift)."""
    r, z = np.asarray(r), np.asarray(z)
    radius = np.hypot(r, z)
    x = z / radius
    coeffs = legendre.legfit(x, radius, degree)
    return coeffs[n]


def relaxation_rate(n_mode, eps, n_nodes=32, dt=0.05, steps=16):
    b = stokes.DropBoundary(n_nodes)
    seg = b.segments[0]
    r, z = geo.drop_nodes(seg.basis, lambda p: 1.0 + eps * legendre.legval(np.cos(p), [0] * n_mode + [1]))
    r, z = geo.redistribute(seg, r, z)

    def velocity(r, z):
        km, ka = geo.curvatures(seg, r, z)
        nr, nz = geo.node_normals(seg, r, z)
        return stokes.solve_traction(b, r, z, (-(km + ka) * nr, -(km + ka) * nz), 1.0)

    @jax.jit
    def rk4(r, z):
        k1 = velocity(r, z)
        k2 = velocity(r + 0.5 * dt * k1[0], z + 0.5 * dt * k1[1])
        k3 = velocity(r + 0.5 * dt * k2[0], z + 0.5 * dt * k2[1])
        k4 = velocity(r + dt * k3[0], z + dt * k3[1])
        r = r + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        z = z + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        return geo.redistribute(seg, r, z)

    amps = [mode_amplitude(r, z, n_mode)]
    for _ in range(steps):
        r, z = rk4(r, z)
        amps.append(mode_amplitude(r, z, n_mode))
    t = dt * np.arange(steps + 1)
    return -np.polyfit(t, np.log(np.abs(amps)), 1)[0]


@pytest.mark.parametrize("n_mode", [2, 3])
def test_lamb_relaxation_rate(n_mode):
    # Average of +ε and −ε cancels the O(ε) nonlinear bias of the measured rate.
    rate = 0.5 * (relaxation_rate(n_mode, 0.01) + relaxation_rate(n_mode, -0.01))
    exact = lamb_rate(n_mode)
    assert abs(rate / exact - 1) < 0.01, (rate, exact)
