"""The number systems the pointwise test computes in, and the little linear algebra it needs.

Three arithmetics, one interface (:class:`Arithmetic`):

- :class:`ModPrime` — exact arithmetic in the prime field 𝔽_p, p = 2⁶¹ − 1. Used when every
  expression is a rational function with rational coefficients and the scheme is explicit, so
  that the whole chain of points stays in the field. Every value is a rational function of the
  uniform random values drawn along the chain (not of the chain's current point alone: the
  image of a random point is not a uniform random point), and its numbers carry a bound on
  that function's degree (:class:`TrackedModP`). A value found nonzero is nonzero as a function;
  a value found zero is wrongly so with probability at most its degree over p
  (Schwartz–Zippel :cite:`schwartz1980fast,zippel1979probabilistic`); the union bound over the
  test's zero decisions is :func:`schwartz_zippel_bound`, printed in the verdict.
- :class:`Rationals` — exact rational arithmetic (``fractions.Fraction``): the witness point of a
  failing rational scheme, so that the book can check it exactly.
- :class:`Reals` — ``mpmath`` floating point with ``dps`` digits (default 60), for schemes with
  sin, cos, exp, sqrt or a chart ψ that must be inverted numerically. These decisions carry no
  probability bound: a rank is a comparison of residuals with a tolerance. A column counts as
  dependent on others when its residual after orthogonal projection is below ``tol`` (default
  10⁻³⁰) times the norm of the largest column: about thirty digits of margin on either side
  (rounding leaves residuals near 10⁻⁵⁵; a genuine direction at a random point is far above
  10⁻³⁰ unless the scheme is nearly singular there).

Matrices are numpy object arrays of the arithmetic's numbers. Everything here is small (at most
(n + m) × (n + m)), so plain Gauss–Jordan and Gram–Schmidt are enough.
"""

from __future__ import annotations

import math
import random
from fractions import Fraction

import mpmath
import numpy as np
import sympy as sp

#: The prime of :class:`ModPrime` (a Mersenne prime).
PRIME = 2**61 - 1


class OutsideDomain(ArithmeticError):
    """A point where an expression is not defined (a pole, a root of a negative number, a value
    that is not real): the caller draws another point."""


class ModP:
    """An element of 𝔽_p (p = :data:`PRIME`); mixes with Python ints."""

    __slots__ = ("v",)

    def __init__(self, v: int):
        self.v = v % PRIME

    @staticmethod
    def _of(o):
        if isinstance(o, ModP):
            return o.v
        if isinstance(o, int):
            return o
        if isinstance(o, Fraction):
            return o.numerator * inverse_mod(o.denominator)
        return NotImplemented

    def __add__(self, o):
        w = ModP._of(o)
        return NotImplemented if w is NotImplemented else ModP(self.v + w)

    __radd__ = __add__

    def __sub__(self, o):
        w = ModP._of(o)
        return NotImplemented if w is NotImplemented else ModP(self.v - w)

    def __rsub__(self, o):
        w = ModP._of(o)
        return NotImplemented if w is NotImplemented else ModP(w - self.v)

    def __mul__(self, o):
        w = ModP._of(o)
        return NotImplemented if w is NotImplemented else ModP(self.v * w)

    __rmul__ = __mul__

    def __truediv__(self, o):
        w = ModP._of(o)
        return NotImplemented if w is NotImplemented else ModP(self.v * inverse_mod(w))

    def __rtruediv__(self, o):
        w = ModP._of(o)
        return NotImplemented if w is NotImplemented else ModP(w * inverse_mod(self.v))

    def __neg__(self):
        return ModP(-self.v)

    def __pos__(self):
        return self

    def __pow__(self, k):
        if not isinstance(k, int):
            raise OutsideDomain(f"a non-integer power ({k}) has no meaning in the prime field")
        if k < 0:
            return ModP(pow(inverse_mod(self.v), -k, PRIME))
        return ModP(pow(self.v, k, PRIME))

    def __eq__(self, o):
        w = ModP._of(o)
        return NotImplemented if w is NotImplemented else (self.v - w) % PRIME == 0

    def __hash__(self):
        return hash(self.v)

    def __repr__(self):
        return f"{self.v} (mod 2^61 - 1)"


