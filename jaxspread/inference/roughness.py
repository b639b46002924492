"""How rough the loss is at the optimum, on the scale at which the solver and the intervals work.

A fit's "converged" (the Gauss–Newton model predicts no χ² decrease above 0.1) and its 95 %
profile intervals (where χ² has risen by 3.84·s², s² = χ²/(n − p): `jaxspread.inference.intervals`) presume
a loss that is smooth on scales finer than the parameters' uncertainty. The discrete model's
loss is not: whether one more ring bonds before the protrusion decays (Eq 13) is a threshold,
and one ring more or less moves a plateau by 2πR_c·ρ^(−1/2) on every frame after it
(docs/fitting.md, "How smooth the loss is"). On such a loss the optimum and the interval ends
are determined only to about the size of the jumps, and a profile keeps meeting "lower" points
that are just the other side of a jump.

`Roughness` measures that at the optimum, cheaply (2·`points` + 1 losses per free parameter in
batches), and says when it is too large for the fit's claims: a failed check, beside which
`fit` does not restart from a profile point that is lower by less than the roughness.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .intervals import LEVEL_95
from .problem import FiniteDifferences
from .solvers import _residuals


@dataclasses.dataclass(frozen=True)
class Roughness:
    """The rms deviation of χ² = ‖r‖² from a parabola along each free parameter at the optimum.

    χ² is evaluated at x + kδ·e_i, k = −`points` … `points` (δ = `spacing` in fit units: 5e-4 is
    0.05 % of a parameter fitted in log space, the onsets held), a parabola is fitted to each
    parameter's values by least squares, and the roughness is the rms of its residuals with the
    parabola's three coefficients taken off the degrees of freedom (χ² units; 0 for a quadratic
    loss, up to rounding). The check fails where it exceeds `limit` (χ², ten times the 0.1 of
    the solver's convergence gate): the optimum is then located only to about the roughness, and
    an interval end to about its ratio to the intervals' level 3.84·s².
    """

    spacing: float = 5e-4
    points: int = 3
    limit: float = 1.0

    def __post_init__(self):
        if not (self.spacing > 0 and self.points >= 2 and self.limit > 0):
            raise ValueError(f"Roughness needs spacing > 0, points >= 2 and limit > 0, got {self}")

    def measure(self, problem, objective, x) -> dict:
        """{free parameter: roughness in χ², or None where fewer than four losses are finite}."""
        x = np.asarray(x, float)
        offsets = self.spacing * np.arange(-self.points, self.points + 1)
        k, names = offsets.size, problem.free
        X = np.repeat(x[None], k * len(names), axis=0)
        for i in range(len(names)):
            X[i * k:(i + 1) * k, i] += offsets
        chi2 = np.asarray([float(np.sum(np.square(r))) for r in _residuals(objective, X)])
        out = {}
        for i, name in enumerate(names):
            c = chi2[i * k:(i + 1) * k]
            ok = np.isfinite(c)
            if ok.sum() < 4:
                out[name] = None
                continue
            u = offsets[ok] / self.spacing  # well-scaled abscissae
            fitted = np.polyval(np.polyfit(u, c[ok], 2), u)
            out[name] = float(np.sqrt(np.sum((c[ok] - fitted) ** 2) / (ok.sum() - 3)))
        return out

    def prediction_noise(self, rough: dict, problem, result) -> float | None:
        """What the roughness alone makes the covariance Jacobian predict (χ²), or None.

        `FitResult.predicted_chi2` is gᵀ(JᵀJ)⁻¹g with g = Jᵀr, J from central differences of
        ±h (`FiniteDifferences.covariance_step`): g_i is, to first order, the central
        difference (½χ²(x + h·e_i) − ½χ²(x − h·e_i))/2h. If each evaluation of χ² carries an
        independent error of rms ε_i (the roughness along i), g_i carries one of variance
        ε_i²/(8h²), and the prediction has the expectation Σ_i ε_i²/(8h²)·[(JᵀJ)⁻¹]_ii from
        that error alone, the sum over the free parameters ((JᵀJ)⁻¹ = covariance_x/s²). None
        without a covariance, a finite-difference Jacobian or every parameter's roughness.
        """
        jacobian, cov, s2 = problem.jacobian, result.covariance_x, result.residual_variance
        eps = [rough.get(n) for n in problem.free]
        if not isinstance(jacobian, FiniteDifferences) or cov is None or any(e is None for e in eps) or not s2 > 0:
            return None
        inverse = np.diag(np.asarray(cov))[:problem.n_free] / s2
        return float(np.sum(np.square(eps) * inverse) / (8.0 * jacobian.covariance_step ** 2))

    def worst(self, rough: dict) -> float:
        """The largest finite roughness (χ²), 0 if none is."""
        values = [v for v in rough.values() if v is not None]
        return max(values, default=0.0)

    def check(self, rough: dict, s2: float = 1.0, predicted: float | None = None,
              noise: float | None = None) -> str | None:
        """The failed check's message, or None if every parameter's roughness is within `limit`;
        `s2` is the fit's residual variance, which scales the intervals' level. With
        `predicted` (`FitResult.predicted_chi2`) and `noise` (`prediction_noise`) it also says
        whether the Gauss–Newton prediction at the optimum lies within the 95 % bound of what
        the roughness alone makes it (3.84 × its expectation, the χ²₁ quantile: a weighted sum
        of such terms stays below it): then the optimum is located as well as this loss
        allows; above it, the loss's trend has a lower point that the solver did not reach."""
        bad = {n: v for n, v in rough.items() if v is not None and v > self.limit}
        if not bad:
            return None
        listed = ", ".join(f"{n} {v:.3g}" for n, v in sorted(bad.items(), key=lambda kv: -kv[1]))
        span = self.spacing * self.points
        message = (f"the loss is rough at the optimum: χ² departs from a parabola by {listed} (rms, over "
                   f"±{span:.2g} in fit units, ±{100 * span:.2g} % of a log parameter), above {self.limit:g}: the "
                   f"optimum is located only to about that (convergence means Δχ² ≤ 0.1), the interval ends "
                   f"to about its ratio to their level, {LEVEL_95:g}·s² = {LEVEL_95 * s2:.3g} in χ²")
        if predicted is None or noise is None:
            return message
        bound = LEVEL_95 * noise
        verdict = ("within it: the optimum is located as well as this roughness allows" if predicted <= bound else
                   "above it: the loss's trend has a lower point, which the local solver did not reach")
        return (f"{message}; at the optimum a Gauss–Newton step on the covariance Jacobian would lower χ² by "
                f"{predicted:.3g}, against a 95 % bound of {bound:.3g} for what the roughness alone makes it "
                f"predict, {verdict}")
