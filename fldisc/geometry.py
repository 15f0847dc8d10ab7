"""Lie derivatives, Lie brackets and distributions on ℝⁿ, in sympy.

Sign convention (used everywhere in fldisc and the book): for vector fields a, b,

    [a, b] = Db·a − Da·b,    ad_f g = [f, g],    ad_f^{k+1} g = [f, ad_f^k g].

Rank decisions on distributions are *generic*: they are made exactly at several random rational
points (see :mod:`fldisc._sym`) and every verdict says so; :meth:`Distribution.rank_at` confirms a
rank at a given operating point.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from typing import NamedTuple

import sympy as sp

from ._frozen import Frozen
from ._sym import (GENERIC_POINTS, as_count, as_matrix, as_point, as_symbols, exact_bracket_closure,
                   generic_rank, rank_at)
from .errors import DimensionError, InvalidInputError, NotSympyError
from .pointwise import generic as pointwise_generic
from .verdict import Verdict


def _column(v, what: str = "vector field", owner: str = "fldisc") -> sp.Matrix:
    if isinstance(v, sp.MatrixBase):
        v = list(v)
    if isinstance(v, (list, tuple)):
        return sp.Matrix(as_matrix(list(v), len(v), 1, what, owner))
    raise NotSympyError(f"{owner}: expected a {what} (sympy Matrix or list), got {type(v).__name__}")


def jacobian(vec, x: Sequence[sp.Symbol]) -> sp.Matrix:
    """The Jacobian matrix D vec = [∂vec_i/∂x_j].

    Parameters
    ----------
    vec : sympy Matrix or list
        A column of k expressions (a row or a flat list is read as a column).
    x : sequence of sympy Symbol
        The n coordinates, distinct.

    Returns
    -------
    sympy Matrix
        The k×n Jacobian.

    Raises
    ------
    NotSympyError
        When ``vec`` is neither a sympy Matrix nor a list, or ``x`` holds non-symbols.
    InvalidInputError
        When ``x`` repeats a symbol, or an entry holds I, NaN or an infinity.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> a, b = sp.symbols("a b")
    >>> fd.jacobian([a * b, a + b], [a, b])
    Matrix([
    [b, a],
    [1, 1]])
    """
    x = as_symbols(x, "x (coordinates)", "jacobian")
    return _column(vec, owner="jacobian").jacobian(sp.Matrix(x))


def lie_derivative(h, f, x: Sequence[sp.Symbol], order: int = 1):
    """L_f^order h = (∂h/∂x)·f applied ``order`` times; h a scalar or a column of scalars.

    Parameters
    ----------
    h : sympy expression, or sympy Matrix or list
        A scalar function, or a column of them (a list is a column).
    f : sympy Matrix or list
        The vector field, n components.
    x : sequence of sympy Symbol
        The n coordinates.
    order : int, optional
        How many times to differentiate (default 1; 0 returns h).

    Returns
    -------
    sympy expression or sympy Matrix
        A scalar for a scalar ``h``, else a column; entries expanded.

    Raises
    ------
    DimensionError
        When f does not have one component per coordinate.
    InvalidInputError
        When ``order`` is not an integer ≥ 0, or x repeats a symbol.
    NotSympyError
        When f, h or x are not sympy (or lists of sympy).

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> fd.lie_derivative(x1**2, [x2, -x1], [x1, x2])
    2*x1*x2
    >>> fd.lie_derivative(x1, [x2, -x1], [x1, x2], order=2)
    -x1
    """
    x = as_symbols(x, "x (coordinates)", "lie_derivative")
    order = as_count(order, "order", "lie_derivative", minimum=0)
    f = _column(f, owner="lie_derivative")
    if f.rows != len(x):
        raise DimensionError(f"lie_derivative: f has {f.rows} components, x has {len(x)}")
    scalar = not isinstance(h, (sp.MatrixBase, list, tuple))   # a list is a column of scalars
    if scalar:
        out = as_matrix([h], 1, 1, "h", "lie_derivative")
    else:
        out = _column(h, "column of scalars h", "lie_derivative")
    for _ in range(order):
        out = (out.jacobian(sp.Matrix(x)) * f).applyfunc(sp.expand)
    return out[0] if scalar else out


def lie_bracket(a, b, x: Sequence[sp.Symbol], simplify: bool = True) -> sp.Matrix:
    """[a, b] = Db·a − Da·b; entries expanded (polynomials) or cancelled (rational functions)
    unless ``simplify`` is False.

    Parameters
    ----------
    a, b : sympy Matrix or list
        Vector fields with n components.
    x : sequence of sympy Symbol
        The n coordinates.
    simplify : bool, optional
        Expand (polynomial entries) or cancel (other entries) the result (default True).

    Returns
    -------
    sympy Matrix
        The n×1 bracket.

    Raises
    ------
    DimensionError
        When a or b does not have n components.
    NotSympyError, InvalidInputError
        When the fields or coordinates are not valid sympy input.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> fd.lie_bracket([1, 0], [0, x1], [x1, x2]).T
    Matrix([[0, 1]])
    """
    x = as_symbols(x, "x (coordinates)", "lie_bracket")
    a, b = _column(a, owner="lie_bracket"), _column(b, owner="lie_bracket")
    if a.rows != len(x) or b.rows != len(x):
        raise DimensionError(f"lie_bracket: fields of length {a.rows}, {b.rows} on {len(x)} states")
    out = jacobian(b, x) * a - jacobian(a, x) * b
    if not simplify:
        return out
    polynomial = all(e.is_polynomial(*x) for e in out)
    return out.applyfunc(sp.expand if polynomial else sp.cancel)


def ad(f, g, x: Sequence[sp.Symbol], k: int = 1) -> sp.Matrix:
    """ad_f^k g, with ad_f^0 g = g and ad_f^{k+1} g = [f, ad_f^k g] (see :func:`lie_bracket`).

    Parameters
    ----------
    f, g : sympy Matrix or list
        Vector fields with n components.
    x : sequence of sympy Symbol
        The n coordinates.
    k : int, optional
        The power, ≥ 0 (default 1).

    Returns
    -------
    sympy Matrix
        The n×1 field ad_f^k g (g itself, as a Matrix, for k = 0).

    Raises
    ------
    InvalidInputError
        When k is not an integer ≥ 0.
    DimensionError
        When f or g does not have n components (k ≥ 1).

    Examples
    --------
    For the pendulum f = (x2, −sin x1), g = (0, 1), with [a, b] = Db·a − Da·b:

    >>> import sympy as sp, fldisc as fd
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> f, g = [x2, -sp.sin(x1)], [0, 1]
    >>> fd.ad(f, g, [x1, x2]).T, fd.ad(f, g, [x1, x2], k=2).T
    (Matrix([[-1, 0]]), Matrix([[0, -cos(x1)]]))
    """
    k = as_count(k, "k", "ad", minimum=0)
    out = _column(g, owner="ad")
    for _ in range(k):
        out = lie_bracket(f, out, x)
    return out


class BracketWitness(NamedTuple):
    """A pair of spanning fields (indices into the basis, and the fields) and their bracket.

    The witness of a failed :meth:`Distribution.is_involutive`.

    Parameters
    ----------
    i, j : int
        Indices of the two fields in the basis (:meth:`Distribution.basis`), i < j.
    a, b : sympy ImmutableMatrix
        The fields X_i and X_j.
    bracket : sympy ImmutableMatrix
        [X_i, X_j], which does not lie in the distribution.

    Attributes
    ----------
    i, j, a, b, bracket
        As given (a named tuple).

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, x3 = sp.symbols("x1 x2 x3")
    >>> w = fd.Distribution([[1, 0, x2], [0, 1, 0]], [x1, x2, x3]).is_involutive().witness
    >>> w.i, w.j, w.bracket.T
    (0, 1, Matrix([[0, 0, -1]]))
    """

    i: int
    j: int
    a: sp.ImmutableMatrix
    b: sp.ImmutableMatrix
    bracket: sp.ImmutableMatrix


class Distribution(Frozen):
    """The span of finitely many vector fields on ℝⁿ (coordinates ``x``).

    ``params`` are further symbols the fields contain (a step size h, physical constants); they
    are sampled like coordinates in generic-rank decisions. ``near`` (a dict symbol → number, or
    a sequence of values for x) is an operating point: ranks are then decided at random points
    close to it, which keeps them inside the domain of the fields (a square root of x1 − 20 is
    real only for x1 ≥ 20). Immutable; the generic rank is computed once.

    Parameters
    ----------
    fields : sequence
        The spanning vector fields, each a sympy Matrix or list of n expressions.
    x : sequence of sympy Symbol
        The n coordinates.
    params : sequence of sympy Symbol, optional
        Further symbols in the fields, sampled like coordinates.
    near : dict or sequence of numbers, optional
        An operating point ({symbol: value}, or n values for x).
    method : {"pointwise", "symbolic"}, optional
        How generic ranks (and so membership and involutivity) are decided: "pointwise"
        (default) evaluates the compiled entries at random points, exactly in the prime field of
        p = 2⁶¹ − 1 when they are rational functions with rational coefficients (a rank found
        there is short of the generic one only if a nonzero minor of degree D vanishes at both
        points: probability at most (D/p)²), else in 60-digit floating point (no probability
        bound); "symbolic" substitutes random rational points in sympy.

    Attributes
    ----------
    fields : tuple of sympy ImmutableMatrix
    x, params : tuple of sympy Symbol
    near : dict or None
        The operating point as {symbol: exact number}.
    method : str
        "pointwise" or "symbolic".
    matrix : sympy Matrix
        The n×k matrix of the fields.

    Raises
    ------
    DimensionError
        When a field does not have n components, or ``near`` has the wrong length.
    NotSympyError
        When a field or a coordinate is not sympy.
    NonFiniteError, InvalidInputError
        When ``near`` holds a non-finite value or a non-number.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, x3 = sp.symbols("x1 x2 x3")
    >>> D = fd.Distribution([[1, 0, x2], [0, 1, 0]], [x1, x2, x3])
    >>> D.rank(), bool(D.is_involutive())
    (2, False)

    A field real only for y ≥ 20, with its rank decided near an operating point:

    >>> y = sp.Symbol("y")
    >>> fd.Distribution([[sp.sqrt(y - 20)]], [y], near=[25]).rank()
    1
    """

    def __init__(self, fields: Sequence, x: Sequence[sp.Symbol], params: Sequence[sp.Symbol] = (),
                 near=None, method: str = "pointwise"):
        self.x = as_symbols(x, "x (coordinates)", "Distribution")
        self.params = as_symbols(params, "params", "Distribution")
        self.fields = tuple(sp.ImmutableMatrix(_column(v, owner="Distribution")) for v in fields)
        for v in self.fields:
            if v.rows != len(self.x):
                raise DimensionError(f"Distribution: a field has {v.rows} components, expected {len(self.x)}")
        if near is not None and not isinstance(near, dict):
            near = as_point(self.x, near, "near", "Distribution")
        self.near = None if near is None else dict(near)
        if method not in ("pointwise", "symbolic"):
            raise InvalidInputError(f"Distribution: method must be 'pointwise' or 'symbolic', got {method!r}")
        self.method = method
        self._freeze()

    def _like(self, fields) -> "Distribution":
        return Distribution(fields, self.x, self.params, self.near, self.method)

    @property
    def matrix(self) -> sp.Matrix:
        """The n×k matrix whose columns are the spanning fields."""
        if not self.fields:
            return sp.zeros(len(self.x), 0)
        return sp.Matrix.hstack(*self.fields)

    @property
    def _symbols(self):
        return self.x + self.params

    def _generic_rank(self, mat) -> int:
        if self.method == "symbolic":
            return generic_rank(mat, self._symbols, near=self.near, what="a distribution")
        return pointwise_generic.generic_rank(mat, self._symbols, near=self.near, what="a distribution")

    @cached_property
    def _rank(self) -> int:
        return self._generic_rank(self.matrix)

    def rank(self) -> int:
        """Generic rank (largest rank at random rational points of the domain, near ``near``).

        Returns
        -------
        int
            The largest rank at reproducible random points where every entry is real and finite
            (see ``method``: two points in the prime field or in 60-digit floating point; with
            "symbolic", three rational points, exact for rational entries, 40-digit SVD
            otherwise).

        Raises
        ------
        UndecidedError
            When no sampled point lies in the domain of the fields (give ``near``).

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x1, x2 = sp.symbols("x1 x2")
        >>> fd.Distribution([[1, x1], [x2, x1 * x2]], [x1, x2]).rank()
        1
        """
        return self._rank

    def rank_at(self, point) -> int:
        """Rank at ``point`` (a dict, or a sequence of coordinate values for x). Raises
        DomainError when a field is not real and finite there.

        Parameters
        ----------
        point : dict or sequence of numbers
            {symbol: value} (it must then also give the ``params`` the fields contain), or n
            values for x.

        Returns
        -------
        int
            The rank there (exact for rational values, 40-digit SVD otherwise).

        Raises
        ------
        DomainError
            When a field is not real and finite at the point.
        DimensionError, NonFiniteError
            When a sequence has the wrong length or a non-finite value.
        InvalidInputError
            When a symbol of the fields (a parameter) is left without a value.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x1, x2 = sp.symbols("x1 x2")
        >>> D = fd.Distribution([[1, 0], [0, x1]], [x1, x2])
        >>> D.rank(), D.rank_at([0, 5])
        (2, 1)
        """
        if not isinstance(point, dict):
            point = as_point(self.x, point, "point", "Distribution.rank_at")
        return rank_at(self.matrix, point, "a distribution")

    def contains(self, v) -> bool:
        """Generic membership: rank[D, v] == rank D.

        Parameters
        ----------
        v : sympy Matrix or list
            A vector field with n components.

        Returns
        -------
        bool
            Whether adding v leaves the generic rank unchanged.

        Raises
        ------
        NotSympyError
            When v is not sympy (or a list of sympy).
        DimensionError
            When v has not n components.
        UndecidedError
            When no sampled point lies in the domain.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x1, x2, x3 = sp.symbols("x1 x2 x3")
        >>> D = fd.Distribution([[1, 0, x2], [0, 1, 0]], [x1, x2, x3])
        >>> D.contains([2, 3, 2 * x2]), D.contains([0, 0, 1])
        (True, False)
        """
        v = _column(v, owner="Distribution.contains")
        if v.rows != len(self.x):
            raise DimensionError(f"Distribution.contains: a field of {v.rows} components on {len(self.x)} coordinates")
        return self._generic_rank(self.matrix.row_join(v)) == self.rank()

    @cached_property
    def _basis_indices(self) -> tuple[int, ...]:
        chosen: list[int] = []
        for k, v in enumerate(self.fields):
            trial = self._like([self.fields[i] for i in chosen] + [v])
            if trial.rank() > len(chosen):
                chosen.append(k)
        return tuple(chosen)

    def basis_indices(self) -> tuple[int, ...]:
        """Indices of a generically independent subset of the spanning fields (greedy, in order).

        Returns
        -------
        tuple of int
            A field is kept when it raises the generic rank of the fields kept before it.

        Raises
        ------
        UndecidedError
            When no sampled point lies in the domain.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x1, x2, x3 = sp.symbols("x1 x2 x3")
        >>> fd.Distribution([[1, 0, 0], [x1, 0, 0], [0, 1, 0]], [x1, x2, x3]).basis_indices()
        (0, 2)
        """
        return self._basis_indices

    def basis(self) -> "Distribution":
        """A generically independent subset of the spanning fields, spanning the same distribution.

        Returns
        -------
        Distribution
            The fields of :meth:`basis_indices`, with the same coordinates, params and ``near``.

        Raises
        ------
        UndecidedError
            When no sampled point lies in the domain.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x1, x2, x3 = sp.symbols("x1 x2 x3")
        >>> B = fd.Distribution([[1, 0, 0], [x1, 0, 0], [0, 1, 0]], [x1, x2, x3]).basis()
        >>> len(B), B.matrix.T
        (2, Matrix([
        [1, 0, 0],
        [0, 1, 0]]))
        """
        return self._like([self.fields[i] for i in self.basis_indices()])

    def __add__(self, other: "Distribution") -> "Distribution":
        if not isinstance(other, Distribution):
            return NotImplemented
        if other.x != self.x:
            raise DimensionError("Distribution: cannot add distributions on different coordinates")
        params = self.params + tuple(p for p in other.params if p not in self.params)
        near = self.near if self.near is not None else other.near
        return Distribution(self.fields + other.fields, self.x, params, near, self.method)

    def is_involutive(self, symbolic: bool = False) -> Verdict:
        """Whether every bracket of spanning fields lies in the distribution.

        Membership is decided by generic ranks at random rational points; with ``symbolic`` it is
        also decided exactly, by ranks over the field of rational functions (when the entries are
        rational functions), and the exact answer is the one returned. The witness of a failure is
        a :class:`BracketWitness` for the first pair of basis fields whose bracket leaves the
        distribution.

        Parameters
        ----------
        symbolic : bool, optional
            Also decide membership exactly over the rational functions (default False).

        Returns
        -------
        Verdict
            ``reason`` says how membership was decided; ``witness`` is a :class:`BracketWitness`
            or None; ``steps`` holds ``("basis", fields)``.

        Raises
        ------
        UndecidedError
            When no sampled point lies in the domain.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x1, x2, x3 = sp.symbols("x1 x2 x3")
        >>> bool(fd.Distribution([[1, 0, 0], [0, 1, x1]], [x1, x2, x3]).is_involutive())
        False
        >>> v = fd.Distribution([[1, 0], [0, x1]], [x1, x2]).is_involutive(symbolic=True)
        >>> bool(v), "confirmed exactly" in v.reason
        (True, True)
        """
        base = self.basis()
        r = len(base.fields)
        how = (f"generic rank, {GENERIC_POINTS} random rational points" if self.method == "symbolic" else
               f"generic rank, {pointwise_generic.POINTS} random points, compiled evaluation")
        exact = exact_bracket_closure(base.fields, self.x) if symbolic and r > 1 else None
        if exact is not None:
            how += "; confirmed exactly over the rational functions"
        for i in range(r):
            for j in range(i + 1, r):
                if exact is not None:
                    inside = exact is True or exact != (i, j)
                else:
                    inside = base.contains(lie_bracket(base.fields[i], base.fields[j], self.x, simplify=False))
                if not inside:
                    br = lie_bracket(base.fields[i], base.fields[j], self.x)
                    return Verdict(False, f"[X{i}, X{j}] is not in the distribution ({how})",
                                   witness=BracketWitness(i, j, base.fields[i], base.fields[j],
                                                          sp.ImmutableMatrix(br)),
                                   steps=(("basis", base.fields),))
        return Verdict(True, f"all {r * (r - 1) // 2} brackets of a basis of {r} fields lie in the "
                             f"distribution ({how})", steps=(("basis", base.fields),))

    def __len__(self) -> int:
        return len(self.fields)

    def __repr__(self) -> str:
        return f"Distribution({len(self.fields)} fields on {len(self.x)} coordinates)"
