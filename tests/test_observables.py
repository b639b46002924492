"""Optional observables (cell surface area, cell height): file format, residual layout, simulator rows."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread.inference import Curve, CurveSet, DataError, ErrorModel, FitProblem, load_curves, write_curves
import jaxspread.inference.problem as problem_module
from jaxspread import Config, Params, simulate

HEADER = "cell_id,ligand_density_per_um2,time_s,contact_area_um2,cell_area_um2,cell_height_um,note\n"


def test_observable_columns_load_with_gaps_and_round_trip(tmp_path):
    path = tmp_path / "obs.csv"
    path.write_text(HEADER + "a,300,0,0,230,7.9,x\na,300,2,10,,7.5,y\na,300,4,25,240,,z\n"
                    "b,1000,0,0,231,8.0,\nb,1000,2,12,233,7.7,\n")
    curves = load_curves(path)
    a = curves.curves[0]
    assert curves.observables == ("cell_area", "cell_height")
    assert np.array_equal(a.observed["cell_area"], [230.0, np.nan, 240.0], equal_nan=True)
    assert np.array_equal(a.observed["cell_height"], [7.9, 7.5, np.nan], equal_nan=True)
    assert a.extra == {"note": ("x", "y", "z")}  # the observables are not "extra" strings
    values, mask = curves.padded_observed("cell_area")
    assert mask.tolist() == [[True, False, True], [True, True, False]]
    assert values[1, :2].tolist() == [231.0, 233.0]
    write_curves(tmp_path / "back.csv", curves)
    back = load_curves(tmp_path / "back.csv")
    for c, d in zip(curves, back):
        for name in ("cell_area", "cell_height"):
            assert np.array_equal(c.observed[name], d.observed[name], equal_nan=True)
        assert c.extra == d.extra


@pytest.mark.parametrize("value, message", [("-3", "negative value -3.0 in column 'cell_height_um'"),
                                            ("tall", "non-numeric value 'tall' in column 'cell_height_um'")])
def test_bad_observable_values_name_the_row(tmp_path, value, message):
    path = tmp_path / "bad.csv"
    path.write_text(HEADER + f"a,300,0,0,230,7.9,\na,300,2,10,231,{value},\n")
    with pytest.raises(DataError, match=f"row 3: {message}"):
        load_curves(path)


def _curves_with_observables():
    t = np.arange(0.0, 40.0, 2.0)
    height = np.where(np.arange(t.size) % 3 == 0, np.nan, 8.0 - 0.05 * t)  # some frames unmeasured
    return CurveSet((
        Curve("a", 300.0, t, 2.0 * t, observed={"cell_area": 230.0 + t, "cell_height": height}),
        Curve("b", 3000.0, t[:12], 3.0 * t[:12], observed={"cell_area": 230.0 + 2 * t[:12]}),
    ))


def test_observables_enter_the_residuals_with_their_own_errors():
    curves = _curves_with_observables()
    problem = FitProblem(curves, "protrusive", ("s0",))
    assert [name for name, _ in problem.series] == ["contact_area", "cell_area", "cell_height"]
    n_height = int(np.sum(np.isfinite(curves.curves[0].observed["cell_height"])))
    assert problem.n_data == 20 + 12 + 20 + 12 + n_height  # b has no height column at all
    t_grid = jnp.asarray(problem.grid([0.0, 0.0]))
    # rows: observable-major, densities (300, 3000) within: the data exactly, at zero onsets
    a = jnp.stack([2.0 * t_grid, 3.0 * t_grid, 230.0 + t_grid, 230.0 + 2 * t_grid,
                   8.0 - 0.05 * t_grid, 8.0 - 0.05 * t_grid])
    x = jnp.asarray(problem.pack(problem.start, [0.0, 0.0]))
    r = np.asarray(problem.residuals(x, a, t_grid))
    assert r.shape == problem.data_mask().shape and np.max(np.abs(r)) < 1e-9
    # one σ more of simulated height on curve a: σ_data/σ_model at its measured frames (σ = 0.2 ⊕ 3 %
    # at the model's height, 1 σ above the data), 0 elsewhere
    e = problem.observables["cell_height"]
    sigma_at = np.asarray(e.sigma(jnp.asarray(8.0 - 0.05 * curves.curves[0].t)))
    a2 = a.at[4].add(jnp.asarray(np.interp(np.asarray(t_grid), curves.curves[0].t, sigma_at)))
    r2 = np.asarray(problem.curve_residuals(jnp.zeros(2), a2, t_grid))
    L = 20
    measured = np.isfinite(curves.curves[0].observed["cell_height"])
    at_model = np.asarray(e.sigma(jnp.asarray(8.0 - 0.05 * curves.curves[0].t + sigma_at)))
    assert np.allclose(r2[0, 2 * L:][measured], (sigma_at / at_model)[measured])
    assert np.all(r2[0, 2 * L:][~measured] == 0.0)
    assert np.max(np.abs(r2[:, :2 * L])) < 1e-9 and np.max(np.abs(r2[1])) < 1e-9
    # contact area only when asked; an observable the data lack is an error
    assert FitProblem(curves, "protrusive", ("s0",), observables={}).n_data == 32
    only = FitProblem(curves, "protrusive", ("s0",), observables={"cell_area": ErrorModel(1.0, 0.0)})
    assert [n for n, _ in only.series] == ["contact_area", "cell_area"]
    with pytest.raises(ValueError, match="'cell_height' is not in the data"):
        FitProblem(CurveSet(curves.curves[1:]), "protrusive", ("s0",), observables={"cell_height": ErrorModel()})


def test_simulator_rows_are_the_trajectory_quantities(monkeypatch):
    # A stand-in trajectory whose quantities name their run, to check the batch layout exactly.
    class Fake:
        def __init__(self, params, t):
            t = t[None, :]
            self.contact_area = params.s0[:, None] * t + params.site_shift[:, None]
            self.cell_area = params.rho_l[:, None] + t
            self.cell_height = params.t0[:, None] + 0.0 * t
            self.status, self.steps = jnp.zeros(params.s0.shape, int), jnp.ones(params.s0.shape, int)

    monkeypatch.setattr(problem_module, "make_simulator", lambda model, config, **options: Fake)
    problem = FitProblem(_curves_with_observables(), "discrete", ("s0", "t0"), shifts=2)
    t = jnp.arange(0.0, 9.0, 4.0)
    U = jnp.log(jnp.asarray([[[0.7, 50.0], [0.9, 60.0]]]))  # one set per curve: a at 300, b at 3000 µm⁻²
    a, (status, _) = problem.simulator(Config(), per_curve=True)(U, t)
    assert a.shape == (1, 6, t.size) and status.shape == (4,)
    for k, (s0, t0, rho) in enumerate([(0.7, 50.0, 300.0), (0.9, 60.0, 3000.0)]):  # observable-major rows
        assert np.allclose(a[0, k], s0 * t + 0.25)  # the mean of the shifts 0 and 1/2
        assert np.allclose(a[0, 2 + k], rho + t) and np.allclose(a[0, 4 + k], t0)
    b, _ = problem.simulator(Config())(U[0], t)  # two sets, each at both densities
    assert b.shape == (2, 6, t.size)
    assert np.allclose(b[1, 0], 0.9 * t + 0.25) and np.allclose(b[1, 3], 3000.0 + t) and np.allclose(b[0, 5], 50.0)


def test_cell_height_is_the_top_of_the_free_surface():
    config = Config(n_free=6, n_disk=4, max_steps=100)
    traj = simulate(Params(), "protrusive", jnp.asarray([0.0, 2.0]), config)
    z = np.asarray(traj.z)
    assert np.allclose(traj.cell_height, z.max(axis=-1)) and np.all(traj.cell_height > 0.5 * Params().d0)
