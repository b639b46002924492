"""Contact-area-vs-time curves: a validated CSV loader, a writer and a padded array view.

The file format is the long CSV of docs/numerics.md §5, one row per observation::

    cell_id, ligand_density_per_um2, time_s, contact_area_um2[, sigma_um2][, cell_area_um2][, cell_height_um][, extra...]

Units: ligand density in molecules/µm², time in s, contact area in µm². Two optional columns are
further observables of the same frames (`OBSERVABLE_COLUMNS`): the cell's total surface area
A_cell (µm², the contact disk included) and its height (µm, top above the substrate); an empty
value means "not measured in this frame" (NaN in `Curve.observed`). The optional column
`sigma_um2` (`SIGMA_COLUMN`) is the standard deviation of that frame's measured contact area
(µm², positive; `Curve.sigma`): the fit weighs the frame by it instead of by its error model;
an empty value means "none given" (the error model's σ). Other extra columns are kept
(as strings, per observation) and written back by `write_curves`, but nothing here interprets them.
Rows of one cell need not be contiguous; within a cell, rows must be in strictly increasing time.

Every problem in a file raises one `DataError` naming the file, the row (the 1-based line number in
the file) and the problem. Nothing is dropped silently: blank lines and comment lines (first
non-blank character ``#``) are the only rows skipped, and each one is listed in `CurveSet.skipped`.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections.abc import Iterator, Mapping
from typing import NamedTuple

import numpy as np

__all__ = [
    "AREA_COLUMN",
    "CELL_COLUMN",
    "DENSITY_COLUMN",
    "MAX_PLAUSIBLE_AREA_UM2",
    "OBSERVABLE_COLUMNS",
    "REQUIRED_COLUMNS",
    "SIGMA_COLUMN",
    "TIME_COLUMN",
    "Curve",
    "CurveSet",
    "DataError",
    "PaddedCurves",
    "Skipped",
    "load_curves",
    "write_curves",
]

CELL_COLUMN = "cell_id"
DENSITY_COLUMN = "ligand_density_per_um2"
TIME_COLUMN = "time_s"
AREA_COLUMN = "contact_area_um2"
REQUIRED_COLUMNS = (CELL_COLUMN, DENSITY_COLUMN, TIME_COLUMN, AREA_COLUMN)
# Optional observables of each frame: name (a `jaxspread.Trajectory` quantity) -> CSV column.
OBSERVABLE_COLUMNS = {"cell_area": "cell_area_um2", "cell_height": "cell_height_um"}
# Optional: the measurement's own standard deviation of each frame's contact area (µm²).
SIGMA_COLUMN = "sigma_um2"

# A neutrophil's maximal contact area is ~300 µm² (paper, Fig 2E); an area far above that is almost
# certainly a pixel count or a different unit, which would silently wreck every fit downstream.
MAX_PLAUSIBLE_AREA_UM2 = 2000.0


class DataError(ValueError):
    """A curve file that cannot be used; the message names the file, the row and the problem."""


class Skipped(NamedTuple):
    """A line of the file deliberately not read as data: `row` is its 1-based line number."""

    row: int
    reason: str


def _frozen_array(values) -> np.ndarray:
    array = np.array(values, dtype=np.float64)
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class Curve:
    """One cell's contact area against time.

    **Fields:**
    - `cell_id`: the cell's label in the file.
    - `density`: ligand density of its substrate, molecules/µm².
    - `t`: observation times, s, shape (n,), n ≥ 2 (read-only array).
    - `area`: contact areas at `t`, µm², shape (n,) (read-only array).
    - `extra`: extra CSV columns, column name -> one string per observation.
    - `observed`: further observables of the same frames (`OBSERVABLE_COLUMNS`), name -> values
      at `t` (read-only array, NaN where a frame was not measured).
    - `sigma`: None, or the standard deviation of each frame's contact area, µm², at `t`
      (read-only array, > 0, NaN where none is given: the fit's error model applies there).
    """

    cell_id: str
    density: float
    t: np.ndarray
    area: np.ndarray
    extra: Mapping[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    observed: Mapping[str, np.ndarray] = dataclasses.field(default_factory=dict)
    sigma: np.ndarray | None = None

    def __post_init__(self):
        t, area = _frozen_array(self.t), _frozen_array(self.area)
        if self.sigma is not None:
            sigma = _frozen_array(self.sigma)
            if sigma.shape != t.shape or not np.all(np.isnan(sigma) | ((sigma > 0) & np.isfinite(sigma))):
                raise ValueError(f"cell {self.cell_id!r}: sigma must be positive and finite (or NaN: none "
                                 f"given) at each of the {t.size} observations")
            object.__setattr__(self, "sigma", sigma)
        if t.ndim != 1 or t.shape != area.shape or t.size < 2:
            raise ValueError(
                f"cell {self.cell_id!r}: t and area must be 1-D of equal length >= 2, "
                f"got shapes {t.shape} and {area.shape}"
            )
        for name, values in self.extra.items():
            if len(values) != t.size:
                raise ValueError(
                    f"cell {self.cell_id!r}: extra column {name!r} has {len(values)} values "
                    f"for {t.size} observations"
                )
        observed = {}
        for name, values in self.observed.items():
            if name not in OBSERVABLE_COLUMNS:
                raise ValueError(f"cell {self.cell_id!r}: unknown observable {name!r}; "
                                 f"choose from {', '.join(OBSERVABLE_COLUMNS)}")
            observed[name] = _frozen_array(values)
            if observed[name].shape != t.shape:
                raise ValueError(f"cell {self.cell_id!r}: observable {name!r} has shape "
                                 f"{observed[name].shape} for {t.size} observations")
        object.__setattr__(self, "observed", observed)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "area", area)
        object.__setattr__(self, "density", float(self.density))
        object.__setattr__(self, "extra", {k: tuple(v) for k, v in self.extra.items()})


class PaddedCurves(NamedTuple):
    """Curves padded to a common length, for vmapped residuals.

    Shapes are (n_cells, n_max) except `density`, (n_cells,). Past the end of a curve, `t` and
    `area` repeat the curve's last observation (finite, and `t` stays non-decreasing) and `mask` is
    False, so a masked residual is exactly zero there.
    """

    t: np.ndarray
    area: np.ndarray
    mask: np.ndarray
    density: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class CurveSet:
    """The curves of several cells, in the order they first appear in the file.

    **Fields:**
    - `curves`: one `Curve` per cell.
    - `source`: the file it was read from, or None.
    - `skipped`: the lines deliberately not read as data (blank and comment lines).
    """

    curves: tuple[Curve, ...]
    source: str | None = None
    skipped: tuple[Skipped, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "curves", tuple(self.curves))
        object.__setattr__(self, "skipped", tuple(self.skipped))
        ids = [c.cell_id for c in self.curves]
        if len(set(ids)) != len(ids):
            raise ValueError(f"cell ids must be unique, got {ids}")

    def __len__(self) -> int:
        return len(self.curves)

    def __iter__(self) -> Iterator[Curve]:
        return iter(self.curves)

    @property
    def n_cells(self) -> int:
        """Number of cells."""
        return len(self.curves)

    @property
    def densities(self) -> np.ndarray:
        """Sorted unique ligand densities, molecules/µm²."""
        return np.unique(np.array([c.density for c in self.curves], dtype=np.float64))

    @property
    def extra_columns(self) -> tuple[str, ...]:
        """Names of the extra columns, in order of first appearance."""
        return tuple(dict.fromkeys(name for c in self.curves for name in c.extra))

    @property
    def has_sigma(self) -> bool:
        """Whether any frame gives its own contact-area σ (`Curve.sigma`)."""
        return any(c.sigma is not None and np.any(np.isfinite(c.sigma)) for c in self.curves)

    @property
    def observables(self) -> tuple[str, ...]:
        """The optional observables (`OBSERVABLE_COLUMNS`) measured in at least one frame."""
        return tuple(n for n in OBSERVABLE_COLUMNS
                     if any(n in c.observed and np.any(np.isfinite(c.observed[n])) for c in self.curves))

    def by_density(self, rho: float) -> CurveSet:
        """The cells at ligand density `rho` (molecules/µm², matched to 1e-12 relative)."""
        chosen = tuple(c for c in self.curves if math.isclose(c.density, rho, rel_tol=1e-12))
        if not chosen:
            available = self.densities.tolist()
            raise ValueError(f"no cells at density {rho!r}; densities are {available}")
        return CurveSet(chosen, source=self.source)

    def padded(self) -> PaddedCurves:
        """Fixed-shape arrays (t, area, mask, density), padded to the longest curve."""
        if not self.curves:
            raise ValueError("cannot pad an empty CurveSet")
        n_max = max(c.t.size for c in self.curves)
        t = np.empty((self.n_cells, n_max))
        area = np.empty((self.n_cells, n_max))
        mask = np.zeros((self.n_cells, n_max), dtype=bool)
        for i, c in enumerate(self.curves):
            n = c.t.size
            t[i, :n], t[i, n:] = c.t, c.t[-1]
            area[i, :n], area[i, n:] = c.area, c.area[-1]
            mask[i, :n] = True
        density = np.array([c.density for c in self.curves], dtype=np.float64)
        return PaddedCurves(t=t, area=area, mask=mask, density=density)

    def padded_observed(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(values, mask) of an optional observable, shaped like `padded()`; mask False where the
        frame was not measured (values 0 there) or past the end of a curve."""
        n_max = max(c.t.size for c in self.curves)
        values = np.full((self.n_cells, n_max), np.nan)
        for i, c in enumerate(self.curves):
            if name in c.observed:
                values[i, :c.t.size] = c.observed[name]
        mask = np.isfinite(values)
        return np.where(mask, values, 0.0), mask

    def padded_sigma(self) -> np.ndarray:
        """The frames' own contact-area σ (`Curve.sigma`), shaped like `padded()`; NaN where a
        frame gives none and past the end of a curve."""
        n_max = max(c.t.size for c in self.curves)
        sigma = np.full((self.n_cells, n_max), np.nan)
        for i, c in enumerate(self.curves):
            if c.sigma is not None:
                sigma[i, :c.t.size] = c.sigma
        return sigma


def _row_error(name: str, row: int, problem: str) -> DataError:
    return DataError(f"{name}: row {row}: {problem}")


def _parse_number(text: str, column: str, name: str, row: int) -> float:
    stripped = text.strip()
    if not stripped:
        raise _row_error(name, row, f"empty value in column {column!r}")
    try:
        value = float(stripped)
    except ValueError:
        problem = f"non-numeric value {stripped!r} in column {column!r}"
        raise _row_error(name, row, problem) from None
    if not math.isfinite(value):
        raise _row_error(name, row, f"non-finite value {stripped!r} in column {column!r}")
    return value


class _CellRows:
    """Accumulates one cell's rows while the file is read."""

    def __init__(self, density: float, row: int):
        self.density = density
        self.density_row = row
        self.rows: list[int] = []
        self.t: list[float] = []
        self.area: list[float] = []
        self.extra: list[tuple[str, ...]] = []
        self.observed: list[dict[str, float]] = []
        self.sigma: list[float] = []


def load_curves(path: str | os.PathLike) -> CurveSet:
    """Read and validate a long-format contact-area CSV (see the module docstring).

    **Arguments:**
    - `path`: the CSV file. The first line that is neither blank nor a comment is the header.

    **Returns:** a `CurveSet`, cells in order of first appearance, with `skipped` listing every
    blank or comment line.

    **Raises:** `DataError` for a missing or empty file, a missing required column, a malformed,
    empty, non-numeric or non-finite value, a negative density or area, an area above
    `MAX_PLAUSIBLE_AREA_UM2` (pixels instead of µm²?), a `sigma_um2` that is not positive,
    times not strictly increasing within a cell, duplicate times, a density that changes
    within a cell, or a cell with a single point.
    """
    name = os.fspath(path)
    try:
        with open(name, newline="", encoding="utf-8-sig") as f:
            lines = f.readlines()
    except FileNotFoundError:
        raise DataError(f"{name}: file not found") from None
    except IsADirectoryError:
        raise DataError(f"{name}: is a directory, not a CSV file") from None
    except UnicodeDecodeError as e:
        raise DataError(f"{name}: not a UTF-8 text file ({e.reason})") from None

    skipped: list[Skipped] = []
    header: list[str] | None = None
    index: dict[str, int] = {}
    extra_index: list[int] = []
    observable_index: dict[str, int] = {}
    sigma_index: int | None = None
    cells: dict[str, _CellRows] = {}
    for row, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped:
            skipped.append(Skipped(row, "blank line"))
            continue
        if stripped.startswith("#"):
            skipped.append(Skipped(row, "comment line"))
            continue
        try:
            fields = next(csv.reader([line]))
        except csv.Error as e:
            raise _row_error(name, row, f"malformed CSV ({e})") from None

        if header is None:
            header = [h.strip() for h in fields]
            duplicates = sorted({h for h in header if header.count(h) > 1})
            if duplicates:
                problem = f"duplicate column name(s) {', '.join(map(repr, duplicates))} in header"
                raise _row_error(name, row, problem)
            for column in REQUIRED_COLUMNS:
                if column not in header:
                    found = ", ".join(map(repr, header))
                    problem = f"missing required column {column!r} in header (found: {found})"
                    raise _row_error(name, row, problem)
            index = {h: i for i, h in enumerate(header)}
            observable_index = {n: index[c] for n, c in OBSERVABLE_COLUMNS.items() if c in index}
            sigma_index = index.get(SIGMA_COLUMN)
            special = set(REQUIRED_COLUMNS) | set(OBSERVABLE_COLUMNS.values()) | {SIGMA_COLUMN}
            extra_index = [i for i, h in enumerate(header) if h not in special]
            continue

        if len(fields) != len(header):
            problem = f"expected {len(header)} fields as in the header, found {len(fields)}"
            raise _row_error(name, row, problem)
        cell_id = fields[index[CELL_COLUMN]].strip()
        if not cell_id:
            raise _row_error(name, row, f"empty value in column {CELL_COLUMN!r}")
        density = _parse_number(fields[index[DENSITY_COLUMN]], DENSITY_COLUMN, name, row)
        time = _parse_number(fields[index[TIME_COLUMN]], TIME_COLUMN, name, row)
        area = _parse_number(fields[index[AREA_COLUMN]], AREA_COLUMN, name, row)
        if density < 0:
            problem = f"negative ligand density {density!r} in column {DENSITY_COLUMN!r}"
            raise _row_error(name, row, problem)
        if area < 0:
            problem = f"negative contact area {area!r} in column {AREA_COLUMN!r}"
            raise _row_error(name, row, problem)
        if area > MAX_PLAUSIBLE_AREA_UM2:
            problem = (
                f"contact area {area!r} in column {AREA_COLUMN!r} exceeds "
                f"{MAX_PLAUSIBLE_AREA_UM2:g} µm² (a neutrophil spreads to ~300 µm²): "
                "looks like pixels? expected µm²"
            )
            raise _row_error(name, row, problem)

        cell = cells.setdefault(cell_id, _CellRows(density, row))
        if density != cell.density:
            problem = (
                f"cell {cell_id!r}: ligand density changes from {cell.density!r} "
                f"(row {cell.density_row}) to {density!r}"
            )
            raise _row_error(name, row, problem)
        if cell.t and time == cell.t[-1]:
            problem = (
                f"cell {cell_id!r}: duplicate time {time!r} (rows {cell.rows[-1]} and {row})"
            )
            raise _row_error(name, row, problem)
        if cell.t and time < cell.t[-1]:
            problem = (
                f"cell {cell_id!r}: time not strictly increasing: {time!r} after "
                f"{cell.t[-1]!r} (rows {cell.rows[-1]} and {row})"
            )
            raise _row_error(name, row, problem)
        observed = {}
        for obs, i in observable_index.items():
            column = OBSERVABLE_COLUMNS[obs]
            text = fields[i].strip()
            observed[obs] = _parse_number(text, column, name, row) if text else math.nan
            if observed[obs] < 0:
                raise _row_error(name, row, f"negative value {observed[obs]!r} in column {column!r}")
        sigma = math.nan
        if sigma_index is not None and fields[sigma_index].strip():
            sigma = _parse_number(fields[sigma_index], SIGMA_COLUMN, name, row)
            if not sigma > 0:
                problem = (f"non-positive uncertainty {sigma!r} in column {SIGMA_COLUMN!r} (the contact "
                           "area's standard deviation, µm², must be > 0; leave it empty for the error model's)")
                raise _row_error(name, row, problem)
        cell.rows.append(row)
        cell.t.append(time)
        cell.sigma.append(sigma)
        cell.area.append(area)
        cell.observed.append(observed)
        cell.extra.append(tuple(fields[i] for i in extra_index))

    if header is None:
        raise DataError(f"{name}: empty file (no header line)")
    if not cells:
        raise DataError(f"{name}: no data rows after the header")
    for cell_id, cell in cells.items():
        if len(cell.t) < 2:
            raise DataError(
                f"{name}: row {cell.rows[0]}: cell {cell_id!r} has a single point; "
                "a curve needs at least 2"
            )

    extra_names = [header[i] for i in extra_index]
    curves = tuple(
        Curve(
            cell_id=cell_id,
            density=cell.density,
            t=cell.t,
            area=cell.area,
            extra={n: tuple(e[j] for e in cell.extra) for j, n in enumerate(extra_names)},
            observed={n: [o[n] for o in cell.observed] for n in observable_index},
            sigma=None if sigma_index is None else cell.sigma,
        )
        for cell_id, cell in cells.items()
    )
    return CurveSet(curves, source=name, skipped=tuple(skipped))


def write_curves(path: str | os.PathLike, curveset: CurveSet) -> None:
    """Write `curveset` as a long-format CSV that `load_curves` reads back exactly.

    Numbers are written with `repr` (shortest exact float64 round trip) and strings are quoted, so a
    cell id such as ``#3`` is not mistaken for a comment. `sigma_um2` (where any frame gives
    one), the observables' columns and then the extra columns follow the required ones; a cell
    lacking one (or a frame not measured) gets empty strings there.
    """
    extras = curveset.extra_columns
    observables = curveset.observables
    sigma_column = (SIGMA_COLUMN,) if curveset.has_sigma else ()
    with open(os.fspath(path), "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, quoting=csv.QUOTE_NONNUMERIC)
        writer.writerow(REQUIRED_COLUMNS + sigma_column + tuple(OBSERVABLE_COLUMNS[n] for n in observables) + extras)
        for c in curveset.curves:
            for j in range(c.t.size):
                measured = [c.observed[n][j] if n in c.observed else math.nan for n in observables]
                sigma = [c.sigma[j] if c.sigma is not None else math.nan] if sigma_column else []
                writer.writerow(
                    [c.cell_id, c.density, float(c.t[j]), float(c.area[j])]
                    + [float(v) if math.isfinite(v) else "" for v in sigma + measured]
                    + [c.extra[n][j] if n in c.extra else "" for n in extras]
                )
