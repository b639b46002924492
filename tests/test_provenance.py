"""`jaxspread.app.provenance`: version, command, data SHA-256, model, config and UTC times of a run."""

import datetime
import hashlib
import importlib.metadata
import json
import pathlib

import jax
import numpy as np

from jaxspread import Config, get_model
from jaxspread.app.provenance import record, utc_now


def test_record_names_what_made_the_file(tmp_path):
    data = tmp_path / "my data.csv"
    data.write_bytes(b"cell_id,time_s\na,1\n")
    started = utc_now()
    entry = record(["jaxspread", "fit", str(data), "--set", "s0=0.5"], started,
                   get_model("protrusive", eq11="reference"), Config(n_free=12, n_disk=6), data=data)
    assert entry["jaxspread_version"] == importlib.metadata.version("jaxspread")
    assert entry["jax_version"] == jax.__version__
    assert entry["command"] == f"jaxspread fit '{data}' --set s0=0.5"  # quoted as a shell needs it
    assert entry["data"] == {"path": str(data), "sha256": hashlib.sha256(data.read_bytes()).hexdigest()}
    assert entry["model"]["name"] == "protrusive" and "eq11='reference'" in entry["model"]["definition"]
    assert entry["config"]["n_free"] == 12 and entry["config"]["step"] == "SemiImplicit()"
    start, end = (datetime.datetime.fromisoformat(entry[k]) for k in ("started_utc", "finished_utc"))
    assert start.utcoffset() == datetime.timedelta(0) and start <= end


def test_no_data_no_data_entry():
    assert "data" not in record(["jaxspread", "simulate"], utc_now(), get_model("brownian"), Config())


def test_posterior_summary_json_takes_the_provenance_and_writes_null_for_nan(tmp_path, monkeypatch):
    import jaxspread.inference.posterior as posterior
    from jaxspread.app import fit_output, fit_plots

    class InferenceData:
        def to_netcdf(self, path):
            open(path, "wb").close()

    monkeypatch.setattr(fit_plots, "plot_posterior", lambda result, trace, pair, **_: None)
    summary = {"s0": {"q2.5": 0.1, "q97.5": 0.2, "r_hat": float("nan"), "ess_bulk": 5.0}}
    result = posterior.PosteriorResult(
        names=("s0",), cells=("c",), x=np.zeros((1, 2, 2)), inference_data=InferenceData(), summary=summary,
        step_size=0.1, inverse_mass_matrix=np.eye(2), divergences=0, failures={}, gradients=4, batches=2,
        wall_time=1.0, warmup_time=0.5, max_steps=10)
    paths = fit_output.save_posterior(result, tmp_path, extra={"provenance": {"command": "jaxspread fit d.csv --posterior"}})
    saved = json.loads(pathlib.Path(paths["summary"]).read_text())
    assert saved["provenance"] == {"command": "jaxspread fit d.csv --posterior"}
    assert saved["summary"]["s0"]["r_hat"] is None and saved["settings"]["seed"] == 0
