"""A `FitProblem` as PEtab (format version 1) tables, for the parts of it that PEtab can express.

    from jaxspread.app.petab_export import write_petab
    write_petab(problem, "DIR/petab", result)     # result: a `FitResult`, or None (the start)

or `jaxspread fit … --petab` (DIR/petab/). Writes, UTF-8 and tab-separated, numbers as Python's
shortest round-trip `repr`:

- `conditions.tsv`: with `layout="cells"` (default) one condition per curve, whose id is the
  curve's cell id made a PEtab identifier (`petab_ids`), overriding `rho_l` (its ligand density,
  µm⁻²) and `onset` with the parameter `onset_<id>` (s): the time on the data's clock at which
  the cell touched the substrate, so that the model's own clock is τ = time − onset, as in the
  fit. With `layout="densities"` one condition per ligand density (`rho_l` only), and the
  onsets fixed at the result's (below).
- `measurements.tsv`: one row per observed frame: every frame's contact area (µm²), and the
  frames of the further fitted observables (`FitProblem.observables`: cell_area µm², cell_height
  µm) where measured; `time` in s on the data's clock ("cells") or on the model's clock t − onset
  with the result's onsets ("densities"); `noiseParameters`: the frame's own σ (CSV column
  sigma_um2) where it gives one; `datasetId`: <cell id>_<observableId>.
- `observables.tsv`: `contact_area` (and `cell_area`, `cell_height` where fitted), the model's
  quantity of that name, noise normal with σ = sqrt(a² + (b·y)²) at the simulated value y, a and
  b the `ErrorModel`'s; the frames with their own σ have the observable `contact_area_own_sigma`
  (the same formula, σ = the row's noiseParameters).
- `parameters.tsv`: every `Params` field but `rho_l` (a condition column) and `site_shift`
  (averaged over, `FitProblem.shifts`), then the onsets ("cells"). A free parameter: estimate 1,
  scale `log` (the fit's u = ln θ) or, with `FitProblem.bounds`, `lin` within them; bounds: its
  `FitProblem.bounds`, else the global search's box (`jaxspread.inference.search.search_box`, start·3^±1 by
  default); nominal value: the result's estimate, else the start. A log-normal prior is
  `objectivePriorType` logNormal with (ln value; sd_log). An onset: estimate 1, `lin`, bounds
  nominal ± `onset_window` s (as `jaxspread.inference.pypesto_problem`), nominal the result's onset, else
  the curve's first observed time (a placeholder: the fit's starting onsets come from its global
  search). A fixed field: estimate 0, `lin`, nominal its value.
- `problem.yaml`: the PEtab problem file naming the four tables, and no model file.
- `README.md`: what the tables leave out (`unexpressed`).

PEtab cannot express (listed in README.md, `unexpressed`): the model itself (no SBML: the ids
`contact_area`, `cell_area`, `cell_height`, `rho_l`, `onset` and the `Params` names refer to
jaxspread's model and its `Config`, with the time shift as the parameter `onset`); the logistic
coordinate of a bounded parameter and a prior on one (normal in that coordinate); the average
over site shifts; the fit's weights (σ at the model's curve held fixed in each least-squares solve
and recomputed between solves, `jaxspread.inference.reweighting`: a quasi-likelihood, where PEtab's Gaussian
likelihood with σ at the simulation also counts ln σ, so optima differ by about b²); the residual
scale s² = Σr²/(n − p) that the fit's profile intervals divide Δχ² by (PEtab's likelihood takes
σ as given); and that the box of an unbounded parameter only bounds the search's starts and the
profiles, not the local fit.
"""

from __future__ import annotations

import csv
import math
import pathlib
import re
from collections.abc import Mapping

import numpy as np

from jaxspread.physics.params import FIELDS

__all__ = ["LAYOUTS", "PETAB_FILES", "condition_rows", "measurement_rows", "observable_rows", "parameter_rows",
           "petab_ids", "unexpressed", "write_petab"]

LAYOUTS = ("cells", "densities")
# The files `write_petab` writes, in its folder.
PETAB_FILES = ("problem.yaml", "conditions.tsv", "measurements.tsv", "observables.tsv", "parameters.tsv",
               "README.md")
