"""Complete elliptic integrals K(m) and E(m) in JAX (parameter convention m = k²).

JAX has no complete elliptic integrals; the ring Stokeslet and stresslet need them at every
pair of boundary points, so they are computed by the arithmetic–geometric mean with a fixed
number of iterations (jit-, vmap- and grad-friendly, float64-accurate to ~1e-15 relative on
m ∈ [0, 1 − 1e-12]).

Two numerical details matter (docs/numerics.md §6):
- the complementary parameter m1 = 1 − m can be passed separately, so that callers who know
  it from a separation distance (the ring kernels do) do not lose digits forming 1 − m;
- derivatives are not taken through the AGM (where dE/dm cancels near m = 1) but from the
  closed forms dK/dm = (E − m1 K)/(2m m1), dE/dm = (E − K)/(2m), with the quotients by m
  from their small-m polynomials near m = 0 (finite at m = 0).

Below `SMALL_M`, where closed forms that divide by m^k lose digits, the moments L_{n,k} are
evaluated by `moment_polynomial`: the Chebyshev truncation of their Taylor series on
[0, 2·SERIES_CENTRE] ⊇ [0, SMALL_M], written as a polynomial in m − SERIES_CENTRE. It reaches
the Taylor series' accuracy with 11–14 terms instead of 22 (the nearest singularity, m = 1, is
~12 half-widths from the centre), and every pair of points pays for it under jit.
"""

from fractions import Fraction
from math import comb, factorial

import jax
import jax.numpy as jnp
import numpy as np

_AGM_ITERATIONS = 8  # quadratic convergence: 8 reach 1e-15 for m1 ≥ 1e-16 in float64
SMALL_M = 0.15  # below: small-m polynomials (closed forms dividing by m³ lose ~1e-12 here)
SERIES_TERMS = 22  # Taylor terms of `moment_series` (1e-16 at m = 0.15)
SERIES_CENTRE = 0.078125  # 5/64, binary: the polynomials cover [0, 5/32] ⊇ [0, SMALL_M]
_POLY_TOL = Fraction(1, 10**17)  # neglected Chebyshev tail, relative to L_{n,k}(0)
_TAYLOR_TERMS = 30  # Taylor truncation behind the polynomials: ~1e-22 at m = 5/32
_PI = Fraction("3.14159265358979323846264338327950288419716939937510")


def _taylor(n, k, terms):
    """Exact Taylor coefficients in m of L_{n,k}(m)/π (binomial series times Wallis)."""
    coeffs = []
    binom = Fraction(1)  # (n/2)_j / j!
    for j in range(terms):
        wallis = Fraction(
            factorial(2 * k) * factorial(2 * j),
            2 * 4 ** (k + j) * factorial(k) * factorial(j) * factorial(k + j),
        )
        coeffs.append(binom * wallis)
        binom *= Fraction(n + 2 * j, 2 * (j + 1))
    return coeffs


def moment_series(n, k, terms=SERIES_TERMS):
    """Taylor coefficients in m of L_{n,k}(m) = ∫₀^{π/2} cos^{2k}θ (1 − m sin²θ)^(−n/2) dθ.

    Binomial series of the integrand times Wallis integrals, in exact rational arithmetic.
    """
    return np.array([float(c * _PI) for c in _taylor(n, k, terms)])


def _chebyshev_monomials(degree):
    """Integer monomial coefficients of T_0 … T_degree (row l: T_l)."""
    rows = [[1], [0, 1]]
    for _ in range(2, degree + 1):
        prev, last = rows[-2], rows[-1]
        nxt = [0] + [2 * c for c in last]
        for i, c in enumerate(prev):
            nxt[i] -= c
        rows.append(nxt)
    return rows[: degree + 1]


def moment_polynomial(n, k, tol=_POLY_TOL):
    """Coefficients in u = m − SERIES_CENTRE of a polynomial equal to L_{n,k} on [0, SMALL_M].

    The Chebyshev series on [0, 2h] (h = SERIES_CENTRE, x = u/h) of the exact Taylor series
    follows from (1 + x)^j = 2^(−j) [C(2j, j) T_0 + 2 Σ_l C(2j, j − l) T_l(x)]; it is
    truncated where the neglected coefficients sum below `tol`·L_{n,k}(0) (L grows with m,
    so this bounds the relative error) and re-expanded in powers of u, all in exact rational
    arithmetic; only the final coefficients are rounded.
    """
    h = Fraction(SERIES_CENTRE)
    taylor = _taylor(n, k, _TAYLOR_TERMS)
    scaled = [c * (h / 2) ** j for j, c in enumerate(taylor)]
    cheb = [
        (2 if l else 1) * sum(scaled[j] * comb(2 * j, j - l) for j in range(l, len(scaled)))
        for l in range(len(scaled))
    ]
    degree, tail = len(cheb) - 1, Fraction(0)
    while degree > 0 and tail + abs(cheb[degree]) <= tol * taylor[0]:
        tail += abs(cheb[degree])
        degree -= 1
    monomials = _chebyshev_monomials(degree)
    power_x = [sum(cheb[l] * monomials[l][i] for l in range(i, degree + 1) if i < len(monomials[l]))
               for i in range(degree + 1)]
    return np.array([float(c * _PI / h**i) for i, c in enumerate(power_x)])


def small_m_polynomial(coeffs, m, small):
    """`moment_polynomial` coefficients evaluated at m where `small`, at the centre elsewhere
    (the inner half of a double `where`: the caller selects the branch)."""
    return horner(coeffs, jnp.where(small, m - SERIES_CENTRE, 0.0))


def horner(coeffs, x):
    """Polynomial Σ c_j x^j by Horner's rule."""
    out = jnp.zeros_like(x) + coeffs[-1]
    for c in coeffs[-2::-1]:
        out = out * x + c
    return out


def pochhammer(x, n):
    """Rising factorial (x)_n = x(x + 1)…(x + n − 1), in the arithmetic of x.

    A `Fraction` gives an exact `Fraction` and a float a float; (x)_0 = 1 of the same type.
    """
    out = x**0
    for i in range(n):
        out *= x + i
    return out


_B_POLY = moment_polynomial(1, 1)  # (E − m1 K)/m = L_{1,1}
_D_POLY = moment_polynomial(3, 1)  # (K − E)/m = L_{3,1}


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
    b = jnp.where(small, small_m_polynomial(_B_POLY, m, small), (e - m1 * k) / mc)
    d = jnp.where(small, small_m_polynomial(_D_POLY, m, small), (k - e) / mc)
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
