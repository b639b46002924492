"""The fitting problem: which parameters are free, how they are transformed, and the residuals.

A `FitProblem` couples RICM contact-area curves (`CurveSet`) to a model version. Its unknowns are
packed in one vector x = [u_1 … u_p, onset_1 … onset_n]:

- u_i: the free physical parameters, positive ones in log space (u = ln θ), bounded ones through
  a logistic map onto (lo, hi) (u = logit((θ − lo)/(hi − lo))), so every x is a valid model;
- onset_c: for each curve c, the time (s, on the data's own clock) at which that cell touched the
  substrate, i.e. model time τ = t − onset_c. The experimental t = 0 is arbitrary, so these are
  nuisance parameters.

Every ligand density of the data is simulated in one `vmap` (the discrete model's average over
lateral site shifts is the same `vmap`) on a uniform save grid; the simulated contact area at the
observed times is a cubic Hermite interpolant of that grid, differentiable in both the parameters
and the onsets. Residuals are weighted, (A_model − A_obs)/σ, followed by one residual per prior,
(u − u_prior)/sd (a log-normal prior on θ). σ² = a² + (r·A)² (`ErrorModel`) is evaluated at the
*model's* curve A = A_model, not at the observation: with a relative part r, σ at the observation
weighs an observation below the curve more than one above it and biases the fit low by about 2r²,
while the quasi-likelihood equation Σ (A_obs − A_model)·∂A_model/∂θ / σ(A_model)² = 0 is unbiased.
The σ of each frame is an array held fixed during a least-squares solve (`curve_residuals`'
`sigma`, from `model_sigma` at the current estimate): `jaxspread.inference.fit` reweights between solves
(`jaxspread.inference.reweighting.Reweighting`), so the loss stays a sum of squares. A frame's own σ where the
data give one (`Curve.sigma`, the CSV column sigma_um2) is absolute: it is used as given.

Further observables of the same frames (the cell's surface area A_cell and its height, optional
CSV columns, `jaxspread.inference.data.OBSERVABLE_COLUMNS`) enter the same way, each with its own
`ErrorModel`, whenever the data have them (`FitProblem.observables`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from jaxspread import Config, Model, Params, get_model, make_simulator, validate

from .data import CurveSet

__all__ = ["OBSERVABLE_ERRORS", "ErrorModel", "FiniteDifferences", "FitProblem", "ForwardMode",
           "hermite_interpolate"]

# Set per curve by the data (ligand density) or by the shift average, never fitted.
NOT_FREE = {"rho_l": "the ligand density of each curve comes from the data",
            "site_shift": "site shifts are averaged over (`FitProblem.shifts`)"}


class ErrorModel(eqx.Module):
    """Measurement error of one RICM contact area: σ² = absolute² + (relative·A)² (µm²)."""

    absolute: float = 2.0
    relative: float = 0.03

    def sigma(self, area):
        return jnp.sqrt(self.absolute**2 + (self.relative * area) ** 2)


# Default error models of the optional observables (units of the observable: µm², µm): a cell's
# surface area from a 3-D reconstruction to ~2 % (≈ 5 µm² of ≈ 230 µm²), its height to ~0.2 µm
# (a confocal z step) and 3 %.
OBSERVABLE_ERRORS = {"cell_area": ErrorModel(absolute=5.0, relative=0.02),
                     "cell_height": ErrorModel(absolute=0.2, relative=0.03)}


def _sigma(errors, values, own):
    """σ of frames whose curve takes `values` (the model's, in a fit): `own` (a frame's own σ,
    absolute) where it is not NaN, else the `ErrorModel` `errors`' σ at the value."""
    return jnp.where(jnp.isnan(own), errors.sigma(values), own)


