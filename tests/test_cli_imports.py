"""What the simulator imports: never the inference layer or the application above it, and
matplotlib only to plot.

The inference layer (`jaxspread.inference`) is checked twice: importing every module of the core
(every module outside `jaxspread.inference` and `jaxspread.app`, in a fresh interpreter) leaves
it and the application out of `sys.modules`, and no core module names either in an import
statement, also inside a function (tests/test_layering.py checks every layer that way).
`jaxspread/__main__.py` is the exception: it runs the console script (`jaxspread.app.main`).

matplotlib: importing every module, the inference layer and the application included, leaves it
out too (no module imports it at module level), and so do `params` and `simulate --help` of `jaxspread.app.cli` (registered on a
parser of their own, without the `fit` and `demo` commands), each in a fresh interpreter.
"""

import ast
import pathlib
import subprocess
import sys

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "jaxspread"

SCRIPT = """
import importlib, os, pkgutil, sys
import jaxspread
def walk(path, prefix):  # the modules below path, without importing the skipped packages
    for m in pkgutil.iter_modules(path):
        name = prefix + m.name
        if m.name == "__main__" or name in ("jaxspread.inference", "jaxspread.app"):
            continue
        yield name
        if m.ispkg:
            yield from walk([os.path.join(path[0], m.name)], name + ".")
names = list(walk(jaxspread.__path__, "jaxspread."))
for name in names:
    importlib.import_module(name)
print(len(names), sorted(m for m in sys.modules if m.split(".")[0] in ("fitting", "matplotlib")
                         or m.startswith(("jaxspread.inference", "jaxspread.app"))))
"""

SCRIPT_ALL = """
import importlib, pkgutil, sys
import jaxspread
names = [m.name for m in pkgutil.walk_packages(jaxspread.__path__, "jaxspread.") if not m.name.endswith("__main__")]
for name in names:
    importlib.import_module(name)
print(len(names), sorted(m for m in sys.modules if m.split(".")[0] == "matplotlib"))
"""

COMMAND = """
import argparse, contextlib, io, sys
from jaxspread.app.cli import add_params, add_simulate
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


def test_importing_every_core_module_leaves_inference_app_and_matplotlib_out():
    count, loaded = _python(SCRIPT)
    assert int(count) >= 15  # the walk found the package's modules
    assert loaded == "[]", f"importing jaxspread loaded {loaded}"


def test_importing_every_module_leaves_matplotlib_out():
    count, loaded = _python(SCRIPT_ALL)
    assert int(count) >= 30  # the walk found the inference layer's and the application's modules too
    assert loaded == "[]", f"importing every module loaded {loaded}"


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


def _core_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).parts
        if parts[0] not in ("inference", "app", "__main__.py"):
            yield path


def test_no_core_module_imports_inference_or_app():
    offenders = [f"{path.relative_to(PACKAGE)}: {name}" for path in _core_modules()
                 for name in _imported_modules(path)
                 if name.split(".")[0] == "fitting" or name.startswith(("jaxspread.inference", "jaxspread.app"))]
    assert not offenders, offenders
