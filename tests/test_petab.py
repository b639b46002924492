"""The PEtab export (`jaxspread.app.petab_export`): the tables' columns and rows against the problem.

No simulation: the tables come from the data, the error models, the start, the bounds and a
stand-in result. The lint test (PEtab's own checker, `petab.v1.lint`) runs where the `petab`
package is installed and is skipped elsewhere.
"""

import csv
import math
import types

import numpy as np
import pytest

from jaxspread.inference import Curve, CurveSet, ErrorModel, FitProblem
from jaxspread.app.petab_export import PETAB_FILES, petab_ids, write_petab
from jaxspread.inference.search import search_box
from jaxspread import Params
from jaxspread.app import output
from jaxspread.physics.params import FIELDS

T = np.arange(0.0, 20.0, 2.0)
SIGMA = np.where(np.arange(T.size) == 3, 1.5, np.nan)  # frame 3 of cell "a 1" gives its own σ
HEIGHT = np.where(np.arange(T.size) % 2 == 0, 4.0 + 0.1 * T, np.nan)  # cell height every other frame
ONSETS = {"a 1": 3.0, "2b": -1.5, "c": 0.5}
VALUES = {"s0": 0.75, "t0": 61.0}

# The columns PEtab (format version 1) requires of each table, and those it allows.
REQUIRED = {"conditions.tsv": {"conditionId"},
            "measurements.tsv": {"observableId", "simulationConditionId", "measurement", "time"},
            "observables.tsv": {"observableId", "observableFormula", "noiseFormula"},
            "parameters.tsv": {"parameterId", "parameterScale", "lowerBound", "upperBound", "nominalValue",
                               "estimate"}}
OPTIONAL = {"conditions.tsv": {"conditionName"},
            "measurements.tsv": {"noiseParameters", "datasetId"},
            "observables.tsv": {"observableName", "observableTransformation", "noiseDistribution"},
            "parameters.tsv": {"parameterName", "objectivePriorType", "objectivePriorParameters"}}


def _problem(**kw):
    curves = CurveSet((Curve("a 1", 300.0, T, 2.0 * T, sigma=SIGMA, observed={"cell_height": HEIGHT}),
                       Curve("2b", 3000.0, T[:6], 3.0 * T[:6], observed={"cell_height": HEIGHT[:6]}),
                       Curve("c", 300.0, T, 2.5 * T, observed={"cell_height": HEIGHT})))
    kw = {"start": Params(s0=0.8, t0=50.0), "bounds": {"t0": (10.0, 200.0)}, "priors": {"s0": (0.7, 0.5)},
          "errors": ErrorModel(absolute=1.5, relative=0.04), **kw}
    return FitProblem(curves, "discrete", ("s0", "t0"), **kw)


def _result():
    return types.SimpleNamespace(values=dict(VALUES), onsets=dict(ONSETS))


def _read(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f, delimiter="\t"))


def _noise(formula, **symbols):
    """A noise formula's value (PEtab writes powers as ^)."""
    return eval(formula.replace("^", "**"), {"__builtins__": {}, "sqrt": math.sqrt}, symbols)


@pytest.fixture
def exported(tmp_path):
    problem = _problem()
    paths = write_petab(problem, tmp_path / "petab", _result())
    return problem, paths, {name: _read(paths[name]) for name in REQUIRED}


def test_the_tables_have_petabs_columns_and_the_files_are_outputs(exported):
    _, paths, tables = exported
    assert list(paths) == list(PETAB_FILES) and all(p.is_file() for p in paths.values())
    for name, rows in tables.items():
        columns = set(rows[0])
        assert REQUIRED[name] <= columns, name
        extra = columns - REQUIRED[name] - OPTIONAL[name]
        assert extra == ({"rho_l", "onset"} if name == "conditions.tsv" else set()), name
    assert {f"petab/{n}" for n in PETAB_FILES} <= set(output.OUTPUT_FILES)  # `claim_out_dir` knows them
    yaml = paths["problem.yaml"].read_text()
    assert yaml.startswith("format_version: 1\nparameter_file: parameters.tsv\n")
    for name in ("conditions.tsv", "measurements.tsv", "observables.tsv"):
        assert f"  - {name}\n" in yaml
    assert "not expressed" in paths["README.md"].read_text().lower()