OWN_SIGMA = "contact_area_own_sigma"  # the observable of the frames that give their own σ
NOT_IN_TABLE = ("rho_l", "site_shift")  # Params fields without a parameter row (module docstring)
MEASUREMENT_COLUMNS = ("observableId", "simulationConditionId", "measurement", "time", "noiseParameters",
                       "datasetId")


def _number(value):
    """A TSV cell of a number: Python's shortest round-trip repr ('' for None)."""
    return "" if value is None else repr(float(value))


def _identifier(text):
    """`text` as a PEtab id: letters, digits and underscores, not starting with a digit."""
    ident = re.sub(r"\W", "_", str(text), flags=re.ASCII)
    return ident if ident and not ident[0].isdigit() else "c_" + ident


def petab_ids(problem):
    """{cell_id: PEtab id} of the problem's curves: the cell id with every character other than
    an ASCII letter, digit or underscore replaced by _ ("c_" put before a leading digit), made
    unique by a suffix _2, _3, … where two cells give the same id."""
    out, used = {}, set()
    for c in problem.curves:
        base = ident = _identifier(c.cell_id)
        k = 2
        while ident in used:
            ident, k = f"{base}_{k}", k + 1
        used.add(ident)
        out[c.cell_id] = ident
    return out


def _density_id(density):
    return _identifier(f"rho_{density:g}")


def _estimates(problem, result):
    """({free name: value}, {cell_id: onset s} or None) of `result`: a `FitResult` (or anything
    with `values` and `onsets`), a mapping {name: value}, or None (the start)."""
    if result is None:
        return {n: float(getattr(problem.start, n)) for n in problem.free}, None
    values = result if isinstance(result, Mapping) else result.values
    missing = [n for n in problem.free if n not in values]
    if missing:
        raise ValueError(f"the result has no value for the free parameter(s) {', '.join(missing)}")
    onsets = None if isinstance(result, Mapping) else getattr(result, "onsets", None)
    if onsets is not None:
        absent = [c.cell_id for c in problem.curves if c.cell_id not in onsets]
        if absent:
            raise ValueError(f"the result has no onset for the curve(s) {', '.join(absent)}")
        onsets = {k: float(v) for k, v in onsets.items()}
    return {n: float(values[n]) for n in problem.free}, onsets


def condition_rows(problem, layout="cells"):
    """The condition table: [{column: text}] (see the module docstring)."""
    if layout == "cells":
        ids = petab_ids(problem)
        return [{"conditionId": ids[c.cell_id], "conditionName": f"cell {c.cell_id}, rho_l {c.density:g} per um2",
                 "rho_l": _number(c.density), "onset": f"onset_{ids[c.cell_id]}"} for c in problem.curves]
    return [{"conditionId": _density_id(d), "conditionName": f"rho_l {d:g} per um2", "rho_l": _number(d)}
            for d in problem.densities]


def observable_rows(problem):
    """The observable table: [{column: text}], contact area first, then `contact_area_own_sigma`
    where frames give their own σ, then the further fitted observables."""
    def row(ident, name, quantity, noise):
        return {"observableId": ident, "observableName": name, "observableFormula": quantity,
                "observableTransformation": "lin", "noiseFormula": noise, "noiseDistribution": "normal"}

    def error_formula(quantity, errors):
        return f"sqrt({_number(errors.absolute)}^2 + ({_number(errors.relative)} * {quantity})^2)"

    rows = [row("contact_area", "contact area (um2)", "contact_area", error_formula("contact_area", problem.errors))]
    if problem.curves.has_sigma:
        rows.append(row(OWN_SIGMA, "contact area, frames with their own sigma (um2)", "contact_area",
                        f"noiseParameter1_{OWN_SIGMA}"))
    units = {"cell_area": "um2", "cell_height": "um"}
    for name, errors in problem.observables.items():
        rows.append(row(name, f"{name.replace('_', ' ')} ({units.get(name, '')})", name, error_formula(name, errors)))
    return rows


