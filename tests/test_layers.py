"""The import graph of fldisc: layers without a cycle, no hidden imports, no private names across
modules.

Every module of the package is read with :mod:`ast` (nothing is imported), and every import
statement is resolved to the fldisc module it loads, at module level and inside functions,
relative or absolute. The layers, lowest first:

0 base       errors, budget, verdict, _frozen, _params, _sym, _branches, _singular, domain,
             pointwise/, numeric/
1 model      systems, systems_general, geometry, flows
2 linearization/
3 maps/
4 schemes/
5 simulation/, grizzle/, flatness/
6 examples/
7 interop, plots/, widgets/
8 the package itself (``fldisc/__init__.py``), which gathers the public names

The checks:

(a) no import runs up the order (a module imports only its own layer and the layers below);
(b) no import inside a function, except of an optional third-party dependency (``OPTIONAL``),
    and no ``importlib.import_module`` or ``__import__`` call except in ``DYNAMIC`` (each with
    its reason);
(c) no import of another module's private name (``from .base import _helper``); importing a
    private *module* (``from .. import _sym``) is fine, since its public names are shared within
    the package by design; and no use of another module's private attribute: ``obj._name`` (or
    ``getattr(obj, "_name")``) in a module that does not define ``_name`` itself (a def, a class,
    an assignment in a class body or at module level, ``self._name = ...``,
    ``object.__setattr__(self, "_name", ...)``, any other assignment of ``x._name`` in it, or a
    ``__slots__`` entry), except on ``self`` and ``cls`` and for the third-party private API of
    ``FOREIGN_PRIVATE`` (each with its reason);
(d) no cycle among fldisc's modules. Importing ``fldisc.a.b`` runs ``fldisc/a/__init__.py``
    first, so such an import is an arrow to the package ``fldisc.a`` too (unless the importer is
    inside ``fldisc.a``: a package's own modules are loaded while it loads). Imports under
    ``if TYPE_CHECKING:`` never run: (a) and (c) read them, (d) does not.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "fldisc"

#: The layers, lowest first: a module belongs to the layer of the longest prefix listed here.
LAYERS = (
    ("base", ("fldisc.errors", "fldisc.budget", "fldisc.verdict", "fldisc._frozen", "fldisc._params",
              "fldisc._sym", "fldisc._branches", "fldisc._singular", "fldisc.domain", "fldisc.pointwise",
              "fldisc.numeric")),
    ("model", ("fldisc.systems", "fldisc.systems_general", "fldisc.geometry", "fldisc.flows")),
    ("linearization", ("fldisc.linearization",)),
    ("maps", ("fldisc.maps",)),
    ("schemes", ("fldisc.schemes",)),
    ("simulation, grizzle, flatness", ("fldisc.simulation", "fldisc.grizzle", "fldisc.flatness")),
    ("examples", ("fldisc.examples",)),
    ("interop, plots, widgets", ("fldisc.interop", "fldisc.plots", "fldisc.widgets")),
    ("the package", ("fldisc",)),
)

#: Third-party packages that may be imported inside a function, and why.
OPTIONAL = {
    "matplotlib": "the plotting backend of fldisc.plots; `import fldisc` works without it",
    "ipywidgets": "the live explorer's widgets, needed only in a Jupyter kernel",
    "control": "python-control, an optional extra used only by fldisc.interop",
    "playwright": "the headless browser of the rendered-book checks, a test extra",
    "PIL": "Pillow, which only writes the explorer's PNG frames (comes with matplotlib)",
    "casadi": "a competitor in the benchmarks, an optional extra",
    "IPython": "display of widgets and HTML, present only in a kernel",
}

#: Private attributes of other libraries' objects that fldisc must use, and why.
FOREIGN_PRIVATE = {
    "_repr_mimebundle_": "IPython's display protocol, public by convention despite its underscore: the "
                         "explorer shows itself through its ipywidgets box's own bundle",
}

#: (module, function) pairs allowed to call importlib.import_module or __import__, and why.
DYNAMIC = {
    ("fldisc", "__getattr__"): "the lazy loader of fldisc.plots and fldisc.widgets, which need "
                               "matplotlib (and ipywidgets): `import fldisc` works without them",
}


@dataclass(frozen=True)
class Import:
    """One resolved import statement: ``importer`` (line ``line``) loads the fldisc module
    ``target`` (or a third-party module when ``target`` does not start with ``fldisc``) and
    takes the names ``names`` from it (empty for ``import x``)."""

    importer: str
    line: int
    target: str
    names: tuple
    function: str | None
    typing_only: bool

    @property
    def where(self) -> str:
        return f"{module_path(self.importer)}:{self.line}"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def module_path(name: str) -> str:
    return str(MODULES[name].relative_to(ROOT))


def is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def layer(name: str) -> int:
    """The index in LAYERS of the longest prefix of ``name`` (KeyError for an unmapped module)."""
    best, index = "", None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (name == prefix or name.startswith(prefix + ".")) and len(prefix) > len(best):
                best, index = prefix, i
    if index is None:
        raise KeyError(name)
    return index


def absolute(importer: str, node: ast.ImportFrom) -> str:
    """The module a ``from ... import`` statement of ``importer`` names, made absolute."""
    if not node.level:
        return node.module
    package = importer.split(".")
    if not is_package(importer):
        package.pop()
    base = package[: len(package) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def statements(tree: ast.Module):
    """(node, enclosing function name or None, under TYPE_CHECKING) for every node of the tree."""
    def walk(node, function, typing_only):
        for child in ast.iter_child_nodes(node):
            inner = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else function
            yield child, function, typing_only
            typing = typing_only or (isinstance(child, ast.If) and is_type_checking(child))
            yield from walk(child, inner, typing)
    yield from walk(tree, None, False)


def imports_of(name: str):
    """Every import statement of the module ``name``, resolved (one Import per target module)."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"), filename=str(MODULES[name]))
    for node, function, typing_only in statements(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(name, node.lineno, alias.name, (), function, typing_only)
        elif isinstance(node, ast.ImportFrom):
            target = absolute(name, node)
            modules = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in MODULES]
            names = tuple(a.name for a in node.names if f"{target}.{a.name}" not in MODULES)
            for module in modules:
                yield Import(name, node.lineno, module, (), function, typing_only)
            if names or not modules:
                yield Import(name, node.lineno, target, names, function, typing_only)


