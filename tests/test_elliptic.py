"""Complete elliptic integrals against scipy and the closed-form derivatives."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import special

from jaxspread.numerics.elliptic import ellipe, ellipk, ellipke

M = np.concatenate([np.linspace(0.0, 0.999, 3001), 1.0 - np.logspace(-12, -3, 400)])


def test_values_match_scipy_to_1e13():
    k, e = ellipke(jnp.asarray(M))
    assert np.max(np.abs(np.asarray(k) / special.ellipk(M) - 1)) < 1e-13
    assert np.max(np.abs(np.asarray(e) / special.ellipe(M) - 1)) < 1e-13


def test_complementary_parameter_is_used():
    # With m1 given exactly, K keeps full accuracy where 1 − m rounds.
    m1 = np.logspace(-15, -9, 20)
    k = ellipk(jnp.asarray(1.0 - m1), jnp.asarray(m1))
    assert np.max(np.abs(np.asarray(k) / special.ellipkm1(m1) - 1)) < 1e-13


def test_logarithmic_behaviour_near_one():
    # K(m) = ln(4/√m1) + O(m1 ln m1), E(m) = 1 + (m1/2)(ln(4/√m1) − 1/2) + O(m1² ln m1).
    m1 = np.logspace(-12, -6, 7)
    k, e = ellipke(jnp.asarray(1.0 - m1), jnp.asarray(m1))
    lead = np.log(4.0 / np.sqrt(m1))
    assert np.all(np.abs(np.asarray(k) - lead) < 2 * m1 * np.abs(np.log(m1)))
    err = np.abs(np.asarray(e) - 1 - 0.5 * m1 * (lead - 0.5))
    assert np.all(err < np.maximum(2 * m1**2 * np.abs(np.log(m1)), 1e-14))


def test_derivatives_match_closed_forms():
    m = M[(M > 1e-6) & (M < 1 - 1e-9)]
    dk = jax.vmap(jax.grad(ellipk))(jnp.asarray(m))
    de = jax.vmap(jax.grad(ellipe))(jnp.asarray(m))
    K, E = special.ellipk(m), special.ellipe(m)
    dk_exact = (E - (1 - m) * K) / (2 * m * (1 - m))
    de_exact = (E - K) / (2 * m)
    assert np.max(np.abs(np.asarray(dk) / dk_exact - 1)) < 1e-10
    assert np.max(np.abs(np.asarray(de) / de_exact - 1)) < 1e-10


@pytest.mark.parametrize("fn, value", [(ellipk, np.pi / 8), (ellipe, -np.pi / 8)])
def test_derivative_finite_at_zero(fn, value):
    # dK/dm(0) = π/8, dE/dm(0) = −π/8: the AGM starts from c0² = m, not √m.
    assert abs(float(jax.grad(fn)(0.0)) - value) < 1e-14


def test_jit_vmap_forward_mode():
    f = jax.jit(jax.vmap(jax.jacfwd(lambda m: jnp.stack(ellipke(m)))))
    out = f(jnp.linspace(0.0, 0.9, 5))
    assert out.shape == (5, 2) and np.all(np.isfinite(out))