def measurement_rows(problem, layout="cells", onsets=None):
    """The measurement table: [{column: text}], curve by curve, each curve's contact area then its
    further observables (see the module docstring). `onsets` ({cell_id: s}) are needed by
    `layout="densities"` (times t − onset)."""
    ids = petab_ids(problem)
    if layout == "densities" and onsets is None:
        raise ValueError("layout 'densities' puts the times on the model's clock: it needs the fit's onsets")
    rows = []
    for c in problem.curves:
        if layout == "cells":
            condition, shift = ids[c.cell_id], 0.0
        else:
            condition, shift = _density_id(c.density), onsets[c.cell_id]
        own = np.full(c.t.shape, np.nan) if c.sigma is None else c.sigma
        series = [("contact_area", c.area)] + [(n, c.observed[n]) for n in problem.observables]
        for name, values in series:
            for t, y, s in zip(c.t, values, own if name == "contact_area" else np.full(c.t.shape, np.nan)):
                if not math.isfinite(y):
                    continue  # a frame where this observable was not measured
                has_own = math.isfinite(s)
                observable = OWN_SIGMA if has_own else name
                rows.append({"observableId": observable, "simulationConditionId": condition,
                             "measurement": _number(y), "time": _number(t - shift),
                             "noiseParameters": _number(s) if has_own else "",
                             "datasetId": f"{ids[c.cell_id]}_{observable}"})
    return rows


def parameter_rows(problem, result=None, layout="cells", spread=3.0, onset_window=60.0):
    """The parameter table: [{column: text}] (see the module docstring); `spread`: the search
    box of a free parameter without bounds, start·spread^±1 (`MultiStart.spread`)."""
    from ..inference.search import search_box

    values, onsets = _estimates(problem, result)
    box = dict(zip(problem.free, zip(*(np.exp(b) for b in search_box(problem, spread)))))
    priors = bool(problem.priors)
    rows = []
    for name, info in FIELDS.items():
        if name in NOT_IN_TABLE:
            continue
        row = {"parameterId": name, "parameterName": f"{info.meaning} ({info.unit})" if info.unit else info.meaning}
        if name in problem.free:
            lo, hi = problem.bounds.get(name, box[name])
            row.update(parameterScale="lin" if name in problem.bounds else "log", lowerBound=_number(lo),
                       upperBound=_number(hi), nominalValue=_number(values[name]), estimate="1")
        else:
            row.update(parameterScale="lin", lowerBound="", upperBound="",
                       nominalValue=_number(getattr(problem.start, name)), estimate="0")
        if priors:
            prior = problem.priors.get(name) if name not in problem.bounds else None
            row.update(objectivePriorType="logNormal" if prior else "",
                       objectivePriorParameters=f"{_number(math.log(prior[0]))};{_number(prior[1])}" if prior else "")
        rows.append(row)
    if layout == "cells":
        ids = petab_ids(problem)
        for c in problem.curves:
            nominal = float(c.t[0]) if onsets is None else onsets[c.cell_id]
            row = {"parameterId": f"onset_{ids[c.cell_id]}",
                   "parameterName": f"onset of cell {c.cell_id}: its first contact on the data's clock (s)",
                   "parameterScale": "lin", "lowerBound": _number(nominal - onset_window),
                   "upperBound": _number(nominal + onset_window), "nominalValue": _number(nominal), "estimate": "1"}
            if priors:
                row.update(objectivePriorType="", objectivePriorParameters="")
            rows.append(row)
    return rows


