"""The discrete contact rule's soft bond step and its average over a time step (`jaxspread.contact`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread.contact import bond_step, step_averaged_bond


def test_bond_step_is_a_c1_step_of_compact_support():
    x = jnp.array([-1.0, 0.0, 0.25, 0.5, 0.75, 1.0, 2.0])
    np.testing.assert_allclose(bond_step(x), [0.0, 0.0, 0.15625, 0.5, 0.84375, 1.0, 1.0], atol=1e-15)
    slope = jax.vmap(jax.grad(bond_step))(x)
    np.testing.assert_allclose(slope, [0.0, 0.0, 1.125, 1.5, 1.125, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("x0, x1", [(-0.3, 1.7), (0.2, 0.6), (1.4, -0.5), (-2.0, -1.0), (0.1, 0.10005), (3.0, 5.0)])
def test_step_average_equals_the_time_average(x0, x1):
    """The mean of the step over a linear path x0 → x1, against a fine midpoint rule."""
    n = 200_000
    s = (np.arange(n) + 0.5) / n
    expected = np.mean(np.asarray(bond_step(jnp.asarray(x0 + (x1 - x0) * s))))
    assert float(step_averaged_bond(x0, x1)) == pytest.approx(expected, abs=1e-9)


def test_step_average_is_the_fraction_of_the_step_past_a_sharp_threshold():
    """Far sharper than the step's motion: the weight is the time fraction spent past the threshold
    (so a bond's time moves continuously inside a step)."""
    width = 1e-4  # in units of the step's height change
    for crossing in (0.1, 0.5, 0.8):
        # x passes the centre of the step (x = 1/2) at the given fraction of the step.
        x0, x1 = 0.5 - crossing / width, 0.5 + (1 - crossing) / width
        assert float(step_averaged_bond(x0, x1)) == pytest.approx(1 - crossing, abs=2 * width)


def test_step_average_gradients_are_finite_and_match_differences():
    f = jax.grad(lambda p: step_averaged_bond(p[0], p[1]))
    for x0, x1 in [(0.3, 0.3), (0.3, 0.30001), (-0.5, 1.5), (0.2, 0.9)]:
        g = np.asarray(f(jnp.array([x0, x1])))
        assert np.all(np.isfinite(g))
        h = 1e-6
        fd = [(step_averaged_bond(x0 + h * (i == 0), x1 + h * (i == 1))
               - step_averaged_bond(x0 - h * (i == 0), x1 - h * (i == 1))) / (2 * h) for i in range(2)]
        np.testing.assert_allclose(g, np.asarray(fd, float), rtol=1e-5, atol=1e-7)
