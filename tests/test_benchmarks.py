"""Every `benchmarks/*.py` script runs in its `--quick` mode (a smoke test at tiny sizes).

A script without `--quick` fails (argparse exits with 2). Each runs in a temporary folder, the
current directory being the only place a quick run may write to. Even at tiny sizes each script
compiles simulators or gradients (minutes on 2 cores), so all are long runs (`slow`).
"""

import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCRIPTS = sorted(ROOT.glob("benchmarks/*.py"))


def test_benchmarks_exist():
    assert SCRIPTS, f"no scripts in {ROOT / 'benchmarks'}"


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_quick(script, tmp_path):
    if script.name == "pypesto_compare.py":  # an optional extra; without it the script exits 1 (test_pypesto.py)
        pytest.importorskip("pypesto")
    path = [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    proc = subprocess.run([sys.executable, str(script), "--quick"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, f"{script.name} --quick exited with {proc.returncode}:\n{proc.stderr[-3000:]}"
