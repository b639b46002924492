"""A fit objective with residuals linear in the unknowns, r = Mx − b, for the profile and check tests.

Every profile of it is an exact parabola, whose 95 % interval is x̂ ± 1.96 SE from least squares:
the reference the profile code is checked against, computed here without it.
"""

import math

import numpy as np


class Linear:
    """r = Mx − b over the unknowns of `problem` (its free parameters and onsets); M, b random (`seed`).

    `fail_above = (index, value)` makes the residuals NaN where x[index] > value (a failed run).
    """

    def __init__(self, problem, seed=3, noise=1.0):
        rng = np.random.default_rng(seed)
        n, p = problem.data_mask().size, problem.n_free + problem.n_curves
        self.M = rng.standard_normal((n, p)) * 5.0
        self.b = self.M @ problem.pack(problem.start, [1.0, -2.0]) + noise * rng.standard_normal(n)
        self.dof = n - p
        self.fail_above = None

    def residuals(self, x):
        x = np.asarray(x)
        bad = self.fail_above is not None and x[self.fail_above[0]] > self.fail_above[1]
        return self.M @ x - self.b + (np.nan if bad else 0.0)

    def residuals_and_jacobian(self, x, covariance=False):
        return self.residuals(x), self.M

    def optimum(self):
        return np.linalg.lstsq(self.M, self.b, rcond=None)[0]

    def result(self, problem, x=None):
        """The `FitResult` at x (default: the least-squares optimum), reported as converged."""
        from jaxspread.inference.fitter import _result

        x = self.optimum() if x is None else np.asarray(x, float)
        r = self.M @ x - self.b
        info = {"residuals": r, "jacobian": self.M, "history": [0.5 * r @ r], "iterations": 1,
                "converged": True, "outcome": "converged", "message": "converged"}
        return _result(problem, x, info, "test", 100, 0.0)

    def se(self, i):
        """The least-squares standard error of unknown i, s²(MᵀM)⁻¹ with s² = ‖r‖²/(n − p)."""
        r = self.M @ self.optimum() - self.b
        return math.sqrt(float(r @ r) / self.dof * np.linalg.inv(self.M.T @ self.M)[i, i])
