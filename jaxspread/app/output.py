"""File output shared by the commands, the fit's files (`fit_output`) and the benchmarks: folders, CSV, NPZ, JSON.

`prepare_out_dir` is called after the options are checked and before any computing, so that a
folder that cannot be written to is reported at once (naming the option) rather than after
minutes of work; `remove_if_empty` takes back a folder it created when the run then fails
before writing anything. `claim_out_dir` then keeps the outputs of an earlier run from mixing
with the new ones (`--overwrite`).

Every JSON file and document goes through `dumps` (`write_json` uses it): standard JSON only,
with null where a number is NaN or infinite, written with the permissions of an ordinary new
file (the umask's, typically readable by the group) rather than a temporary file's 0600.
"""

import json
import math
import os
import pathlib
import secrets
import tempfile

import numpy as np


class OutputError(ValueError):
    """An output folder that cannot be created or written to; the message names the option."""


# The formats `--format` offers for the figures (the GIF stays a GIF), the first the default.
FIGURE_FORMATS = ("png", "pdf", "svg")

# Every figure a `jaxspread` command draws, by name: `figure_file` gives its file in a format.
FIGURES = (
    "area", "tension_protrusion", "shapes",  # simulate
    "fit", "waterfall", "profiles", "population", "summary",  # fit and demo
    "posterior/trace", "posterior/pair",  # --posterior
)


def figure_file(name, fmt=FIGURE_FORMATS[0]):
    """The file (relative to the output folder) of the figure `name` (one of `FIGURES`, such as
    "fit" or "posterior/trace") drawn in the format `fmt` (one of `FIGURE_FORMATS`): "fit.pdf".
    Raises `ValueError` for another name or format."""
    if name not in FIGURES:
        raise ValueError(f"unknown figure {name!r}; one of {', '.join(FIGURES)}")
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"unknown figure format {fmt!r}; one of {', '.join(FIGURE_FORMATS)}")
    return f"{name}.{fmt}"


# Every file a `jaxspread` command (simulate, fit, demo) writes into its output folder, each
# figure in every format: what `claim_out_dir` looks for, and the only files it removes.
OUTPUT_FILES = (
    "trajectory.csv", "shapes.npz", "summary.json", "spreading.gif",  # simulate
    "fit.json", "fit_state.json", "population.json",  # fit and demo
    "posterior/posterior.nc", "posterior/summary.json",  # --posterior
    "petab/problem.yaml", "petab/conditions.tsv", "petab/measurements.tsv", "petab/observables.tsv",
    "petab/parameters.tsv", "petab/README.md",  # fit --petab
    "run.log",  # every command
    *(figure_file(name, fmt) for name in FIGURES for fmt in FIGURE_FORMATS),
)


def prepare_out_dir(path, option="--out"):
    """Create the folder `path` if needed and check that a file can be written in it.

    **Returns:** `(folder, created)`: the folder as a `pathlib.Path`, and the top-most folder this
    call created (None if `path` existed), for `remove_if_empty`. Raises `OutputError`
    ("`option` PATH: why") if `path` is a file, cannot be created or is not writable.
    """
    out = pathlib.Path(path)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{option} {out}: exists and is not a directory")
    created = None
    if not out.exists():
        created = out
        while not created.parent.exists():
            created = created.parent
        try:
            out.mkdir(parents=True)
        except OSError as error:
            raise OutputError(f"{option} {out}: cannot create the directory ({error.strerror})") from None
    try:
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as error:
        remove_if_empty(created)
        raise OutputError(f"{option} {out}: cannot write to the directory ({error.strerror})") from None
    return out, created


def earlier_outputs(out):
    """The `OUTPUT_FILES` that are files in the folder `out`, in that order."""
    return [name for name in OUTPUT_FILES if (pathlib.Path(out) / name).is_file()]


def claim_out_dir(out, overwrite, option="--out", hint=""):
    """Make sure no output of an earlier run in the folder `out` mixes with this run's.

    Without `overwrite`, raises `OutputError` (naming --overwrite; `hint` is appended) if `out`
    holds any `OUTPUT_FILES`: a run replaces only the files it writes, so, for example, the
    profiles.png of an earlier fit would stay beside a new fit run with --no-intervals. With
    `overwrite`, removes them (and their folders, such as posterior/, where then empty).
    Other files are never touched.
    """
    out = pathlib.Path(out)
    found = earlier_outputs(out)
    if found and not overwrite:
        shown = ", ".join(found[:4]) + (f" and {len(found) - 4} more" if len(found) > 4 else "")
        raise OutputError(f"{option} {out} holds the outputs of an earlier run ({shown}); pass --overwrite to "
                          f"replace them{hint}, or choose another {option}")
    for name in found:
        (out / name).unlink()
    for folder in sorted({(out / name).parent for name in found} - {out}, key=lambda p: -len(p.parts)):
        try:
            folder.rmdir()
        except OSError:  # holds other files
            pass


def remove_if_empty(created):
    """Remove the folders `prepare_out_dir` created (`created` and below) if they hold no file."""
    if created is None:
        return
    for folder in sorted(pathlib.Path(created).glob("**/"), key=lambda p: -len(p.parts)):
        try:
            folder.rmdir()
        except OSError:
            return


def write_csv(path, columns):
    """Write `columns`, a sequence of (name, 1-D values), as CSV with a header (10 significant
    digits; NaN for missing values)."""
    names = [name for name, _ in columns]
    n = len(columns[0][1]) if columns else 0
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for i in range(n):
            fh.write(",".join(f"{values[i]:.10g}" for _, values in columns) + "\n")


def write_npz(path, **arrays):
    """Write numpy arrays to an uncompressed `.npz` file."""
    np.savez(path, **{k: np.asarray(v) for k, v in arrays.items()})


def json_ready(value):
    """`value` as plain JSON data: numpy arrays and scalars become lists and Python numbers,
    tuples become lists, and every NaN or infinite float becomes None (null).

    JSON has no NaN or Infinity; Python's `json` writes them as bare tokens that strict readers
    (jq, JavaScript's `JSON.parse`, most other languages) reject. Where a writer knows why a
    number is missing it says so in a field beside it; this function only removes the token.
    Mappings keep their keys; anything else is returned unchanged (`json` rejects what it
    cannot write).
    """
    if isinstance(value, dict):
        return {key: json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(item) for item in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return json_ready(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(payload):
    """`payload` as indented UTF-8 JSON text, through `json_ready` (never a NaN or Infinity token)."""
    return json.dumps(json_ready(payload), indent=2, ensure_ascii=False, allow_nan=False)


def write_json(path, payload):
    """Write `payload` as `dumps` JSON, atomically: the text goes to a new file in the same folder,
    which is then renamed over `path`, so a partial file never replaces a good one.

    The new file is created with mode 0666 less the umask, as `open` would create it (a
    `tempfile.mkstemp` file is 0600: readable by its owner only).
    """
    path = pathlib.Path(path)
    text = dumps(payload)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
