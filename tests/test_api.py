"""Each module's `__all__` names what the module itself defines (issue 28: `fitter`, now
`jaxspread.inference.fitter`, listed four names of `intervals`, so `from … import *` failed).
Every module of every subpackage is checked."""

import importlib
import inspect
import pkgutil

import pytest

import jaxspread

MODULES = [m.name for m in pkgutil.walk_packages(jaxspread.__path__, "jaxspread.") if not m.name.endswith("__main__")]


@pytest.mark.parametrize("name", MODULES)
def test_all_names_what_the_module_defines(name):
    module = importlib.import_module(name)
    for public in getattr(module, "__all__", []):
        assert hasattr(module, public), f"{name}.__all__ names {public!r}, which it does not have"
        obj = getattr(module, public)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert obj.__module__ == name, f"{name}.__all__ names {public!r}, defined in {obj.__module__}"
