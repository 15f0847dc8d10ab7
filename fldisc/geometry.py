"""Lie derivatives, Lie brackets and distributions on ℝⁿ, in sympy.

Sign convention (used everywhere in fldisc and the book): for vector fields a, b,

    [a, b] = Db·a − Da·b,    ad_f g = [f, g],    ad_f^{k+1} g = [f, ad_f^k g].

Rank decisions on distributions are *generic*: they are made exactly at several random rational
points (see :mod:`fldisc._sym`) and every verdict says so; :meth:`Distribution.rank_at` confirms a
rank at a given operating point.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import sympy as sp

from ._sym import GENERIC_POINTS, exact_bracket_closure, generic_rank, rank_at, as_point
from .errors import DimensionError, NotSympyError
from .verdict import Verdict


def _column(v) -> sp.Matrix:
    if isinstance(v, sp.MatrixBase):
        return sp.Matrix(v).reshape(len(v), 1)
    if isinstance(v, (list, tuple)):
        return sp.Matrix(v)
    raise NotSympyError(f"expected a vector field (sympy Matrix or list), got {type(v).__name__}")


def jacobian(vec, x: Sequence[sp.Symbol]) -> sp.Matrix:
    """The Jacobian matrix D vec = [∂vec_i/∂x_j]."""
    return _column(vec).jacobian(sp.Matrix(x))


def lie_derivative(h, f, x: Sequence[sp.Symbol], order: int = 1):
    """L_f^order h = (∂h/∂x)·f applied ``order`` times; h a scalar or a column of scalars."""
    f = _column(f)
    if f.rows != len(x):
        raise DimensionError(f"lie_derivative: f has {f.rows} components, x has {len(x)}")
    scalar = not isinstance(h, (sp.MatrixBase, list, tuple))   # a list is a column of scalars
    out = sp.Matrix([h]) if scalar else sp.Matrix(h).reshape(len(h), 1)
    for _ in range(order):
        out = (out.jacobian(sp.Matrix(x)) * f).applyfunc(sp.expand)
    return out[0] if scalar else out


def lie_bracket(a, b, x: Sequence[sp.Symbol], simplify: bool = True) -> sp.Matrix:
    """[a, b] = Db·a − Da·b; entries expanded (polynomials) or cancelled (rational functions)
    unless ``simplify`` is False."""
    a, b = _column(a), _column(b)
    if a.rows != len(x) or b.rows != len(x):
        raise DimensionError(f"lie_bracket: fields of length {a.rows}, {b.rows} on {len(x)} states")
    out = jacobian(b, x) * a - jacobian(a, x) * b
    if not simplify:
        return out
    polynomial = all(e.is_polynomial(*x) for e in out)
    return out.applyfunc(sp.expand if polynomial else sp.cancel)


def ad(f, g, x: Sequence[sp.Symbol], k: int = 1) -> sp.Matrix:
    """ad_f^k g, with ad_f^0 g = g."""
    out = _column(g)
    for _ in range(k):
        out = lie_bracket(f, out, x)
    return out


class BracketWitness(NamedTuple):
    """A pair of spanning fields (indices into the basis, and the fields) and their bracket."""

    i: int
    j: int
    a: sp.ImmutableMatrix
    b: sp.ImmutableMatrix
    bracket: sp.ImmutableMatrix


class Distribution:
    """The span of finitely many vector fields on ℝⁿ (coordinates ``x``).

    ``params`` are further symbols the fields contain (a step size h, physical constants); they
    are sampled like coordinates in generic-rank decisions.
    """

    def __init__(self, fields: Sequence, x: Sequence[sp.Symbol], params: Sequence[sp.Symbol] = ()):
        self.x = tuple(x)
        self.params = tuple(params)
        self.fields = tuple(sp.ImmutableMatrix(_column(v)) for v in fields)
        for v in self.fields:
            if v.rows != len(self.x):
                raise DimensionError(f"Distribution: a field has {v.rows} components, expected {len(self.x)}")

    @property
    def matrix(self) -> sp.Matrix:
        """The n×k matrix whose columns are the spanning fields."""
        if not self.fields:
            return sp.zeros(len(self.x), 0)
        return sp.Matrix.hstack(*self.fields)

    @property
    def _symbols(self):
        return self.x + self.params

    def rank(self) -> int:
        """Generic rank (largest rank at random rational points)."""
        return generic_rank(self.matrix, self._symbols)

    def rank_at(self, point) -> int:
        """Rank at ``point`` (a dict, or a sequence of coordinate values for x)."""
        if not isinstance(point, dict):
            point = as_point(self.x, point)
        return rank_at(self.matrix, point)

    def contains(self, v) -> bool:
        """Generic membership: rank[D, v] == rank D."""
        v = _column(v)
        return generic_rank(self.matrix.row_join(v), self._symbols) == self.rank()

    def basis_indices(self) -> tuple[int, ...]:
        """Indices of a generically independent subset of the spanning fields (greedy, in order)."""
        chosen: list[int] = []
        for k, v in enumerate(self.fields):
            trial = Distribution([self.fields[i] for i in chosen] + [v], self.x, self.params)
            if trial.rank() > len(chosen):
                chosen.append(k)
        return tuple(chosen)

    def basis(self) -> "Distribution":
        """A generically independent subset of the spanning fields, spanning the same distribution."""
        return Distribution([self.fields[i] for i in self.basis_indices()], self.x, self.params)

    def __add__(self, other: "Distribution") -> "Distribution":
        if other.x != self.x:
            raise DimensionError("Distribution: cannot add distributions on different coordinates")
        params = self.params + tuple(p for p in other.params if p not in self.params)
        return Distribution(self.fields + other.fields, self.x, params)

    def is_involutive(self, symbolic: bool = False) -> Verdict:
        """Whether every bracket of spanning fields lies in the distribution.

        Membership is decided by generic ranks at random rational points; with ``symbolic`` it is
        also decided exactly, by ranks over the field of rational functions (when the entries are
        rational functions), and the exact answer is the one returned. The witness of a failure is
        a :class:`BracketWitness` for the first pair of basis fields whose bracket leaves the
        distribution.
        """
        base = self.basis()
        r = len(base.fields)
        how = f"generic rank, {GENERIC_POINTS} random rational points"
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
