"""Stresses on the free surface (Eq 4): cortex (Eq 7) and protrusion (Eqs 8, 13).

The continuum adhesion stress (Eq 6) is in `adhesion`. All return nodal (σ_r, σ_z) in Pa, with
lengths in µm and tension in mN/m (1 mN/m / 1 µm = 1000 Pa).
"""

import jax.numpy as jnp

MN_PER_M_PER_UM_IN_PA = 1000.0
"""A tension of 1 mN/m over a length of 1 µm is 1000 Pa (1 mN/m = 1000 Pa·µm): the one unit factor
between the interface's tensions (mN/m) and stresses (Pa) at lengths in µm."""


def laplace_stress(tension, kappa_m, kappa_a, nr, nz):
    """Laplace stress −τ(κ_m + κ_a)·n of a uniform surface tension, in any consistent units.

    **Arguments:** `tension` τ in stress × length (Pa·µm gives Pa); principal curvatures (1/length,
    positive when convex); outward unit normal (nr, nz).

    **Returns:** (σ_r, σ_z) in the units of τ·κ.
    """
    normal = -tension * (kappa_m + kappa_a)
    return normal * nr, normal * nz


def cortex_stress(tension, kappa_m, kappa_a, nr, nz):
    """Laplace stress of the cortex, −τ(κ_m + κ_a)·n (Eq 7), in Pa.

    **Arguments:** `tension` τ (mN/m); principal curvatures (1/µm, positive when convex);
    outward unit normal (nr, nz).
    """
    return laplace_stress(MN_PER_M_PER_UM_IN_PA * tension, kappa_m, kappa_a, nr, nz)


def protrusion_profile(s, s_contact, s0):
    """Spatial profile of the protrusion stress, exp(−(s_contact − s)/s0) (Eq 8).

    `s` is the arc length along the free surface from the pole (µm), `s_contact` its value at
    the contact line; the profile is 1 at the leading edge and decays over `s0` (µm).
    """
    return jnp.exp(-(s_contact - s) / s0)


def protrusion_stress(amplitude, s, s_contact, s0, nr, nz):
    """Protrusion stress σ_prot·exp(−(s_contact − s)/s0)·n along the outward normal (Eq 8), Pa.

    `amplitude` is σ_prot (Eq 11), or σ̃_prot = σ_prot·e^(−(t − t_bind)/t0) for the transient
    protrusion of the discrete model (Eq 13).
    """
    normal = amplitude * protrusion_profile(s, s_contact, s0)
    return normal * nr, normal * nz
