"""The files of a fit: fit.json (`save_fit`, its one writer) and the posterior's folder
(`save_posterior`). The inference layer returns the results; these write them, through
`jaxspread.app.output.write_json` (standard JSON, null for NaN, group-readable files).
"""

import os

from . import fit_plots, output

__all__ = ["posterior_files", "save_fit", "save_posterior", "save_pypesto"]


def save_fit(result, path, extra=None):
    """Write fit.json: `FitResult.to_json`, then the entries of the mapping `extra` (the command
    line's model, data file, seed, error models and provenance), to `path`."""
    output.write_json(path, {**result.to_json(), **(extra or {})})


def posterior_files(fmt=output.FIGURE_FORMATS[0]):
    """{what: file name} of the files `save_posterior` writes in its folder, the figures in the
    format `fmt` (`output.figure_file`): netcdf, summary, trace, pair."""
    return {"netcdf": "posterior.nc", "summary": "summary.json",
            **{what: os.path.basename(output.figure_file(f"posterior/{what}", fmt)) for what in ("trace", "pair")}}


def save_posterior(result, folder, extra=None, fmt=output.FIGURE_FORMATS[0], dpi=None):
    """Write posterior.nc (ArviZ NetCDF), summary.json (`PosteriorResult.to_json`, and the entries
    of the mapping `extra`: the command line's provenance), trace and pair figures
    (`fit_plots.plot_posterior`, in the format `fmt` at `dpi` dots per inch, None: its own) into
    `folder` (created if needed); returns {what: path} (`posterior_files`)."""
    os.makedirs(folder, exist_ok=True)
    paths = {what: os.path.join(folder, name) for what, name in posterior_files(fmt).items()}
    result.inference_data.to_netcdf(paths["netcdf"])
    output.write_json(paths["summary"], {**result.to_json(), **(extra or {})})
    fit_plots.plot_posterior(result, paths["trace"], paths["pair"], dpi=dpi)
    return paths


def save_pypesto(result, path):
    """Write the pyPESTO `Result` `result` to the HDF5 file `path` (replacing a file there) with
    pyPESTO's own store, `pypesto.store.write_result`: the problem's bounds, names and scales (not
    its objective, which cannot be stored), every start's optimum (x in fit units, fval = ½‖r‖²),
    and the profiles and samples where the result has them. Read it back with
    `pypesto.store.read_result(path, optimize=True, profile=True)`.

    **Returns:** the path, a `pathlib.Path`.
    """
    import pathlib

    try:
        import pypesto.store
    except ImportError as e:
        raise ImportError("saving a pyPESTO result needs pyPESTO: pip install -e '.[pypesto]'") from e
    path = pathlib.Path(path)
    if path.exists():
        path.unlink()  # pyPESTO's writers add groups to an existing file: start from an empty one
    pypesto.store.write_result(result, str(path), overwrite=True)
    return path
