"""`jaxspread simulate`: files, CSV columns and units, shifts, the GIF and --no-gif, the seconds in
summary.json, and its robustness as a command.

Runs go through the console script in a subprocess, at 8 + 4 elements, with the session's
persistent compilation cache (conftest), so the runs of one configuration (the protrusive run,
Ctrl-C) compile once; TF_CPP_MIN_LOG_LEVEL=3 silences XLA's log line on loading from that cache,
so stderr holds only what the command prints. Option errors are checked in-process: they fail
before any compiling.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from jaxspread import Status
from jaxspread.app import plotting
from jaxspread.app.cli import CompileClock, failure, union_length
from jaxspread.app.main import main

TINY = ["--n-free", "8", "--n-disk", "4", "--n-save", "21"]
BASE_COLUMNS = ["time_s", "contact_area_um2", "cell_area_um2", "tension_mN_per_m", "protrusion_Pa",
                "contact_radius_um", "volume_um3"]
PLOTS = ["area.png", "tension_protrusion.png", "shapes.png", "spreading.gif"]
FILES = ["trajectory.csv", "shapes.npz", "summary.json", "run.log", *PLOTS]


def interactive_sigint():
    """In the child: SIGINT as in a terminal. A shell starts background jobs with SIGINT ignored,
    and Python then keeps ignoring it; a user's Ctrl-C reaches a foreground command."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    return header, {name: body[:, i] for i, name in enumerate(header)}


@pytest.fixture(scope="module")
def env():
    return {**os.environ, "PYTHONUNBUFFERED": "1", "TF_CPP_MIN_LOG_LEVEL": "3"}


def _command(*argv):
    return [sys.executable, "-m", "jaxspread", "simulate", *argv]


def _run(env, *argv):
    return subprocess.run(_command(*argv), capture_output=True, text=True, env=env, timeout=900)


def _one_error_line(stderr, start):
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(start), stderr[-3000:]
    return lines[0]


def _last_line(stderr, start):
    """The last line on stderr (the error, after the progress lines), which starts with `start`."""
    lines = stderr.strip().splitlines()
    assert lines and lines[-1].startswith(start), stderr[-3000:]
    return lines[-1]


@pytest.fixture(scope="module")
def protrusive_run(env, tmp_path_factory):
    out = tmp_path_factory.mktemp("simulate")
    return _run(env, "--model", "protrusive", *TINY, "--t-end", "5", "--out", str(out)), out