def test_one_condition_per_curve_with_its_density_and_onset(exported):
    problem, _, tables = exported
    ids = petab_ids(problem)
    assert ids == {"a 1": "a_1", "2b": "c_2b", "c": "c"}
    assert [(r["conditionId"], float(r["rho_l"]), r["onset"]) for r in tables["conditions.tsv"]] == [
        (ids[c.cell_id], c.density, f"onset_{ids[c.cell_id]}") for c in problem.curves]


def test_one_measurement_row_per_observed_frame_with_its_value_time_and_sigma(exported):
    problem, _, tables = exported
    rows = tables["measurements.tsv"]
    n_height = sum(int(np.isfinite(c.observed["cell_height"]).sum()) for c in problem.curves)
    assert len(rows) == sum(c.t.size for c in problem.curves) + n_height == problem.n_data
    ids = petab_ids(problem)
    for c in problem.curves:
        mine = [r for r in rows if r["simulationConditionId"] == ids[c.cell_id]]
        area = [r for r in mine if r["observableId"].startswith("contact_area")]
        np.testing.assert_array_equal([float(r["time"]) for r in area], c.t)  # the data's clock
        np.testing.assert_array_equal([float(r["measurement"]) for r in area], c.area)
        own = np.full(c.t.size, np.nan) if c.sigma is None else c.sigma
        for r, s in zip(area, own):
            assert r["observableId"] == ("contact_area_own_sigma" if np.isfinite(s) else "contact_area")
            assert r["noiseParameters"] == (repr(float(s)) if np.isfinite(s) else "")
        height = [r for r in mine if r["observableId"] == "cell_height"]
        seen = np.isfinite(c.observed["cell_height"])
        np.testing.assert_array_equal([float(r["time"]) for r in height], c.t[seen])
        np.testing.assert_array_equal([float(r["measurement"]) for r in height], c.observed["cell_height"][seen])


def test_the_noise_formula_is_the_error_models_sigma(exported):
    problem, _, tables = exported
    rows = {r["observableId"]: r for r in tables["observables.tsv"]}
    assert list(rows) == ["contact_area", "contact_area_own_sigma", "cell_height"]
    assert all(r["noiseDistribution"] == "normal" and r["observableTransformation"] == "lin" for r in rows.values())
    for area in (0.0, 37.5, 250.0):
        formula = rows["contact_area"]["noiseFormula"]
        assert _noise(formula, contact_area=area) == pytest.approx(float(problem.errors.sigma(area)), rel=1e-12)
        formula = rows["cell_height"]["noiseFormula"]
        assert _noise(formula, cell_height=area) == pytest.approx(
            float(problem.observables["cell_height"].sigma(area)), rel=1e-12)
    own = rows["contact_area_own_sigma"]
    assert own["observableFormula"] == "contact_area"
    assert own["noiseFormula"] == "noiseParameter1_contact_area_own_sigma"
    # The frame's own σ is what the fit uses there.
    curve = problem.curves.curves[0]
    assert problem.area_sigma(curve)[3] == 1.5


def test_parameters_have_the_fits_scales_bounds_nominal_values_and_priors(exported):
    problem, _, tables = exported
    rows = {r["parameterId"]: r for r in tables["parameters.tsv"]}
    fields = [n for n in FIELDS if n not in ("rho_l", "site_shift")]
    ids = petab_ids(problem)
    assert list(rows) == fields + [f"onset_{ids[c.cell_id]}" for c in problem.curves]
    lo, hi = search_box(problem)
    s0 = rows["s0"]  # unbounded: fitted as ln s0, bounded by the search box
    assert (s0["parameterScale"], s0["estimate"]) == ("log", "1")
    assert float(s0["lowerBound"]) == pytest.approx(math.exp(lo[0])) and float(s0["upperBound"]) == pytest.approx(
        math.exp(hi[0]))
    assert float(s0["lowerBound"]) == pytest.approx(0.8 / 3) and float(s0["upperBound"]) == pytest.approx(0.8 * 3)
    assert float(s0["nominalValue"]) == VALUES["s0"]
    assert (s0["objectivePriorType"], s0["objectivePriorParameters"]) == ("logNormal", f"{math.log(0.7)!r};0.5")
    t0 = rows["t0"]  # bounded: logistic in the fit, lin within its bounds here
    assert (t0["parameterScale"], t0["estimate"], float(t0["lowerBound"]), float(t0["upperBound"])) == (
        "lin", "1", 10.0, 200.0)
    assert float(t0["nominalValue"]) == VALUES["t0"]
    for name in fields:
        if name not in problem.free:
            row = rows[name]
            assert (row["estimate"], row["parameterScale"], row["lowerBound"]) == ("0", "lin", "")
            assert float(row["nominalValue"]) == getattr(problem.start, name)
    for c in problem.curves:
        row = rows[f"onset_{ids[c.cell_id]}"]
        assert (row["estimate"], row["parameterScale"], float(row["nominalValue"])) == ("1", "lin", ONSETS[c.cell_id])
        assert (float(row["lowerBound"]), float(row["upperBound"])) == (ONSETS[c.cell_id] - 60, ONSETS[c.cell_id] + 60)