def inverse_mod(v: int) -> int:
    """The inverse of ``v`` modulo :data:`PRIME`.

    Parameters
    ----------
    v : int

    Returns
    -------
    int

    Raises
    ------
    OutsideDomain
        When v ≡ 0.

    Examples
    --------
    >>> inverse_mod(2) * 2 % PRIME
    1
    """
    v %= PRIME
    if v == 0:
        raise OutsideDomain("division by zero at this point")
    return pow(v, PRIME - 2, PRIME)


class TrackedModP(ModP):
    """An element of 𝔽_p that also carries a bound ``d`` on its *height* as a function of the
    random values drawn so far: it is N(ω)/D(ω) with polynomials N, D of degree ≤ d in the
    independent uniform variables ω (the chain's random start, its random inputs, h and the
    generic parameters). A random value has height 1, a constant 0; a sum, difference, product
    or quotient of two values of heights a and b has height ≤ a + b (at most max(a, b) when one
    is a constant), a k-th power ≤ ``|k|·a``. Mixes with Python ints and Fractions (height 0).
    """

    __slots__ = ("d",)

    def __init__(self, v: int, d: int = 0):
        self.v = v % PRIME
        self.d = d

    def _other(self, o):
        """(value, height of the result) for a binary operation with ``o``, or None."""
        if type(o) is TrackedModP:
            a, b = self.d, o.d
            return o.v, (a if b == 0 else b if a == 0 else a + b)
        w = ModP._of(o)
        return None if w is NotImplemented else (w, self.d)

    def __add__(self, o):
        got = self._other(o)
        return NotImplemented if got is None else TrackedModP(self.v + got[0], got[1])

    __radd__ = __add__

    def __sub__(self, o):
        got = self._other(o)
        return NotImplemented if got is None else TrackedModP(self.v - got[0], got[1])

    def __rsub__(self, o):
        got = self._other(o)
        return NotImplemented if got is None else TrackedModP(got[0] - self.v, got[1])

    def __mul__(self, o):
        got = self._other(o)
        if got is None:
            return NotImplemented
        w, d = got
        if (self.v == 0 and self.d == 0) or (w % PRIME == 0 and (type(o) is not TrackedModP or o.d == 0)):
            return TrackedModP(0)  # a product with the constant zero is the constant zero
        return TrackedModP(self.v * w, d)

    __rmul__ = __mul__

    def __truediv__(self, o):
        got = self._other(o)
        if got is None:
            return NotImplemented
        w, d = got
        return TrackedModP(self.v * inverse_mod(w), 0 if self.v == 0 and self.d == 0 else d)

    def __rtruediv__(self, o):
        got = self._other(o)
        return NotImplemented if got is None else TrackedModP(got[0] * inverse_mod(self.v), got[1])

    def __neg__(self):
        return TrackedModP(-self.v, self.d)

    def __pow__(self, k):
        if not isinstance(k, int):
            raise OutsideDomain(f"a non-integer power ({k}) has no meaning in the prime field")
        v = pow(inverse_mod(self.v), -k, PRIME) if k < 0 else pow(self.v, k, PRIME)
        return TrackedModP(v, abs(k) * self.d)

    __hash__ = ModP.__hash__


