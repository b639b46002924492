"""Free viscous drop relaxing from a P_n perturbation, integrated in time (DESIGN.md §4.4)."""

import numpy as np
import pytest

from jaxspread import drop, stokes
from jaxspread.analytic import lamb_rate


def relaxation_rate(n_mode, eps, n_nodes=32, dt=0.05, steps=16):
    b = stokes.DropBoundary(n_nodes)
    step = drop.relaxation_stepper(b, 1.0, 1.0, dt)
    r, z = drop.perturbed_drop(b, 1.0, n_mode, eps)
    amps = [drop.mode_amplitude(r, z, n_mode)]
    for _ in range(steps):
        r, z = step(r, z)
        amps.append(drop.mode_amplitude(r, z, n_mode))
    t = dt * np.arange(steps + 1)
    return -np.polyfit(t, np.log(np.abs(amps)), 1)[0]


@pytest.mark.parametrize("n_mode", [2, 3])
def test_lamb_relaxation_rate(n_mode):
    # Average of +ε and −ε cancels the O(ε) nonlinear bias of the measured rate.
    rate = 0.5 * (relaxation_rate(n_mode, 0.01) + relaxation_rate(n_mode, -0.01))
    exact = lamb_rate(n_mode)
    assert abs(rate / exact - 1) < 0.01, (rate, exact)
