"""Each module's `__all__` names what the module itself defines (issue 28: `fitting.fitter`
listed four names of `fitting.intervals`, so `from fitting.fitter import *` failed)."""

import importlib
import inspect
import pkgutil

import pytest

import fitting
import jaxspread

MODULES = [f"{pkg.__name__}.{m.name}" for pkg in (jaxspread, fitting) for m in pkgutil.iter_modules(pkg.__path__)
           if m.name != "__main__"]


@pytest.mark.parametrize("name", MODULES)
def test_all_names_what_the_module_defines(name):
    module = importlib.import_module(name)
    for public in getattr(module, "__all__", []):
        assert hasattr(module, public), f"{name}.__all__ names {public!r}, which it does not have"
        obj = getattr(module, public)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert obj.__module__ == name, f"{name}.__all__ names {public!r}, defined in {obj.__module__}"
