"""`jaxspread.app.console`: progress to stderr (not with quiet), results to stdout (stderr with json),
errors to stderr, all of it into the run's log, the JSON document alone on stdout."""

import io
import sys

import pytest

from jaxspread.app.console import Console


def _run(quiet=False, as_json=False, log=None):
    out, err = io.StringIO(), io.StringIO()
    console = Console(quiet=quiet, json=as_json, stdout=out, stderr=err)
    with console.capture():
        print("step 1")  # the library's progress: a plain print
        if log is not None:
            console.open_log(log)
        print("step 2")
        console.result("table", "wrote x")
        print("jaxspread fit: error: bad", file=sys.stderr)
        console.document({"loss": float("nan")})
    return out.getvalue(), err.getvalue()


@pytest.mark.parametrize("quiet, as_json, stdout, stderr", [
    (False, False, "table\nwrote x\n", "step 1\nstep 2\njaxspread fit: error: bad\n"),
    (True, False, "table\nwrote x\n", "jaxspread fit: error: bad\n"),
    (False, True, '{\n  "loss": null\n}\n', "step 1\nstep 2\ntable\nwrote x\njaxspread fit: error: bad\n"),
    (True, True, '{\n  "loss": null\n}\n', "jaxspread fit: error: bad\n"),
])
def test_where_the_lines_go(quiet, as_json, stdout, stderr, tmp_path):
    log = tmp_path / "run.log"
    assert _run(quiet, as_json, log) == (stdout, stderr)
    # The log has every line, those before it was opened first; never the JSON document.
    assert log.read_text() == "step 1\nstep 2\ntable\nwrote x\njaxspread fit: error: bad\n"


def test_the_streams_are_restored_and_a_dropped_log_is_gone(tmp_path):
    before = sys.stdout, sys.stderr
    console = Console(stdout=io.StringIO(), stderr=io.StringIO())
    with console.capture():
        console.open_log(tmp_path / "run.log")
        print("compiling…")
        console.drop_log()
    assert (sys.stdout, sys.stderr) == before
    assert not (tmp_path / "run.log").exists()


def test_a_resumed_run_appends_to_its_log(tmp_path):
    log = tmp_path / "run.log"
    log.write_text("first run\n")
    console = Console(stdout=io.StringIO(), stderr=io.StringIO())
    with console.capture():
        console.open_log(log, append=True)
        print("resuming")
    assert log.read_text() == "first run\nresuming\n"
