"""Command line: `jaxspread solver-demo` end to end, and clear errors for bad input (DESIGN.md §5)."""

import json
import subprocess
import sys

import pytest

from jaxspread.cli import main


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    status = main(["solver-demo", "--out", str(out), "--n", "24"])
    return status, out


def test_demo_writes_its_files(demo_run):
    status, out = demo_run
    assert status == 0
    for name in ("relaxation.png", "velocity_field.png", "summary.json"):
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, name
    assert (out / "relaxation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_numbers_against_exact_solutions(demo_run):
    _, out = demo_run
    s = json.loads((out / "summary.json").read_text())
    rl, rc, pc = s["relaxation"], s["resting_cell"], s["pushed_cell"]
    # Lamb's P2 rate (τ/(µa))·20/19 with τ = 10 Pa·µm (0.01 mN/m), µ = 1660 Pa·s, a = 4.25 µm.
    assert rl["lamb_rate_per_s"] == pytest.approx(10.0 / (1660.0 * 4.25) * 20 / 19, rel=1e-12)
    assert abs(rl["rate_per_s"] / rl["lamb_rate_per_s"] - 1) < 0.02
    assert rl["volume_drift_rel"] < 1e-3
    # A spherical cap with uniform tension is at rest; the disk carries the Laplace pressure 2τ/a.
    assert rc["max_speed_over_tau_over_mu"] < 1e-6
    assert rc["laplace_pressure_Pa"] == pytest.approx(2 * 10.0 / 4.25, rel=1e-12)
    assert rc["disk_pressure_rel_err"] < 1e-6
    # The pushed cell moves (σ s0/µ ≈ 0.5 µm/s sets the scale), with force and volume balance.
    assert 1e-3 < pc["max_speed_um_per_s"] < 10.0
    assert pc["force_disk_z_pN"] > 0
    assert pc["force_imbalance_rel"] < 1e-3
    assert pc["volume_rate_rel"] < 1e-3


@pytest.mark.parametrize(
    "argv, message",
    [
        (["solver-demo", "--n", "4"], "--n: must be between 16 and 256"),
        (["solver-demo", "--n", "many"], "--n: expected an integer"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        ([], "required: COMMAND"),
    ],
)
def test_bad_arguments_exit_with_a_message(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code != 0
    assert message in capsys.readouterr().err


def test_out_must_be_a_directory(tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("")
    with pytest.raises(SystemExit) as exc:
        main(["solver-demo", "--out", str(target)])
    assert exc.value.code != 0
    assert "exists and is not a directory" in capsys.readouterr().err


def test_python_dash_m_entry_point():
    res = subprocess.run(
        [sys.executable, "-m", "jaxspread", "solver-demo", "--help"],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0
    assert "--out DIR" in res.stdout and "--n N" in res.stdout
