"""`jaxspread.output`: the one JSON writer (no NaN tokens, group-readable files) and `--out` folders."""

import json
import os

import numpy as np
import pytest

from jaxspread import output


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


def test_fit_result_save_goes_through_the_same_writer(tmp_path, umask_022, monkeypatch):
    from fitting.fitter import FitResult

    monkeypatch.setattr(FitResult, "to_json", lambda self: {"loss": float("nan"), "aic": np.inf})
    FitResult.__new__(FitResult).save(tmp_path / "fit.json")
    assert json.loads((tmp_path / "fit.json").read_text()) == {"loss": None, "aic": None}
    assert (tmp_path / "fit.json").stat().st_mode & 0o777 == 0o644
