"""Every `benchmarks/*.py` script runs in its `--quick` mode (a smoke test at tiny sizes).

A script without `--quick` fails (argparse exits with 2). Each runs in a temporary folder, the
current directory being the only place a quick run may write to.
"""

import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCRIPTS = sorted(ROOT.glob("benchmarks/*.py"))
# Over ~60 s in quick mode on the project's 2-core CPU (simulator and gradient compiles dominate).
SLOW = {"convergence.py", "figures.py", "fit.py", "gradient_check.py", "recovery_design.py", "run.py",
        "trajectory.py"}


@pytest.mark.parametrize(
    "script",
    [pytest.param(s, id=s.name, marks=[pytest.mark.slow] if s.name in SLOW else []) for s in SCRIPTS],
)
def test_quick(script, tmp_path):
    path = [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    proc = subprocess.run([sys.executable, str(script), "--quick"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, f"{script.name} --quick exited with {proc.returncode}:\n{proc.stderr[-3000:]}"
