"""Ring kernels against brute-force azimuthal integration of the 3-D Stokeslet/stresslet."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

from jaxspread.numerics import kernels

# (r0, z0, r, z, nr, nz): far pairs, near-axis pairs, close pairs.
PAIRS = [
    (1.0, 0.0, 2.0, 1.0, 0.6, 0.8),
    (1.0, 0.3, 0.02, 2.0, 0.0, 1.0),
    (0.01, 0.0, 1.5, -0.5, 0.8, -0.6),
    (1e-4, 0.5, 0.3, 0.1, 0.28, 0.96),
    (2.0, 1.0, 2.0 + 1e-3, 1.0 - 2e-3, 0.894427191, 0.447213595),
    (0.7, 0.0, 0.7 - 3e-5, 1e-5, 0.316227766, 0.948683298),
    (3.0, 0.0, 1.0, 0.0, 0.0, -1.0),
]


def brute(r0, z0, r, z, nr, nz):
    """M, Q, R by adaptive quadrature over the azimuth of the 3-D kernels (divided by 8π)."""

    def integrand(phi, which):
        c, s = np.cos(phi), np.sin(phi)
        d = np.array([r * c - r0, r * s, z - z0])
        rho = np.linalg.norm(d)
        er_src = np.array([c, s, 0.0])
        ez = np.array([0.0, 0.0, 1.0])
        ex = np.array([1.0, 0.0, 0.0])
        n = nr * er_src + nz * ez
        tgt = {"r": ex, "z": ez}
        src = {"r": er_src, "z": ez}
        kind, a, b = which
        if kind == "M":
            val = tgt[a] @ src[b] / rho + (d @ tgt[a]) * (d @ src[b]) / rho**3
        elif kind == "Q":
            val = -6 * (d @ tgt[a]) * (d @ src[b]) * (d @ n) / rho**5
        else:  # R: double layer of the Cartesian field e_x
            val = -6 * (d @ tgt[a]) * (d @ ex) * (d @ n) / rho**5
        return r * val / (8 * np.pi)

    breaks = [0.0] + list(np.geomspace(1e-7, 1.0, 15)) + [np.pi]
    out = {}
    for key in [("M", a, b) for a in "rz" for b in "rz"] + [("Q", a, b) for a in "rz" for b in "rz"] + [("R", a, "") for a in "rz"]:
        val = sum(
            quad(integrand, lo, hi, args=(key,), epsabs=0, epsrel=1e-13, limit=200)[0]
            for lo, hi in zip(breaks[:-1], breaks[1:])
        )
        out[key] = 2 * val  # the integrand is even in φ
    return out


@pytest.mark.parametrize("pair", PAIRS)
def test_ring_kernels_match_azimuthal_quadrature(pair):
    r0, z0, r, z, nr, nz = pair
    a, big_a, m, m1 = kernels.separation(r0, z0, r, z)
    k = kernels.ring_kernels(r0, z0, r, z, nr, nz, kernels.moments(jnp.asarray(m), jnp.asarray(m1)), big_a)
    ref = brute(*pair)
    got = {("M", a_, b_): k["M"][i] for i, (a_, b_) in enumerate(["rr", "rz", "zr", "zz"])}
    got.update({("Q", a_, b_): k["Q"][i] for i, (a_, b_) in enumerate(["rr", "rz", "zr", "zz"])})
    got.update({("R", "r", ""): k["R"][0], ("R", "z", ""): k["R"][1]})
    scale = max(abs(v) for v in ref.values())
    for key, val in ref.items():
        assert abs(float(got[key]) - val) <= 1e-10 * scale + 1e-9 * abs(val), key


@pytest.mark.parametrize(
    "m1", [1e-10, 1e-6, 1e-3, 0.1, 0.5, 1 - kernels.SMALL_M * (1 + 1e-6), 1 - kernels.SMALL_M * (1 - 1e-6), 0.99, 1.0]
)
def test_moments_match_quadrature(m1):
    # Both branches (closed forms for m ≥ SMALL_M, series below) to 1e-13 relative.
    m = 1.0 - m1
    got = kernels.moments(jnp.asarray(m), jnp.asarray(m1))
    for (n, k), val in zip(kernels._ORDERS, got):
        # u = cos θ resolves the peak of width √m1 at u = 0.
        g = lambda u: u ** (2 * k) * (m1 + m * u * u) ** (-n / 2) / np.sqrt(1 - u * u)
        edges = [0.0] + list(np.geomspace(1e-8, 0.5, 30)) + [1.0]
        ref = sum(quad(g, a, b, epsabs=0, epsrel=1e-13, limit=400)[0] for a, b in zip(edges[:-1], edges[1:]))
        assert abs(float(val) / ref - 1) < 1e-12, (n, k)


def test_log_coefficients_remove_the_singularity():
    # L_{n,k}(m) − Λ_{n,k}(m1) ln m1 has a finite limit as m1 → 0 for the orders that
    # are only log-singular (the others carry powers of 1/m1 that the geometric
    # prefactors of the kernels cancel).
    log_only = [i for i, (n, k) in enumerate(kernels._ORDERS) if k >= (n - 1) // 2]
    vals = []
    for m1 in (1e-6, 1e-8, 1e-10):
        L = kernels.moments(jnp.asarray(1 - m1), jnp.asarray(m1))
        lam = kernels.log_moments(jnp.asarray(m1))
        vals.append([float(L[i] - lam[i] * np.log(m1)) for i in log_only])
    vals = np.array(vals)
    assert np.max(np.abs(vals[1:] - vals[:-1])) < 1e-4