def hermite_interpolate(t0, dt, y, t):
    """Cubic Hermite interpolant of samples `y` on the uniform grid t0 + k·dt, at times `t`.

    Slopes are second-order differences (central inside, one-sided at the ends), so quadratics
    are reproduced exactly; outside the grid the end values are held. Continuous with a continuous first derivative, so residuals are smooth in the onsets.
    """
    n = y.shape[-1]
    first = -1.5 * y[:1] + 2.0 * y[1:2] - 0.5 * y[2:3]
    last = 1.5 * y[-1:] - 2.0 * y[-2:-1] + 0.5 * y[-3:-2]
    slope = jnp.concatenate([first, 0.5 * (y[2:] - y[:-2]), last])  # × dt
    s = jnp.clip((t - t0) / dt, 0.0, n - 1.0)
    k = jnp.clip(jnp.floor(s).astype(int), 0, n - 2)
    x = s - k
    h00, h10 = (1 + 2 * x) * (1 - x) ** 2, x * (1 - x) ** 2
    h01, h11 = x * x * (3 - 2 * x), x * x * (x - 1)
    return h00 * y[k] + h10 * slope[k] + h01 * y[k + 1] + h11 * slope[k + 1]


class FiniteDifferences(eqx.Module):
    """Sensitivities of the simulated curves by finite differences in log units.

    The optimizer uses differences of `step`, central by default (`central`; False: forward,
    half the runs); the covariance uses central differences of `covariance_step`. A central
    difference is the mean of the forward differences at +h and −h (the same compiled
    function, the step being a traced argument); each step's p perturbed sets run in one `vmap`
    (`grid_jacobian`). Why differences rather than AD: the pathwise AD derivative is
    exact for the simulated curve, but the discrete model's curve is rough on scales far below a
    percent (the final number of rings bonded is not monotone in the parameters), while a
    difference over several percent says how a curve moves when a parameter changes by that
    much. Why ±10 % central rather than a few percent forward: an error of rms ε in each
    evaluation of χ² gives a forward difference over h a gradient error of variance ε²/(2h²),
    a central one ε²/(8h²), while the central difference's truncation error is second order;
    on a rough loss a narrow forward secant's Gauss–Newton steps are noise (docs/fitting.md,
    "How smooth the loss is").
    """

    step: float = 0.1
    covariance_step: float = 0.1
    central: bool = True

    def steps(self, covariance=False):
        """The difference steps whose Jacobians are averaged: (h,), or (+h, −h) for the covariance
        and with `central` (twice the runs; on a rough loss the secant's noise falls with h)."""
        if covariance:
            return (self.covariance_step, -self.covariance_step)
        return (self.step, -self.step) if self.central else (self.step,)

    def grid_jacobian(self, objective, u, step):
        """(A, ∂A/∂u) on the grid: the forward difference over `step` (±) of the p sets u + step·e_k,
        one batch of `objective.areas`, from the base point u, run alone (the single-set program
        of the solver's trial steps, so usually remembered from the last one).

        The base is not in the batch: the central difference, the mean of the differences at +h
        and −h, does not involve it (it cancels), so each Jacobian step costs p runs, not p + 1.
        It enters where a run failed on one side (that entry is then the other side's one-sided
        difference) and in a forward difference (`central=False`): those compare runs of two
        programs, which differ by rounding that the time loop amplifies to ~1e-4 of the area,
        ~0.1 % of a derivative over a 10 % step.

        `u` may hold several sets (…, p), each perturbed alike (the random-effects objective's
        cells, one set per curve): still p runs of that shape."""
        p = u.shape[-1]
        base = objective.areas(u[None])[0]
        offsets = step * jnp.eye(p).reshape((p,) + (1,) * (u.ndim - 1) + (p,))
        a_rows = objective.areas(u[None] + offsets)
        return base, jnp.moveaxis((a_rows - base[None]) / step, 0, -1)


class ForwardMode(eqx.Module):
    """Pathwise sensitivities by forward-mode AD (`jax.jacfwd`, one tangent per parameter)."""

    def steps(self, covariance=False):
        return (0.0,)  # not a difference: the step is ignored

    def grid_jacobian(self, objective, u, step):
        """(A, ∂A/∂u) on the grid by one `jax.jacfwd` of the simulator (its own compiled program)."""
        def build(areas):
            def jacobian(u_):
                def sim(v):
                    a, aux = areas(v[None])
                    return a[0], (a[0], aux)

                da, (a, aux) = jax.jacfwd(sim, has_aux=True)(u_)
                return (a, da), aux

            return jax.jit(jacobian)

        return objective.program("forward-mode Jacobian", build)(u)


