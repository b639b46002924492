"""The package's layers import only downwards (docs/architecture.md).

    app  →  inference  →  jaxspread (the root's re-exports)  →  simulation  →  physics  →  numerics

Every module of `jaxspread` is imported, and its source is scanned with `ast` for every import
statement, at module level or inside a function, relative ones resolved: a module of `numerics`
imports only `numerics`; `physics` adds `numerics`; `simulation` adds `physics`; `inference` adds
`simulation` and the root (`from jaxspread import Config`); `app` may import everything, and
nothing but `jaxspread/__main__.py` imports `app`. Every module must sit in one of the layers (a
module directly under `jaxspread/` other than `__init__` and `__main__` fails), and no file of the
project (package, tests, benchmarks, examples, notebooks) imports a top-level `fitting` or
`jaxspread_cli`, the names the inference layer and the console script had before.
"""

import ast
import importlib
import json
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "jaxspread"

ORDER = ("numerics", "physics", "simulation", "root", "inference", "app")
# What each layer may import: itself and every layer below it.
ALLOWED = {layer: set(ORDER[:i + 1]) for i, layer in enumerate(ORDER)}
ALLOWED["root"] = {"numerics", "physics", "simulation"}  # the root re-exports these only
ALLOWED["__main__"] = {"app"}
GONE = ("fitting", "jaxspread_cli")  # old top-level names: nothing may import them


def module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(name):
    """The layer of module or package `name` ("jaxspread.physics.models" → "physics"); None
    for a name outside the package, "unlayered" for a module directly under the root."""
    parts = name.split(".")
    if parts[0] != "jaxspread":
        return None
    if len(parts) == 1:
        return "root"
    if parts[1] == "__main__":
        return "__main__"
    return parts[1] if parts[1] in ORDER else "unlayered"


def imports(source, name, is_package):
    """Every module `source` (module `name`) imports, absolute, with its line: for `from X import a`
    both X and X.a (a submodule, where it is one)."""
    package = name if is_package else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield target, node.lineno
            for alias in node.names:
                yield f"{target}.{alias.name}", node.lineno


def is_module(name):
    """Whether `name` is a module or package of jaxspread (not a function or class)."""
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def violations(source, name, is_package=False):
    """The imports of `source` (module `name`) that break the layering, as readable lines."""
    layer = layer_of(name)
    found = []
    if layer == "unlayered":
        found.append(f"{name}: sits directly under jaxspread/, in none of the layers {ORDER}")
    for target, line in imports(source, name, is_package):
        if target.split(".")[0] in GONE:
            found.append(f"{name}:{line} imports {target} (gone: the package is jaxspread.inference)")
            continue
        to = layer_of(target)
        if to is None or layer is None or not is_module(target):
            continue
        if to not in ALLOWED.get(layer, set()):
            found.append(f"{name}:{line} ({layer}) imports {target} ({to})")
    return found


MODULES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_module_imports_only_downwards(path):
    name = module_name(path)
    if not name.endswith("__main__"):  # __main__ runs the command line when imported
        importlib.import_module(name)
    found = violations(path.read_text(), name, path.name == "__init__.py")
    assert not found, "\n".join(found)


def test_every_layer_has_modules():
    layers = {layer_of(module_name(p)) for p in MODULES}
    assert {"numerics", "physics", "simulation", "root", "inference", "app"} <= layers


def _project_sources():
    for folder in ("tests", "benchmarks", "examples"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            yield path, path.read_text()
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        code = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
        # IPython magics are not Python: leave those lines out
        yield path, "\n".join(line for line in code.splitlines() if not line.lstrip().startswith(("%", "!")))


def test_nothing_imports_the_old_top_level_names():
    offenders = [f"{path.relative_to(ROOT)}:{line} imports {target}"
                 for path, source in _project_sources()
                 for target, line in imports(source, "tests.x", False) if target.split(".")[0] in GONE]
    assert not offenders, "\n".join(offenders)


@pytest.mark.parametrize("name, source, expected", [
    ("jaxspread.numerics.geometry", "from ..physics import laws", "imports jaxspread.physics.laws (physics)"),
    ("jaxspread.physics.models", "def f():\n    from jaxspread.simulation.timeloop import Config",
     "imports jaxspread.simulation.timeloop (simulation)"),
    ("jaxspread.physics.models", "from .. import Params", "imports jaxspread (root)"),
    ("jaxspread.simulation.driver", "from ..inference import fit", "imports jaxspread.inference (inference)"),
    ("jaxspread.inference.fitter", "from jaxspread.app import output", "imports jaxspread.app.output (app)"),
    ("jaxspread.inference.posterior", "from jaxspread import app", "imports jaxspread.app (app)"),
    ("jaxspread.app.cli", "import fitting.data", "imports fitting.data (gone"),
    ("jaxspread.timeloop", "import numpy", "in none of the layers"),
])
def test_the_check_catches_an_upward_import(name, source, expected):
    """The check can fail: each of these (the layout before the layers had a flat `jaxspread/`,
    a top-level `fitting`, and inference modules importing the output and plotting code) is caught."""
    found = violations(source, name)
    assert any(expected in line for line in found), found


def test_the_check_passes_a_downward_import():
    assert not violations("from ..numerics import geometry as geo\nfrom . import laws", "jaxspread.physics.models")
    assert not violations("from jaxspread import Config\nfrom ..simulation import driver", "jaxspread.inference.problem")
    assert not violations("from jaxspread.inference import fit\nfrom . import output", "jaxspread.app.fit_cli")


def _graph():
    """{module: modules of jaxspread it imports}, imports inside functions included."""
    graph = {}
    for path in MODULES:
        name = module_name(path)
        targets = {t for t, _ in imports(path.read_text(), name, path.name == "__init__.py")
                   if t.split(".")[0] == "jaxspread" and is_module(t) and t != name}
        graph[name] = targets
    return graph


def cycles(graph):
    """The import cycles of `graph` ({module: imported modules}), each as a list of modules. The
    edges between a package and the modules inside it are left out: a package re-exports its
    submodules, and a submodule's `from . import x` (or `from jaxspread import Config`) reaches
    the package's names, not a cycle."""
    def inside(a, b):
        return a.startswith(b + ".")

    def edges(m):
        return {t for t in graph.get(m, ()) if not inside(m, t) and not inside(t, m)}
    found, state = [], {}

    def visit(m, stack):
        state[m] = "open"
        for t in sorted(edges(m)):
            if state.get(t) == "open":
                found.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t, stack + [t])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    return found


def test_no_import_cycles():
    """No module imports, directly or through others, a module that imports it back, not even
    inside a function (`fitter` ↔ `intervals` did: the profiles needed the fit's `Objective`)."""
    found = cycles(_graph())
    assert not found, "\n".join(" → ".join(c) for c in found)


def test_the_cycle_check_can_fail():
    graph = {"jaxspread.inference.fitter": {"jaxspread.inference.intervals"},
             "jaxspread.inference.intervals": {"jaxspread.inference.fitter"}}
    assert cycles(graph) == [["jaxspread.inference.fitter", "jaxspread.inference.intervals",
                              "jaxspread.inference.fitter"]]
