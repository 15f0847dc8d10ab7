"""fldisc.widgets holds itself to the docstring standard of tests/test_docstrings.py (numpydoc
sections that apply, Examples that run as doctests, Raises naming real exceptions), for every
public function and class of its modules and the public methods of its classes."""

from __future__ import annotations

import builtins
import importlib
import inspect
from functools import cached_property

import pytest

from test_docstrings import _public_methods, _raised_names, missing_sections, sections

import fldisc.errors

MODULES = ("fldisc.widgets.controls", "fldisc.widgets.explorer", "fldisc.widgets.messages",
           "fldisc.widgets.multiples", "fldisc.widgets.points", "fldisc.widgets.static", "fldisc.widgets.ui")


def _targets():
    out = []
    for modname in MODULES:
        mod = importlib.import_module(modname)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if getattr(obj, "__module__", None) != modname:
                continue
            if inspect.isclass(obj):
                out.append((f"{modname}.{name}", obj, "class"))
                for meth, raw in _public_methods(obj):
                    kind = "property" if isinstance(raw, (property, cached_property)) else "function"
                    out.append((f"{modname}.{name}.{meth}", raw if kind == "property" else getattr(obj, meth), kind))
            elif inspect.isfunction(obj):
                out.append((f"{modname}.{name}", obj, "function"))
    return out


TARGETS = _targets()


@pytest.mark.parametrize("qual, obj, kind", TARGETS, ids=[t[0] for t in TARGETS])
def test_widget_docstrings_have_the_sections_that_apply(qual, obj, kind):
    if kind == "property":
        assert (obj.__doc__ or "").strip(), f"{qual}: a property needs a docstring"
        return
    assert (obj.__doc__ or "").strip(), f"{qual} has no docstring"
    assert not missing_sections(obj, kind), f"{qual}: numpydoc section(s) missing: {sorted(missing_sections(obj, kind))}"
    body = sections(obj.__doc__).get("Raises")
    for name in _raised_names(body) if body else ():
        exc = getattr(fldisc.errors, name, None) or getattr(builtins, name, None)
        assert inspect.isclass(exc) and issubclass(exc, BaseException), f"{qual}: Raises lists {name!r}"


def test_the_widgets_are_covered():
    names = {q for q, _, _ in TARGETS}
    assert {"fldisc.widgets.explorer.explorer", "fldisc.widgets.explorer.Explorer.update",
            "fldisc.widgets.static.static_explorer", "fldisc.widgets.static.StaticExplorer.html"} <= names
