"""`jaxspread.app.output`: the one JSON writer (no NaN tokens, group-readable files) and `--out` folders."""

import json
import os

import numpy as np
import pytest

from jaxspread.app import output


def test_json_ready_writes_null_for_every_non_finite_number():
    payload = {"a": float("nan"), "b": [1.0, float("inf"), -np.inf], "c": np.array([np.nan, 2.0]),
               "d": np.float64("nan"), "e": (np.int64(3), np.float32(0.5)), "f": {"g": np.bool_(True)}}
    text = output.dumps(payload)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": [None, 2.0], "d": None,
                                "e": [3, 0.5], "f": {"g": True}}


@pytest.fixture
def umask_022():
    previous = os.umask(0o022)
    yield
    os.umask(previous)


def test_write_json_is_atomic_and_readable_by_the_group(tmp_path, umask_022):
    path = tmp_path / "x.json"
    output.write_json(path, {"loss": float("inf")})
    assert json.loads(path.read_text()) == {"loss": None}
    assert path.stat().st_mode & 0o777 == 0o644  # as `open` makes it, not mkstemp's 0600
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]  # no temporary file left


def test_fit_json_goes_through_the_same_writer(tmp_path, umask_022, monkeypatch):
    from jaxspread.app.fit_output import save_fit
    from jaxspread.inference.fitter import FitResult

    monkeypatch.setattr(FitResult, "to_json", lambda self: {"loss": float("nan"), "aic": np.inf})
    save_fit(FitResult.__new__(FitResult), tmp_path / "fit.json")
    assert json.loads((tmp_path / "fit.json").read_text()) == {"loss": None, "aic": None}
    assert (tmp_path / "fit.json").stat().st_mode & 0o777 == 0o644


def _touch(folder, *names):
    for name in names:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("old")


def test_claim_refuses_earlier_outputs_without_overwrite(tmp_path):
    _touch(tmp_path, "fit.json", "run.log", "notes.txt")
    with pytest.raises(output.OutputError, match=r"--out .* holds the outputs of an earlier run \(fit.json, run.log\); "
                                                 r"pass --overwrite to replace them, or choose another --out"):
        output.claim_out_dir(tmp_path, overwrite=False)
    output.claim_out_dir(tmp_path / "nothing_there", overwrite=False)  # other files only, or none: fine
    (tmp_path / "b").mkdir()
    _touch(tmp_path / "b", "notes.txt", "data.csv")
    output.claim_out_dir(tmp_path / "b", overwrite=False)


def test_overwrite_removes_the_outputs_and_nothing_else(tmp_path):
    _touch(tmp_path, "fit.json", "profiles.png", "fit_state.json", "posterior/summary.json", "notes.txt",
           "other/fit.json")
    (tmp_path / "b").mkdir()
    _touch(tmp_path / "b", "posterior/summary.json", "posterior/mine.txt")
    output.claim_out_dir(tmp_path, overwrite=True)
    output.claim_out_dir(tmp_path / "b", overwrite=True)
    left = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert left == ["b/posterior/mine.txt", "notes.txt", "other/fit.json"]
    assert not (tmp_path / "posterior").exists()
