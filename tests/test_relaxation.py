"""Free viscous drop relaxing from a P_n perturbation, integrated in time (docs/numerics.md §4.4)."""

import pytest

from jaxspread.simulation import drop
from jaxspread.physics.analytic import lamb_rate


@pytest.mark.parametrize("n_mode", [2, 3])
def test_lamb_relaxation_rate(n_mode):
    # 16 RK4 steps of 0.05 µa/τ on 32 elements; the average of +ε and −ε cancels the O(ε)
    # nonlinear bias of the measured rate.
    rates = [drop.relaxation_rate(n_mode, eps, 32, 0.05, 16) for eps in (0.01, -0.01)]
    exact = lamb_rate(n_mode)
    assert abs(0.5 * sum(rates) / exact - 1) < 0.01, (rates, exact)
