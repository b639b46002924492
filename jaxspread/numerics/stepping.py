"""Time-step strategies: how one step turns the free-surface traction into a node displacement.

Both take the traction as two functions of the node positions, with the tension τ and the
protrusion amplitude held at their values at the start of the step:
- `spectral(r, z)`: stresses that depend on the whole curve through its spectral derivatives
  (cortex, Eq 7; protrusion, Eq 8);
- `local(r, z)` or None: stresses that at each node depend only on that node (continuum
  adhesion, Eq 6, at a fixed contact radius).

`SemiImplicit` (the default) is the linearly implicit Euler step: geometry and mobility are
frozen at x_n and the traction is linearized about it, f(x_n + Δx) ≈ f(x_n) + J Δx, so the
velocity solves A y = B (f + Δt J u)/µ (`stokes.MixedSystem.solve`). The stiff modes (capillary
waves on the finest spacing, relaxing at rate ~τ/(µh); the adhesion layer's stiffness at high
ligand density) are damped instead of limiting the step, and Δt is set by accuracy alone: a Courant
number on the local node spacing (evaluated with the explicit velocity, an upper bound of what
the step can move) and Δt_max. `Explicit` is forward Euler, kept for comparison: it also needs
Δt ≤ S·µ h_min/τ, the stability limit of the stiffest capillary mode.
The time grid carries no gradient (`stop_gradient`); the displacement does.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import geometry as geo
from .stokes import mixed_system


def _courant_step(seg, r, z, velocity, courant):
    """Largest Δt that moves no node by more than `courant` × its local spacing (normal motion)."""
    ur, uz = velocity
    h = jnp.diff(geo.arc_length(seg, r, z))
    spacing = jnp.minimum(jnp.concatenate([h[:1], h]), jnp.concatenate([h, h[-1:]]))
    # Only the normal velocity changes the shape: tangential motion is undone by the
    # redistribution of the nodes along the curve.
    nr, nz = geo.node_normals(seg, r, z)
    speed = jnp.abs(ur * nr + uz * nz)
    return courant * jnp.min(spacing / jnp.maximum(speed, 1e-300)), jnp.min(h)


def _total(spectral, local, r, z):
    fr, fz = spectral(r, z)
    if local is not None:
        ar, az = local(r, z)
        fr, fz = fr + ar, fz + az
    return fr, fz


class Explicit(eqx.Module):
    """Forward Euler: Δt = min(C·h_i/|u_i·n_i|, S·µ h_min/τ, Δt_max).

    `courant` C: largest normal node displacement per step as a fraction of the local spacing;
    `stability` S: multiplier of the explicit capillary limit µ h_min/τ.
    """

    courant: float = eqx.field(static=True, default=0.1)
    stability: float = eqx.field(static=True, default=1.5)

    def velocity(self, boundary, r, z, spectral, local, mu, tension_pa, dt_limit, fraction=1.0):
        """(Δt, (u_r, u_z)) of one step from the shape (r, z); `tension_pa` τ in Pa·µm.

        Δt is `fraction` × the step the limits allow (a retried step is shorter).
        """
        seg = boundary.segments[0]
        u, _ = mixed_system(boundary, r, z).solve(_total(spectral, local, r, z), mu)
        dt_courant, h_min = _courant_step(seg, r, z, u, self.courant)
        dt = jnp.minimum(jnp.minimum(dt_courant, self.stability * mu * h_min / tension_pa), dt_limit)
        return jax.lax.stop_gradient(fraction * dt), u


class SemiImplicit(eqx.Module):
    """Linearly implicit Euler with the geometry and mobility frozen at the start of the step.

    Δt = min(C·h_i/|u_i·n_i|, Δt_max) with the explicit velocity u, then the velocity of the
    step solves (A − Δt B J S) y = B f(x_n)/µ, with J = ∂f/∂x of the spectral stresses
    (`jax.jacfwd`) plus the nodal 2×2 blocks of the local ones (two `jax.jvp`s). Cost: one more
    Jacobian and one more dense solve per step than `Explicit`; no capillary limit.
    """

    courant: float = eqx.field(static=True, default=0.15)

    def velocity(self, boundary, r, z, spectral, local, mu, tension_pa, dt_limit, fraction=1.0):
        """(Δt, (u_r, u_z)) of one step from the shape (r, z); `tension_pa` is unused.

        Δt is `fraction` × the step the limits allow (a retried step is shorter).
        """
        seg = boundary.segments[0]
        system = mixed_system(boundary, r, z)
        traction = _total(spectral, local, r, z)
        # The Courant limit on the explicit velocity: an upper bound of what the step moves a node
        # (the implicit step only damps), and a guard where the linearization is poor (a
        # membrane far from the adhesion minimum, whose linearized equilibrium lies far away).
        frozen = jax.lax.stop_gradient((system, traction, mu))
        explicit, _ = frozen[0].solve(frozen[1], frozen[2])
        dt_courant, _ = _courant_step(seg, r, z, explicit, self.courant)
        dt = jax.lax.stop_gradient(fraction * jnp.minimum(dt_courant, dt_limit))
        jac = _traction_jacobian(system.velocity_index, spectral, local, r, z)
        u, _ = system.solve(traction, mu, jacobian=jac, dt=dt)
        return dt, u


def _traction_jacobian(index, spectral, local, r, z):
    """∂f/∂x (2(n+1) × len(index)) restricted to the moving coordinates `index` of [r; z]."""
    n1 = r.shape[0]
    x = jnp.concatenate([r, z])
    index = np.asarray(index)

    def spectral_of(dx):
        y = x.at[index].add(dx)
        return jnp.concatenate(spectral(y[:n1], y[n1:]))

    jac = jax.jacfwd(spectral_of)(jnp.zeros(index.size, x.dtype))
    if local is None:
        return jac
    # A local stress at node i depends on (r_i, z_i) only: its Jacobian is four diagonals.
    ones, zeros = jnp.ones_like(r), jnp.zeros_like(r)
    _, (dfr_dr, dfz_dr) = jax.jvp(local, (r, z), (ones, zeros))
    _, (dfr_dz, dfz_dz) = jax.jvp(local, (r, z), (zeros, ones))
    node = np.where(index < n1, index, index - n1)
    is_r = index < n1
    col = np.arange(index.size)
    fr_row = jnp.where(is_r, dfr_dr[node], dfr_dz[node])
    fz_row = jnp.where(is_r, dfz_dr[node], dfz_dz[node])
    return jac.at[node, col].add(fr_row).at[n1 + node, col].add(fz_row)