def unexpressed(problem, layout="cells"):
    """What the PEtab tables of `problem` leave out, one sentence each (README.md)."""
    notes = [f"The model: there is no SBML file. The ids contact_area, cell_area, cell_height, rho_l, onset and "
             f"the parameter ids are quantities of jaxspread's model {problem.model.name!r} "
             f"(jaxspread.get_model) run with its numerical settings (jaxspread.Config: n_free "
             f"{problem.config.n_free}, n_disk {problem.config.n_disk}); the contact area of a simulation is "
             f"interpolated from a save grid of {problem.dt:g} s."]
    if layout == "cells":
        notes.append("The time shift: each cell's onset is a condition parameter (onset_<cell>) that the model "
                     "must read as the time of first contact, its clock running from there (tau = time - onset); "
                     "PEtab has no time shift of its own.")
    else:
        notes.append("The onsets: times are on the model's clock, t - onset with the fit's onsets, which are "
                     "fixed here although the fit estimates them (use layout 'cells' to keep them free).")
    bounded = [n for n in problem.free if n in problem.bounds]
    if bounded:
        notes.append(f"The logistic coordinate of the bounded parameter(s) {', '.join(bounded)}: the fit works in "
                     "logit((value - lo)/(hi - lo)); PEtab has no such scale, so they are 'lin' within the bounds.")
    bounded_priors = [n for n in problem.priors if n in problem.bounds]
    if bounded_priors:
        notes.append(f"The prior(s) on {', '.join(bounded_priors)}: normal in the logistic coordinate, which "
                     "PEtab cannot express; left out of parameters.tsv.")
    if problem.shifts > 1:
        notes.append(f"The average over {problem.shifts} lateral shifts of the ligand sites (site_shift): the "
                     "model's simulated quantities are that average.")
    notes += ["The fit's weights: sigma at the model's curve, held fixed within each least-squares solve and "
              "recomputed between solves (a quasi-likelihood); PEtab's Gaussian likelihood with sigma at the "
              "simulation also counts ln sigma, so with a relative error b its optimum differs by about b^2.",
              "The residual scale: the fit's profile intervals divide delta chi^2 by s^2 = sum r^2/(n - p); "
              "PEtab's likelihood takes sigma as given (s^2 = 1).",
              "The box of a free parameter without bounds (lowerBound, upperBound: the global search's box) "
              "bounds the search's starts and the profiles; the fit's local solver may leave it."]
    return notes


def _write_tsv(path, rows, columns=None):
    columns = columns or list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=columns, delimiter="\t", lineterminator="\n", restval="",
                                extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


PROBLEM_YAML = """format_version: 1
parameter_file: parameters.tsv
problems:
- condition_files:
  - conditions.tsv
  measurement_files:
  - measurements.tsv
  observable_files:
  - observables.tsv
  sbml_files: []
"""


def write_petab(problem, folder, result=None, layout="cells", spread=3.0, onset_window=60.0):
    """Write the PEtab tables of `problem` into `folder` (created if needed).

    **Arguments:**
    - `problem`: the `FitProblem`.
    - `folder`: where the files go (`PETAB_FILES`; others there are left alone).
    - `result`: a `FitResult` (its values become the nominal values, its onsets the onsets'),
      a mapping {free parameter: value}, or None (the start).
    - `layout`: "cells" (one condition per curve, the onsets estimated parameters) or
      "densities" (one condition per ligand density, times t − onset: needs a `FitResult`).
    - `spread`, `onset_window`: the bounds of the free parameters without bounds (start·spread^±1)
      and of the onsets (nominal ± onset_window s).

    **Returns:** {file name: path} of the files written.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    _, onsets = _estimates(problem, result)
    measurements = measurement_rows(problem, layout, onsets)
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {name: folder / name for name in PETAB_FILES}
    (paths["problem.yaml"]).write_text(PROBLEM_YAML, encoding="utf-8")
    _write_tsv(paths["conditions.tsv"], condition_rows(problem, layout))
    columns = [c for c in MEASUREMENT_COLUMNS if c != "noiseParameters" or any(r[c] for r in measurements)]
    _write_tsv(paths["measurements.tsv"], measurements, columns)
    _write_tsv(paths["observables.tsv"], observable_rows(problem))
    _write_tsv(paths["parameters.tsv"], parameter_rows(problem, result, layout, spread, onset_window))
    readme = ["# PEtab export of a jaxspread fit problem", "",
              f"Model {problem.model.name!r}, {problem.n_curves} curve(s), free: {', '.join(problem.free)}; "
              f"layout {layout!r}; nominal values: {'the fit' if result is not None else 'the start'}.", "",
              "## Not expressed in these tables", ""] + [f"- {n}" for n in unexpressed(problem, layout)]
    paths["README.md"].write_text("\n".join(readme) + "\n", encoding="utf-8")
    return paths
