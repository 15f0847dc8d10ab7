"""Docstring hygiene: public functions have numpydoc docstrings (Parameters, Returns, Raises,
Examples), and the examples run as doctests in the suite.

Checked: every function and class named in ``fldisc.__all__``, ``fldisc.simulation.__all__``,
``fldisc.examples.__all__`` and ``fldisc.schemes.__all__``, the public methods (and ``__call__``)
of those classes, and every public function and class of the modules listed in ``CHECKED_MODULES``
(the ones documented in full). The examples themselves run through ``--doctest-modules``
(pyproject.toml, Makefile); this file checks that they are there and that the sections that apply
are. A section "applies" as follows:

- Examples: always, with at least one ``>>>`` line;
- Parameters: when the callable takes arguments (besides self/cls);
- Returns: for a function or method whose body returns a value (``return <expr>``), unless it is
  a generator (then Yields);
- Attributes: for a class (not for an exception type);
- Raises: when the body (of a class: its ``__init__``) contains a ``raise`` statement. This is a
  lower bound: exceptions raised by the helpers a function calls are documented too, but not
  checked here. Every name listed under Raises must be an exception class of
  :mod:`fldisc.errors`, a builtin exception or ``CompilerUnavailable``.

Properties (and cached properties) need a non-empty docstring, not sections.
"""

from __future__ import annotations

import ast
import builtins
import importlib
import inspect
import re
import textwrap
from functools import cached_property

import pytest

import fldisc
import fldisc.errors
from fldisc.numeric.ccode import CompilerUnavailable

#: Packages whose ``__all__`` is the public surface checked here.
SURFACE = ("fldisc", "fldisc.simulation", "fldisc.examples", "fldisc.schemes")

#: Modules documented in full: every public function and class they define is checked (for a
#: module with ``__all__``, the names in it). Their classes' public methods are checked too.
CHECKED_MODULES = (
    "fldisc.systems", "fldisc.geometry", "fldisc.grizzle", "fldisc.linearization", "fldisc.maps", "fldisc.verdict",
    "fldisc._params", "fldisc.schemes.base", "fldisc.schemes.discrete", "fldisc.schemes.fl", "fldisc.numeric",
    "fldisc.numeric.ccode", "fldisc.simulation.accuracy", "fldisc.simulation.laws", "fldisc.simulation.tracking",
    "fldisc.simulation.loops", "fldisc.simulation.references", "fldisc.simulation.stability",
    "fldisc.simulation.trajectory", "fldisc.simulation.kernel", "fldisc.simulation.cabi",
    "fldisc.simulation.driver", "fldisc.simulation.digital", "fldisc.examples",
    "fldisc.examples._base", "fldisc.examples.paper", "fldisc.examples.vehicles",
    "fldisc.examples.robots", "fldisc.examples.process", "fldisc.flatness", "fldisc.schemes.standalone",
)

#: Modules whose names in the surface are checked, but not the methods of their classes (figure
#: and widget classes whose methods are callbacks and drawing steps, not API).
METHODS_UNCHECKED = ("fldisc.plots", "fldisc.widgets", "fldisc.interop")

SECTION_RE = re.compile(r"^([A-Z][A-Za-z ]*[a-z])\n-{3,}\s*$", re.M)
RAISES_OK = {CompilerUnavailable.__name__}


def sections(doc: str | None) -> dict[str, str]:
    """{section title: body} of a numpydoc docstring (the text before the first is "Summary")."""
    doc = inspect.cleandoc(doc or "")
    out, last, start = {}, "Summary", 0
    for m in SECTION_RE.finditer(doc):
        out[last] = doc[start:m.start()]
        last, start = m.group(1), m.end()
    out[last] = doc[start:]
    return out


def _body(fn) -> ast.AST | None:
    """The AST of a function (or the __init__ of a class), or None when there is no source."""
    try:
        src = textwrap.dedent(inspect.getsource(fn))
    except (OSError, TypeError):
        return None
    node = ast.parse(src).body[0]
    if isinstance(node, ast.ClassDef):
        inits = [n for n in node.body if isinstance(n, ast.FunctionDef) and n.name == "__init__"]
        return inits[0] if inits else None
    return node


def _own_nodes(node):
    """The nodes of a function body, not descending into nested functions, lambdas or classes."""
    stack = list(ast.iter_child_nodes(node))
    while stack:
        n = stack.pop()
        yield n
        if not isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            stack.extend(ast.iter_child_nodes(n))


def _raises(node) -> bool:
    return node is not None and any(isinstance(n, ast.Raise) for n in _own_nodes(node))


def _returns_value(node) -> bool:
    return node is not None and any(isinstance(n, ast.Return) and n.value is not None
                                    for n in _own_nodes(node))


def _yields(node) -> bool:
    return node is not None and any(isinstance(n, (ast.Yield, ast.YieldFrom)) for n in _own_nodes(node))


def _takes_arguments(obj) -> bool:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return False
    return any(p.name not in ("self", "cls") for p in sig.parameters.values())


def _module_of(obj) -> str:
    return getattr(obj, "__module__", "") or ""


