"""The `jaxspread` dispatcher: commands, `--version`, `params`, and one-line argument errors."""

import importlib.metadata
import subprocess
import sys

import pytest

from jaxspread import Params
from jaxspread.app.cli import param_rows
from jaxspread.app.main import main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"jaxspread {importlib.metadata.version('jaxspread')}"


def test_params_table_lists_every_field(capsys):
    assert main(["params"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line for line in lines[1:] if line.strip() and not line.startswith("µ")}
    assert list(rows) == [f.name for f in Params.__dataclass_fields__.values()]
    # name, unit, default, allowed range, meaning: read from jaxspread.physics.params, not restated.
    assert rows["s0"].split()[:4] == ["s0", "µm", "0.8", "(0,"]
    assert "decay length of the protrusion stress" in rows["s0"]
    assert rows["site_shift"].split()[:5] == ["site_shift", "1", "0", "[0,", "1]"]
    for name, unit, default, allowed, meaning in param_rows():
        assert unit and default and allowed and len(meaning) > 8, name


@pytest.mark.parametrize("command", ["simulate", "fit"])
def test_help_of_set_points_to_params(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert "jaxspread params" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize(
    "argv, message",
    [
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        ([], "required: COMMAND"),
        (["simulate", "--model", "protrusive", "--out", "x", "--n-free", "2000"],
         "--n-free: must be an integer in [8, 128]"),
        (["simulate", "--model", "protrusive", "--out", "x", "--t-end", "1e9"],
         "--t-end: must be a number in (0, 10000]"),
        (["simulate", "--model", "protrusive", "--out", "x", "--t-end", "nan"],
         "--t-end: must be a number in (0, 10000]"),
        (["simulate", "--model", "discrete", "--out", "x", "--shifts", "0"], "--shifts: must be an integer in [1, 64]"),
        (["fit", "d.csv", "--model", "discrete", "--out", "x", "--bond-width", "-1"],
         "--bond-width: must be a number in (0, 1]"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_python_dash_m_runs_the_console_script():
    res = subprocess.run([sys.executable, "-m", "jaxspread", "simulate", "--help"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "--model" in res.stdout and "--out DIR" in res.stdout
