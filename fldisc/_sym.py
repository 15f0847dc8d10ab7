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
import numpy as np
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
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        value = value.tolist()  # numeric arrays (gains, constant matrices) are welcome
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


def residual_is_zero(mat: sp.MatrixBase) -> tuple[bool, sp.Matrix]:
    """Simplify every entry of ``mat``; return (all zero, simplified matrix)."""
    out = sp.Matrix(mat).applyfunc(simplify_zero)
    return all(e == 0 for e in out), out


def random_rational_points(symbols: Sequence[sp.Symbol], count: int, seed: int = 0) -> list[dict]:
    """``count`` reproducible random points with small rational coordinates (denominators ≤ 13);
    symbols declared positive (a step h) get positive values."""
    rng = random.Random(seed)
    pts = []
    for _ in range(count):
        pts.append({s: sp.Rational(rng.randint(1 if s.is_positive else -97, 97), rng.randint(7, 13))
                    for s in symbols})
    return pts


def rank_at(mat: sp.MatrixBase, point: dict) -> int:
    """Rank of ``mat`` at ``point``: exact for rational values, 40-digit SVD otherwise."""
    val = sp.Matrix(mat).xreplace(point)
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


def as_point(symbols: Sequence[sp.Symbol], values) -> dict:
    """A substitution dict {symbol: value} from a sequence of values (floats made rational)."""
    values = list(values)
    if len(values) != len(symbols):
        raise DimensionError(f"point has {len(values)} coordinates, expected {len(symbols)} ({symbols})")
    return {s: sp.nsimplify(v) if isinstance(v, float) else sp.sympify(v) for s, v in zip(symbols, values)}


def _domain_pair(A: sp.MatrixBase, B: sp.MatrixBase):
    from sympy.polys.matrices import DomainMatrix

    dA, dB = DomainMatrix.from_Matrix(sp.Matrix(A)), DomainMatrix.from_Matrix(sp.Matrix(B))
    dA, dB = dA.unify(dB)
    dA = dA.to_field()
    return dA, dB.convert_to(dA.domain)


def solve_rational(A: sp.MatrixBase, B: sp.MatrixBase) -> sp.Matrix:
    """A⁻¹B for matrices of rational functions, in sympy's fraction-field arithmetic (fast)."""
    dA, dB = _domain_pair(A, B)
    return dA.lu_solve(dB).to_Matrix()


def rref_rows(M: sp.MatrixBase) -> list[sp.Matrix]:
    """The nonzero rows of the reduced row-echelon form of M, over the field of rational
    functions of its symbols (exact)."""
    from sympy.polys.matrices import DomainMatrix

    if M.rows == 0 or M.cols == 0:
        return []
    dM = DomainMatrix.from_Matrix(sp.Matrix(M)).to_field()
    # The sparse Gauss-Jordan of sympy 1.14 can divide by a zero of the fraction field on
    # some inputs (ZeroDivisionError); the dense variant does not.
    R, pivots = dM.rref(method="GJ_dense")
    R = R.to_Matrix()
    return [R.row(i) for i in range(len(pivots))]


def exact_bracket_closure(fields: Sequence[sp.MatrixBase], x: Sequence[sp.Symbol]):
    """Decide exactly whether the brackets [X_i, X_j] = DX_j·X_i − DX_i·X_j of the
    (generically independent) ``fields`` lie in their span.

    The fields are first scaled by their denominators (which changes neither the span nor its
    closure under brackets), so all entries are polynomials; a bracket lies in the span iff every
    bordered (r + 1)-minor through a fixed nonzero r-minor vanishes identically. Those
    determinants are computed fraction-free in sympy's polynomial rings. Returns None when the
    entries are not rational functions, True when every bracket is in the span, or the first
    failing pair (i, j).
    """
    from sympy.polys.matrices import DomainMatrix

    n, r = len(x), len(fields)
    if r == n:
        return True
    cols = []
    for f in fields:
        num_den = [sp.fraction(sp.cancel(e)) for e in f]
        den = sp.lcm([d for _, d in num_den]) if num_den else sp.S.One
        cols.append(sp.Matrix([sp.cancel(e * den) for e in f]))
    S = sp.Matrix.hstack(*cols)
    dS = DomainMatrix.from_Matrix(S)
    if dS.domain.is_EX or dS.domain.is_EXRAW or not (dS.domain.is_ZZ or dS.domain.is_QQ or dS.domain.is_PolynomialRing):
        return None
    syms = sorted(S.free_symbols, key=str)
    point = random_rational_points(syms, 1, seed=11)[0]
    pivots = S.xreplace(point).T.rref()[1]  # rows of S where an r-minor is nonzero
    if len(pivots) < r:
        return None
    others = [k for k in range(n) if k not in pivots]
    for i in range(r):
        for j in range(i + 1, r):
            a, b = cols[i], cols[j]
            br = (b.jacobian(sp.Matrix(x)) * a - a.jacobian(sp.Matrix(x)) * b).applyfunc(sp.expand)
            for k in others:
                rows = list(pivots) + [k]
                minor = S.extract(rows, list(range(r))).row_join(br.extract(rows, [0]))
                dM = DomainMatrix.from_Matrix(minor)
                if not dM.domain.is_zero(dM.det()):
                    return (i, j)
    return True