def _public_methods(cls):
    """(name, raw attribute) of the public methods and properties of a class, from fldisc only."""
    seen = set()
    for klass in cls.__mro__:
        if not _module_of(klass).startswith("fldisc"):
            continue
        for name, raw in vars(klass).items():
            if name in seen or (name.startswith("_") and name != "__call__"):
                continue
            seen.add(name)
            if isinstance(raw, (property, cached_property, staticmethod, classmethod)) or inspect.isfunction(raw):
                yield name, raw


def _targets():
    """(qualified name, object, kind) for everything checked; kind is function, class or property.

    An object reachable under several names (fldisc.simulate is fldisc.simulation.simulate; an
    inherited method) is checked once, under the first name met: the packages of SURFACE come
    first, in order, then the modules."""
    found: dict[str, tuple] = {}
    seen: set[int] = set()

    def put(qual, obj, kind):
        if id(obj) not in seen:
            seen.add(id(obj))
            found[qual] = (obj, kind)

    def add(qual, obj):
        if inspect.isclass(obj):
            put(qual, obj, "class")
            if not _module_of(obj).startswith(METHODS_UNCHECKED):
                for name, raw in _public_methods(obj):
                    if isinstance(raw, (property, cached_property)):
                        put(f"{qual}.{name}", raw, "property")
                    else:
                        put(f"{qual}.{name}", getattr(obj, name), "function")
        elif inspect.isfunction(obj):
            put(qual, obj, "function")

    for pkg in SURFACE:
        mod = importlib.import_module(pkg)
        for name in mod.__all__:
            add(f"{pkg}.{name}", getattr(mod, name))
    for modname in CHECKED_MODULES:
        mod = importlib.import_module(modname)
        names = getattr(mod, "__all__", None) or [n for n in vars(mod) if not n.startswith("_")]
        for name in names:
            obj = getattr(mod, name)
            if (inspect.isclass(obj) or inspect.isfunction(obj)) and _module_of(obj) == modname:
                add(f"{modname}.{name}", obj)
    return sorted((q, o, k) for q, (o, k) in found.items())


TARGETS = _targets()


def required_sections(obj, kind: str) -> set[str]:
    if kind == "property":
        return set()
    need = {"Examples"}
    if kind == "class" and issubclass(obj, BaseException):
        return need  # an exception type: its docstring says when it is raised
    if kind == "class":
        need.add("Attributes")
        if _takes_arguments(obj):
            need.add("Parameters")
        if _raises(_body(obj)):
            need.add("Raises")
        return need
    node = _body(obj)
    if _takes_arguments(obj):
        need.add("Parameters")
    if _yields(node):
        need.add("Yields")
    elif _returns_value(node):
        need.add("Returns")
    if _raises(node):
        need.add("Raises")
    return need


def missing_sections(obj, kind: str) -> set[str]:
    doc = obj.__doc__ if kind != "property" else (obj.__doc__ or getattr(obj, "func", obj).__doc__)
    have = sections(doc)
    missing = {s for s in required_sections(obj, kind) if s not in have}
    if "Examples" in have and ">>>" not in have["Examples"]:
        missing.add("Examples")
    return missing


@pytest.mark.parametrize("qual, obj, kind", TARGETS, ids=[t[0] for t in TARGETS])
def test_docstring_has_the_sections_that_apply(qual, obj, kind):
    if kind == "property":
        doc = obj.__doc__ or ""
        assert doc.strip(), f"{qual}: a property needs a docstring"
        return
    assert (obj.__doc__ or "").strip(), f"{qual} has no docstring"
    missing = missing_sections(obj, kind)
    assert not missing, f"{qual}: numpydoc section(s) missing: {sorted(missing)}"


def _raised_names(body: str) -> list[str]:
    """The exception names of a Raises section: the unindented lines, comma-separated."""
    names = []
    for line in body.splitlines():
        if line and not line[0].isspace():
            names += [n.strip() for n in line.split(",") if n.strip()]
    return names


@pytest.mark.parametrize("qual, obj, kind", TARGETS, ids=[t[0] for t in TARGETS])
def test_raises_names_real_exceptions(qual, obj, kind):
    body = sections(obj.__doc__).get("Raises")
    if body is None:
        return
    names = _raised_names(body)
    assert names, f"{qual}: an empty Raises section"
    for name in names:
        exc = getattr(fldisc.errors, name, None) or getattr(builtins, name, None)
        assert name in RAISES_OK or (inspect.isclass(exc) and issubclass(exc, BaseException)), (
            f"{qual}: Raises lists {name!r}, which is not an exception of fldisc.errors or a builtin")


def test_the_surface_is_covered():
    names = {q for q, _, _ in TARGETS}
    assert {"fldisc.simulate", "fldisc.ControlAffineSystem.param_values", "fldisc.FLScheme.verify",
            "fldisc.examples.Example.scheme", "fldisc.simulation.TrackingLaw.offsets",
            "fldisc.simulation.kernel.LoopLibrary.run"} <= names
    assert len(TARGETS) > 150
