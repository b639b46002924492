"""Complete elliptic integrals K(m) and E(m) in JAX (parameter convention m = k²).

JAX has no complete elliptic integrals; the ring Stokeslet and stresslet need them at every
pair of boundary points, so they are computed by the arithmetic–geometric mean with a fixed
number of iterations (jit-, vmap- and grad-friendly, float64-accurate to ~1e-15 relative on
m ∈ [0, 1 − 1e-12]).

Two numerical details matter (DESIGN.md §6):
- the complementary parameter m1 = 1 − m can be passed separately, so that callers who know
  it from a separation distance (the ring kernels do) do not lose digits forming 1 − m;
- derivatives are not taken through the AGM (where dE/dm cancels near m = 1) but from the
  closed forms dK/dm = (E − m1 K)/(2m m1), dE/dm = (E − K)/(2m), with the quotients by m
  from their power series near m = 0 (finite at m = 0).
"""

from fractions import Fraction
from math import factorial, pi

import jax
import jax.numpy as jnp
import numpy as np

_AGM_ITERATIONS = 8  # quadratic convergence: 8 reach 1e-15 for m1 ≥ 1e-16 in float64
SMALL_M = 0.15  # below: power series in m (22 terms reach 1e-16 at m = 0.15)
SERIES_TERMS = 22


def moment_series(n, k, terms=SERIES_TERMS):
    """Taylor coefficients in m of L_{n,k}(m) = ∫₀^{π/2} cos^{2k}θ (1 − m sin²θ)^(−n/2) dθ.

    Binomial series of the integrand times Wallis integrals, in exact rational arithmetic.
    """
    coeffs = []
    for j in range(terms):
        binom = Fraction(1)
        for i in range(j):
            binom *= Fraction(n, 2) + i
        binom /= factorial(j)
        wallis = Fraction(
            factorial(2 * k) * factorial(2 * j),
            2 * 4 ** (k + j) * factorial(k) * factorial(j) * factorial(k + j),
        )
        coeffs.append(float(binom * wallis) * pi)
    return np.array(coeffs)


def horner(coeffs, x):
    """Polynomial Σ c_j x^j by Horner's rule."""
    out = jnp.zeros_like(x) + coeffs[-1]
    for c in coeffs[-2::-1]:
        out = out * x + c
    return out


_B_SERIES = moment_series(1, 1)  # (E − m1 K)/m
_D_SERIES = moment_series(3, 1)  # (K − E)/m


@jax.custom_jvp
def _ellipke(m, m1):
    return _agm(m, m1)


@_ellipke.defjvp
def _ellipke_jvp(primals, tangents):
    # Closed-form derivatives dK/dm = (E − m1 K)/(2 m m1), dE/dm = (E − K)/(2m), with the
    # quotients by m taken from their series near m = 0; differentiating through the AGM
    # instead loses digits near m = 1 (dE/dm cancels there). The tangent of the one
    # underlying variable is (dm − dm1)/2, exact whenever m + m1 = 1 holds to first order.
    m, m1 = primals
    dm, dm1 = tangents
    k, e = _agm(m, m1)
    small = m < SMALL_M
    mc = jnp.where(small, 0.5, m)
    b = jnp.where(small, horner(_B_SERIES, jnp.where(small, m, 0.0)), (e - m1 * k) / mc)
    d = jnp.where(small, horner(_D_SERIES, jnp.where(small, m, 0.0)), (k - e) / mc)
    t = 0.5 * (dm - dm1)
    return (k, e), (0.5 * b / m1 * t, -0.5 * d * t)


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
    m, m1 = jnp.broadcast_arrays(m, jnp.asarray(m1, dtype=m.dtype))
    return _ellipke(m, m1)


def _agm(m, m1):
    # c_{n+1} = (a_n − b_n)/2 loses relative digits once a_n ≈ b_n, but then 2^n c_n² is
    # far below rounding of the sum; derivatives come from the closed forms (custom JVP).
    a = jnp.ones_like(m)
    b = jnp.sqrt(m1)
    weighted = 0.5 * m  # Σ 2^(n−1) c_n², c_0² = m
    power = 0.5
    for _ in range(_AGM_ITERATIONS):
        a, b, c = 0.5 * (a + b), jnp.sqrt(a * b), 0.5 * (a - b)
        power = 2.0 * power
        weighted = weighted + power * c * c
    k = 0.5 * jnp.pi / a
    return k, k * (1.0 - weighted)


def ellipk(m, m1=None):
    """Complete elliptic integral of the first kind K(m), m = k² ∈ [0, 1)."""
    return ellipke(m, m1)[0]


def ellipe(m, m1=None):
    """Complete elliptic integral of the second kind E(m), m = k² ∈ [0, 1]."""
    return ellipke(m, m1)[1]
