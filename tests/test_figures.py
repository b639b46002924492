"""Figures fit for a paper (issue 28): `--format png|pdf|svg` and `--dpi` on `simulate`, `fit` and
`demo`, each file really of its type and listed in summary.json / fit.json; the fit figure's title
with the profile intervals and a mark where the fit did not converge; units on the profiles' axes;
the shapes drawn as smooth meridians at r ≥ 0.

`simulate` runs in a subprocess at 8 + 4 elements, 5 s (the cheap case of test_cli_simulate.py);
`fit` and `demo` run in-process with the fit replaced by a stub result that carries its own model
curves, so that nothing is simulated (the figures, not the fit, are under test).
"""

import dataclasses
import json
import os
import subprocess
import sys
import types

import numpy as np
import pytest
from PIL import Image

from jaxspread.app import output, plotting
from jaxspread.app.fit_plots import axis_label, fit_title, plot_profiles
from jaxspread.app.main import main
from jaxspread.inference import Curve, CurveSet, write_curves

MAGIC = {"png": lambda head: head.startswith(b"\x89PNG\r\n\x1a\n"), "pdf": lambda head: head.startswith(b"%PDF"),
         "svg": lambda head: b"<svg" in head}
SIMULATE_FIGURES = ("area", "tension_protrusion", "shapes")
TINY = ["--model", "protrusive", "--n-free", "8", "--n-disk", "4", "--n-save", "21", "--t-end", "5", "--no-gif"]


def file_type(path):
    """The format of the figure file `path` from its first bytes: png, pdf, svg, or None."""
    head = path.read_bytes()[:4096]
    return next((fmt for fmt, test in MAGIC.items() if test(head)), None)