def test_simulate_writes_its_files(protrusive_run):
    proc, out = protrusive_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    # Progress on stderr, results on stdout, both in run.log.
    assert proc.stderr.startswith("jaxspread simulate: model protrusive") and "  step" in proc.stderr
    assert proc.stdout.startswith("done: ") and "  step" not in proc.stdout
    assert (out / "run.log").read_text() == proc.stderr + proc.stdout
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for name in PLOTS[:3]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert (out / "spreading.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == Status.OK and summary["last_time_s"] == pytest.approx(5.0)
    assert f"contact area {summary['last_contact_area_um2']:.2f} µm² at t = 5 s" in proc.stdout
    assert sorted(summary["files"]) == sorted(FILES)


def test_summary_records_its_provenance(protrusive_run):
    _, out = protrusive_run
    summary = json.loads((out / "summary.json").read_text())
    record = summary["provenance"]
    assert record["command"].startswith("jaxspread simulate --model protrusive --n-free 8")
    assert record["model"]["name"] == "protrusive" and record["config"]["n_free"] == 8
    assert record["started_utc"] < record["finished_utc"] and record["finished_utc"].endswith("+00:00")
    assert summary["last_state_reason"] is None  # a reason only where last_time_s is null
    umask = os.umask(0)
    os.umask(umask)
    assert (out / "summary.json").stat().st_mode & 0o777 == 0o666 & ~umask  # as open() makes it, not 0600


def test_summary_splits_the_seconds(protrusive_run):
    _, out = protrusive_run
    summary = json.loads((out / "summary.json").read_text())
    # Compiling includes tracing, so it takes time even when XLA's part comes from the cache.
    assert 0 < summary["compile_s"] < summary["wall_s"]
    assert summary["run_s"] > 0 and summary["output_s"] > 0
    assert summary["compile_s"] + summary["run_s"] == pytest.approx(summary["wall_s"])


def test_quiet_json_and_overwrite(env, protrusive_run, tmp_path):
    # A folder with the outputs of an earlier fit and a file of the user's: --overwrite removes the
    # former only; --quiet leaves stderr empty; --json makes stdout summary.json and nothing else.
    for name in ("fit.json", "profiles.png", "posterior/summary.json", "notes.txt"):
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text("old")
    proc = _run(env, "--model", "protrusive", *TINY, "--t-end", "5", "--out", str(tmp_path), "--overwrite",
                "--quiet", "--json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stderr == ""
    assert json.loads(proc.stdout) == json.loads((tmp_path / "summary.json").read_text())
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(FILES + ["notes.txt"])
    log = (tmp_path / "run.log").read_text()
    assert log.startswith("jaxspread simulate: model protrusive") and "  step" in log and "done: " in log


def test_gif_has_a_frame_per_save_up_to_the_limit(protrusive_run):
    _, out = protrusive_run
    _, data = _read_csv(out / "trajectory.csv")
    with Image.open(out / "spreading.gif") as gif:
        assert gif.n_frames == min(plotting.GIF_FRAMES, len(data["time_s"]))
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    assert first.shape == last.shape and np.any(first != last)  # the cell spreads
    assert np.all(first[0, 0] == 255)  # a white background, not the palette's nearest grey


def _spreading_caps(n, nodes=33):
    """n outlines (pole first) of spherical caps, flattening: contact angle 0.9π down to 0.4π."""
    angle = np.linspace(np.pi * 0.9, np.pi * 0.4, n)[:, None]  # contact angle
    radius = (4 / ((1 - np.cos(angle)) ** 2 * (2 + np.cos(angle)))) ** (1 / 3)
    theta = np.linspace(0, 1, nodes)[None] * angle
    return radius * np.sin(theta), radius * (np.cos(theta) - np.cos(angle))


@pytest.mark.parametrize("n, frames", [(7, plotting.GIF_FRAMES), (30, 12),
                                       (plotting.GIF_FRAMES + 21, plotting.GIF_FRAMES)])
def test_write_gif_frames(n, frames, tmp_path):
    r, z = _spreading_caps(n)
    t = np.linspace(0.0, 50.0, n)
    plotting.write_gif(tmp_path / "a.gif", t, r, z, np.pi * r[:, -1] ** 2, "caps", frames=frames)
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.n_frames == min(n, frames)
        shown = []
        for k in range(gif.n_frames):
            gif.seek(k)
            shown.append(np.asarray(gif.convert("RGB")))
    assert all(np.any(a != b) for a, b in zip(shown, shown[1:]))  # every frame moves on


def test_no_gif_writes_everything_else_the_same(env, protrusive_run, tmp_path):
    _, with_gif = protrusive_run
    proc = _run(env, "--model", "protrusive", *TINY, "--t-end", "5", "--no-gif",
                "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not (tmp_path / "spreading.gif").exists()
    kept = [name for name in FILES if name != "spreading.gif"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(kept)
    assert sorted(json.loads((tmp_path / "summary.json").read_text())["files"]) == sorted(kept)
    assert (tmp_path / "trajectory.csv").read_bytes() == (with_gif / "trajectory.csv").read_bytes()


def test_simulate_csv_columns_and_units(protrusive_run):
    _, out = protrusive_run
    header, data = _read_csv(out / "trajectory.csv")
    assert header == BASE_COLUMNS  # no bound_sites for a continuum model
    t, area = data["time_s"], data["contact_area_um2"]
    assert len(t) == 21 and t[0] == 0.0 and t[-1] == pytest.approx(5.0)
    # Irreversible contact that advances: non-decreasing and clearly growing (µm²).
    assert np.all(np.diff(area) >= -1e-12) and area[-1] > 2 * area[0]
    assert area[0] == pytest.approx(np.pi * 0.1276**2, rel=1e-6)  # the resting start
    assert data["contact_radius_um"] == pytest.approx(np.sqrt(area / np.pi), rel=1e-9)
    # Units: resting cell area πd0² = 226.98 µm², volume πd0³/6 = 321.56 µm³, τ = 0.01 mN/m at
    # rest, protrusion a fraction (≥ 5 %) of σ_prot,max = 3529 Pa.
    assert data["cell_area_um2"][0] == pytest.approx(np.pi * 8.5**2, rel=1e-3)
    assert data["volume_um3"] == pytest.approx(np.pi * 8.5**3 / 6, rel=1e-3)
    assert data["tension_mN_per_m"][0] == pytest.approx(0.01, rel=1e-3)
    assert np.all((data["protrusion_Pa"] >= 0.05 * 3529 * 0.99) & (data["protrusion_Pa"] <= 3529))
    shapes = np.load(out / "shapes.npz")
    assert shapes["r"].shape == shapes["z"].shape == (len(t), shapes["r"].shape[1])
    assert shapes["t"] == pytest.approx(t)
    assert shapes["r"][:, -1] == pytest.approx(data["contact_radius_um"], rel=1e-9)
    assert np.all(np.abs(shapes["r"][:, 0]) < 1e-12)  # pole first, on the axis


def test_ctrl_c_stops_writes_the_trajectory_so_far_and_exits_130(env, protrusive_run, tmp_path):
    # Same configuration as protrusive_run (the compiled simulator comes from the cache), but a
    # 200 s run: SIGINT once the first progress line is out.
    proc = subprocess.Popen(_command("--model", "protrusive", *TINY, "--t-end", "200", "--out", str(tmp_path)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=interactive_sigint)
    try:
        for line in proc.stderr:
            if line.startswith("  step"):
                break
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr[-3000:]
    assert time.perf_counter() - sent < 60  # stops at the next chunk, then writes the files
    line = _last_line(stderr, "jaxspread simulate: interrupted: contact area ")
    assert "at t = 0 s" not in line and f"to {tmp_path}" in line
    _, data = _read_csv(tmp_path / "trajectory.csv")
    assert 2 <= len(data["time_s"]) < 21 and np.all(np.isfinite(data["contact_area_um2"]))
    for name in FILES:
        assert (tmp_path / name).is_file(), name
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == Status.INTERRUPTED


def test_failed_run_writes_what_it_reached_with_plots_and_shifts(env, tmp_path):
    # The discrete model, two site shifts in one batch, stopped by a given step budget; --quiet:
    # the error is all there is on stderr.
    proc = _run(env, "--model", "discrete", *TINY, "--shifts", "2", "--t-end", "200", "--max-steps", "100",
                "--quiet", "--out", str(tmp_path))
    assert proc.returncode == 1, proc.stderr[-3000:]
    line = _one_error_line(proc.stderr, "jaxspread simulate: error: the run stopped early: ")
    assert "step budget" in line and "(raise --max-steps)" in line
    header, data = _read_csv(tmp_path / "trajectory.csv")
    assert header == BASE_COLUMNS + ["bound_sites", "contact_area_um2_shift0", "contact_area_um2_shift1"]
    reached = np.isfinite(data["contact_area_um2"])
    assert 2 <= reached.sum() < 21
    per_shift = np.stack([data["contact_area_um2_shift0"], data["contact_area_um2_shift1"]])
    assert data["contact_area_um2"][reached] == pytest.approx(per_shift.mean(axis=0)[reached], rel=1e-9)
    t_last, area_last = data["time_s"][reached][-1], data["contact_area_um2"][reached][-1]
    assert t_last > 0 and area_last > 10 * data["contact_area_um2"][0]
    assert f"last reached: contact area {area_last:.2f} µm² at t = {t_last:g} s" in line
    shapes = np.load(tmp_path / "shapes.npz")
    assert shapes["site_shift"] == pytest.approx([0.0, 0.5])
    assert shapes["r_shifts"].shape[:2] == (2, len(data["time_s"]))
    for name in FILES:
        assert (tmp_path / name).is_file(), name


def _trajectory(status, steps, fail_time):
    return types.SimpleNamespace(status=np.asarray(status), steps=np.asarray(steps),
                                 fail_time=np.asarray(fail_time),
                                 message=lambda: f"{Status(int(np.max(status))).message} (at t = {fail_time} s)")


def test_failure_suggests_more_steps_only_for_a_given_budget():
    # A library-sized budget that runs out (µ = 1e-6 Pa·s: the time step collapses).
    text = failure(_trajectory(Status.MAX_STEPS, 1472, 2e-7), t_end=5.0)
    assert "--max-steps" not in text and "time step became too small" in text
    assert "1472 steps reached only t = 2e-07 s of 5 s" in text
    assert failure(_trajectory(Status.MAX_STEPS, 100, 3.0), 5.0, max_steps=100).endswith("(raise --max-steps)")
    # A library-sized budget that runs out at a steady small step (Brownian, 10⁴ µm⁻², 600 s):
    # 1.1 × 10112 × 600/340 = 19629.2 steps at that pace.
    text = failure(_trajectory(Status.MAX_STEPS, 10112, 340.0), t_end=600.0)
    assert "10112 steps reached t = 340 s of 600 s" in text and "--max-steps 19630 reaches the end" in text
    text = failure(_trajectory([Status.OK, Status.NONFINITE], [9, 9], [np.nan, 1.0]), 5.0, max_steps=100)
    assert "--max-steps" not in text and Status.NONFINITE.message in text


def test_earlier_outputs_are_refused_without_overwrite(tmp_path, capsys):
    (tmp_path / "fit.json").write_text("old")
    assert main(["simulate", "--model", "protrusive", "--out", str(tmp_path)]) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err, f"jaxspread simulate: error: --out {tmp_path} holds the outputs of an "
                                         "earlier run (fit.json); pass --overwrite")
    assert "compiling" not in captured.out + captured.err + line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit.json"]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--set", "bogus=1"], "unknown parameter 'bogus'"),
        (["--set", "s0=abc"], "parameter s0: value 'abc' is not a number"),
        (["--set", "s0=-1"], "parameter s0 = -1.0 is outside its allowed range"),
        (["--density", "-5"], "parameter rho_l = -5.0 is outside its allowed range"),
        (["--density", "10", "--set", "rho_l=20"], "give the ligand density once"),
        (["--shifts", "2"], "--shifts applies to the discrete models"),
        (["--model", "discrete", "--density", "0"], "outside the discrete model's range (0, 25000]"),
        (["--model", "discrete", "--density", "1e6"], "outside the discrete model's range (0, 25000]"),
        (["--model", "discrete", "--shifts", "2", "--set", "site_shift=0.5"], "drop --set site_shift"),
        (["--adhesion", "energy"], "--adhesion applies to the models with continuum adhesion"),
        (["--model", "brownian", "--lower-reference", "fixed"], "--lower-reference applies to the models with protrusion"),
        (["--model", "discrete", "--eq11", "reference"], "--eq11 applies to protrusive and protrusive-adhesion"),
        (["--eq11", "reference", "--lower-reference", "consistent"], "use lower_reference='fixed'"),
        (["--model", "brownian", "--adhesion", "energy", "--density", "1000"],
         "the energy form of adhesion cannot reach Young–Dupré at rho_l = 1000"),
    ],
)
def test_bad_parameters_exit_2_before_creating_the_folder(extra, message, tmp_path, capsys):
    argv = ["simulate", "--model", "protrusive", "--t-end", "1", "--out", str(tmp_path / "o")]
    assert main(argv + extra) == 2
    _one_error_line(capsys.readouterr().err, "jaxspread simulate: error: ")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kind", ["file", "unwritable", "uncreatable"])
