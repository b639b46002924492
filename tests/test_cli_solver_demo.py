"""`examples/solver_demo.py`: the Stokes solver against exact solutions, run as a script."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parent.parent / "examples" / "solver_demo.py"
ENV = {**os.environ, "TF_CPP_MIN_LOG_LEVEL": "3"}


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("solver_demo")
    proc = subprocess.run([sys.executable, str(SCRIPT), "--out", str(out), "--n", "16"],
                          capture_output=True, text=True, env=ENV, timeout=900)
    return proc, out


def test_demo_writes_its_files_and_table(demo_run):
    proc, out = demo_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in ("relaxation.png", "velocity_field.png", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert (out / "relaxation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "free drop: P2 decay rate (±ε average)" in proc.stdout


def test_demo_numbers_against_exact_solutions(demo_run):
    _, out = demo_run
    s = json.loads((out / "summary.json").read_text())
    rl, rc, pc = s["relaxation"], s["resting_cell"], s["pushed_cell"]
    # Lamb's P2 rate (τ/(µa))·20/19 with τ = 10 Pa·µm (0.01 mN/m), µ = 1660 Pa·s, a = 4.25 µm.
    assert rl["lamb_rate_per_s"] == pytest.approx(10.0 / (1660.0 * 4.25) * 20 / 19, rel=1e-12)
    assert abs(rl["rate_per_s"] / rl["lamb_rate_per_s"] - 1) < 0.02
    # A spherical cap with uniform tension is at rest; the disk carries the Laplace pressure 2τ/a.
    assert rc["max_speed_over_tau_over_mu"] < 1e-6
    assert rc["laplace_pressure_Pa"] == pytest.approx(2 * 10.0 / 4.25, rel=1e-12)
    assert rc["disk_pressure_rel_err"] < 1e-6
    # The pushed cell moves (σ s0/µ ≈ 0.5 µm/s sets the scale), with force and volume balance.
    assert 1e-3 < pc["max_speed_um_per_s"] < 10.0
    assert pc["force_disk_z_pN"] > 0
    assert pc["force_imbalance_rel"] < 1e-3
    assert pc["volume_rate_rel"] < 1e-3


@pytest.mark.parametrize("argv, message", [(["--n", "4"], "--n: must be between 16 and 256"),
                                           (["--out", "/proc"], "--out /proc: cannot write to the directory")])
def test_bad_arguments_exit_2_with_a_message(argv, message):
    proc = subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, env=ENV,
                          timeout=300)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
