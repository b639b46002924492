"""Exact solutions used to validate the solver (tests, convergence tables).

Each is an independent closed form from the literature, not computed by the solver.
"""

import numpy as np

from .stresses import MN_PER_M_PER_UM_IN_PA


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


def spherical_cap(contact_area, volume):
    """Spherical cap of given contact area (µm²) and volume (µm³): (height, sphere radius, cell area).

    Solves V = πH(3R² + H²)/6 for the height H (R = contact radius), the cap's exact volume
    formula; the cell area is the cap's curved area π(R² + H²) plus the contact disk πR².
    """
    radius_c = np.sqrt(contact_area / np.pi)
    lo, hi = 0.0, 10.0 * np.cbrt(volume)
    for _ in range(200):  # bisection: V(H) increases monotonically
        mid = 0.5 * (lo + hi)
        if np.pi * mid * (3 * radius_c**2 + mid**2) / 6 < volume:
            lo = mid
        else:
            hi = mid
    height = 0.5 * (lo + hi)
    sphere = (radius_c**2 + height**2) / (2 * height)
    cell_area = np.pi * (radius_c**2 + height**2) + np.pi * radius_c**2
    return height, sphere, cell_area


def young_dupre_contact_area(gamma, volume, tension_law, area0):
    """Equilibrium contact area (µm²) of a drop with adhesion energy γ (µJ/m² = Pa·µm), Eq 10.

    γ = τ(1 + cos θ_c), with θ_c the contact angle of the spherical cap of the given volume and
    τ = tension_law(A_cell/area0) (mN/m) at the cap's total area (paper, Fig 4).
    """

    def residual(area):
        height, sphere, cell_area = spherical_cap(area, volume)
        cos_theta = (sphere - height) / sphere
        tau = float(tension_law(cell_area / area0)) * MN_PER_M_PER_UM_IN_PA  # mN/m → Pa·µm
        return tau * (1.0 + cos_theta) - gamma

    # τ(1 + cos θ_c) grows with the contact area (flatter caps, higher tension): bisection.
    lo, hi = 1e-6, 50.0 * volume ** (2 / 3)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if residual(mid) < 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
