"""Generated C for the hot loops: sympy expressions → C functions (with common-subexpression
elimination), a sparse solver with a static pivot order, the context that turns a failure
to generate into :class:`~fldisc.errors.CompilationError`, and ``cached_source``, which
keeps generated source on disk under a hash of its sympy inputs (so a warm cache skips
common-subexpression elimination and printing). The libraries are built and cached by
:mod:`fldisc.numeric.toolchain` (its names are available here too).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.printing.c import C99CodePrinter

from ..errors import CompilationError
from .toolchain import (CACHE_MAX_BYTES, CACHE_MAX_FILES, CFLAGS, COMPILE_TIMEOUT, CompilerUnavailable,  # noqa: F401
                        build, build_key, cache_dir, compiler, compiler_problem, compiler_version, evict,
                        private_dir, run_bounded)


class _Printer(C99CodePrinter):
    """C99 with small integer powers written as products (x*x instead of pow(x, 2))."""

    def _print_Pow(self, expr):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 1 <= abs(int(exp)) <= 4 and (base.is_Symbol or base.is_Atom):
            prod = "*".join([self._print(base)] * abs(int(exp)))
            return f"({prod})" if exp > 0 else f"(1.0/({prod}))"
        return super()._print_Pow(expr)

    def _print_Rational(self, expr):
        return f"({float(expr.p)!r}/{float(expr.q)!r})"

    def _print_Integer(self, expr):
        return f"{float(expr)!r}"


_PRINTER = _Printer()

#: The version of the C generators: bumped whenever the text they print for the same inputs
#: changes (it is part of every key of ``cached_source``).
GENERATOR_VERSION = 1


def source_key(tag: str, inputs) -> str:
    """The hash that names generated source: the tag, the generator's version, sympy's version
    and the ``srepr`` of every input.

    Parameters
    ----------
    tag : str
        What is generated (the file's prefix).
    inputs : iterable
        The sympy objects (or plain values) the generated text is a function of.

    Returns
    -------
    str
        24 hexadecimal digits of a SHA-256.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.numeric import ccode
    >>> x = sp.Symbol("x")
    >>> ccode.source_key("f", [x**2]) == ccode.source_key("f", [x**2])
    True
    >>> ccode.source_key("f", [x**2]) == ccode.source_key("f", [x**3])
    False
    """
    parts = [tag, str(GENERATOR_VERSION), sp.__version__, *(sp.srepr(i) for i in inputs)]
    return hashlib.sha256("\x00".join(parts).encode()).hexdigest()[:24]


def cached_source(tag: str, inputs, generate: Callable[[], str]) -> str:
    """``generate()``, kept in the cache folder of the libraries under :func:`source_key` of
    ``inputs``: read back on a later call (in any process) instead of generated again.

    The file is written atomically; one that cannot be read or written is regenerated (the
    cache is an optimisation, never a source of errors). The least recently used sources
    beyond the cache's bounds are removed like the libraries.

    Parameters
    ----------
    tag : str
        The prefix of the file's name.
    inputs : iterable
        Everything the generated text depends on (sympy objects, numbers, strings).
    generate : callable
        Returns the source; called only when it is not cached.

    Returns
    -------
    str

    Raises
    ------
    CompilationError
        From ``generate`` (or when no cache folder is usable).

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.numeric import ccode
    >>> a = sp.Symbol("a")
    >>> make = lambda: ccode.c_function("twice", [("x", [a])], [2 * a])
    >>> first = ccode.cached_source("doctest", [a, 2 * a], make)
    >>> ccode.cached_source("doctest", [a, 2 * a], lambda: "not called") == first
    True
    """
    folder = cache_dir()
    path = folder / f"{tag}_{source_key(tag, inputs)}.c"
    try:
        text = path.read_text()
        os.utime(path)
        return text
    except OSError:
        pass
    text = generate()
    _write_atomically(path, text)
    evict(folder, pattern="*.c")
    return text


def _write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file (a reader never sees half a file);
    a failure leaves nothing behind."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    except OSError:
        return
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)


def c_body(groups: Sequence[tuple[str, Sequence[sp.Symbol]]], exprs: Sequence) -> tuple[list[str], list[str]]:
    """(statements, C expressions of ``exprs``): the arguments of each group read into locals
    (``("x", x)`` makes x[0], x[1], … the values of the symbols x) and the common
    subexpressions computed once.

    Parameters
    ----------
    groups : sequence of (str, sequence of sympy Symbol)
        The C array names and the symbols they hold, in order.
    exprs : sequence of sympy expressions

    Returns
    -------
    statements : list of str
        C declarations (``const double …;``), indented by four spaces.
    values : list of str
        One C expression per entry of ``exprs``.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.numeric import ccode
    >>> x, y = sp.symbols("x y")
    >>> lines, values = ccode.c_body([("x", [x, y])], [x * y + sp.sin(x * y)])
    >>> [ln.strip() for ln in lines], values
    (['const double _a0 = x[0];', 'const double _a1 = x[1];', 'const double _t0 = _a0*_a1;'], ['_t0 + sin(_t0)'])
    """
    lines, rename, k = [], {}, 0
    for g, syms in groups:
        for i, s in enumerate(syms):
            c = sp.Symbol(f"_a{k}")
            k += 1
            rename[s] = c
            lines.append(f"    const double {c} = {g}[{i}];")
        if not syms:
            lines.append(f"    (void){g};")
    exprs = [sp.sympify(e).xreplace(rename) for e in exprs]
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_t"), order="none")
    for t, e in subs:
        lines.append(f"    const double {t} = {_PRINTER.doprint(e)};")
    return lines, [_PRINTER.doprint(e) for e in reduced]


def c_function(name: str, groups: Sequence[tuple[str, Sequence[sp.Symbol]]], exprs: Sequence) -> str:
    """The C source of ``static void name(const double *a, …, double *out)`` writing the
    entries of ``exprs`` into ``out`` (see :func:`c_body`).

    Parameters
    ----------
    name : str
        The C function's name.
    groups : sequence of (str, sequence of sympy Symbol)
        Its array arguments and the symbols they hold.
    exprs : sequence of sympy expressions
        Written to out[0], out[1], …

    Returns
    -------
    str
        C99 source (small integer powers as products).

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.numeric import ccode
    >>> x, a = sp.symbols("x a")
    >>> print(ccode.c_function("f", [("x", [x]), ("p", [a])], [a * x**2]))
    static void f(const double *x, const double *p, double *out) {
        const double _a0 = x[0];
        const double _a1 = p[0];
        out[0] = (_a0*_a0)*_a1;
    }
    """
    args = ", ".join(f"const double *{g}" for g, _ in groups)
    lines, values = c_body(groups, exprs)
    out = [f"    out[{i}] = {v};" for i, v in enumerate(values)] or ["    (void)out;"]
    return "\n".join([f"static void {name}({args}{', ' if args else ''}double *out) {{"] + lines + out + ["}"])


@contextmanager
def generating(owner: str):
    """A context in which every failure to generate C becomes a CompilationError.

    sympy's C printer raises for functions C99 lacks (``besselj``); the callers' fallbacks
    need one exception type that says what could not be generated and why.

    Parameters
    ----------
    owner : str
        What is being generated, for the message.

    Yields
    ------
    None

    Raises
    ------
    CompilationError
        From any exception raised inside (KeyboardInterrupt and other non-errors pass).

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.numeric import ccode
    >>> x = sp.Symbol("x")
    >>> with ccode.generating("demo"):
    ...     ccode.c_function("f", [("x", [x])], [sp.besselj(0, x)])
    Traceback (most recent call last):
    ...
    fldisc.errors.CompilationError: generating C for demo failed: PrintMethodNotImplementedError: Unsupported by ...: besselj...
    """
    try:
        yield
    except CompilationError:
        raise
    except Exception as exc:
        raise CompilationError(f"generating C for {owner} failed: {type(exc).__name__}: {exc}") from exc


def static_pivot_order(J) -> list[int]:
    """A row order for eliminating the (numeric, square) matrix ``J`` without pivoting: the
    pivots partial pivoting chooses at this point (a generic point of the Jacobian).

    Parameters
    ----------
    J : array-like, (n, n)
        The matrix at a generic point.

    Returns
    -------
    list of int
        perm with row perm[k] as the k-th pivot row; the identity order when J is singular.

    Examples
    --------
    >>> from fldisc.numeric import ccode
    >>> ccode.static_pivot_order([[1.0, 2.0], [3.0, 4.0]])
    [1, 0]
    """
    A = np.array(J, dtype=float)
    n = len(A)
    perm = list(range(n))
    for k in range(n):
        p = k + int(np.argmax(np.abs(A[k:, k])))
        if A[p, k] == 0.0:
            return list(range(n))
        A[[k, p]], perm[k], perm[p] = A[[p, k]], perm[p], perm[k]
        A[k + 1:, k:] -= np.outer(A[k + 1:, k] / A[k, k], A[k, k:])
    return perm


def sparse_solve(name: str, groups, matrix: sp.MatrixBase, perm: Sequence[int]) -> str:
    """C source of ``static int name(<groups>, double *b)``: evaluate the square ``matrix`` (in
    the symbols of ``groups``) and solve matrix · y = b in place (b becomes y), by elimination
    with the static row order ``perm`` and no pivoting: straight-line code on the structural
    nonzeros (and their fill-in) only. Returns 1, leaving b unchanged, when a pivot is tiny
    compared with its row (the caller then solves with partial pivoting).

    Parameters
    ----------
    name : str
        The C function's name.
    groups : sequence of (str, sequence of sympy Symbol)
        Its array arguments and the symbols the matrix is written in.
    matrix : sympy Matrix
        Square, n×n.
    perm : sequence of int
        The static row order (e.g. :func:`static_pivot_order` at a generic point).

    Returns
    -------
    str
        C99 source of the solver.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.numeric import ccode
    >>> x = sp.Symbol("x")
    >>> src = ccode.sparse_solve("solve", [("x", [x])], sp.Matrix([[1, 0], [x, 2]]), [0, 1])
    >>> src.splitlines()[0], "a0_1" in src
    ('static int solve(const double *x, double *b) {', False)
    """
    n = matrix.rows
    nz = {(i, j) for i in range(n) for j in range(n) if matrix[perm[i], j] != 0}
    order = sorted(nz)
    lines, values = c_body(groups, [matrix[perm[i], j] for i, j in order])
    args = ", ".join(f"const double *{g}" for g, _ in groups)
    lines = [f"static int {name}({args}, double *b) {{"] + lines
    lines += [f"    double a{i}_{j} = {v};" for (i, j), v in zip(order, values)]
    lines += [f"    double c{i} = b[{perm[i]}];" for i in range(n)]
    for k in range(n):
        if (k, k) not in nz:
            lines.append("    return 1;")
            break
        row = [f"fabs(a{k}_{j})" for j in range(n) if (k, j) in nz]
        lines.append(f"    {{ double s = {' + '.join(row)}; if (!(fabs(a{k}_{k}) > 1e-12 * s)) return 1; }}")
        for i in range(k + 1, n):
            if (i, k) not in nz:
                continue
            lines.append(f"    {{ const double f = a{i}_{k} / a{k}_{k};")
            for j in range(k + 1, n):
                if (k, j) in nz:
                    if (i, j) not in nz:
                        nz.add((i, j))
                        lines.append(f"      double a{i}_{j} = 0.0;")
                    lines.append(f"      a{i}_{j} -= f * a{k}_{j};")
            lines.append(f"      c{i} -= f * c{k}; }}")
    for i in reversed(range(n)):
        terms = "".join(f" - a{i}_{j} * c{j}" for j in range(i + 1, n) if (i, j) in nz)
        lines.append(f"    c{i} = (c{i}{terms}) / a{i}_{i};")
    lines += [f"    b[{j}] = c{j};" for j in range(n)]
    lines.append("    return 0;\n}")
    return _hoist_fill(lines)


def _hoist_fill(lines: list[str]) -> str:
    """Move the declarations of fill-in entries (``double aI_J = 0.0;`` inside a block) to the
    top of the function, so that they outlive their block."""
    fill = [ln.strip() for ln in lines if ln.startswith("      double a") and ln.strip().endswith("= 0.0;")]
    body = [ln for ln in lines if not (ln.startswith("      double a") and ln.strip() in fill)]
    return "\n".join(body[:1] + ["    " + f for f in fill] + body[1:])
