"""Provenance of a command's output files: what made them, from what, when.

`record` is the `provenance` entry of summary.json, fit.json, population.json and
posterior/summary.json: the package version (and Python's and JAX's), the full command line,
the data file's SHA-256, the model and the numerical configuration as the run used them, and
the start of the run and the end of the file, in ISO 8601 UTC, so that a result can be traced
to its inputs and rerun.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import importlib.metadata
import platform
import shlex

import equinox as eqx
import jax


def version():
    """The installed jaxspread's version."""
    try:
        return importlib.metadata.version("jaxspread")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def utc_now():
    """The time now in ISO 8601, UTC, to the millisecond (e.g. 2025-01-31T12:00:00.000+00:00)."""
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds")


def sha256(path):
    """The SHA-256 of the file `path`, as hexadecimal."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _plain(value):
    """`value` if JSON holds it as it is, else its one-line equinox representation."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return eqx.tree_pformat(value, width=10_000)


def describe(module):
    """{field: value} of a dataclass or `eqx.Module` (a `Config`), values made plain (`_plain`)."""
    return {f.name: _plain(getattr(module, f.name)) for f in dataclasses.fields(module)}


def record(command, started, model, config, data=None):
    """The provenance entry (module docstring).

    **Arguments:** `command`: the command line as a list (program name first); `started`: the
    run's start (`utc_now`); `model`: the `jaxspread.Model` run; `config`: its `Config`; `data`:
    the data file, or None. The end time is now: call this when the file is written.
    """
    entry = {
        "jaxspread_version": version(),
        "python_version": platform.python_version(),
        "jax_version": jax.__version__,
        "command": shlex.join(command),
        "model": {"name": model.name, "definition": _plain(model)},
        "config": describe(config),
        "started_utc": started,
        "finished_utc": utc_now(),
    }
    if data is not None:
        entry["data"] = {"path": str(data), "sha256": sha256(data)}
    return entry
