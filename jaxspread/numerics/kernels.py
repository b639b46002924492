"""Axisymmetric ring Stokeslet and stresslet (free space), from complete elliptic integrals.

A ring of radius r at height z (source) acts on a point (r0, z0) of the meridian plane
(target). With δ = r − r0, ẑ = z − z0, a = δ² + ẑ², A = (r + r0)² + ẑ², the azimuthal
integrals of the 3-D kernels reduce to moments

    J_n^k = ∫₀^{2π} c^k ρ^(−n) dφ,   c = 1 − cos φ,   ρ² = a + 2 r r0 c,

(n = 1, 3, 5), written as J_n^k = 4·2^k A^(−n/2) L_{n,k}(m) with m = 4 r r0/A and
L_{n,k}(m) = ∫₀^{π/2} cos^{2k}θ (1 − m sin²θ)^(−n/2) dθ. Powers of c (not of cos φ) keep
close pairs free of cancellation, and the complementary parameter m1 = a/A is formed from
the separation directly (docs/numerics.md §6). Near the axis (small m) the closed forms divide by
m^k; there short polynomials in m are used instead (`elliptic.moment_polynomial`; both
branches are sanitized: double-where). Under jit every pair pays for both branches.

`log_moments` gives the coefficient Λ_{n,k}(m1) of ln m1 in L_{n,k} as a Taylor polynomial
in m1 (exact rational coefficients, computed once): it is what the singular quadrature
subtracts and integrates analytically next to a collocation point. A polynomial (not the
exact coefficient, which involves K(m1)) keeps the subtraction smooth near the axis.

Kernels (velocity at the target = (1/8π) ∫ kernel · density ds over the meridian):
- single layer `M_{αβ}` (Stokeslet ring, including the ring length factor r);
- double layer `Q_{αβ}` (stresslet ring contracted with the source normal), and `R_α`,
  the double layer of the *Cartesian* unit field e_x seen from the target's meridian: with
  it the rigid-body identity is applied to both velocity components (free term and corner
  angle come out exactly, docs/numerics.md §3).
"""

from fractions import Fraction
from math import comb, factorial

import jax.numpy as jnp
import numpy as np

from .elliptic import SMALL_M, ellipke, horner, moment_polynomial, pochhammer, small_m_polynomial

_ORDERS = ((1, 0), (1, 1), (3, 0), (3, 1), (3, 2), (5, 0), (5, 1), (5, 2), (5, 3))
_LOG_DEGREE = 6  # degree of the Taylor polynomial of the log coefficient in m1


def _log_coefficients(n, k, degree):
    """Taylor coefficients in m1 of Λ_{n,k}, the coefficient of ln m1 in L_{n,k}.

    Uses K = K_h − (1/π)K(m1) ln m1 and E = E_h − (1/π)(K(m1) − E(m1)) ln m1 and the
    recurrence of W(p) = ∫(1 − m sin²θ)^p dθ; Laurent series are carried with an offset and
    the negative powers are checked to cancel.
    """
    depth = degree + 4
    half = Fraction(1, 2)
    a = [(pochhammer(half, j) / factorial(j)) ** 2 for j in range(depth)]
    b = [pochhammer(half, j) * pochhammer(-half, j) / factorial(j) ** 2 for j in range(depth)]
    shift = 2  # series stored as coefficients of m1^(i - shift)

    def series(coeffs):
        out = [Fraction(0)] * (depth + shift)
        for i, c in enumerate(coeffs):
            if i + shift < len(out):
                out[i + shift] = c
        return out

    def mul(p, q):
        out = [Fraction(0)] * len(p)
        for i, pi_ in enumerate(p):
            if pi_ == 0:
                continue
            for j, qj in enumerate(q):
                idx = i + j - shift
                if 0 <= idx < len(out):
                    out[idx] += pi_ * qj
        return out

    def add(*terms):
        return [sum(c) for c in zip(*terms)]

    def scale(p, s):
        return [s * c for c in p]

    def monomial(power, coeff=Fraction(1)):
        out = [Fraction(0)] * (depth + shift)
        out[power + shift] = coeff
        return out

    k_log = series([-half * c for c in a])
    e_log = series([-half * (ca - cb) for ca, cb in zip(a, b)])
    one_plus_m1 = add(monomial(0), monomial(1))
    w = {
        Fraction(1, 2): e_log,
        Fraction(-1, 2): k_log,
        Fraction(-3, 2): mul(e_log, monomial(-1)),
        Fraction(-5, 2): scale(
            add(mul(scale(one_plus_m1, 2), mul(e_log, monomial(-2))), scale(mul(k_log, monomial(-1)), -1)),
            Fraction(1, 3),
        ),
    }
    total = [Fraction(0)] * (depth + shift)
    for i in range(k + 1):
        term = mul(monomial(k - i, Fraction(comb(k, i)) * (-1) ** (k - i)), w[Fraction(i) - Fraction(n, 2)])
        total = add(total, term)
    inv_m_power = series([Fraction(comb(k + j - 1, j)) if k > 0 else Fraction(int(j == 0)) for j in range(depth)])
    total = mul(total, inv_m_power)
    if any(c != 0 for c in total[:shift]):
        raise AssertionError(f"log coefficient of L_{n},{k} has negative powers")
    return np.array([float(c) for c in total[shift : shift + degree + 1]])


