"""Small sympy utilities shared by the modules: validation, fresh symbols, zero tests and
generic ranks.

Generic ranks are decided exactly: the matrix is evaluated at several random rational points
(exact rational arithmetic whenever the entries are rational functions, 40-digit floating point
otherwise) and the largest rank found is the generic rank. For rational entries that is correct
with probability one, and every caller says in its verdict that the rank is a generic one.

Sample points honour the assumptions of the symbols (a positive symbol gets positive values)
and the domain of the expressions: a point where an entry is not a finite real number (the
square root of a negative number, a pole) is not used, and the sampler widens its range until
it finds points in the domain. Given an operating point (``near``), points are taken in a small
neighbourhood of it instead, which keeps them in the domain the caller cares about.
"""

from __future__ import annotations

import math
import numbers
import random
from collections.abc import Iterable, Sequence

import mpmath
import numpy as np
import sympy as sp
from sympy.polys.matrices import DomainMatrix

from .errors import (DimensionError, DomainError, ForeignSymbolError, InvalidInputError, NonFiniteError,
                     NotSympyError, UndecidedError)

#: How many random rational points a generic-rank decision samples.
GENERIC_POINTS = 3
#: How many candidate points the sampler tries before it gives up on a domain.
MAX_CANDIDATES = 80


# --- validation --------------------------------------------------------------------------------

def as_symbols(seq, what: str, owner: str) -> tuple[sp.Symbol, ...]:
    """Return ``seq`` as a tuple of distinct sympy Symbols, or raise naming ``what``."""
    if isinstance(seq, sp.Symbol):
        seq = [seq]
    if isinstance(seq, sp.MatrixBase):
        seq = list(seq)
    if isinstance(seq, (str, bytes)) or seq is None:
        raise NotSympyError(f"{owner}: {what} must be a sequence of sympy Symbols, got {seq!r} "
                            f"(make symbols with sympy.symbols('x1 x2', real=True))")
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


def check_expression(e: sp.Basic, what: str, owner: str) -> None:
    """Raise InvalidInputError if ``e`` holds the imaginary unit, NaN or an infinity."""
    bad = [a for a in (sp.I, sp.nan, sp.zoo, sp.oo, -sp.oo) if e.has(a)]
    if bad:
        raise InvalidInputError(f"{owner}: {what} contains {bad[0]} ({e}); fldisc works with real, "
                                f"finite expressions")


def _sympify_strict(value, what: str, owner: str):
    if isinstance(value, sp.Basic):
        out = value
    elif isinstance(value, numbers.Real) and not isinstance(value, bool):
        if not math.isfinite(float(value)):
            raise NonFiniteError(f"{owner}: {what} contains the non-finite number {value}")
        out = sp.sympify(value)
    else:
        raise NotSympyError(f"{owner}: {what} must be sympy (got {type(value).__name__}: {value!r})")
    check_expression(out, what, owner)
    return out


def as_matrix(value, rows: int, cols: int, what: str, owner: str) -> sp.ImmutableMatrix:
    """Return ``value`` as an immutable rows×cols sympy matrix, or raise naming ``what``.

    A flat sequence of length ``rows`` is accepted for a column (cols == 1).
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        value = value.tolist()  # numeric arrays (gains, constant matrices) are welcome
    if isinstance(value, sp.MatrixBase):
        mat = value
        for e in mat:
            check_expression(sp.sympify(e), what, owner)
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


def as_count(value, what: str, owner: str, minimum: int = 1) -> int:
    """``value`` as an int ≥ ``minimum`` (no bool, no float such as 2.5), or InvalidInputError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InvalidInputError(f"{owner}: {what} must be an integer ≥ {minimum}, got {value!r}")
    return int(value)


# --- fresh symbols -----------------------------------------------------------------------------

def fresh_symbols(stem: str, count: int | None, taken: set[str], **assumptions) -> tuple[sp.Symbol, ...]:
    """Symbols ``stem1 … stem<count>`` (or the single ``stem`` when count is None) whose names
    differ from every name in ``taken``. When one of them is taken, the stem gets underscores
    (``v_1``, ``v__1``, …) until none is: fldisc's own symbols (the new inputs v, the linear
    coordinates z, the step h) can then never be confused with a user's."""
    for k in range(12):
        base = stem + "_" * k
        if count is None:
            names = [base]
        else:
            names = [f"{base}{i + 1}" for i in range(count)]
        if not set(names) & taken:
            return tuple(sp.Symbol(nm, **assumptions) for nm in names)
    raise InvalidInputError(f"could not find free names for the stem {stem!r}")  # pragma: no cover