def dynamic_imports_of(name: str):
    """(line, function) of every call of importlib.import_module or __import__ in ``name``."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    for node, function, _ in statements(tree):
        if isinstance(node, ast.Call):
            f = node.func
            if (isinstance(f, ast.Attribute) and f.attr == "import_module") or (
                    isinstance(f, ast.Name) and f.id in ("__import__", "import_module")):
                yield node.lineno, function


def is_private(attr: str) -> bool:
    """Whether ``attr`` is private: a leading underscore, and not a dunder such as ``__init__``."""
    return attr.startswith("_") and not (attr.startswith("__") and attr.endswith("__"))


def is_own(node: ast.expr) -> bool:
    """Whether ``node`` is ``self`` or ``cls``, whose private attributes are the class's own."""
    return isinstance(node, ast.Name) and node.id in ("self", "cls")


def string_argument(call: ast.Call, index: int) -> str | None:
    """The positional argument ``index`` of ``call`` when it is a string literal, else None."""
    if len(call.args) > index and isinstance(call.args[index], ast.Constant):
        value = call.args[index].value
        return value if isinstance(value, str) else None
    return None


def defined_names(tree: ast.Module) -> set[str]:
    """The names a module defines for itself: defs and classes at any depth, assignments at module
    level or in a class body, attributes it assigns (``self._x = ...``, or its own mark on a
    foreign object such as a matplotlib figure, by assignment, ``object.__setattr__`` or
    ``setattr``) and the entries of ``__slots__``."""
    names = set()
    bodies = [tree.body] + [n.body for n in ast.walk(tree) if isinstance(n, ast.ClassDef)]
    for body in bodies:
        for stmt in body:
            targets = stmt.targets if isinstance(stmt, ast.Assign) else (
                [stmt.target] if isinstance(stmt, (ast.AnnAssign, ast.AugAssign)) else [])
            for target in targets:
                for n in ast.walk(target):
                    if isinstance(n, ast.Name):
                        names.add(n.id)
                if isinstance(target, ast.Name) and target.id == "__slots__":
                    names.update(c.value for c in ast.walk(stmt.value)
                                 if isinstance(c, ast.Constant) and isinstance(c.value, str))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Call) and isinstance(node.func, (ast.Attribute, ast.Name)):
            func = node.func.attr if isinstance(node.func, ast.Attribute) else node.func.id
            if func in ("__setattr__", "setattr") and (name := string_argument(node, 1)):
                names.add(name)
    return names