def _simulate(out, *extra):
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "TF_CPP_MIN_LOG_LEVEL": "3"}
    proc = subprocess.run([sys.executable, "-m", "jaxspread", "simulate", *TINY, "--out", str(out), "--quiet", *extra],
                          capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((out / "summary.json").read_text())


def test_figure_file_names_every_format_and_output_files_knows_them():
    assert output.figure_file("fit", "pdf") == "fit.pdf"
    assert output.figure_file("posterior/trace", "svg") == "posterior/trace.svg"
    for name in output.FIGURES:
        for fmt in output.FIGURE_FORMATS:
            assert output.figure_file(name, fmt) in output.OUTPUT_FILES  # `claim_out_dir` removes them
    with pytest.raises(ValueError, match="format"):
        output.figure_file("fit", "jpg")
    with pytest.raises(ValueError, match="figure"):
        output.figure_file("nope", "png")


def test_simulate_format_svg_writes_svg_figures_and_no_png(tmp_path):
    summary = _simulate(tmp_path, "--format", "svg")
    for name in SIMULATE_FIGURES:
        path = tmp_path / f"{name}.svg"
        assert file_type(path) == "svg", name
        assert 1_000 < path.stat().st_size < 2_000_000, name  # a real figure, not a raster dump
    assert not list(tmp_path.glob("*.png"))
    assert sorted(summary["files"]) == sorted(p.name for p in tmp_path.iterdir())


def test_simulate_dpi_sets_the_pixel_size_and_the_default_is_unchanged(tmp_path):
    _simulate(tmp_path / "default")
    _simulate(tmp_path / "dpi", "--dpi", "55")
    for name in SIMULATE_FIGURES:
        default, low = (Image.open(tmp_path / folder / f"{name}.png").size for folder in ("default", "dpi"))
        assert file_type(tmp_path / "dpi" / f"{name}.png") == "png"
        # Constrained layout may trim the figure by a pixel or two; the size scales with the dpi.
        assert low[0] == pytest.approx(default[0] * 55 / plotting.DPI, abs=3), name
        assert low[1] == pytest.approx(default[1] * 55 / plotting.DPI, abs=3), name


def test_simulate_refuses_a_bad_format_or_dpi(tmp_path, capsys):
    for extra in (["--format", "jpg"], ["--dpi", "0"]):
        with pytest.raises(SystemExit) as stop:
            main(["simulate", *TINY, "--out", str(tmp_path / "o"), *extra])
        assert stop.value.code == 2
    assert not (tmp_path / "o").exists()


# --- fit and demo, with a stub fit ---------------------------------------------------------------

def _curve(density=1000.0, cell="cell_1"):
    t = np.arange(0.0, 40.0, 2.0)
    return Curve(cell, density, t, 60.0 * (1.0 - np.exp(-np.maximum(t - 6.0, 0.0) / 15.0)) + 0.05)


def stub_fit(problem, outcome="converged", **_):
    """A `FitResult` of `problem` at its start: random residuals and Jacobian, a model curve per
    density of its own (nothing simulated), one polished start, and a profile of each free
    parameter with its 95 % interval."""
    from jaxspread.inference.fitter import _result

    x = np.asarray(problem.pack(problem.start, [0.0] * problem.n_curves))
    n = problem.data_mask().size
    r = np.random.default_rng(1).standard_normal(n)
    info = {"residuals": r, "jacobian": np.random.default_rng(0).standard_normal((n, x.size)),
            "history": [0.5 * r @ r], "iterations": 1, "converged": outcome == "converged", "outcome": outcome,
            "message": "converged" if outcome == "converged" else "no step lowers the loss"}
    result = _result(problem, x, info, "stub", 100, 0.0)
    t = np.linspace(-10.0, 40.0, 51)
    curves = np.stack([60.0 * (1.0 - np.exp(-np.maximum(t, 0.0) / 15.0))] * len(problem.densities))
    values = result.values
    profiles = {n: {"values": [0.5 * v, v, 2.0 * v], "delta_chi2": [5.0, 0.0, 5.0], "open": [False, False]}
                for n, v in values.items()}
    return dataclasses.replace(
        result, model_time=t, model_curves=curves, starts=[{"values": values, "loss": result.loss}],
        optima=[{"values": values, "loss": result.loss, "outcome": outcome, "iterations": 1}],
        intervals={n: (0.7 * v, 1.4 * v) for n, v in values.items()},
        intervals_open={n: (False, False) for n in values}, interval_ends={n: ("closed", "closed") for n in values},
        profiles=profiles)


@pytest.fixture
def stubbed(monkeypatch):
    import jaxspread.inference.fitter

    monkeypatch.setattr(jaxspread.inference.fitter, "fit", stub_fit)


@pytest.fixture
def data(tmp_path):
    path = tmp_path / "data.csv"
    write_curves(path, CurveSet((_curve(),)))
    return path


def _fit(data, out, *extra):
    return main(["fit", str(data), "--model", "protrusive", "--free", "s0", "--n-free", "8", "--out", str(out),
                 "--quiet", *extra])


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_fit_format_writes_its_figures_in_that_format_and_lists_them(fmt, data, tmp_path, stubbed):
    out = tmp_path / "o"
    assert _fit(data, out, "--format", fmt, "--json") == 0
    for name in ("fit", "waterfall", "profiles"):
        path = out / f"{name}.{fmt}"
        assert file_type(path) == fmt, name
        assert 1_000 < path.stat().st_size < 2_000_000, name
    assert not list(out.glob("*.png"))
    files = sorted(p.name for p in out.iterdir())
    assert f"fit.{fmt}" in files and set(files) <= set(output.OUTPUT_FILES)


def test_fit_dpi_scales_the_png_and_overwrite_removes_the_other_formats(data, tmp_path, stubbed):
    out = tmp_path / "o"
    assert _fit(data, out, "--format", "svg") == 0
    assert _fit(data, out, "--dpi", "220", "--overwrite") == 0
    assert not list(out.glob("*.svg"))  # an earlier run's figures in another format are outputs too
    assert file_type(out / "fit.png") == "png"
    assert _fit(data, tmp_path / "plain") == 0
    wide, plain = Image.open(out / "fit.png").size, Image.open(tmp_path / "plain" / "fit.png").size
    assert wide[0] == pytest.approx(2 * plain[0], abs=4) and wide[1] == pytest.approx(2 * plain[1], abs=4)


def test_demo_format_pdf_writes_pdf_figures_and_lists_them(tmp_path, stubbed, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--format", "pdf", "--quiet", "--json", "--no-intervals"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for name in ("summary", "fit", "waterfall", "profiles"):
        assert file_type(out / f"{name}.pdf") == "pdf", name
        assert f"{name}.pdf" in summary["files"]
    assert not list(out.glob("*.png"))
    written = {p.name for p in out.iterdir()}  # the stub fit writes no fit_state.json
    assert written <= set(summary["files"]) and set(summary["files"]) - written == {"fit_state.json"}


def test_fit_title_shows_the_profile_intervals_and_marks_a_fit_that_did_not_converge(data, tmp_path):
    from jaxspread.app.fit_cli import build_problem
    from jaxspread.app.main import build_parser
    from jaxspread.inference import load_curves

    args = build_parser().parse_args(["fit", str(data), "--model", "protrusive", "--free", "s0,t0", "--n-free", "8",
                                      "--out", str(tmp_path / "o")])
    problem = build_problem(args, load_curves(data))
    result = stub_fit(problem)
    title = fit_title(problem, result)
    lo, hi = result.intervals["s0"]
    assert f"s0 = {result.values['s0']:.4g} µm [{lo:.4g}, {hi:.4g}]" in title and "t0 = " in title
    assert "±" not in title and "NOT CONVERGED" not in title  # the profiles, not the Gauss–Newton errors
    stalled = fit_title(problem, stub_fit(problem, outcome="stalled"))
    assert stalled.startswith("NOT CONVERGED (stalled): no step lowers the loss")
    bare = fit_title(problem, dataclasses.replace(result, intervals={}))
    assert "(no profile interval)" in bare and "[" not in bare


def test_profile_axes_carry_units(tmp_path, monkeypatch):
    labels = []
    from matplotlib.axes import Axes

    original = Axes.set_xlabel
    monkeypatch.setattr(Axes, "set_xlabel", lambda ax, text, *a, **k: labels.append(text) or original(ax, text))
    result = types.SimpleNamespace(
        profiles={"s0": {"values": [0.2, 0.4, 0.8], "delta_chi2": [5, 0, 5]},
                  "s0*sigma_prot_max": {"values": [10, 20, 40], "delta_chi2": [5, 0, 5]}},
        intervals={"s0": (0.3, 0.6)}, combinations={"s0*sigma_prot_max": {"interval": (15, 30), "unit": "mN/m"}})
    plot_profiles(result, tmp_path / "profiles.svg")
    assert labels == ["s0 (µm)", "s0*sigma_prot_max (mN/m)"]
    assert file_type(tmp_path / "profiles.svg") == "svg"
    assert axis_label("receptor_sharpness") == "receptor_sharpness" and axis_label("t0") == "t0 (s)"


def test_shapes_are_smooth_meridians_at_non_negative_r():
    theta = np.linspace(0.0, np.pi, 9)  # a coarse sphere of radius 4 on the substrate, pole first
    r, z = 4.0 * np.sin(theta), 4.0 * (1.0 + np.cos(theta))
    rs, zs = plotting.smooth_meridian(r, z, points=10)
    assert rs.min() >= 0.0 and rs.size == 10 * (r.size - 1) + 1
    np.testing.assert_allclose(rs[::10], r, atol=1e-12)  # through the nodes
    np.testing.assert_allclose(zs[::10], z, atol=1e-12)
    # Between the nodes it lies near the circle: within a third of the chords' (the polygon's)
    # largest distance from it (Akima: 0.019 µm against 0.077 µm at 9 nodes).
    chord_gap = 4.0 * (1.0 - np.cos(np.pi / 16))
    assert np.max(np.abs(np.hypot(rs, zs - 4.0) - 4.0)) < chord_gap / 3