def fresh_column(stem: str, count: int, taken=frozenset()) -> sp.Matrix:
    """A column of ``count`` real :func:`fresh_symbols` ``stem1 … stem<count>`` avoiding the
    names in ``taken``."""
    return sp.Matrix(fresh_symbols(stem, count, set(taken), real=True))


def fresh_symbol(stem: str, taken: set[str], **assumptions) -> sp.Symbol:
    """One symbol named ``stem`` (with underscores appended while the name is taken)."""
    return fresh_symbols(stem, None, taken, **assumptions)[0]


# --- zero tests --------------------------------------------------------------------------------

def _clearly_nonzero(expr, tries: int = 2) -> bool:
    """True when ``expr`` evaluates, at one of ``tries`` random rational points, to a finite real
    number of modulus > 1e-8 at 30 digits: then it is not identically zero and simplifying it
    (trigsimp on a large rational trigonometric expression can take many seconds) cannot make
    it so. False means "not shown nonzero" (zero there, or outside the domain), never "zero"."""
    syms = sorted(expr.free_symbols, key=lambda s: s.name)
    for point in random_rational_points(syms, tries, seed=11):
        try:
            c = complex(sp.N(expr.xreplace(point), 30))
        except (TypeError, ValueError, ZeroDivisionError):
            continue
        if math.isfinite(c.real) and math.isfinite(c.imag) and abs(c.imag) <= 1e-20 * (1 + abs(c.real)) \
                and abs(c.real) > 1e-8:
            return True
    return False


def simplify_zero(expr) -> sp.Expr:
    """Simplify ``expr`` towards zero: cancel first (rational functions), then simplify — unless
    a numerical evaluation already shows that it is not identically zero."""
    expr = sp.sympify(expr)
    if expr == 0:
        return sp.S.Zero
    r = sp.cancel(sp.together(sp.expand(expr)))
    if r != 0 and not _clearly_nonzero(r):
        r = sp.simplify(r)
    return r


def residual_is_zero(mat: sp.MatrixBase) -> tuple[bool, sp.Matrix]:
    """Simplify every entry of ``mat``; return (all zero, simplified matrix)."""
    out = sp.Matrix(mat).applyfunc(simplify_zero)
    return all(e == 0 for e in out), out


# --- points ------------------------------------------------------------------------------------

def _number(v, what: str):
    """A point coordinate as an exact sympy number (floats become rationals), or raise."""
    if isinstance(v, sp.Basic):
        if not v.is_number:
            raise InvalidInputError(f"{what} must be a number, got {v}")
        if v.has(sp.nan, sp.zoo, sp.oo, -sp.oo) or v.is_real is False:
            raise NonFiniteError(f"{what} = {v} is not a finite real number")
        return v
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise InvalidInputError(f"{what} must be a real number, got {v!r} ({type(v).__name__})")
    if not math.isfinite(float(v)):
        raise NonFiniteError(f"{what} = {v} is not finite")
    if isinstance(v, numbers.Integral):
        return sp.Integer(int(v))
    return sp.nsimplify(float(v), rational=True)


def as_point(symbols: Sequence[sp.Symbol], values, what: str = "point", owner: str = "fldisc") -> dict:
    """A substitution dict {symbol: exact number} from a sequence of finite real values
    (floats made rational). Raises DimensionError for a wrong length, NonFiniteError for NaN or
    infinity, InvalidInputError for a value that is not a number."""
    if isinstance(values, dict):
        raise InvalidInputError(f"{owner}: {what} must be a sequence of {len(symbols)} numbers, got a dict")
    try:
        values = list(np.ravel(np.asarray(values, dtype=object))) if not isinstance(values, sp.MatrixBase) \
            else list(values)
    except TypeError:
        raise InvalidInputError(f"{owner}: {what} must be a sequence of numbers, got {values!r}")
    if len(values) != len(symbols):
        raise DimensionError(f"{owner}: {what} has {len(values)} coordinates, expected {len(symbols)} "
                             f"({', '.join(map(str, symbols))})")
    return {s: _number(v, f"{owner}: {what}[{i}] ({s})") for i, (s, v) in enumerate(zip(symbols, values))}


def _random_value(rng: random.Random, s: sp.Symbol, scale: int, center=None):
    q = sp.Rational(rng.randint(1, 97), rng.randint(7, 13))
    if center is not None:
        step = q * sp.Rational(1, 1000) * (1 + abs(center))
        sign = 1 if rng.random() < 0.5 else -1
        v = center + sign * step
        if (s.is_positive and v <= 0) or (s.is_nonnegative and v < 0) or (s.is_negative and v >= 0):
            v = center - sign * step
        return v
    if s.is_positive or s.is_nonnegative:
        return q * scale
    if s.is_negative or s.is_nonpositive:
        return -q * scale
    return q * scale if rng.random() < 0.5 else -q * scale