def test_without_a_result_the_nominal_values_are_the_start(tmp_path):
    problem = _problem(priors={})
    rows = {r["parameterId"]: r for r in _read(write_petab(problem, tmp_path)["parameters.tsv"])}
    assert float(rows["s0"]["nominalValue"]) == 0.8 and float(rows["t0"]["nominalValue"]) == 50.0
    assert float(rows["onset_a_1"]["nominalValue"]) == T[0]  # the placeholder: the first frame's time
    assert "objectivePriorType" not in rows["s0"]  # no prior: no prior columns
    assert "layout 'cells'; nominal values: the start" in (tmp_path / "README.md").read_text()


def test_the_densities_layout_puts_times_on_the_models_clock(tmp_path):
    problem = _problem()
    paths = write_petab(problem, tmp_path, _result(), layout="densities")
    conditions = _read(paths["conditions.tsv"])
    assert [(r["conditionId"], float(r["rho_l"])) for r in conditions] == [("rho_300", 300.0), ("rho_3000", 3000.0)]
    assert set(conditions[0]) == {"conditionId", "conditionName", "rho_l"}
    rows = _read(paths["measurements.tsv"])
    for c in problem.curves:
        area = [r for r in rows if r["datasetId"].startswith(petab_ids(problem)[c.cell_id] + "_contact_area")]
        assert {r["simulationConditionId"] for r in area} == {f"rho_{c.density:g}"}
        np.testing.assert_allclose([float(r["time"]) for r in area], c.t - ONSETS[c.cell_id])
    assert not any(r["parameterId"].startswith("onset") for r in _read(paths["parameters.tsv"]))
    assert "fixed here although the fit estimates them" in paths["README.md"].read_text()
    with pytest.raises(ValueError, match="needs the fit's onsets"):
        write_petab(problem, tmp_path, None, layout="densities")
    with pytest.raises(ValueError, match="layout must be one of"):
        write_petab(problem, tmp_path, layout="curves")


def test_ids_are_made_unique_and_the_readme_names_what_is_left_out(tmp_path):
    curves = CurveSet((Curve("x-1", 300.0, T, 2.0 * T), Curve("x_1", 300.0, T, 2.0 * T)))
    problem = FitProblem(curves, "discrete", ("s0",), start=Params(s0=0.8), shifts=4)
    assert petab_ids(problem) == {"x-1": "x_1", "x_1": "x_1_2"}
    readme = write_petab(problem, tmp_path)["README.md"].read_text()
    assert "no SBML file" in readme and "average over 4 lateral shifts" in readme
    assert "logistic" not in readme  # no bounded parameter


def test_fit_petab_option_writes_the_tables_into_out(tmp_path, capsys):
    from jaxspread.app.fit_cli import run_petab
    from jaxspread.app.main import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["fit", "--help"])
    assert "--petab" in capsys.readouterr().out
    args = build_parser().parse_args(["fit", "d.csv", "--model", "discrete", "--out", str(tmp_path), "--petab"])
    assert args.petab
    files = run_petab(_problem(), _result(), tmp_path)
    assert files == [f"petab/{n}" for n in PETAB_FILES]
    assert output.earlier_outputs(tmp_path) == files  # a later run without --overwrite is refused


def test_petab_lints_the_export(tmp_path):
    pytest.importorskip("petab")
    import petab.v1
    import petab.v1.lint

    for layout in ("cells", "densities"):
        paths = write_petab(_problem(), tmp_path / layout, _result(), layout=layout)
        problem = petab.v1.Problem.from_yaml(str(paths["problem.yaml"]))
        assert not petab.v1.lint.lint_problem(problem), layout  # True: errors found
        assert len(problem.measurement_df) == _problem().n_data
        assert set(problem.x_free_ids) == {"s0", "t0"} | ({f"onset_{i}" for i in ("a_1", "c_2b", "c")}
                                                          if layout == "cells" else set())
