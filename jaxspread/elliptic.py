"""Complete elliptic integrals K(m) and E(m) in JAX (parameter convention m = k²).

JAX has no complete elliptic integrals; the ring Stokeslet and stresslet need them at every
pair of boundary points, so they are computed by the arithmetic–geometric mean with a fixed
number of iterations (jit-, vmap- and grad-friendly, float64-accurate to ~1e-15 relative on
m ∈ [0, 1 − 1e-12]).

Two numerical details matter (DESIGN.md §6):
- the complementary parameter m1 = 1 − m can be passed separately, so that callers who know
  it from a separation distance (the ring kernels do) do not lose digits forming 1 − m;
- the AGM's c-sequence is started from c0² = m and continued by c_{n+1} = c_n²/(4a_{n+1})
  (no square root of m and no difference a − b), which keeps dE/dm finite at m = 0 and
  avoids cancellation once a_n ≈ b_n.
"""

import jax.numpy as jnp

_AGM_ITERATIONS = 10  # quadratic convergence: 7 suffice for m1 ≥ 1e-12 in float64


def ellipke(m, m1=None):
    """Both complete elliptic integrals at once.

    **Arguments:**
    - `m`: parameter m = k², in [0, 1).
    - `m1`: optional complementary parameter 1 − m, computed accurately by the caller.

    **Returns:** `(K(m), E(m))` with K(m) = ∫₀^{π/2} (1 − m sin²θ)^(−1/2) dθ and
    E(m) = ∫₀^{π/2} (1 − m sin²θ)^(1/2) dθ.
    """
    m = jnp.asarray(m)
    if m1 is None:
        m1 = 1.0 - m
    a = jnp.ones_like(m)
    b = jnp.sqrt(m1)
    c2 = m  # c_0²
    weighted = 0.5 * c2  # Σ 2^(n−1) c_n²
    power = 0.5
    for _ in range(_AGM_ITERATIONS):
        a_next = 0.5 * (a + b)
        b = jnp.sqrt(a * b)
        c = c2 / (4.0 * a_next)
        c2 = c * c
        a = a_next
        power = 2.0 * power
        weighted = weighted + power * c2
    k = 0.5 * jnp.pi / a
    return k, k * (1.0 - weighted)


def ellipk(m, m1=None):
    """Complete elliptic integral of the first kind K(m), m = k² ∈ [0, 1)."""
    return ellipke(m, m1)[0]


def ellipe(m, m1=None):
    """Complete elliptic integral of the second kind E(m), m = k² ∈ [0, 1]."""
    return ellipke(m, m1)[1]
