"""What `jaxspread` imports: never the fitting layer above it, and matplotlib only to plot.

`fitting` is checked twice: importing `jaxspread` and every submodule (in a fresh interpreter)
leaves it out of `sys.modules`, and no module of the package names it in an import statement,
also inside a function. `jaxspread/__main__.py` is the exception: it runs the console script,
whose dispatcher (`jaxspread_cli`) sits above both packages.

matplotlib: importing every module leaves it out too (no module imports it at module level),
and so do `params` and `simulate --help` of `jaxspread.cli` (registered on a parser of their own,
without `fitting.cli`'s commands), each in a fresh interpreter.
"""

import ast
import pathlib
import subprocess
import sys

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "jaxspread"

SCRIPT = """
import importlib, pkgutil, sys
import jaxspread
names = [m.name for m in pkgutil.iter_modules(jaxspread.__path__) if m.name != "__main__"]
for name in names:
    importlib.import_module("jaxspread." + name)
print(len(names), sorted(m for m in sys.modules if m.split(".")[0] in ("fitting", "matplotlib")))
"""

COMMAND = """
import argparse, contextlib, io, sys
from jaxspread.cli import add_params, add_simulate
parser = argparse.ArgumentParser(prog="jaxspread")
commands = parser.add_subparsers()
add_params(commands)
add_simulate(commands)
with contextlib.redirect_stdout(io.StringIO()) as shown:
    try:
        args = parser.parse_args(sys.argv[1:])
        args.handler(args)
    except SystemExit:  # --help
        pass
loaded = sorted(m for m in sys.modules if m.split(".")[0] == "matplotlib")
print(len(shown.getvalue().splitlines()), loaded)
"""


def _python(script, *argv):
    """Run `script` in a fresh interpreter; its last line of output, split at the first space."""
    proc = subprocess.run([sys.executable, "-c", script, *argv], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip().splitlines()[-1].split(" ", 1)


def test_importing_every_module_leaves_fitting_and_matplotlib_out():
    count, loaded = _python(SCRIPT)
    assert int(count) >= 15  # the walk found the package's modules
    assert loaded == "[]", f"importing jaxspread loaded {loaded}"


@pytest.mark.parametrize("argv", [["params"], ["simulate", "--help"]])
def test_params_and_simulate_help_leave_matplotlib_out(argv):
    lines, loaded = _python(COMMAND, *argv)
    assert int(lines) > 10  # the command printed its table or its help
    assert loaded == "[]", f"jaxspread {' '.join(argv)} loaded {loaded}"


def _imported_modules(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module


def test_no_module_imports_fitting():
    offenders = [f"{path.name}: {name}" for path in sorted(PACKAGE.glob("*.py")) if path.name != "__main__.py"
                 for name in _imported_modules(path) if name.split(".")[0] in ("fitting", "jaxspread_cli")]
    assert not offenders, offenders
