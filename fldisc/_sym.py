"""Small sympy utilities shared by the modules: validation, zero tests and generic ranks.

Generic ranks are decided exactly: the matrix is evaluated at several random rational points
(exact rational arithmetic whenever the entries are rational functions, 40-digit floating point
otherwise) and the largest rank found is the generic rank. For rational entries that is correct
with probability one, and every caller says in its verdict that the rank is a generic one.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Sequence

import mpmath
import sympy as sp

from .errors import DimensionError, ForeignSymbolError, InvalidInputError, NotSympyError

#: How many random rational points a generic-rank decision samples.
GENERIC_POINTS = 3


def as_symbols(seq, what: str, owner: str) -> tuple[sp.Symbol, ...]:
    """Return ``seq`` as a tuple of distinct sympy Symbols, or raise naming ``what``."""
    if isinstance(seq, sp.Symbol):
        seq = [seq]
    if isinstance(seq, sp.MatrixBase):
        seq = list(seq)
    try:
        items = tuple(seq)
    except TypeError:
        raise NotSympyError(f"{owner}: {what} must be a sequence of sympy Symbols, got {seq!r}")
    for s in items:
        if not isinstance(s, sp.Symbol):
            raise NotSympyError(f"{owner}: {what} must hold sympy Symbols, got {s!r} ({type(s).__name__})")
    if len(set(items)) != len(items):
        raise InvalidInputError(f"{owner}: {what} has repeated symbols: {items}")
    return items


def _sympify_strict(value, what: str, owner: str):
    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return sp.sympify(value)
    raise NotSympyError(f"{owner}: {what} must be sympy (got {type(value).__name__}: {value!r})")


def as_matrix(value, rows: int, cols: int, what: str, owner: str) -> sp.ImmutableMatrix:
    """Return ``value`` as an immutable rows×cols sympy matrix, or raise naming ``what``.

    A flat sequence of length ``rows`` is accepted for a column (cols == 1).
    """
    if isinstance(value, sp.MatrixBase):
        mat = value
    elif isinstance(value, (list, tuple)):
        entries = [[_sympify_strict(e, what, owner) for e in (row if isinstance(row, (list, tuple)) else [row])]
                   for row in value]
        try:
            mat = sp.Matrix(entries)
        except (ValueError, sp.matrices.exceptions.ShapeError) as exc:
            raise DimensionError(f"{owner}: {what} is not a rectangular array: {exc}")
    else:
        raise NotSympyError(f"{owner}: {what} must be a sympy Matrix or a list, got {type(value).__name__}")
    if cols == 1 and mat.shape == (1, rows) and rows != 1:
        mat = mat.T
    if mat.shape != (rows, cols):
        raise DimensionError(f"{owner}: {what} must be {rows}×{cols}, got {mat.shape[0]}×{mat.shape[1]}")
    return sp.ImmutableMatrix(mat)


def check_symbols(expr, allowed: Iterable[sp.Symbol], what: str, owner: str) -> None:
    """Raise ForeignSymbolError if ``expr`` has free symbols outside ``allowed``."""
    extra = set(expr.free_symbols) - set(allowed)
    if extra:
        names = ", ".join(sorted(map(str, extra)))
        raise ForeignSymbolError(
            f"{owner}: {what} contains symbols that are not states, inputs or parameters: {names}")


def simplify_zero(expr) -> sp.Expr:
    """Simplify ``expr`` towards zero: cancel first (rational functions), then simplify."""
    expr = sp.sympify(expr)
    if expr == 0:
        return sp.S.Zero
    r = sp.cancel(sp.together(sp.expand(expr)))
    if r != 0:
        r = sp.simplify(r)
    return r


def is_zero(expr) -> bool:
    """True iff ``expr`` simplifies to zero."""
    return simplify_zero(expr) == 0


def residual_is_zero(mat: sp.MatrixBase) -> tuple[bool, sp.Matrix]:
    """Simplify every entry of ``mat``; return (all zero, simplified matrix)."""
    out = sp.Matrix(mat).applyfunc(simplify_zero)
    return all(e == 0 for e in out), out


def random_rational_points(symbols: Sequence[sp.Symbol], count: int, seed: int = 0) -> list[dict]:
    """``count`` reproducible random points with small rational coordinates (denominators ≤ 13)."""
    rng = random.Random(seed)
    pts = []
    for _ in range(count):
        pts.append({s: sp.Rational(rng.randint(-97, 97), rng.randint(7, 13)) for s in symbols})
    return pts


def rank_at(mat: sp.MatrixBase, point: dict) -> int:
    """Rank of ``mat`` at ``point``: exact for rational values, 40-digit SVD otherwise."""
    val = sp.Matrix(mat).subs(point)
    if all(e.is_Rational for e in val):
        return val.rank()
    try:
        with mpmath.workdps(40):
            num = mpmath.matrix([[mpmath.mpf(sp.N(e, 45)) for e in val.row(i)] for i in range(val.rows)])
            if num.rows == 0 or num.cols == 0:
                return 0
            sv = mpmath.svd_r(num, compute_uv=False)
            top = max(abs(s) for s in sv) if len(sv) else 0
            return sum(1 for s in sv if abs(s) > mpmath.mpf(10) ** -30 * max(1, top))
    except (TypeError, ValueError):  # complex or undefined values at this point
        return -1


def generic_rank(mat: sp.MatrixBase, symbols: Sequence[sp.Symbol], count: int = GENERIC_POINTS,
                 seed: int = 0) -> int:
    """The generic rank of ``mat``: the largest rank at ``count`` random rational points."""
    if mat.rows == 0 or mat.cols == 0:
        return 0
    free = [s for s in symbols if s in mat.free_symbols] or list(symbols)
    free += sorted(set(mat.free_symbols) - set(free), key=str)
    return max(rank_at(mat, p) for p in random_rational_points(free, count, seed))


def to_float_point(symbols: Sequence[sp.Symbol], values) -> dict:
    """A substitution dict {symbol: value} from a sequence of values (sympified)."""
    values = list(values)
    if len(values) != len(symbols):
        raise DimensionError(f"point has {len(values)} coordinates, expected {len(symbols)} ({symbols})")
    return {s: sp.nsimplify(v) if isinstance(v, float) else sp.sympify(v) for s, v in zip(symbols, values)}
