"""Generated C for the hot loops: sympy expressions → C functions (with common-subexpression
elimination) → a shared library built by the system's C compiler and loaded with ctypes.

A library is built once per source text: it is cached on disk under ``$FLDISC_CACHE`` (default
``~/.cache/fldisc``), named by the SHA-256 of its source, so a notebook that is run again or a
test process that builds the same scheme loads it without compiling. Where no C compiler is
found (``$CC``, ``cc``, ``gcc``, ``clang``), :func:`compiler` returns None and callers use their
pure-Python paths.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter

#: Flags of every build: optimized, position independent, IEEE semantics kept (no fast-math, so
#: that NaN and infinity checks work and results match the numpy paths to rounding).
CFLAGS = ("-O3", "-fno-math-errno", "-shared", "-fPIC", "-std=c99")


class CompilerUnavailable(RuntimeError):
    """No working C compiler: the generated-C paths are not available on this machine.

    Raised by :func:`build`; the simulation loops then use their pure-Python paths. A
    RuntimeError, not a :class:`~fldisc.errors.FldiscError`: it is about the machine, not the
    input.

    Examples
    --------
    >>> from fldisc.numeric import ccode
    >>> issubclass(ccode.CompilerUnavailable, RuntimeError)
    True
    """


@lru_cache(maxsize=1)
def compiler() -> str | None:
    """The C compiler to use, or None when there is none.

    The first of ``$CC``, ``cc``, ``gcc``, ``clang`` found on the PATH; looked up once per
    process.

    Returns
    -------
    str or None
        The compiler's full path.

    Examples
    --------
    >>> from fldisc.numeric import ccode
    >>> cc = ccode.compiler()
    >>> cc is None or cc.startswith("/")
    True
    """
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


def cache_dir() -> Path:
    """Where built libraries are kept (created on first use).

    Returns
    -------
    pathlib.Path
        ``$FLDISC_CACHE``, default ``~/.cache/fldisc``.

    Raises
    ------
    OSError
        When the directory cannot be created.

    Examples
    --------
    >>> from fldisc.numeric import ccode
    >>> ccode.cache_dir().is_dir()
    True
    """
    root = Path(os.environ.get("FLDISC_CACHE", Path.home() / ".cache" / "fldisc"))
    root.mkdir(parents=True, exist_ok=True)
    return root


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


def build(source: str, tag: str = "fldisc") -> ctypes.CDLL:
    """Compile ``source`` into a shared library (or load the cached one) and return it.

    Raises CompilerUnavailable when there is no compiler, RuntimeError (with the compiler's
    message) when the build fails.

    Parameters
    ----------
    source : str
        C source.
    tag : str, optional
        The prefix of the library's file name (default ``"fldisc"``).

    Returns
    -------
    ctypes.CDLL
        The library ``<cache_dir>/<tag>_<sha256 of flags and source>.so``.

    Raises
    ------
    CompilerUnavailable
        When no C compiler is found.
    RuntimeError
        When the compiler fails (the message ends with its stderr).

    Examples
    --------
    >>> import ctypes, sympy as sp
    >>> from fldisc.numeric import ccode
    >>> a = sp.Symbol("a")
    >>> twice = ccode.c_function("twice", [("x", [a])], [2 * a])
    >>> call = "void call(const double *x, double *o) { twice(x, o); }"
    >>> lib = ccode.build(twice + chr(10) + call, "doctest")
    >>> lib.call.restype = None
    >>> out = (ctypes.c_double * 1)()
    >>> lib.call((ctypes.c_double * 1)(1.5), out)
    >>> out[0]
    3.0
    """
    cc = compiler()
    if cc is None:
        raise CompilerUnavailable("no C compiler found (set CC, or install gcc)")
    key = hashlib.sha256(("\n".join(CFLAGS) + "\n" + source).encode()).hexdigest()[:24]
    target = cache_dir() / f"{tag}_{key}.so"
    if not target.exists():
        with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
            c_file = Path(tmp) / "kernel.c"
            c_file.write_text(source)
            out = Path(tmp) / "kernel.so"
            proc = subprocess.run([cc, *CFLAGS, "-o", str(out), str(c_file), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise RuntimeError(f"building generated C failed ({cc}): {proc.stderr[-2000:]}")
            os.replace(out, target)  # atomic: a concurrent build of the same source is harmless
    return ctypes.CDLL(str(target))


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
    import numpy as np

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
