"""`jaxspread fit` as a command: every bad option, data file or state is one line (exit 2) found
before the output folder is created, and Ctrl-C keeps a state that `--resume` accepts (exit 130).

The data are one made-up curve (the checks concern the command, not the fit); only the Ctrl-C
test compiles, at 8 + 4 elements, in a subprocess.
"""

import hashlib
import json
import os
import signal
import subprocess
import sys
import types

import numpy as np
import pytest

from jaxspread.inference import Curve, CurveSet, write_curves
from jaxspread.app.fit_cli import STATE_FILE, SUMMARY_KEYS, load_state
from jaxspread.app import output
from jaxspread.app.main import build_parser, main


def interactive_sigint():
    """In the child: SIGINT as in a terminal. A shell starts background jobs with SIGINT ignored,
    and Python then keeps ignoring it; a user's Ctrl-C reaches a foreground command."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _curve(density):
    t = np.arange(0.0, 40.0, 2.0)
    return Curve("cell_1", density, t, 60.0 * (1.0 - np.exp(-np.maximum(t - 6.0, 0.0) / 15.0)) + 0.05)


@pytest.fixture
def data(tmp_path):
    path = tmp_path / "data.csv"
    write_curves(path, CurveSet((_curve(1000.0),)))
    return path


def _fit_argv(data, out, *extra, model="protrusive"):
    return ["fit", str(data), "--model", model, "--free", "s0", "--n-free", "8", "--out", str(out), *extra]


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jaxspread fit: error: "), err
    return lines[0]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--free", "bogus"], "unknown parameter 'bogus'"),
        (["--set", "s0=-1"], "parameter s0 = -1.0 is outside its allowed range"),
        (["--bounds", "s0=1"], "--bounds 's0=1': expected name=A:B"),
        (["--bond-width", "0.1"], "--bond-width applies to the discrete models"),
        (["--adhesion", "energy"], "--adhesion applies to the models with continuum adhesion"),
        (["--resume"], "--resume: no "),
    ],
)
def test_option_errors_leave_no_output_folder(extra, message, data, tmp_path, capsys):
    out = tmp_path / "new" / "out"
    assert main(_fit_argv(data, out, *extra)) == 2
    assert message in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("density", [1e6, 30000.0])
def test_densities_outside_the_models_range_are_rejected_up_front(density, tmp_path, capsys):
    path = tmp_path / "data.csv"
    write_curves(path, CurveSet((_curve(density),)))
    assert main(_fit_argv(path, tmp_path / "o", model="discrete")) == 2
    line = _one_line(capsys.readouterr().err)
    assert str(path) in line and "outside the discrete model's range (0, 25000]" in line
    assert not (tmp_path / "o").exists()


def test_zero_density_is_rejected_for_the_discrete_model(tmp_path, capsys):
    path = tmp_path / "data.csv"
    write_curves(path, CurveSet((_curve(0.0),)))
    assert main(_fit_argv(path, tmp_path / "o", model="discrete")) == 2
    assert "(0, 25000]" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("out, message", [("/proc", "cannot write to the directory"),
                                          ("/proc/x", "cannot create the directory")])
def test_out_is_checked_before_fitting(out, message, data, capsys):
    assert main(_fit_argv(data, out)) == 2
    assert f"--out {out}: {message}" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("text", ["", "{not json", '{"options": {}}', "[]"])
def test_corrupt_or_empty_state_is_one_line(text, data, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / STATE_FILE).write_text(text)
    assert main(_fit_argv(data, out, "--resume")) == 2
    assert "is not a readable fit state" in _one_line(capsys.readouterr().err)


def test_resume_with_other_options_names_them(data, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    args = build_parser().parse_args(_fit_argv(data, out, "--set", "t0=50"))
    options = {k: getattr(args, k) for k in ("data", "model", "free", "set", "bounds", "prior", "shifts",
                                             "n_free", "bond_width", "solver", "starts", "polish", "seed")}
    (out / STATE_FILE).write_text(json.dumps({"options": options, "state": {"screening": {"x": [], "loss": []}}}))
    assert main(_fit_argv(data, out, "--set", "t0=60", "--shifts", "1", "--resume")) == 2
    line = _one_line(capsys.readouterr().err)
    assert "written with other --set;" in line
    assert main(_fit_argv(data, out, "--free", "t0", "--solver", "optax", "--set", "t0=50", "--resume")) == 2
    assert "written with other --free, --solver;" in _one_line(capsys.readouterr().err)
    assert main(_fit_argv(data, out, "--set", "t0=50", "--seed", "3", "--resume")) == 2
    assert "written with other --seed;" in _one_line(capsys.readouterr().err)


def test_ctrl_c_keeps_the_state_written_before_the_iteration_was_printed(data, tmp_path):
    out = tmp_path / "o"
    argv = _fit_argv(data, out, "--max-iter", "50", "--starts", "4")
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "TF_CPP_MIN_LOG_LEVEL": "3"}
    proc = subprocess.Popen([sys.executable, "-m", "jaxspread", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, preexec_fn=interactive_sigint)
    saved = None
    try:
        for line in proc.stderr:  # the progress
            if line.startswith("  iteration   1"):
                # The state of the iteration just printed is already on disk.
                saved = json.loads((out / STATE_FILE).read_text())
                break
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert saved is not None and saved["state"]["current"]["iteration"] >= 1, stderr[-3000:]
    assert proc.returncode == 130, stderr[-3000:]
    assert stderr.strip().splitlines()[-1] == (f"jaxspread fit: interrupted: the last state is in "
                                               f"{out / STATE_FILE} (continue with --resume)")
    state = load_state(build_parser().parse_args(argv + ["--resume"]), out / STATE_FILE)
    assert len(state["screening"]["x"]) == 4 and state["polished"] == []
    current = state["current"]
    assert current["iteration"] >= 1 and len(current["history"]) == current["iteration"] + 1


def test_error_model_options_and_per_row_sigma(data, tmp_path, capsys):
    from jaxspread.app.fit_cli import build_problem, load_curves

    args = build_parser().parse_args(_fit_argv(data, tmp_path, "--sigma-abs", "0.5", "--sigma-rel", "0.1"))
    problem = build_problem(args, load_curves(data))
    assert (problem.errors.absolute, problem.errors.relative) == (0.5, 0.1)
    default = build_problem(build_parser().parse_args(_fit_argv(data, tmp_path)), load_curves(data)).errors
    assert (default.absolute, default.relative) == (2.0, 0.03)  # ErrorModel's
    with pytest.raises(SystemExit):
        main(_fit_argv(data, tmp_path / "o", "--sigma-abs", "0"))
    assert "--sigma-abs: must be a number in (0, 1000]" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("cell_id,ligand_density_per_um2,time_s,contact_area_um2,sigma_um2\na,300,0,1,0.2\na,300,2,5,-1\n")
    assert main(_fit_argv(bad, tmp_path / "o")) == 2
    assert f"{bad}: row 3: non-positive uncertainty -1.0 in column 'sigma_um2'" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("module", ["blackjax", "arviz"])
def test_a_missing_extra_is_one_line_naming_the_install_before_any_work(module, data, tmp_path, monkeypatch,
                                                                         capsys):
    # `import module` now fails as if it were not installed; the other is a stand-in (a real
    # blackjax import would start JAX's backend in this process).
    for name in ("blackjax", "arviz"):
        monkeypatch.setitem(sys.modules, name, None if name == module else types.ModuleType(name))
    assert main(_fit_argv(data, tmp_path / "o", "--posterior")) == 2
    line = _one_line(capsys.readouterr().err)
    assert line == (f"jaxspread fit: error: --posterior needs the optional packages blackjax and arviz, and {module} "
                    "cannot be imported: pip install 'jaxspread[posterior]'")
    assert not (tmp_path / "o").exists()


def test_earlier_outputs_are_refused_without_overwrite(data, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "fit.json").write_text("{}")
    (out / STATE_FILE).write_text("{}")
    assert main(_fit_argv(data, out)) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"--out {out} holds the outputs of an earlier run (fit.json, {STATE_FILE}); pass --overwrite" in line
    assert "(or --resume to continue the fit)" in line
    assert main(_fit_argv(data, out, "--resume", "--overwrite")) == 2
    assert "--overwrite would remove the fit_state.json that --resume continues from" in _one_line(
        capsys.readouterr().err)
    assert sorted(p.name for p in out.iterdir()) == ["fit.json", STATE_FILE]


class Seen(Exception):
    """Raised by a stand-in to stop the command once it has seen what it was given."""


def test_seed_reaches_the_global_search_and_the_posterior(data, tmp_path, monkeypatch, capsys):
    import jaxspread.app.fit_cli as cli
    import jaxspread.inference.fitter
    import jaxspread.inference.posterior

    seen = {}

    def search_only(problem, search, **_):
        seen["search"] = search.seed
        raise Seen

    def sampler_only(problem, result, settings):
        seen["posterior"] = settings.seed
        raise Seen

    monkeypatch.setattr(jaxspread.inference.fitter, "fit", search_only)
    with pytest.raises(Seen):
        cli.run_fit(build_parser().parse_args(_fit_argv(data, tmp_path, "--seed", "11")), None, None, tmp_path)
    monkeypatch.setattr(jaxspread.inference.posterior, "sample_posterior", sampler_only)
    with pytest.raises(Seen):
        cli.run_posterior(build_parser().parse_args(_fit_argv(data, tmp_path, "--seed", "12")), None, None, tmp_path)
    assert seen == {"search": 11, "posterior": 12}


@pytest.fixture(scope="module")
def json_fit(tmp_path_factory):
    """A short fit (4 starts, 1 iteration, 8 + 4 elements) with --quiet --json, in a subprocess."""
    folder = tmp_path_factory.mktemp("json_fit")
    data = folder / "data.csv"
    write_curves(data, CurveSet((_curve(1000.0),)))
    out = folder / "o"
    argv = _fit_argv(data, out, "--starts", "4", "--polish", "1", "--max-iter", "1", "--no-intervals", "--quiet",
                     "--json", "--seed", "7", "--sigma-abs", "3", "--sigma-rel", "0.05")
    env = {**os.environ, "TF_CPP_MIN_LOG_LEVEL": "3"}
    proc = subprocess.run([sys.executable, "-m", "jaxspread", *argv], capture_output=True, text=True, env=env,
                          timeout=900)
    return proc, out, data


def test_json_is_the_summary_of_fit_json_and_quiet_leaves_stderr_empty(json_fit):
    proc, out, data = json_fit
    assert proc.stderr == ""
    summary = json.loads(proc.stdout)
    assert summary["exit_status"] == proc.returncode and summary["out"] == str(out)
    record = json.loads((out / "fit.json").read_text())
    assert {k: summary[k] for k in SUMMARY_KEYS} == {k: record[k] for k in SUMMARY_KEYS}
    assert record["seed"] == 7
    prov = record["provenance"]
    assert prov["data"]["sha256"] == hashlib.sha256(data.read_bytes()).hexdigest()
    assert prov["command"].startswith(f"jaxspread fit {data} --model protrusive") and prov["command"].endswith("0.05")
    assert prov["model"]["name"] == "protrusive" and prov["config"]["n_free"] == 8
    assert prov["started_utc"] < prov["finished_utc"]
    umask = os.umask(0)
    os.umask(umask)
    for name in ("fit.json", STATE_FILE):  # as open() makes them, not 0600
        assert (out / name).stat().st_mode & 0o777 == 0o666 & ~umask, name
    assert record["error_model"] == {"contact_area": {"absolute": 3.0, "relative": 0.05, "frames_with_own_sigma": 0}}
    assert sorted(summary["files"]) == sorted(p.name for p in out.iterdir())
    assert set(summary["files"]) <= set(output.OUTPUT_FILES)
    log = (out / "run.log").read_text()
    assert "global search: 4 starts" in log and "  iteration   1" in log  # the progress
    assert "parameter" in log and f"wrote {out / 'fit.json'}" in log  # and the results


@pytest.mark.slow
def test_fit_with_observables_random_effects_and_posterior_writes_everything(tmp_path):
    # Two cells at two densities with the optional observables: every stage of `fit` end to end.
    t = np.arange(0.0, 30.0, 2.0)
    rise = 1.0 - np.exp(-np.maximum(t - 4.0, 0.0) / 12.0)
    curves = CurveSet(tuple(
        Curve(f"c{k}", rho, t, 40.0 * (k + 1) * rise + 0.05,
              observed={"cell_area": 227.0 + 5.0 * rise, "cell_height": 8.0 - 1.5 * rise})
        for k, rho in enumerate((300.0, 3000.0))))
    data = tmp_path / "obs.csv"
    write_curves(data, curves)
    out = tmp_path / "o"
    code = main(["fit", str(data), "--model", "protrusive", "--free", "s0,sigma_prot_max", "--n-free", "8",
                 "--out", str(out), "--starts", "1", "--max-iter", "2", "--no-intervals",
                 "--random-effects", "s0", "--posterior", "--posterior-samples", "4", "--chains", "2"])
    assert code in (0, 1, 3)  # the fit's outcome at 2 iterations; the stages must all run
    fit_json = json.loads((out / "fit.json").read_text())
    assert fit_json["n_data"] == 3 * 2 * t.size
    population = json.loads((out / "population.json").read_text())
    assert set(population["cells"]) == {"c0", "c1"} and population["effects"] == ["s0"]
    for name in ("population.png", "posterior/posterior.nc", "posterior/summary.json", "posterior/trace.png",
                 "posterior/pair.png"):
        assert (out / name).stat().st_size > 0, name
