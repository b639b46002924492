"""`jaxspread simulate` end to end (DESIGN.md §5): files, CSV columns and units, errors, shifts.

Short runs only (a few simulated seconds; each distinct Config costs one ~10 s compile).
"""

import csv

import numpy as np
import pytest

from jaxspread.cli import main

BASE_COLUMNS = [
    "time_s",
    "contact_area_um2",
    "cell_area_um2",
    "tension_mN_per_m",
    "protrusion_Pa",
    "contact_radius_um",
    "volume_um3",
]
FILES = [
    "trajectory.csv",
    "shapes.npz",
    "summary.json",
    "area.png",
    "tension_protrusion.png",
    "shapes.png",
    "spreading.gif",
]


def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    return header, {name: body[:, i] for i, name in enumerate(header)}


@pytest.fixture(scope="module")
def protrusive_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("simulate")
    argv = ["simulate", "--model", "protrusive", "--t-end", "3", "--max-steps", "200"]
    status = main(argv + ["--out", str(out)])
    return status, out


def test_simulate_writes_its_files(protrusive_run):
    status, out = protrusive_run
    assert status == 0
    for name in FILES:
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, name
    for name in ("area.png", "tension_protrusion.png", "shapes.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert (out / "spreading.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_simulate_csv_columns_and_units(protrusive_run):
    _, out = protrusive_run
    header, data = _read_csv(out / "trajectory.csv")
    assert header == BASE_COLUMNS  # no bound_sites for a continuum model
    t, area = data["time_s"], data["contact_area_um2"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(3.0)
    assert np.all(np.diff(t) > 0)
    # Irreversible contact that advances: non-decreasing and clearly growing (µm²).
    assert np.all(np.diff(area) >= -1e-12)
    assert area[-1] > 2 * area[0]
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


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--set", "bogus=1"], "unknown parameter 'bogus'"),
        (["--set", "s0=abc"], "parameter s0: value 'abc' is not a number"),
        (["--set", "s0=-1"], "parameter s0 = -1.0 is outside its allowed range"),
        (["--density", "-5"], "parameter rho_l = -5.0 is outside its allowed range"),
        (["--density", "10", "--set", "rho_l=20"], "give the ligand density once"),
        (["--shifts", "2"], "--shifts applies to the discrete models"),
    ],
)
def test_bad_parameters_exit_nonzero_naming_them(extra, message, tmp_path, capsys):
    argv = ["simulate", "--model", "protrusive", "--t-end", "1", "--out", str(tmp_path / "o")]
    status = main(argv + extra)
    assert status == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1 and err.startswith("jaxspread simulate: error: ")
    assert not (tmp_path / "o").exists()  # nothing is written for bad options


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--model", "nope"], "invalid choice: 'nope'"),
        (["--model", "discrete", "--t-end", "-1"], "--t-end: must be a finite number > 0"),
        (["--model", "discrete", "--shifts", "0"], "--shifts: must be an integer ≥ 1"),
    ],
)
def test_bad_options_are_argparse_errors(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", *argv, "--out", str(tmp_path)])
    assert exc.value.code != 0
    assert message in capsys.readouterr().err


def test_discrete_shifts_in_one_vmap(tmp_path):
    status = main(
        ["simulate", "--model", "discrete", "--t-end", "2", "--shifts", "2", "--out", str(tmp_path)]
    )
    assert status == 0
    header, data = _read_csv(tmp_path / "trajectory.csv")
    assert header == BASE_COLUMNS + [
        "bound_sites",
        "contact_area_um2_shift0",
        "contact_area_um2_shift1",
    ]
    per_shift = np.stack([data["contact_area_um2_shift0"], data["contact_area_um2_shift1"]])
    assert data["contact_area_um2"] == pytest.approx(per_shift.mean(axis=0), rel=1e-9)
    assert np.all(np.isfinite(per_shift)) and np.all(per_shift[:, -1] > per_shift[:, 0])
    shapes = np.load(tmp_path / "shapes.npz")
    assert shapes["site_shift"] == pytest.approx([0.0, 0.5])
    assert shapes["r_shifts"].shape[:2] == (2, len(data["time_s"]))
    for name in FILES:
        assert (tmp_path / name).is_file(), name


def test_early_stop_writes_what_exists_and_exits_1(tmp_path, capsys):
    status = main(
        ["simulate", "--model", "protrusive", "--t-end", "3", "--max-steps", "10",
         "--out", str(tmp_path)]
    )
    assert status == 1
    captured = capsys.readouterr()
    assert "step budget (max_steps) exhausted" in captured.err and "--max-steps" in captured.err
    _, data = _read_csv(tmp_path / "trajectory.csv")
    assert 1 <= len(data["time_s"]) < 21 and data["time_s"][0] == 0.0
    assert np.all(np.isfinite(data["contact_area_um2"]))
    assert (tmp_path / "shapes.npz").is_file()