def test_out_is_checked_before_computing(kind, tmp_path, capsys):
    out = {"file": tmp_path / "a_file", "unwritable": "/proc", "uncreatable": "/proc/x/y"}[kind]
    if kind == "file":
        out.write_text("")
    assert main(["simulate", "--model", "protrusive", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err, f"jaxspread simulate: error: --out {out}: ")
    assert {"file": "exists and is not a directory", "unwritable": "cannot write to the directory",
            "uncreatable": "cannot create the directory"}[kind] in line
    assert "compiling" not in captured.out


def test_bad_density_in_a_subprocess_is_one_line_without_traceback(env, tmp_path):
    proc = _run(env, "--model", "discrete", "--density", "0", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    _one_error_line(proc.stderr, "jaxspread simulate: error: ligand site density 0")
    assert not (tmp_path / "o").exists()


def test_union_length():
    assert union_length([]) == 0
    assert union_length([(5.0, 6.0), (0.0, 2.0), (1.0, 3.0)]) == pytest.approx(4.0)
    assert union_length([(0.0, 10.0), (2.0, 3.0), (9.0, 10.0)]) == pytest.approx(10.0)


def test_compile_clock_counts_compiling_not_running():
    # Last in the file: it starts JAX's backend in this process, after the tests that fork.
    def f(x):
        return jnp.sin(x) * 2 + 1

    step = jax.jit(f)
    x = jnp.arange(3.0)
    with CompileClock() as first:
        step(x).block_until_ready()
    with CompileClock() as again:
        step(x).block_until_ready()
    assert first.seconds > 0 and again.seconds == 0
