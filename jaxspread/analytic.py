"""Exact solutions used to validate the solver (tests, convergence tables).

Each is an independent closed form from the literature, not computed by the solver.
"""

import numpy as np


def point_force_flow(r, z, nr, nz, z_force, mu=1.0):
    """Stokes flow of a unit axial point force at (0, z_force): (u_r, u_z), (f_r, f_z).

    u = G·e_z/(8πµ) with G the free-space Stokeslet; the traction is σ·n with the
    Stokeslet stress σ_ik = −(6/8π) x̂_i x̂_z x̂_k/|x̂|⁵ (x̂ = x − x_force), n = (nr, nz).
    """
    dz = z - z_force
    rho = np.sqrt(r**2 + dz**2)
    ur = r * dz / rho**3 / (8 * np.pi * mu)
    uz = (1 / rho + dz**2 / rho**3) / (8 * np.pi * mu)
    dn = r * nr + dz * nz
    fr = -6 * r * dz * dn / rho**5 / (8 * np.pi)
    fz = -6 * dz * dz * dn / rho**5 / (8 * np.pi)
    return (ur, uz), (fr, fz)


def lamb_rate(n, tension=1.0, mu=1.0, radius=1.0):
    """Decay rate of the Legendre mode P_n of a viscous drop in an inviscid medium (Lamb).

    λ_n = (τ/(µa))·n(n+2)(2n+1) / (2(2n² + 4n + 3)): 20/19 for n = 2, 35/22 for n = 3.
    """
    return tension / (mu * radius) * n * (n + 2) * (2 * n + 1) / (2 * (2 * n**2 + 4 * n + 3))


def sphere_drag(mu, radius, speed):
    """Stokes drag 6πµaU of a translating rigid sphere (traction −3µU/(2a) ẑ uniformly)."""
    return 6 * np.pi * mu * radius * speed
