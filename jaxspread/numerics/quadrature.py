"""One-dimensional quadrature rules on [0, 1] (numpy, computed once).

- `gauss_legendre(q)`: ∫₀¹ g(t) dt ≈ Σ w_i g(t_i).
- `gauss_log(q)`: ∫₀¹ g(t)·(−ln t) dt ≈ Σ w_i g(t_i), exact for polynomials of degree 2q − 1.
  Used to integrate the logarithmic part of the ring Stokeslet analytically on the elements
  next to a collocation node (the log subtraction of docs/numerics.md §3).
"""

import functools

import numpy as np


@functools.cache
def gauss_legendre(q):
    """Gauss–Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(q)
    return 0.5 * (x + 1.0), 0.5 * w


@functools.cache
def gauss_log(q):
    """Gauss nodes and weights on [0, 1] for the weight −ln t.

    The recurrence coefficients are obtained by the Stieltjes procedure on a discretization
    of the measure that resolves the logarithm (Gauss–Legendre panels graded geometrically
    toward t = 0), then nodes and weights by Golub–Welsch. Accurate to ~1e-15.
    """
    xs, ws = [], []
    x, w = np.polynomial.legendre.leggauss(40)
    edges = np.concatenate([[0.0], 2.0 ** -np.arange(80, -1, -1, dtype=float)])
    for lo, hi in zip(edges[:-1], edges[1:]):
        t = lo + (hi - lo) * 0.5 * (x + 1.0)
        xs.append(t)
        ws.append(0.5 * (hi - lo) * w * -np.log(t))
    t = np.concatenate(xs)
    mu = np.concatenate(ws)
    alpha, beta = np.zeros(q), np.zeros(q)
    p_prev = np.zeros_like(t)
    p = np.ones_like(t)
    norm_prev = 1.0
    for k in range(q):
        norm = np.sum(mu * p * p)
        alpha[k] = np.sum(mu * t * p * p) / norm
        beta[k] = norm / norm_prev if k > 0 else norm
        p_next = (t - alpha[k]) * p - (beta[k] if k > 0 else 0.0) * p_prev
        p_prev, p, norm_prev = p, p_next, norm
    jacobi = np.diag(alpha) + np.diag(np.sqrt(beta[1:]), 1) + np.diag(np.sqrt(beta[1:]), -1)
    nodes, vectors = np.linalg.eigh(jacobi)
    return nodes, beta[0] * vectors[0] ** 2
