"""The bundled example data set: synthetic RICM-like contact-area curves, and how it was made.

`example_data_path()` is the CSV shipped with the package (`jaxspread/inference/example_data.csv`);
`python -m jaxspread.inference.example` regenerates it exactly (fixed seed). It is synthetic: no microscope
was involved. Recipe (all in `make_example`):

- model: the discrete protrusive zipper (`jaxspread.get_model("discrete")`) at 24 + 12 elements
  (finer than the fit's default, so a fit sees a small model error, as with real data);
- four IgG densities, 100, 300, 1000 and 3000 molecules/µm², five cells each;
- cell-to-cell variability: each cell's s0, σ_prot,max and t0 are the defaults (0.8 µm, 3529 Pa,
  66 s) times log-normal factors (sd of the log 0.1, 0.1 and 0.2), its diameter d0 = 8.5 µm
  times a normal factor (sd 0.04);
- frames every 2 s, from 4–16 s before contact until 150–200 s after it; before contact the
  contact area is 0;
- each cell's clock starts at an arbitrary time: contact happens 16–60 s after its t = 0;
- measurement noise: Gaussian, σ² = (1.5 µm²)² + (0.03·A)², areas clipped at 0.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from .data import Curve, CurveSet, write_curves

__all__ = ["DENSITIES", "ClosedForm", "closed_form_area", "closed_form_population", "example_data_path", "make_example", "noisy_curves", "true_areas", "true_series"]

DENSITIES = (100.0, 300.0, 1000.0, 3000.0)
CELLS_PER_DENSITY = 5
SEED = 20221208


def example_data_path() -> str:
    """Path of the bundled example CSV."""
    return os.path.join(os.path.dirname(__file__), "example_data.csv")


def make_example(seed=SEED, densities=DENSITIES, cells=CELLS_PER_DENSITY, progress=True) -> CurveSet:
    """Simulate the example cells (one batch) and sample them like RICM movies."""
    from jaxspread import Config, Params, Status, simulate

    rng = np.random.default_rng(seed)
    n = len(densities) * cells
    rho = np.repeat(np.asarray(densities, float), cells)
    base = Params()
    params = base.replace(
        rho_l=rho,
        s0=base.s0 * np.exp(0.1 * rng.standard_normal(n)),
        sigma_prot_max=base.sigma_prot_max * np.exp(0.1 * rng.standard_normal(n)),
        t0=base.t0 * np.exp(0.2 * rng.standard_normal(n)),
        d0=base.d0 * (1.0 + 0.04 * rng.standard_normal(n)),
        site_shift=rng.uniform(0.0, 1.0, n),
    )
    t_model = np.arange(0.0, 201.0, 1.0)
    if progress:
        print(f"simulating {n} example cells ...", flush=True)
    traj = simulate(params, "discrete", t_model, Config(n_free=24, n_disk=12))
    if np.any(traj.status != Status.OK):
        raise RuntimeError(f"example simulation failed: {traj.message()}")
    areas = np.asarray(traj.contact_area)
    curves = []
    for i in range(n):
        before, after = rng.uniform(4.0, 16.0), rng.uniform(150.0, 200.0)
        onset = rng.uniform(16.0, 60.0)
        tau = np.arange(-before, after, 2.0)
        true = np.where(tau < 0.0, 0.0, np.interp(tau, t_model, areas[i]))
        sigma = np.sqrt(1.5**2 + (0.03 * true) ** 2)
        area = np.maximum(true + sigma * rng.standard_normal(tau.size), 0.0)
        cell = f"d{int(rho[i])}_c{i % cells + 1}"
        curves.append(Curve(cell, rho[i], np.round(tau + onset, 3), np.round(area, 3)))
    return CurveSet(tuple(curves))


def true_areas(params, densities, config, t_end, model="discrete"):
    """(t, {density: contact area}) of one cell at each ligand density, 1 s apart to `t_end` (s)."""
    t, series = true_series(params, densities, config, t_end, model, ("contact_area",))
    return t, {rho: s["contact_area"] for rho, s in series.items()}


def true_series(params, densities, config, t_end, model="discrete",
                names=("contact_area", "cell_area", "cell_height")):
    """(t, {density: {name: values}}): trajectory quantities `names` (`jaxspread.Trajectory`
    attributes) of one cell at each ligand density, 1 s apart to `t_end` (s)."""
    import jax
    import jax.numpy as jnp

    from jaxspread import Status, get_model, make_simulator

    run = jax.jit(make_simulator(get_model(model) if isinstance(model, str) else model, config, t_end + 1.0))
    t = np.arange(0.0, t_end + 1.0, 1.0)
    out = {}
    for rho in densities:
        traj = run(params.replace(rho_l=float(rho)), jnp.asarray(t))
        if int(traj.status) != Status.OK:
            raise RuntimeError(f"the synthetic cell failed at {rho:g} µm⁻²: {traj.message()}")
        out[float(rho)] = {n: np.asarray(getattr(traj, n)) for n in names}
    return t, out


def noisy_curves(t, areas, errors, seed, duration, onsets=(15.0, 40.0), observed=None, observed_errors=None):
    """RICM-like curves of `true_areas`: frames every 2 s from 6 s before contact for `duration`
    s, noise of the `jaxspread.inference.ErrorModel` `errors`, onsets uniform in `onsets` (s). Returns
    (CurveSet, {cell_id: onset}).

    `observed`: optional {density: {name: values on t}} of further observables ("cell_area",
    "cell_height", from `true_series`), sampled at the same frames with the noise of
    `observed_errors` (default `jaxspread.inference.OBSERVABLE_ERRORS`) from a second random stream, so
    the contact areas are those drawn without them. Before contact they hold their t = 0 value.
    """
    from .problem import OBSERVABLE_ERRORS

    observed_errors = {**OBSERVABLE_ERRORS, **(observed_errors or {})}
    rng, rng_observed = np.random.default_rng(seed), np.random.default_rng([seed, 1])
    curves, truth = [], {}
    for rho, a in areas.items():
        onset = rng.uniform(*onsets)
        tau = np.arange(-6.0, duration, 2.0)
        true = np.where(tau < 0, 0.0, np.interp(tau, t, a))
        sigma = np.sqrt(errors.absolute**2 + (errors.relative * true) ** 2)
        area = np.maximum(true + sigma * rng.standard_normal(tau.size), 0.0)
        extra = {}
        for name, values in (observed or {}).get(rho, {}).items():
            clean = np.interp(np.maximum(tau, 0.0), t, values)
            e = observed_errors[name]
            noise = np.sqrt(e.absolute**2 + (e.relative * clean) ** 2) * rng_observed.standard_normal(tau.size)
            extra[name] = np.maximum(clean + noise, 0.0)
        curves.append(Curve(f"cell_{int(rho)}", rho, tau + onset, area, observed=extra))
        truth[curves[-1].cell_id] = onset
    return CurveSet(tuple(curves)), truth


class ClosedForm:
    """A stand-in for `jaxspread.make_simulator(model, config)` with a closed form, to check the
    statistics of the fitting layer where simulations would take hours (tests, benchmarks):
    A(t) = 150 µm² · (s0/0.8 µm) · ρ/(ρ + 300 µm⁻²) · (1 − exp(−t σ_prot,max/(3529 Pa · 15 s))).
    Use it as `monkeypatch.setattr(jaxspread.inference.problem, "make_simulator", lambda model, config, **options: ClosedForm)`.
    """

    def __init__(self, params, t):
        import jax.numpy as jnp

        self.contact_area = closed_form_area(params.s0[:, None], params.sigma_prot_max[:, None],
                                             params.rho_l[:, None], t[None, :])
        self.status = jnp.zeros(params.s0.shape, int)
        self.steps = jnp.ones(params.s0.shape, int)


def closed_form_area(s0, sigma_prot_max, rho, t):
    """The contact area (µm²) of `ClosedForm` (numpy or jax arrays; t ≥ 0 in s)."""
    import jax.numpy as jnp

    return 150.0 * s0 / 0.8 * rho / (rho + 300.0) * (1.0 - jnp.exp(-t * sigma_prot_max / (3529.0 * 15.0)))


def closed_form_population(seed, spread=0.2, cells=3, densities=DENSITIES, errors=None):
    """Curves of a log-normal population of `ClosedForm` cells: s0 = 0.8 µm · exp(spread·z) per
    cell, σ_prot,max = 3529 Pa, onsets uniform in (10, 30) s, frames every 2 s from 6 s before
    contact to 120 s after, noise of `errors` (default `jaxspread.inference.ErrorModel()`). Returns
    (CurveSet, {cell_id: s0})."""
    from .problem import ErrorModel

    errors = errors or ErrorModel()
    rng = np.random.default_rng(seed)
    curves, truth = [], {}
    for rho in densities:
        for k in range(cells):
            s0 = 0.8 * np.exp(spread * rng.standard_normal())
            onset = rng.uniform(10.0, 30.0)
            tau = np.arange(-6.0, 120.0, 2.0)
            true = np.where(tau < 0, 0.0, np.asarray(closed_form_area(s0, 3529.0, rho, np.maximum(tau, 0.0))))
            sigma = np.sqrt(errors.absolute**2 + (errors.relative * true) ** 2)
            cid = f"d{int(rho)}_c{k}"
            curves.append(Curve(cid, rho, tau + onset, np.maximum(true + sigma * rng.standard_normal(tau.size), 0.0)))
            truth[cid] = s0
    return CurveSet(tuple(curves)), truth


def main(argv=None):
    parser = argparse.ArgumentParser(description="Regenerate the bundled synthetic example data.")
    parser.add_argument("--out", default=example_data_path())
    args = parser.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    curves = make_example()
    write_curves(args.out, curves)
    print(f"wrote {args.out}: {len(curves)} cells, {sum(c.t.size for c in curves)} rows")


if __name__ == "__main__":
    main()