def private_attribute_uses(tree: ast.Module):
    """(line, attribute) of every use of a private attribute the module does not define, on an
    object other than ``self``/``cls``: ``obj._name`` or ``getattr``/``hasattr(obj, "_name")``."""
    own = defined_names(tree) | set(FOREIGN_PRIVATE)
    for node in sorted(ast.walk(tree), key=lambda n: getattr(n, "lineno", 0)):
        if isinstance(node, ast.Attribute) and not is_own(node.value):
            attr = node.attr
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
              and node.func.id in ("getattr", "hasattr") and node.args and not is_own(node.args[0])):
            attr = string_argument(node, 1)
        else:
            continue
        if attr and is_private(attr) and attr not in own:
            yield node.lineno, attr


IMPORTS = [imp for name in MODULES for imp in imports_of(name)]
INTERNAL = [imp for imp in IMPORTS if imp.target == "fldisc" or imp.target.startswith("fldisc.")]


def owner_module(target: str) -> str | None:
    """The fldisc module a target names (a name inside a module resolves to the module)."""
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target or None


def arrows() -> dict[str, set[str]]:
    """The runtime import graph: module → the fldisc modules its import statements load."""
    graph = {name: set() for name in MODULES}
    for imp in INTERNAL:
        if imp.typing_only:
            continue
        target = owner_module(imp.target)
        if target != imp.importer:
            graph[imp.importer].add(target)
        parts = target.split(".")
        for package in (".".join(parts[:k]) for k in range(1, len(parts))):
            if not imp.importer.startswith(package + "."):
                graph[imp.importer].add(package)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def shortest_cycle(graph: dict[str, set[str]], start: str) -> list[str]:
    """The shortest cycle through ``start`` (breadth first), as a list from start back to it."""
    previous, frontier = {start: None}, [start]
    while frontier:
        following = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w == start:
                    path = [v]
                    while previous[path[-1]] is not None:
                        path.append(previous[path[-1]])
                    return [start, *reversed(path[:-1]), start] if len(path) > 1 else [start, start]
                if w not in previous:
                    previous[w] = v
                    following.append(w)
        frontier = following
    return []


def layer_label(name: str) -> str:
    return f"{name} (layer {layer(name)}, {LAYERS[layer(name)][0]})"


# --- the checks --------------------------------------------------------------------------------

def test_every_module_has_a_layer():
    unmapped = []
    for name in MODULES:
        try:
            layer(name)
        except KeyError:
            unmapped.append(f"{module_path(name)}: {name} is in no layer; add it to LAYERS")
    assert not unmapped, "\n".join(unmapped)


def test_no_import_runs_up_the_layers():
    wrong = [f"{imp.where}: {layer_label(imp.importer)} → {layer_label(owner_module(imp.target))} "
             f"runs up the layer order"
             for imp in INTERNAL if layer(owner_module(imp.target)) > layer(imp.importer)]
    assert not wrong, "\n".join(wrong)


def test_no_import_inside_a_function():
    wrong = [f"{imp.where}: {imp.importer} imports {imp.target} inside {imp.function}(); "
             f"import it at the top of the module"
             for imp in IMPORTS
             if imp.function is not None and imp.target.partition(".")[0] not in OPTIONAL]
    wrong += [f"{module_path(name)}:{line}: {name} imports a module by name inside {function}()"
              for name in MODULES for line, function in dynamic_imports_of(name)
              if (name, function) not in DYNAMIC]
    assert not wrong, "\n".join(wrong)


def test_no_private_name_crosses_a_module():
    wrong = [f"{imp.where}: {imp.importer} → {imp.target}.{n}: {n} is private to {imp.target}; "
             f"make it public (or move it)"
             for imp in INTERNAL if owner_module(imp.target) != imp.importer
             for n in imp.names if n.startswith("_") and not n.startswith("__")]
    assert not wrong, "\n".join(wrong)


def test_no_private_attribute_crosses_a_module():
    wrong = [f"{module_path(name)}:{line}: {name} uses the private attribute {attr}, which it does not "
             f"define; use (or add) a public name of the module that owns it"
             for name, path in MODULES.items()
             for line, attr in private_attribute_uses(ast.parse(path.read_text(encoding="utf-8")))]
    assert not wrong, "\n".join(wrong)