def random_rational_points(symbols: Sequence[sp.Symbol], count: int, seed: int = 0, near: dict | None = None,
                           scale: int = 1) -> list[dict]:
    """``count`` reproducible random points with small rational coordinates (denominators ≤ 13)
    that respect the sign assumptions of the symbols; within about 10⁻¹ (relative) of ``near``
    for the symbols it fixes (a dict symbol → number), else of magnitude up to 14·``scale``."""
    rng = random.Random(seed)
    near = near or {}
    return [{s: _random_value(rng, s, scale, near.get(s)) for s in symbols} for _ in range(count)]


def _real_values(val: sp.Matrix):
    """The entries of a numeric matrix as exact rationals (when they all are) or 45-digit mpmath
    reals; None when one of them is not a finite real number (outside the domain)."""
    if all(e.is_Rational for e in val):
        return val
    out = []
    for e in val:
        if e.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
            return None
        try:
            c = complex(sp.N(e, 45))
        except (TypeError, ValueError, ZeroDivisionError):
            return None
        if not (math.isfinite(c.real) and math.isfinite(c.imag)) or abs(c.imag) > 1e-30 * (1 + abs(c.real)):
            return None
        with mpmath.workdps(45):  # created at the working precision, not the global 15 digits
            out.append(mpmath.mpf(sp.N(sp.re(e), 45)))
    return out


def _rank_of(val: sp.Matrix, values) -> int:
    if values is val:
        return val.rank()
    with mpmath.workdps(40):
        num = mpmath.matrix(val.rows, val.cols)
        for k, x in enumerate(values):
            num[k // val.cols, k % val.cols] = x
        sv = mpmath.svd_r(num, compute_uv=False)
        top = max(abs(s) for s in sv) if len(sv) else 0
        return sum(1 for s in sv if abs(s) > mpmath.mpf(10) ** -30 * max(1, top))


def rank_at(mat: sp.MatrixBase, point: dict, what: str = "the matrix") -> int:
    """Rank of ``mat`` at ``point``: exact for rational values, 40-digit SVD otherwise. Raises
    DomainError when an entry is not a finite real number there."""
    val = sp.Matrix(mat).xreplace(point)
    if val.rows == 0 or val.cols == 0:
        return 0
    if val.free_symbols:
        names = ", ".join(sorted(map(str, val.free_symbols)))
        raise InvalidInputError(f"rank of {what}: the point leaves {names} without a value")
    values = _real_values(val)
    if values is None:
        raise DomainError(f"{what} is not real and finite at {_show(point)}: the point is outside "
                          f"the domain of its entries")
    return _rank_of(val, values)


def _show(point: dict) -> str:
    return "(" + ", ".join(f"{s} = {v}" for s, v in point.items()) + ")"


def domain_points(mat: sp.MatrixBase, symbols: Sequence[sp.Symbol], count: int = GENERIC_POINTS,
                  seed: int = 0, near: dict | None = None, what: str = "the matrix") -> list[dict]:
    """``count`` random rational points (see :func:`random_rational_points`) at which every entry
    of ``mat`` is a finite real number. Without ``near`` the range widens (×10, ×100, ×1000) while
    too few points fall in the domain. Raises UndecidedError when none is found."""
    syms = list(dict.fromkeys(list(symbols) + sorted(set(mat.free_symbols) - set(symbols), key=str)))
    found: list[dict] = []
    tried = 0
    for scale in ((1,) if near else (1, 10, 100, 1000)):
        for p in random_rational_points(syms, MAX_CANDIDATES // (1 if near else 4), seed + scale, near, scale):
            tried += 1
            if _real_values(sp.Matrix(mat).xreplace(p)) is not None:
                found.append(p)
                if len(found) == count:
                    return found
    if found:
        return found
    where = f"near {_show(near)}" if near else "in the sampled ranges"
    raise UndecidedError(f"{what}: none of {tried} random points {where} lies in the domain where its "
                         f"entries are real and finite; give an operating point `at` inside the domain")


def generic_rank(mat: sp.MatrixBase, symbols: Sequence[sp.Symbol], count: int = GENERIC_POINTS,
                 seed: int = 0, near: dict | None = None, what: str = "the matrix") -> int:
    """The generic rank of ``mat``: the largest rank at ``count`` random rational points of its
    domain (near ``near`` when given)."""
    if mat.rows == 0 or mat.cols == 0:
        return 0
    return max(rank_at(mat, p, what) for p in domain_points(mat, symbols, count, seed, near, what))


# --- exact linear algebra over the rational functions -------------------------------------------

def _domain_pair(A: sp.MatrixBase, B: sp.MatrixBase):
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
