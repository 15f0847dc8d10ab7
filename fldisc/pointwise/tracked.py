"""Arrays of elements of 𝔽_p with their heights, computed a whole array at a time.

:class:`~fldisc.pointwise.arith.TrackedModP` carries, with each residue, a bound on its height
(the degree of the rational function of the random draws it is a value of). Computing with
object arrays of such numbers calls Python for every operation on every entry; a
:class:`TrackedArray` holds two object arrays instead — the residues (Python ints in [0, p)) and
the heights — and runs every operation on the whole array in numpy. The heights follow exactly
the rules of :class:`~fldisc.pointwise.arith.TrackedModP`, entry by entry and in the same order
of operations (a sum or a product adds heights; a product with the constant zero — residue 0,
height 0 — is the constant zero), so a computation gives the same residues, the same heights and
the same zero decisions whether it runs on numbers or on arrays.

The eliminations of :class:`~fldisc.pointwise.arith.ModPrime` (pivot columns, membership in a
span, Gauss–Jordan) run on these arrays: one rank-one update per pivot instead of one vector
operation per pair of columns.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from .arith import PRIME, ModP, ModPrime, OutsideDomain, TrackedModP, inverse_mod


def _scalar(o):
    """(residue, height) of a number, or None."""
    if isinstance(o, TrackedModP):
        return o.v, o.d
    if isinstance(o, ModP):
        return o.v, 0
    if isinstance(o, (int, np.integer)):
        return int(o) % PRIME, 0
    if isinstance(o, Fraction):
        return o.numerator * inverse_mod(o.denominator) % PRIME, 0
    return None


def _objects(shape, fill=0) -> np.ndarray:
    out = np.empty(shape, dtype=object)
    out.fill(fill)
    return out


class TrackedArray:
    """An array of elements of 𝔽_p (p = :data:`~fldisc.pointwise.arith.PRIME`) with heights.

    Parameters
    ----------
    v, d : numpy object arrays of the same shape
        The residues (ints in [0, p)) and their heights (ints ≥ 0).

    Examples
    --------
    >>> import random
    >>> from fldisc.pointwise.arith import ModPrime
    >>> A = ModPrime()
    >>> x = A.random(random.Random(0))
    >>> M = TrackedArray.of([[x, 1], [0, x]])
    >>> P = M @ M
    >>> P.d.tolist(), P[0, 1].v == (2 * x).v
    ([[2, 2], [0, 2]], True)
    """

    __slots__ = ("v", "d")
    __array_ufunc__ = None  # numpy defers to the operators below

    def __init__(self, v: np.ndarray, d: np.ndarray):
        self.v, self.d = v, d

    @classmethod
    def of(cls, M) -> "TrackedArray":
        """M (a TrackedArray, or nested lists or an array of TrackedModP, ints and Fractions)."""
        if isinstance(M, TrackedArray):
            return M
        M = np.array(M, dtype=object)
        v, d = _objects(M.shape), _objects(M.shape)
        for k, e in np.ndenumerate(M):
            got = _scalar(e)
            if got is None:
                raise OutsideDomain(f"{e!r} is not an element of the prime field")
            v[k], d[k] = got
        return cls(v, d)

    @classmethod
    def zeros(cls, *shape) -> "TrackedArray":
        return cls(_objects(shape), _objects(shape))

    # --- shape ----------------------------------------------------------------------------
    shape = property(lambda self: self.v.shape)
    ndim = property(lambda self: self.v.ndim)
    size = property(lambda self: self.v.size)
    T = property(lambda self: TrackedArray(self.v.T, self.d.T))

    def transpose(self, *axes) -> "TrackedArray":
        return TrackedArray(self.v.transpose(*axes), self.d.transpose(*axes))

    def reshape(self, *shape) -> "TrackedArray":
        return TrackedArray(self.v.reshape(*shape), self.d.reshape(*shape))

    def ravel(self) -> "TrackedArray":
        return TrackedArray(self.v.ravel(), self.d.ravel())

    def copy(self) -> "TrackedArray":
        return TrackedArray(self.v.copy(), self.d.copy())

    def __len__(self):
        return len(self.v)

    def __iter__(self):
        for k in range(len(self.v)):
            yield self[k]

    def __getitem__(self, key):
        v = self.v[key]
        if isinstance(v, np.ndarray):
            return TrackedArray(v, self.d[key])
        return TrackedModP(v, self.d[key])

    def __setitem__(self, key, value):
        if isinstance(value, TrackedArray):
            self.v[key], self.d[key] = value.v, value.d
            return
        got = _scalar(value)
        if got is None:
            value = TrackedArray.of(value)
            self.v[key], self.d[key] = value.v, value.d
        else:
            self.v[key], self.d[key] = got

    def tolist(self):
        return np.array(list(map(TrackedModP, self.v.ravel(), self.d.ravel())) or [],
                        dtype=object).reshape(self.shape).tolist()

    def __repr__(self):
        return f"TrackedArray(v={self.v.tolist()}, d={self.d.tolist()})"

    # --- arithmetic -----------------------------------------------------------------------
    def constant_zero(self) -> np.ndarray:
        """Where the entry is the constant zero (residue 0 and height 0)."""
        return (self.v == 0) & (self.d == 0)

    @staticmethod
    def _operand(o):
        if isinstance(o, TrackedArray):
            return o.v, o.d
        got = _scalar(o)
        if got is not None:
            return got
        if isinstance(o, (np.ndarray, list)):
            t = TrackedArray.of(o)
            return t.v, t.d
        return None

    def __add__(self, o):
        got = self._operand(o)
        return NotImplemented if got is None else TrackedArray((self.v + got[0]) % PRIME, self.d + got[1])

    __radd__ = __add__

    def __sub__(self, o):
        got = self._operand(o)
        return NotImplemented if got is None else TrackedArray((self.v - got[0]) % PRIME, self.d + got[1])

    def __rsub__(self, o):
        got = self._operand(o)
        return NotImplemented if got is None else TrackedArray((got[0] - self.v) % PRIME, self.d + got[1])

    def __neg__(self):
        return TrackedArray((-self.v) % PRIME, self.d.copy())

    def __mul__(self, o):
        got = self._operand(o)
        if got is None:
            return NotImplemented
        w, e = got
        zero = self.constant_zero() | ((np.asarray(w, dtype=object) == 0) & (np.asarray(e, dtype=object) == 0))
        d = np.where(zero, 0, self.d + e).astype(object)
        return TrackedArray((self.v * w) % PRIME, d)

    __rmul__ = __mul__

    def __matmul__(self, o):
        o = TrackedArray.of(o)
        return _matmul(self, o)

    def __rmatmul__(self, o):
        return _matmul(TrackedArray.of(o), self)

    def __array_function__(self, func, types, args, kwargs):
        if func in (np.concatenate, np.stack, np.column_stack):
            parts = [TrackedArray.of(a) for a in args[0]]
            return TrackedArray(func([p.v for p in parts], *args[1:], **kwargs),
                                func([p.d for p in parts], *args[1:], **kwargs))
        return NotImplemented


def _matmul(a: TrackedArray, b: TrackedArray):
    """a @ b: each entry Σ_k a_ik b_kj, its height Σ over the terms that are not products with
    the constant zero of (height a_ik + height b_kj)."""
    v = a.v @ b.v
    nza = np.where(a.constant_zero(), 0, 1).astype(object)
    nzb = np.where(b.constant_zero(), 0, 1).astype(object)
    d = (a.d * nza) @ nzb + nza @ (b.d * nzb)
    if not isinstance(v, np.ndarray):
        return TrackedModP(v, d)
    return TrackedArray(v % PRIME, d)


class Echelon:
    """Greedy pivot columns of a matrix of 𝔽_p, with the zero decisions the column-by-column
    elimination of :meth:`fldisc.pointwise.arith.Arithmetic.independent_columns` makes, and the
    reduction of further columns by those pivots.

    Parameters
    ----------
    M : TrackedArray (rows × cols)
    extra : TrackedArray (rows × q), optional
        Columns reduced by the pivots of M, never pivots themselves.

    Attributes
    ----------
    chosen : list of int
        The pivot columns of M.
    decisions : list of int
        The heights of the values of M's elimination found zero (constant zeros excluded).
    extra_decisions : list of list of int
        The same for the reduction of each extra column, including the final scan for a
        nonzero entry.
    outside : numpy bool array (q,)
        Whether each extra column has a nonzero entry after the reduction (it leaves the span).

    Examples
    --------
    >>> E = Echelon(TrackedArray.of([[1, 2], [1, 2]]), TrackedArray.of([[3, 1], [3, 0]]))
    >>> E.chosen, E.outside.tolist(), E.decisions
    ([0], [False, True], [])
    """

    def __init__(self, M: TrackedArray, extra: TrackedArray | None = None):
        rows, cols = M.shape
        q = 0 if extra is None else extra.shape[1]
        v = np.concatenate([M.v, extra.v], axis=1) if q else M.v.copy()
        d = np.concatenate([M.d, extra.d], axis=1) if q else M.d.copy()
        self.chosen: list[int] = []
        self.decisions: list[int] = []
        self.extra_decisions: list[list[int]] = [[] for _ in range(q)]
        for k in range(cols):
            piv = self._scan(v[:, k], d[:, k], self.decisions)
            if piv is None:
                continue
            self.chosen.append(k)
            self._reduce(v, d, k, piv, cols)
        self.outside = np.zeros(q, dtype=bool)
        for c in range(q):
            self.outside[c] = self._scan(v[:, cols + c], d[:, cols + c], self.extra_decisions[c]) is not None

    @staticmethod
    def _scan(v, d, record) -> int | None:
        """The first row with a nonzero residue; the heights of the zeros before it recorded."""
        nonzero = np.flatnonzero(v != 0)
        piv = int(nonzero[0]) if nonzero.size else len(v)
        before = d[:piv]
        record.extend(int(e) for e in before[before > 0])
        return None if piv == len(v) else piv

    def _reduce(self, v, d, k: int, piv: int, cols: int) -> None:
        """Subtract column k (scaled) from every later column with a nonzero entry in row piv."""
        later = np.arange(k + 1, v.shape[1])
        if not later.size:
            return
        pv, pd = v[piv, later], d[piv, later]
        zero = pv == 0
        for c, h in zip(later[zero & (pd > 0)], pd[zero & (pd > 0)]):
            (self.decisions if c < cols else self.extra_decisions[c - cols]).append(int(h))
        act = later[~zero]
        if not act.size:
            return
        inv = inverse_mod(int(v[piv, k]))
        sv = v[piv, act] * inv % PRIME              # v[piv] / b[piv]
        sd = d[piv, act] + d[piv, k]
        bv, bd = v[:, k], d[:, k]
        bzero = (bv == 0) & (bd == 0)
        prod_d = np.where(bzero[:, None], 0, np.add.outer(bd, sd)).astype(object)
        v[:, act] = (v[:, act] - np.multiply.outer(bv, sv)) % PRIME
        d[:, act] = d[:, act] + prod_d


def gauss_jordan(M: TrackedArray, n: int, record: list) -> TrackedArray:
    """The last columns of the reduced form of [A | B] (A its first n columns, invertible):
    A⁻¹B, with the zero decisions of the row-by-row Gauss–Jordan elimination recorded.

    Raises
    ------
    OutsideDomain
        When A is singular at this point.

    Examples
    --------
    >>> X = gauss_jordan(TrackedArray.of([[2, 0, 2], [0, 3, 6]]), 2, [])
    >>> X.v.ravel().tolist()
    [1, 2]
    """
    v, d = M.v.copy(), M.d.copy()
    for c in range(n):
        piv = Echelon._scan(v[c:, c], d[c:, c], record)
        if piv is None:
            raise OutsideDomain("a matrix that should be invertible is singular at this point")
        piv += c
        if piv != c:
            v[[c, piv]], d[[c, piv]] = v[[piv, c]], d[[piv, c]]
        sv, sd = inverse_mod(int(v[c, c])), d[c, c]                 # 1 / M[c, c]
        zero = (v[c] == 0) & (d[c] == 0)
        v[c] = v[c] * sv % PRIME
        d[c] = np.where(zero, 0, d[c] + sd).astype(object)
        others = np.array([r for r in range(v.shape[0]) if r != c], dtype=int)
        col_v, col_d = v[others, c], d[others, c]
        found = (col_v == 0) & (col_d > 0)
        record.extend(int(h) for h in col_d[found])
        act = others[col_v != 0]
        if act.size:
            rv, rd = v[act, c].copy(), d[act, c].copy()
            zero = (v[c] == 0) & (d[c] == 0)
            prod_d = np.where(zero[None, :], 0, np.add.outer(rd, d[c])).astype(object)
            v[act] = (v[act] - np.multiply.outer(rv, v[c])) % PRIME
            d[act] = d[act] + prod_d
    return TrackedArray(v[:, n:], d[:, n:])


class ModPrimeArrays(ModPrime):
    """:class:`~fldisc.pointwise.arith.ModPrime` whose matrices are :class:`TrackedArray`: the
    same residues, heights and zero decisions, computed an array at a time.

    Examples
    --------
    >>> import random
    >>> A = ModPrimeArrays()
    >>> x = A.random(random.Random(0))
    >>> A.independent_columns(A.array([[x, 2 * x], [1, 2]])), len(A.zero_heights)
    ([0], 2)
    """

    def array(self, M) -> TrackedArray:
        return TrackedArray.of(M)

    def zeros(self, *shape) -> TrackedArray:
        return TrackedArray.zeros(*shape)

    def eye(self, n: int) -> TrackedArray:
        out = TrackedArray.zeros(n, n)
        out.v[range(n), range(n)] = 1
        return out

    def independent_columns(self, M, scale=None) -> list[int]:
        E = Echelon(TrackedArray.of(M))
        self.zero_heights.extend(E.decisions)
        return E.chosen

    def independent_rows(self, M, col_scale=None) -> list[int]:
        return self.independent_columns(TrackedArray.of(M).T)

    def in_span(self, basis, v, scale=None) -> bool:
        return self.first_outside(basis, TrackedArray.of(v).reshape(-1, 1)) is None

    def first_outside(self, basis, V, scale=None) -> int | None:
        basis, V = TrackedArray.of(basis), TrackedArray.of(V)
        if basis.shape[1] == 0:  # a scan of each column for a nonzero entry
            E = Echelon(TrackedArray.zeros(V.shape[0], 0), V)
        else:
            E = Echelon(basis, V)
        out = np.flatnonzero(E.outside)
        last = int(out[0]) if out.size else V.shape[1] - 1
        for c in range(last + 1):  # the decisions of one membership test per column, in order
            self.zero_heights.extend(E.decisions)
            self.zero_heights.extend(E.extra_decisions[c])
        return int(out[0]) if out.size else None

    def solve(self, A, B) -> TrackedArray:
        A, B = TrackedArray.of(A), TrackedArray.of(B)
        return gauss_jordan(np.concatenate([A, B], axis=1), A.shape[0], self.zero_heights)