def test_no_import_cycle():
    graph = arrows()
    found = cycles(graph)
    lines = []
    for component in found:
        members = set(component)
        up = sorted(f"{a} → {b}" for a in component for b in graph[a] if b in members and layer(b) > layer(a))
        lines.append(f"{len(component)} modules import each other in a cycle: {', '.join(component)}")
        lines.append("  for example " + " → ".join(shortest_cycle(graph, component[0])))
        lines.append("  its arrows up the layers: " + ("; ".join(up) or "none (a cycle inside one layer)"))
    assert not found, "\n".join(lines)


# --- the reader itself, on small cases whose answer is known ------------------------------------

@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
    ({"a": {"b"}, "b": {"a"}, "c": {"a"}}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"d"}}, [["a", "b", "c"]]),
    ({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c"}}, [["a", "b"], ["c", "d"]]),
])
def test_cycles_finds_the_strongly_connected_components(graph, expected):
    assert sorted(cycles(graph)) == expected


def test_shortest_cycle_walks_back_to_its_start():
    graph = {"a": {"b", "d"}, "b": {"c"}, "c": {"a"}, "d": {"e"}, "e": {"f"}, "f": {"a"}}
    assert shortest_cycle(graph, "a") == ["a", "b", "c", "a"]
    assert shortest_cycle({"a": {"a"}}, "a") == ["a", "a"]
    assert shortest_cycle({"a": {"b"}, "b": set()}, "a") == []


def test_relative_imports_resolve_to_modules():
    assert absolute("fldisc.schemes.fl", ast.parse("from ..maps import x").body[0]) == "fldisc.maps"
    assert absolute("fldisc.schemes", ast.parse("from .fl import x").body[0]) == "fldisc.schemes.fl"
    assert absolute("fldisc", ast.parse("from . import errors").body[0]) == "fldisc"
    assert absolute("fldisc.maps.lift", ast.parse("from . import base").body[0]) == "fldisc.maps"
    found = {(imp.target, imp.names) for imp in imports_of("fldisc.linearization.outputs")}
    assert ("fldisc._singular", ()) in found
    assert ("fldisc.linearization.transform", ("Linearization",)) in found


def test_an_import_of_a_submodule_loads_its_package_first():
    graph = arrows()
    assert {"fldisc.simulation.laws", "fldisc.simulation"} <= graph["fldisc.interop"]
    assert "fldisc.linearization" not in graph["fldisc.linearization.outputs"]    # its own package
    assert "fldisc" not in graph["fldisc.interop"]


PRIVATE_CASES = """
import other

class Box:
    __slots__ = ("_slot",)
    _shared = {}

    def __init__(self, lin):
        self._mine = lin._phi                     # 1: _phi belongs to another module
        object.__setattr__(self, "_set", 1)

    def _helper(self, other_box):
        return other_box._mine, other_box._set, other_box._slot, Box._shared, self._anything

def use(lin, nt, fig):
    fig._mark = 1                                 # this module's own mark on a foreign object
    getattr(lin, "_gain_law"), fig._mark          # 2: the same by name
    getattr(lin, "_helper")                       # defined here: fine
    lin.__class__, nt._repr_mimebundle_           # a dunder; an allowed foreign name
    return other._private(lin)                    # 3: a module's private function
"""


def test_private_attribute_uses_flags_only_foreign_private_names():
    found = [attr for _, attr in private_attribute_uses(ast.parse(PRIVATE_CASES))]
    assert found == ["_phi", "_gain_law", "_private"]
    assert {"_slot", "_shared", "_mine", "_set", "_helper", "_mark", "Box"} <= defined_names(ast.parse(PRIVATE_CASES))


def test_layers_follow_the_contract():
    assert layer("fldisc.pointwise.series") == layer("fldisc._sym") == 0
    assert layer("fldisc.systems") == 1 < layer("fldisc.linearization.transform") == 2
    assert layer("fldisc.schemes.fl") == 4 < layer("fldisc.simulation.loops") == 5
    assert layer("fldisc.examples._base") == 6 < layer("fldisc.interop") == 7 < layer("fldisc") == 8
    with pytest.raises(KeyError):
        layer("fldiscx")