class Arithmetic:
    """The interface: numbers, random samples, zero tests and the small linear algebra."""

    exact = True
    name = ""
    #: How the verdict describes this arithmetic.
    description = ""

    def number(self, q):
        raise NotImplementedError

    def constant(self, p: int, q: int = 1):
        return self.number(Fraction(p, q))

    def float_constant(self, text: str):
        raise OutsideDomain(f"the constant {text} is not rational: exact arithmetic cannot hold it")

    def functions(self) -> dict:
        """Functions the generated code may call (name → callable)."""
        return {}

    def check(self, v):
        """``v`` if it is a finite real number of this arithmetic, else OutsideDomain."""
        return v

    def is_zero(self, v) -> bool:
        return v == 0

    def array(self, M) -> np.ndarray:
        """M (nested lists or an array, ints allowed) as an object array of this arithmetic's numbers."""
        M = np.array(M, dtype=object)
        out = np.empty(M.shape, dtype=object)
        for k, e in np.ndenumerate(M):
            out[k] = self.check(e)
        return out

    def zeros(self, *shape) -> np.ndarray:
        out = np.empty(shape, dtype=object)
        z = self.number(0)
        for k in np.ndindex(*shape):
            out[k] = z
        return out

    def eye(self, n: int) -> np.ndarray:
        out = self.zeros(n, n)
        for k in range(n):
            out[k, k] = self.number(1)
        return out

    # --- linear algebra --------------------------------------------------------------------
    def independent_columns(self, M: np.ndarray, scale=None) -> list[int]:
        """Indices of the columns of M that are independent of the earlier ones (greedy, in
        order): the pivot columns of its row-echelon form. ``scale`` only matters for floating
        point (see :meth:`Reals.independent_columns`)."""
        M = self.array(M)
        rows, cols = M.shape
        basis: list[tuple[int, np.ndarray]] = []  # (pivot row, reduced column)
        chosen = []
        for k in range(cols):
            v = M[:, k].copy()
            for piv, b in basis:
                if not self.is_zero(v[piv]):
                    v = v - b * (v[piv] / b[piv])
            piv = next((r for r in range(rows) if not self.is_zero(v[r])), None)
            if piv is not None:
                basis.append((piv, v))
                chosen.append(k)
        return chosen

    def independent_rows(self, M: np.ndarray, col_scale=None) -> list[int]:
        """Indices of the rows of M independent of the earlier ones (greedy): the pivot columns
        of rref(Mᵀ). ``col_scale`` only matters for floating point."""
        return self.independent_columns(M.T)

    def in_span(self, basis: np.ndarray, v: np.ndarray, scale=None) -> bool:
        """Whether the column v lies in the span of the (independent) columns of ``basis``."""
        if basis.shape[1] == 0:
            return all(self.is_zero(e) for e in v)
        return len(self.independent_columns(np.column_stack([basis, v]))) == basis.shape[1]

    def first_outside(self, basis: np.ndarray, V: np.ndarray, scale=None) -> int | None:
        """The first column of V (in order) that is not in the span of the columns of ``basis``,
        or None: :meth:`in_span` column by column, stopping at the first one outside."""
        for c in range(V.shape[1]):
            if not self.in_span(basis, V[:, c], scale=scale):
                return c
        return None

    def solve(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """A⁻¹B for a square invertible A (Gauss–Jordan; partial pivoting for floats)."""
        n = A.shape[0]
        M = self.array(np.column_stack([A, B]))
        for c in range(n):
            piv = self._pivot(M, c)
            if piv is None:
                raise OutsideDomain("a matrix that should be invertible is singular at this point")
            if piv != c:
                M[[c, piv]] = M[[piv, c]]
            M[c] = M[c] * (1 / M[c, c])
            for r in range(n):
                if r != c and not self.is_zero(M[r, c]):
                    M[r] = M[r] - M[c] * M[r, c]
        return M[:, n:]

    def _pivot(self, M, c):
        return next((r for r in range(c, M.shape[0]) if not self.is_zero(M[r, c])), None)

    def to_sympy(self, v):
        """A sympy number for a record (exact backends: a Rational)."""
        return sp.Rational(v.numerator, v.denominator) if isinstance(v, Fraction) else sp.sympify(v)


def power_of_ten(x: float) -> str:
    """``1e-30`` as ``10⁻³⁰`` (the nearest power of ten): a reason printed in the book may wrap
    at the column edge, and a browser may break "1e-30" after its hyphen, never inside 10⁻³⁰."""
    return "10" + str(round(math.log10(x))).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))


