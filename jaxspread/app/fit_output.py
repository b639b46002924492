"""The files of a fit: fit.json (`save_fit`, its one writer) and the posterior's folder
(`save_posterior`). The inference layer returns the results; these write them, through
`jaxspread.app.output.write_json` (standard JSON, null for NaN, group-readable files).
"""

import os

from . import fit_plots, output

__all__ = ["save_fit", "save_posterior"]


def save_fit(result, path, extra=None):
    """Write fit.json: `FitResult.to_json`, then the entries of the mapping `extra` (the command
    line's model, data file, seed, error models and provenance), to `path`."""
    output.write_json(path, {**result.to_json(), **(extra or {})})


def save_posterior(result, folder, extra=None):
    """Write posterior.nc (ArviZ NetCDF), summary.json (`PosteriorResult.to_json`, and the entries
    of the mapping `extra`: the command line's provenance), trace.png and pair.png
    (`fit_plots.plot_posterior`) into `folder`; returns {what: path}."""
    os.makedirs(folder, exist_ok=True)
    paths = {k: os.path.join(folder, f) for k, f in
             (("netcdf", "posterior.nc"), ("summary", "summary.json"), ("trace", "trace.png"),
              ("pair", "pair.png"))}
    result.inference_data.to_netcdf(paths["netcdf"])
    output.write_json(paths["summary"], {**result.to_json(), **(extra or {})})
    fit_plots.plot_posterior(result, paths["trace"], paths["pair"])
    return paths
