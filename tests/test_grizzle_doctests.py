"""The examples in the docstrings of fldisc.grizzle run as doctests."""

import doctest
import importlib
import pkgutil

import pytest

import fldisc.grizzle

MODULES = ["fldisc.grizzle"] + [f"fldisc.grizzle.{m.name}" for m in pkgutil.iter_modules(fldisc.grizzle.__path__)]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