class ModPrime(Arithmetic):
    """Exact arithmetic in 𝔽_p with the heights of :class:`TrackedModP`, recording every zero
    test that answers "zero" (``zero_heights``): the only decisions that can be wrong (see
    :func:`schwartz_zippel_bound`)."""

    name = "mod p"
    description = "exact arithmetic in the prime field of p = 2^61 − 1 at random points"

    def __init__(self):
        self.zero_heights: list[int] = []

    def number(self, q):
        if isinstance(q, Fraction):
            return TrackedModP(q.numerator * inverse_mod(q.denominator))
        return TrackedModP(int(q))

    def random(self, rng: random.Random, positive: bool = False):
        return TrackedModP(rng.randrange(1, PRIME), 1)

    def check(self, v):
        if isinstance(v, int):
            return TrackedModP(v)
        if not isinstance(v, ModP):
            raise OutsideDomain(f"{v!r} is not an element of the prime field")
        return v

    def is_zero(self, v) -> bool:
        zero = (v.v if isinstance(v, ModP) else v % PRIME) == 0
        if zero and isinstance(v, TrackedModP) and v.d > 0:  # a constant zero is no decision
            self.zero_heights.append(v.d)
        return zero

    def to_sympy(self, v):
        return sp.Integer(v.v if isinstance(v, ModP) else v % PRIME)


def schwartz_zippel_bound(zero_heights) -> tuple[float, int, int]:
    """(bound, D, N): the probability that one of N zero decisions of heights ≤ D was wrong.

    A decision "v = 0" at the chain's points is wrong only if v, a rational function N(ω)/D(ω)
    of the independent uniform values ω ∈ 𝔽_p drawn along the chain, is not identically zero
    although N(ω) = 0. By the Schwartz–Zippel lemma that has probability at most deg N/p for
    each decision, and by the union bound at most Σ d/p for all of them (the decisions of the
    path the computation takes when none is wrong); a point where a denominator vanishes is
    redrawn, which divides this by at most 1 − Σ d/p. Decisions "v ≠ 0" are exact. One
    assumption is not probabilistic: that p divides no numerator that is nonzero over ℚ.

    Parameters
    ----------
    zero_heights : sequence of int
        The heights of the values found zero.

    Returns
    -------
    bound : float
        Σd/(p − Σd), or 1.0 when that says nothing.
    D : int
        The largest height.
    N : int
        The number of decisions.

    Examples
    --------
    >>> from fldisc.pointwise.arith import schwartz_zippel_bound, PRIME
    >>> b, D, N = schwartz_zippel_bound([3, 5])
    >>> D, N, abs(b - 8 / (PRIME - 8)) < 1e-30
    (5, 2, True)
    """
    total = sum(int(d) for d in zero_heights)
    bound = 1.0 if total >= PRIME / 2 else total / (PRIME - total)
    return bound, max((int(d) for d in zero_heights), default=0), len(zero_heights)


class Rationals(Arithmetic):
    name = "rational"
    description = "exact rational arithmetic at a random rational point"

    #: Numbers whose numerator or denominator grows beyond this many bits abort the computation
    #: (the heights of a chain of points grow like deg(F)^steps).
    MAX_BITS = 4096

    def number(self, q):
        return Fraction(q)

    def random(self, rng: random.Random, positive: bool = False):
        q = Fraction(rng.randint(1, 29), rng.randint(7, 13))
        return q if positive or rng.random() < 0.5 else -q

    def check(self, v):
        if isinstance(v, int):
            return Fraction(v)
        if not isinstance(v, Fraction):
            raise OutsideDomain(f"{v!r} is not rational")
        if max(v.numerator.bit_length(), v.denominator.bit_length()) > self.MAX_BITS:
            raise OverflowError("the rational numbers of the chain grew too large")
        return v


