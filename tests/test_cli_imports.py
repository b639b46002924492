"""The simulator never depends on the fitting layer above it: `jaxspread` does not import `fitting`.

Checked twice: importing `jaxspread` and every submodule (in a fresh interpreter) leaves
`fitting` out of `sys.modules`, and no module of the package names `fitting` in an import
statement, also inside a function. `jaxspread/__main__.py` is the exception: it runs the
console script, whose dispatcher (`jaxspread_cli`) sits above both packages.
"""

import ast
import pathlib
import subprocess
import sys

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "jaxspread"

SCRIPT = """
import importlib, pkgutil, sys
import jaxspread
names = [m.name for m in pkgutil.iter_modules(jaxspread.__path__) if m.name != "__main__"]
for name in names:
    importlib.import_module("jaxspread." + name)
print(len(names), sorted(m for m in sys.modules if m == "fitting" or m.startswith("fitting.")))
"""


def test_importing_every_module_leaves_fitting_out():
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    count, loaded = proc.stdout.strip().split(" ", 1)
    assert int(count) >= 15  # the walk found the package's modules
    assert loaded == "[]", f"importing jaxspread loaded {loaded}"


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