@dataclasses.dataclass(frozen=True, eq=False)
class FitProblem:
    """Curves, model and what is free.

    **Fields:**
    - `curves`: the data (`jaxspread.inference.load_curves`).
    - `model`: a model name (`jaxspread.MODELS`) or a `jaxspread.Model`.
    - `free`: names of the fitted `Params` fields (any field except `rho_l` and `site_shift`).
    - `start`: starting values of the free parameters and values of the fixed ones
      (default `Params()` with the model's viscosity).
    - `config`: numerical settings of the simulations (default: the simulator's converged
      `Config()`; coarser settings are several % off, docs/validation.md §2).
    - `bounds`: optional {name: (lo, hi)} in interface units (logistic transform).
    - `priors`: optional {name: (value, sd_log)}: a log-normal prior, one extra residual.
    - `errors`: the measurement `ErrorModel` of the contact area, for the frames that do not
      give their own σ (`Curve.sigma`).
    - `observables`: {name: ErrorModel} of the optional observables fitted besides the contact
      area ("cell_area", "cell_height"); default None: every one the data have, with
      `OBSERVABLE_ERRORS`; {} fits the contact area only.
    - `shifts`: number of lateral site shifts averaged (discrete models only).
    - `dt`: spacing of the simulated save grid (s).
    - `t_end`: end of the simulated model time (s); default: the longest curve after its
      initial onset estimate plus 30 s.
    - `jacobian`: how the Levenberg–Marquardt Jacobian of the simulated curves is computed:
      `FiniteDifferences()` (default) or `ForwardMode()`.
    """

    curves: CurveSet
    model: Model | str
    free: tuple[str, ...]
    start: Params | None = None
    config: Config = Config()
    bounds: Mapping[str, tuple[float, float]] = dataclasses.field(default_factory=dict)
    priors: Mapping[str, tuple[float, float]] = dataclasses.field(default_factory=dict)
    errors: ErrorModel = ErrorModel()
    observables: Mapping[str, ErrorModel] | None = None
    shifts: int = 1
    dt: float = 2.0
    t_end: float | None = None
    jacobian: FiniteDifferences | ForwardMode = FiniteDifferences()

    def __post_init__(self):
        model = get_model(self.model) if isinstance(self.model, str) else self.model
        object.__setattr__(self, "model", model)
        start = Params(mu=model.viscosity) if self.start is None else self.start
        object.__setattr__(self, "start", start)
        free = tuple(self.free)
        object.__setattr__(self, "free", free)
        names = tuple(f.name for f in dataclasses.fields(Params))
        if not free:
            raise ValueError("nothing to fit: `free` is empty")
        for name in free:
            if name not in names:
                raise ValueError(f"unknown parameter {name!r} in free; choose from {', '.join(names)}")
            if name in NOT_FREE:
                raise ValueError(f"{name!r} cannot be fitted: {NOT_FREE[name]}")
        if len(set(free)) != len(free):
            raise ValueError(f"free parameters repeated: {free}")
        for mapping, what in ((self.bounds, "bounds"), (self.priors, "priors")):
            for name in mapping:
                if name not in free:
                    raise ValueError(f"{what} given for {name!r}, which is not free")
        for name, (lo, hi) in self.bounds.items():
            value = getattr(start, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"bounds of {name!r} must be finite with lo < hi, got ({lo}, {hi})")
            if not lo < value < hi:
                raise ValueError(f"start value {name} = {value} is outside its bounds ({lo}, {hi})")
        for name, (value, sd) in self.priors.items():
            if not (value > 0 and sd > 0):
                raise ValueError(f"prior of {name!r} needs a positive value and sd_log, got ({value}, {sd})")
        for name in free:
            if name not in self.bounds and not getattr(start, name) > 0:
                raise ValueError(f"start value {name} = {getattr(start, name)} must be > 0 (fitted in log space)")
        if len(self.curves) == 0:
            raise ValueError("no curves to fit")
        if self.shifts < 1:
            raise ValueError(f"shifts must be >= 1, got {self.shifts}")
        if self.shifts > 1 and not model.discrete:
            raise ValueError(f"shifts applies to the discrete models (lateral shifts of the ligand rings); "
                             f"model {model.name!r} has none, so use shifts=1")
        if not self.dt > 0:
            raise ValueError(f"dt must be > 0, got {self.dt}")
        present = self.curves.observables
        if self.observables is None:
            observables = {n: OBSERVABLE_ERRORS[n] for n in present}
        else:
            observables = dict(self.observables)
            for name in observables:
                if name not in present:
                    raise ValueError(f"observable {name!r} is not in the data (columns present: "
                                     f"{', '.join(present) or 'none'})")
        object.__setattr__(self, "observables", observables)
        validate(start)
        for c in self.curves:
            model.check(start.replace(rho_l=float(c.density)))

    # --- bookkeeping -----------------------------------------------------------------------

    @property
    def n_free(self):
        return len(self.free)

    @property
    def n_curves(self):
        return len(self.curves)

    @property
    def densities(self):
        return self.curves.densities

    @property
    def n_data(self):
        """Number of observations (every observable's measured frames)."""
        return int(sum(mask.sum() for _, mask, _, _ in self._measured()))

    @property
    def series(self):
        """The fitted observables, contact area first: ((name, ErrorModel), …)."""
        return (("contact_area", self.errors),) + tuple(self.observables.items())

    def density_index(self):
        d = self.densities
        return np.array([int(np.argmin(np.abs(d - c.density))) for c in self.curves])

    def grid(self, onsets):
        """The uniform simulated save grid (s) covering every curve for the given onsets."""
        t_end = self.t_end
        if t_end is None:
            t_end = max(float(c.t[-1] - o) for c, o in zip(self.curves, onsets)) + 30.0
        n = int(np.ceil(t_end / self.dt)) + 1
        return np.arange(n) * self.dt

    # --- transforms -----------------------------------------------------------------------

    def to_u(self, name, value):
        if name in self.bounds:
            lo, hi = self.bounds[name]
            f = (value - lo) / (hi - lo)
            return jnp.log(f) - jnp.log1p(-f)
        return jnp.log(value)

    def from_u(self, name, u):
        if name in self.bounds:
            lo, hi = self.bounds[name]
            return lo + (hi - lo) * jax.nn.sigmoid(u)
        return jnp.exp(u)

    def params(self, x):
        """`Params` with the free fields taken from the packed vector x."""
        return self.start.replace(**{n: self.from_u(n, x[i]) for i, n in enumerate(self.free)})

    def values(self, x):
        """{name: value} of the free parameters (interface units)."""
        return {n: float(self.from_u(n, x[i])) for i, n in enumerate(self.free)}

    def onsets(self, x):
        return x[self.n_free:]

    def pack(self, params, onsets):
        u = [float(self.to_u(n, getattr(params, n))) for n in self.free]
        return np.concatenate([np.asarray(u, float), np.asarray(onsets, float)])

    def value_jacobian(self, x):
        """dθ_i/du_i of the free parameters (diagonal of the transform's Jacobian)."""
        return np.array([float(jax.grad(lambda u, n=n: self.from_u(n, u))(x[i])) for i, n in enumerate(self.free)])

    # --- model and residuals ------------------------------------------------------------

    def simulator(self, config, per_curve=False, reverse=True):
        """U, t_grid -> (A [m, n_series·n_rows, n_grid], (status, steps) [m·n_rows·shifts]).

        `U` holds m sets of the free physical parameters in fit units, shape (m, n_free), each
        run at every ligand density (n_rows = n_densities); with `per_curve`, shape (m, n_curves,
        n_free), one set per curve, each run at its curve's density (n_rows = n_curves). All
        runs are one flat batch of `make_simulator` (a flat batch: nesting one `vmap` in
        another ran 2.3× slower), the site shifts averaged. The rows of A are observable-major:
        row o·n_rows + k is observable o of `series` (contact area first) at row k. `reverse`:
        the simulator that reverse mode can differentiate (`make_simulator`); False: the one
        that stops when the runs end (evaluation and forward mode only, faster).
        """
        run = make_simulator(self.model, config, reverse=reverse)
        rows = [c.density for c in self.curves] if per_curve else self.densities
        n_d, k, names = len(rows), self.shifts, [name for name, _ in self.series]
        rho = jnp.repeat(jnp.asarray(rows, dtype=float), k)
        shift = jnp.tile(jnp.arange(k) / k, n_d)

        def areas(U, t_grid):
            m = U.shape[0]
            U = U.reshape(m, n_d, self.n_free) if per_curve else U[:, None, :]
            free = {n: jnp.repeat(jnp.broadcast_to(self.from_u(n, U[..., i]), (m, n_d)).reshape(-1), k)
                    for i, n in enumerate(self.free)}
            fixed = {f.name: jnp.full(m * n_d * k, getattr(self.start, f.name), dtype=float)
                     for f in dataclasses.fields(Params) if f.name not in free}
            fixed.update(rho_l=jnp.tile(rho, m), site_shift=jnp.tile(shift, m))
            traj = run(Params(**fixed, **free), t_grid)
            a = jnp.stack([getattr(traj, n) for n in names]).reshape(len(names), m, n_d, k, -1).mean(axis=3)
            return jnp.moveaxis(a, 0, 1).reshape(m, len(names) * n_d, -1), (traj.status, traj.steps)

        return areas

    def area_sigma(self, curve, model=None):
        """σ (µm²) of each frame of `curve`'s contact area: the frame's own (`Curve.sigma`) where
        it gives one, else the `errors` model's at `model` (the fitted curve at the frames, as a
        fit weighs them); without `model`, at the observed areas."""
        own = np.full(curve.area.shape, np.nan) if curve.sigma is None else curve.sigma
        at = curve.area if model is None else np.asarray(model, float)
        return np.asarray(_sigma(self.errors, jnp.asarray(at), jnp.asarray(own)))

    def _measured(self):
        """[(values, mask, ErrorModel, own σ)] of each fitted observable, padded like
        `CurveSet.padded`; the own σ (`Curve.sigma`; NaN: none given) is the contact area's."""
        pad = self.curves.padded()
        out = [(pad.area, pad.mask, self.errors, self.curves.padded_sigma())]
        for name, errors in self.observables.items():
            values, mask = self.curves.padded_observed(name)  # False past each curve's end too
            out.append((values, mask, errors, np.full(values.shape, np.nan)))
        return out

    def _observations(self):
        """(values, mask) of every fitted observable side by side, shaped as `curve_residuals`."""
        measured = self._measured()
        return (np.concatenate([v for v, _, _, _ in measured], axis=1),
                np.concatenate([m for _, m, _, _ in measured], axis=1))

    @property
    def reweighted(self):
        """Whether σ depends on the curve it is evaluated at: an error model with a relative part
        on a fitted observable (for the contact area, on a frame without its own σ). Where it
        does not, σ at the model is σ at the data and `fit` runs no reweighting round."""
        for values, mask, errors, own in self._measured():
            if errors.relative != 0 and np.any(mask & np.isnan(own)):
                return True
        return False

    def curve_model(self, onsets, a_grid, t_grid, per_curve=False):
        """The simulated observables at the observed frames (Hermite interpolation of `a_grid`
        at t − onset), shape (n_curves, n_series·longest curve) like `curve_residuals`."""
        pad = self.curves.padded()
        idx = jnp.arange(self.n_curves) if per_curve else jnp.asarray(self.density_index())
        n_rows = self.n_curves if per_curve else len(self.densities)
        dt = t_grid[1] - t_grid[0]

        def curve(t, k, onset):
            return hermite_interpolate(t_grid[0], dt, a_grid[k], t - onset)

        t = jnp.asarray(pad.t)
        return jnp.concatenate([jax.vmap(curve)(t, o * n_rows + idx, onsets) for o in range(len(self.series))],
                               axis=1)

    def sigma_at(self, values):
        """σ of every frame for curves taking `values` (n_curves, n_series·longest curve; the
        shape of `curve_residuals`): each observable's `ErrorModel` at the value, the frame's own
        σ where the data give one (not reweighted: it is absolute), 1 where nothing is measured."""
        measured = self._measured()
        n = measured[0][0].shape[1]
        return jnp.concatenate([jnp.where(mask, _sigma(errors, values[:, o * n:(o + 1) * n], jnp.asarray(own)), 1.0)
                                for o, (_, mask, errors, own) in enumerate(measured)], axis=1)

    def model_sigma(self, onsets, a_grid, t_grid, per_curve=False):
        """σ at the model's curve (`sigma_at` of `curve_model`): the weights of a fit at the
        estimate that simulated `a_grid`, to be held fixed (`curve_residuals`' `sigma`)."""
        return self.sigma_at(self.curve_model(onsets, a_grid, t_grid, per_curve))

    def observed_sigma(self):
        """σ at the observations (`sigma_at` of the data), shape as `curve_residuals`: only the
        pilot weights of a fit's global search and first polish, before σ is taken at the model
        (σ at the observation biases a fit with a relative error low)."""
        return np.asarray(self.sigma_at(jnp.asarray(self._observations()[0])))

    def curve_residuals(self, onsets, a_grid, t_grid, per_curve=False, sigma=None):
        """Weighted data residuals of each curve, shape (n_curves, n_series·longest curve): the
        curve's observables side by side (`series` order), padding and unmeasured frames 0.
        `a_grid` comes from `simulator(config, per_curve)`.

        `sigma`: the σ of every entry (that shape; `model_sigma` at the current estimate),
        data held fixed: the residuals are (A_model − A_obs)/sigma and their derivatives those
        of A_model alone, so the loss is a sum of squares with weights as an argument (no
        recompilation when they change). None: σ at this `a_grid`'s own curve (`model_sigma`),
        likewise not differentiated (`jax.lax.stop_gradient`)."""
        model = self.curve_model(onsets, a_grid, t_grid, per_curve)
        values, mask = self._observations()
        sigma = jax.lax.stop_gradient(self.sigma_at(model)) if sigma is None else sigma
        return jnp.where(mask, (model - values) / sigma, 0.0)

    def prior_residuals(self, u):
        """(u − u_prior)/sd of each prior (log-normal priors), from the free parameters u."""
        return jnp.asarray([(u[self.free.index(n)] - self.to_u(n, v)) / sd for n, (v, sd) in self.priors.items()],
                           dtype=u.dtype)

    def residuals(self, x, a_grid, t_grid, sigma=None):
        """Weighted data residuals (padded, masked to 0; `sigma` as in `curve_residuals`)
        followed by the prior residuals."""
        data = self.curve_residuals(self.onsets(x), a_grid, t_grid, sigma=sigma)
        return jnp.concatenate([data.ravel(), self.prior_residuals(x[:self.n_free])])

    def data_mask(self):
        """Which entries of `residuals` are observations (True) rather than padding or priors."""
        return np.concatenate([self._observations()[1].ravel(), np.zeros(len(self.priors), bool)])

    def data_sigma(self, sigma=None):
        """σ of the observations, in the order of `residuals`' entries where `data_mask`: of the
        weights `sigma` (shaped as `curve_residuals`; a fit's `Objective.sigma`), by default
        σ at the observations (`observed_sigma`)."""
        sigma = self.observed_sigma() if sigma is None else np.asarray(sigma)
        return sigma.ravel()[self._observations()[1].ravel()]