_SMALL = tuple(moment_polynomial(n, k) for n, k in _ORDERS)  # L_{n,k} for m < SMALL_M
_LOG = np.stack([_log_coefficients(n, k, _LOG_DEGREE) for n, k in _ORDERS])


def moments(m, m1):
    """The nine reduced moments L_{n,k}(m) in the order of `_ORDERS`.

    `m1 = 1 − m` must be supplied by the caller from the separation (no cancellation).
    """
    small = m < SMALL_M
    mc = jnp.where(small, 0.5, m)
    m1c = jnp.where(small, 0.5, m1)
    K, E = ellipke(mc, m1c)
    w52 = (2.0 * (1.0 + m1c) * E - m1c * K) / (3.0 * m1c * m1c)
    w32 = E / m1c
    inv_m = 1.0 / mc
    closed = (
        K,
        (E - m1c * K) * inv_m,
        w32,
        (K - E) * inv_m,
        ((1.0 + m1c) * E - 2.0 * m1c * K) * inv_m**2,
        w52,
        (w32 - m1c * w52) * inv_m,
        (m1c**2 * w52 - 2.0 * m1c * w32 + K) * inv_m**2,
        (-(m1c**3) * w52 + 3.0 * m1c**2 * w32 - 3.0 * m1c * K + E) * inv_m**3,
    )
    return tuple(
        jnp.where(small, small_m_polynomial(_SMALL[i], m, small), closed[i])
        for i in range(len(_ORDERS))
    )


def log_moments(m1):
    """Taylor polynomials (in m1) of the coefficients of ln m1 in each L_{n,k}."""
    return tuple(horner(_LOG[i], m1) for i in range(len(_ORDERS)))


def separation(r0, z0, r, z):
    """(a, A, m, m1) for target (r0, z0) and source ring (r, z), without cancellation."""
    dz = z - z0
    a = (r - r0) ** 2 + dz**2
    big_a = (r + r0) ** 2 + dz**2
    return a, big_a, 4.0 * r * r0 / big_a, a / big_a


def ring_kernels(r0, z0, r, z, nr, nz, reduced, big_a):
    """Single- and double-layer ring kernels from reduced moments.

    **Arguments:**
    - `r0, z0`: target; `r, z, nr, nz`: source ring position and outward unit normal.
    - `reduced`: the nine L_{n,k} (from `moments`) — or their log coefficients (from
      `log_moments`) to obtain the coefficient of ln m1 in every kernel.
    - `big_a`: A = (r + r0)² + (z − z0)².

    **Returns:** dict with `M` = (M_rr, M_rz, M_zr, M_zz), `Q` = (Q_rr, Q_rz, Q_zr, Q_zz) and
    `R` = (R_r, R_z), each already divided by 8π: velocity = ∫ kernel · density ds.
    """
    l10, l11, l30, l31, l32, l50, l51, l52, l53 = reduced
    inv_sqrt = 1.0 / jnp.sqrt(big_a)
    inv_a = inv_sqrt * inv_sqrt
    s1 = 4.0 * inv_sqrt / (8.0 * jnp.pi)
    s3 = s1 * inv_a
    s5 = s3 * inv_a
    j10, j11 = s1 * l10, 2.0 * s1 * l11
    j30, j31, j32 = s3 * l30, 2.0 * s3 * l31, 4.0 * s3 * l32
    j50, j51, j52, j53 = s5 * l50, 2.0 * s5 * l51, 4.0 * s5 * l52, 8.0 * s5 * l53

    d = r - r0
    dz = z - z0
    d2 = d * d
    rr0 = r * r0
    m_rr = r * (j10 - j11 + d2 * (j30 - j31) - rr0 * j32)
    m_rz = r * dz * (d * j30 - r * j31)
    m_zr = r * dz * (d * j30 + r0 * j31)
    m_zz = r * (j10 + dz * dz * j30)

    e0 = nr * d + nz * dz  # d·n = e0 + e1 c
    e1 = nr * r0
    g0, g1, g2 = d2, -d2, -rr0  # (δ − r c)(δ + r0 c) = g0 + g1 c + g2 c²
    q_rr = -6.0 * r * (
        g0 * e0 * j50 + (g0 * e1 + g1 * e0) * j51 + (g1 * e1 + g2 * e0) * j52 + g2 * e1 * j53
    )
    q_rz = -6.0 * r * dz * (d * e0 * j50 + (d * e1 - r * e0) * j51 - r * e1 * j52)
    q_zr = -6.0 * r * dz * (d * e0 * j50 + (d * e1 + r0 * e0) * j51 + r0 * e1 * j52)
    q_zz = -6.0 * r * dz * dz * (e0 * j50 + e1 * j51)
    r_r = -6.0 * r * (
        d2 * e0 * j50
        + (d2 * e1 - 2.0 * d * r * e0) * j51
        + (r * r * e0 - 2.0 * d * r * e1) * j52
        + r * r * e1 * j53
    )
    return {"M": (m_rr, m_rz, m_zr, m_zz), "Q": (q_rr, q_rz, q_zr, q_zz), "R": (r_r, q_rz)}