class Reals(Arithmetic):
    exact = False
    name = "float"

    def __init__(self, dps: int = 60, tol: float = 1e-30):
        self.dps = dps
        self.ctx = mpmath.MPContext()
        self.ctx.dps = dps
        self.tol = self.ctx.mpf(tol)
        self.description = (f"{dps}-digit floating point (mpmath) at random points; a column counts as "
                            f"dependent when its residual is below {power_of_ten(tol)} of the largest column")

    def number(self, q):
        if isinstance(q, Fraction):
            return self.ctx.mpf(q.numerator) / q.denominator
        return self.ctx.mpf(q)

    def float_constant(self, text: str):
        return self.ctx.mpf(text)

    def functions(self) -> dict:
        ctx = self.ctx
        out = {}
        for name in ("sin", "cos", "tan", "exp", "log", "sqrt", "asin", "acos", "atan", "sinh", "cosh",
                     "tanh", "cot", "sec", "csc", "asinh", "acosh", "atanh", "erf", "cbrt"):
            if hasattr(ctx, name):
                out[name] = getattr(ctx, name)
        return out

    def random(self, rng: random.Random, positive: bool = False, center=None):
        if center is not None:
            return self.ctx.mpf(center) + self.ctx.mpf(rng.uniform(-0.1, 0.1)) * (1 + abs(float(center)))
        v = self.ctx.mpf(rng.uniform(0.2, 1.2))
        return v if positive or rng.random() < 0.5 else -v

    def check(self, v):
        ctx = self.ctx
        if isinstance(v, (int, Fraction)):
            return self.number(v)
        if isinstance(v, ctx.mpc):
            if abs(v.imag) > self.tol * (1 + abs(v.real)):
                raise OutsideDomain("a value is not real at this point")
            v = v.real
        if not isinstance(v, ctx.mpf) or not ctx.isfinite(v):
            raise OutsideDomain(f"a value is not a finite real number at this point ({v})")
        return v

    def is_zero(self, v) -> bool:
        return abs(v) == 0

    def norm(self, v) -> object:
        return self.ctx.sqrt(sum((e * e for e in v), self.ctx.mpf(0)))

    def independent_columns(self, M: np.ndarray, scale=None) -> list[int]:
        """Greedy, by modified Gram–Schmidt with one re-orthogonalization, on the columns each
        divided by its scale: a column is independent of the chosen ones when its scaled residual
        exceeds ``tol``. ``scale`` is "columns" (each column's own norm: for columns known to be
        nonzero, of any sizes), a sequence (one reference size per column: the size of the terms
        it was computed from, so that a column that cancels to rounding noise counts as zero), or
        None (the largest column norm, for all)."""
        cols = [np.array([self.check(e) for e in M[:, k]], dtype=object) for k in range(M.shape[1])]
        norms = [self.norm(v) for v in cols]
        if scale is None:
            top = max(norms, default=self.ctx.mpf(0))
            refs = [top] * len(cols)
        elif isinstance(scale, str) and scale == "columns":
            refs = norms
        else:
            refs = list(scale)
        ortho: list[np.ndarray] = []
        chosen = []
        for k, v in enumerate(cols):
            if refs[k] == 0 or norms[k] <= self.tol * refs[k]:
                continue
            r = v / refs[k]
            for _ in range(2):
                for q in ortho:
                    r = r - q * sum((a * b for a, b in zip(q, r)), self.ctx.mpf(0))
            rn = self.norm(r)
            if rn > self.tol:
                ortho.append(r / rn)
                chosen.append(k)
        return chosen

    def independent_rows(self, M: np.ndarray, col_scale=None) -> list[int]:
        """Greedy independent rows of M after dividing each column by its reference size
        ``col_scale`` (a row of rounding noise, where the exact value is 0, is never a pivot)."""
        if col_scale is not None:
            M = np.array([[M[r, c] / col_scale[c] for c in range(M.shape[1])] for r in range(M.shape[0])],
                         dtype=object).reshape(M.shape)
        return self.independent_columns(M.T)

    def in_span(self, basis: np.ndarray, v: np.ndarray, scale=None) -> bool:
        """Whether v lies in the span of the columns of ``basis`` (known to be nonzero, taken at
        their own sizes); ``scale`` (default ``|v|``) is the size of the terms v was computed from:
        a bracket that cancels to rounding noise of its two terms counts as zero."""
        size = self.norm(v)
        ref = size if scale is None else scale
        if ref == 0 or size <= self.tol * ref:
            return True
        M = np.column_stack([basis, v]) if basis.shape[1] else v.reshape(-1, 1)
        refs = [self.norm(M[:, k]) for k in range(M.shape[1] - 1)] + [ref]
        return len(self.independent_columns(M, refs)) == basis.shape[1]

    def _pivot(self, M, c):
        best = max(range(c, M.shape[0]), key=lambda r: abs(M[r, c]))
        return None if M[best, c] == 0 else best

    def to_sympy(self, v):
        return sp.Float(mpmath.nstr(v, 30, min_fixed=-math.inf, max_fixed=math.inf), 30)
