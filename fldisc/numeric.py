"""sympy → fast numeric callables, with common-subexpression elimination, compiled once.

- :func:`compile_matrix` lambdifies a sympy matrix with ``cse=True`` into a numpy function of
  groups of arguments returning an array of the matrix's shape (one point);
- :func:`compile_scalar` gives the same values as a tuple of Python floats, computed with
  ``math`` (the fast path of one trajectory: no array is allocated);
- :func:`compile_batch` evaluates on a batch, arrays of shape (N, len(group)) in, (N, k) out;
- :func:`compile_program` compiles a fused sequence of stages (e.g. a closed-loop step: the
  control, the image Φ(ξ⁺), then Φ⁻¹ and a Newton correction), each stage reduced by ``cse``,
  into one generated Python function; its body can be inlined into a generated loop
  (:mod:`fldisc.simulate` does so).

Everything is cached on the (immutable) expressions, so each scheme, transformation and feedback
is compiled once per process.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import sympy as sp

from .errors import InvalidInputError


@lru_cache(maxsize=512)
def _compile(expr: sp.ImmutableMatrix, groups: tuple[tuple[sp.Symbol, ...], ...]):
    return sp.lambdify([list(g) for g in groups], expr, modules="numpy", cse=True)


def compile_matrix(expr, *groups: Sequence[sp.Symbol]):
    """A numpy function ``fun(*values)`` evaluating ``expr`` (a sympy matrix), returned as a
    float array of the matrix's shape. ``groups`` are the argument groups, e.g. ``(x, u)``; each
    value is a sequence of floats of the group's length.
    """
    expr = sp.ImmutableMatrix(expr)
    key = tuple(tuple(g) for g in groups)
    raw = _compile(expr, key)
    shape = expr.shape

    def fun(*values):
        return np.asarray(raw(*values), dtype=float).reshape(shape)

    fun.expr = expr
    return fun


# --- fused, multi-stage programs -------------------------------------------------------------
#
# compile_matrix goes through lambdify and a numpy call per matrix, which is right for symbolic
# checks and for a few evaluations, but a closed loop of a thousand steps needs the step itself to
# be cheap: one Python function doing the arithmetic on floats (``module="math"``), or on the
# columns of a batch (``module="numpy"``), with no array allocation per matrix. A *program* is a
# sequence of stages, each assigning new symbols from expressions in the inputs and in earlier
# stages; each stage is reduced by common-subexpression elimination and printed as Python.
# Stages keep expressions small: Φ⁻¹ is a stage after the stage that computes its argument,
# instead of being substituted into it.

_PRINTERS = {}


def _fast_pow(printer_cls):
    """A printer that writes small integer powers of a name as products, parenthesized (x*x is
    faster than x**2 for floats, and than numpy's general power for arrays); after ``cse`` the
    bases of powers are names."""

    class FastPow(printer_cls):
        def _print_Pow(self, expr, rational=False):
            base, exp = expr.as_base_exp()
            if exp.is_Integer and 1 <= abs(int(exp)) <= 4 and base.is_Symbol:
                prod = "*".join([self._print(base)] * abs(int(exp)))
                return f"({prod})" if exp > 0 else f"(1/({prod}))"
            return super()._print_Pow(expr, rational=rational)

    return FastPow


def _printer(module: str):
    if module not in _PRINTERS:
        if module == "math":
            from sympy.printing.pycode import PythonCodePrinter
            _PRINTERS[module] = _fast_pow(PythonCodePrinter)({"fully_qualified_modules": True})
        elif module == "numpy":
            from sympy.printing.numpy import NumPyPrinter
            _PRINTERS[module] = _fast_pow(NumPyPrinter)({"fully_qualified_modules": True})
        else:
            raise InvalidInputError(f"compile_program: module must be 'math' or 'numpy', got {module!r}")
    return _PRINTERS[module]


class Program:
    """A compiled multi-stage program; see :func:`compile_program`.

    Calling it with one sequence of values per input group returns the tuple of outputs (floats for
    ``module="math"``; arrays, or scalars for constant outputs, for ``module="numpy"``).
    ``source`` is the generated Python; ``lines(indent)`` is its body, for inlining into a loop
    (it reads the input names ``names[s]`` and assigns the names of every stage).
    """

    def __init__(self, name, module, names, body, outputs, fun):
        self.name, self.module, self.names = name, module, names
        self._body, self.outputs, self._fun = body, outputs, fun
        self.source = fun.__fldisc_source__

    def __call__(self, *values):
        return self._fun(*values)

    def lines(self, indent: str = "") -> list[str]:
        return [indent + line for line in self._body]

    def __repr__(self) -> str:
        return f"Program({self.name!r}, {self.module}, {len(self._body)} lines)"


def program_body(inputs, stages, outputs, module: str):
    """(input names per group, body lines, output names, renaming) of a program, without
    compiling it (see :func:`compile_program`). A stage target whose expression reduces to a
    symbol or a number is not assigned but substituted downstream (copy propagation), so that
    e.g. a residual z2 − z2 vanishes before it is printed; an output that is a name is returned
    under that name."""
    printer = _printer(module)
    rename = {}
    counter = [0]

    def fresh(sym):
        name = f"_v{counter[0]}"
        counter[0] += 1
        rename[sym] = sp.Symbol(name)
        return name

    groups = []
    for g in inputs:
        groups.append(tuple(fresh(s) for s in g))
    body = []
    tmp = sp.numbered_symbols("_t")
    for targets, exprs in stages:
        if len(exprs) != len(targets):
            raise InvalidInputError("compile_program: a stage needs one expression per target")
        exprs = [sp.sympify(e).xreplace(rename) for e in exprs]
        subs, reduced = sp.cse(exprs, symbols=tmp, order="none")
        for t, e in subs:
            body.append(f"{t} = {printer.doprint(e)}")
        for s, e in zip(targets, reduced):
            if isinstance(e, (sp.Symbol, sp.Number)):
                rename[s] = e
            else:
                body.append(f"{fresh(s)} = {printer.doprint(e)}")
    outs = [sp.sympify(e).xreplace(rename) for e in outputs]
    subs, reduced = sp.cse(outs, symbols=tmp, order="none")
    for t, e in subs:
        body.append(f"{t} = {printer.doprint(e)}")
    out_names = []
    for i, e in enumerate(reduced):
        if isinstance(e, sp.Symbol):
            out_names.append(str(e))
        else:
            body.append(f"_o{i} = {printer.doprint(e)}")
            out_names.append(f"_o{i}")
    return groups, body, out_names, rename


def exec_source(source: str, name: str, extra=None):
    """Execute generated ``source`` defining ``name`` in a namespace with math and numpy."""
    namespace = {"math": math, "numpy": np}
    if extra:
        namespace.update(extra)
    code = compile(source, f"<fldisc-generated {name}>", "exec")
    exec(code, namespace)  # noqa: S102 - our own generated code, from sympy printers
    fun = namespace[name]
    fun.__fldisc_source__ = source
    return fun


@lru_cache(maxsize=256)
def _compile_program(inputs, stages, outputs, module, name):
    groups, body, out_names, _ = program_body(inputs, stages, outputs, module)
    args = [f"_g{i}" for i in range(len(groups))]
    src = [f"def {name}({', '.join(args)}):"]
    for a, g in zip(args, groups):
        if g:
            src.append(f"    [{', '.join(g)}] = {a}")
    src += ["    " + line for line in body]
    src.append(f"    return ({', '.join(out_names)}{',' if len(out_names) == 1 else ''})")
    fun = exec_source("\n".join(src) + "\n", name)
    return Program(name, module, groups, body, out_names, fun)


def compile_program(inputs: Sequence[Sequence[sp.Symbol]], stages, outputs, module: str = "math",
                    name: str = "program") -> Program:
    """Compile a fused multi-stage program (cached on its expressions).

    ``inputs``: argument groups of symbols; ``stages``: pairs (targets, expressions) evaluated in
    order, each expression in the inputs and the targets of earlier stages; ``outputs``: the
    expressions returned. Every stage is reduced by ``sympy.cse``. With ``module="math"`` the
    program computes on Python floats (a domain error such as the square root of a negative
    number or a division by zero raises ``ValueError``/``ZeroDivisionError``); with
    ``module="numpy"`` each input value may be an array (a column of a batch), and domain errors
    give NaN or inf.
    """
    if not name.isidentifier():
        raise InvalidInputError(f"compile_program: the name {name!r} is not a Python identifier")
    key_inputs = tuple(tuple(g) for g in inputs)
    key_stages = tuple((tuple(t), tuple(sp.sympify(e) for e in ex)) for t, ex in stages)
    key_outputs = tuple(sp.sympify(e) for e in outputs)
    return _compile_program(key_inputs, key_stages, key_outputs, module, name)


def compile_scalar(expr, *groups: Sequence[sp.Symbol]) -> Program:
    """A pure-Python (``math``) function of the argument groups returning the entries of ``expr``
    (a sympy matrix, flattened row by row) as a tuple of floats: the fast path for one point."""
    expr = sp.ImmutableMatrix(expr)
    return compile_program(groups, (), list(expr), module="math", name="scalar_fun")


def compile_batch(expr, *groups: Sequence[sp.Symbol]):
    """A numpy function evaluating the entries of ``expr`` on a batch: each argument is an array
    of shape (N, len(group)) (or (len(group),), broadcast); the result has shape (N, len(expr))."""
    expr = sp.ImmutableMatrix(expr)
    prog = compile_program(groups, (), list(expr), module="numpy", name="batch_fun")
    size = len(expr)

    def fun(*values):
        cols = [np.atleast_2d(np.asarray(v, dtype=float)).T for v in values]
        outs = prog(*cols)
        N = max([c.shape[1] for c in cols if c.ndim == 2] + [1])
        res = np.empty((N, size))
        for j, o in enumerate(outs):
            res[:, j] = o
        return res

    fun.program = prog
    return fun
