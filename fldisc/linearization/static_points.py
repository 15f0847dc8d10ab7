"""The static feedback linearizability test decided at points (``method="pointwise"``).

The fields ad_f^j g_k and their Jacobians are evaluated at random points from Taylor series of
the flow of f (:mod:`fldisc.pointwise.series`); the rank of every G_i and the membership of the
brackets of its basis fields are decided there (:mod:`fldisc.pointwise.lie`), at
:data:`POINTS` independent points, keeping the largest ranks (ranks only drop at special points).

Rational data (f, g rational functions of the states and of the parameters left symbolic, with
rational coefficients) are evaluated exactly modulo the prime p = 2²⁶ − 5 at uniformly random
points of 𝔽_p. A decision is wrong only if a nonzero polynomial — a minor of G_i, or a bordered
minor through a bracket — vanishes at every point it was made at; by the Schwartz–Zippel lemma
:cite:`schwartz1980fast,zippel1979probabilistic` that has probability at most (D/p)^c for a
polynomial of degree D and c independent points, and the verdict states the union bound over
its decisions, from degree bounds computed from f and g (see :func:`degree_bounds`). Other data
are evaluated in 60-digit floating point, with a tolerance: that path has no such bound.

A failure by a bracket is confirmed, when the data are rational, at a random small rational
point in exact rational arithmetic: there the bracket of two fields of G_i lies outside G_i, so
G_i is not involutive near that point or not of constant rank there — an exact certificate that
the conditions fail near it.
"""

from __future__ import annotations

import random
from fractions import Fraction
from functools import cache

import sympy as sp

from .._sym import domain_points
from ..errors import DomainError, UndecidedError
from ..geometry import ad, lie_bracket
from ..pointwise.arith import OutsideDomain
from ..pointwise.lie import step_at
from ..pointwise.series import SMALL_PRIME, Backend, FlowSeries, choose_backend
from ..verdict import Step, Witness

#: Independent random points per decision.
POINTS = 2
#: Fresh points a decision may draw when one falls outside the domain of the fields.
REDRAWS = 40
#: The last step i at which a failing bracket is confirmed in exact rational arithmetic (the
#: heights of the rationals grow with the order of the series).
CERTIFY_UP_TO = 3


def label(pos: int, m: int) -> str:
    """The name of field number ``pos`` of G_i (fields in the order g_1..g_m, ad_f g_1, …).

    Parameters
    ----------
    pos : int
        The field's position.
    m : int
        The number of inputs.

    Returns
    -------
    str
        "g_k", "ad_f g_k" or "ad_f^j g_k".

    Examples
    --------
    >>> label(0, 2), label(3, 2), label(4, 1)
    ('g_1', 'ad_f g_2', 'ad_f^4 g_1')
    """
    j, k = divmod(pos, m)
    return f"g_{k + 1}" if j == 0 else f"ad_f^{j} g_{k + 1}" if j > 1 else f"ad_f g_{k + 1}"


class SymbolicFields:
    """The fields ad_f^j g_k as sympy matrices, built on first access (the records of the
    pointwise path show them; the decisions never need them).

    Parameters
    ----------
    f, g : sympy Matrix
        The drift (n×1) and the input fields (n×m).
    x : sequence of Symbols

    Attributes
    ----------
    levels : list of lists of sympy ImmutableMatrix
        The fields built so far, ad_f^j g_k at levels[j][k].

    Examples
    --------
    >>> import sympy as sp
    >>> a, b = sp.symbols("a b")
    >>> F = SymbolicFields(sp.Matrix([b, 0]), sp.Matrix([0, 1]), [a, b])
    >>> [list(v) for v in F.upto(1)]
    [[0, 1], [-1, 0]]
    """

    def __init__(self, f, g, x):
        self.f, self.g, self.x = f, g, x
        self.levels = [[sp.ImmutableMatrix(g[:, k]) for k in range(g.shape[1])]]

    def upto(self, i: int) -> tuple:
        """The fields of G_i, in order (g_1..g_m, ad_f g_1, …, ad_f^i g_m)."""
        while len(self.levels) <= i:
            self.levels.append([sp.ImmutableMatrix(ad(self.f, gk, self.x)) for gk in self.levels[-1]])
        return tuple(v for level in self.levels[:i + 1] for v in level)


def static_step(i: int, rank: int, m: int, fields, upto: int, involutive=None) -> Step:
    """The Step of G_i: its rank, its involutivity and the fields spanning it (sympy, built when
    read from a :class:`SymbolicFields`, or given as a tuple).

    Parameters
    ----------
    i, rank, m : int
    fields : SymbolicFields or tuple of sympy Matrix
    upto : int
        The level whose fields span this G_i (i, or the first full one).
    involutive : Verdict, optional

    Returns
    -------
    Step
        ``test="static"``, ``dim`` the rank, ``labels`` the names of the spanning fields.

    Examples
    --------
    >>> import fldisc as fd
    >>> st = fd.static_fl_test(fd.examples.paper_example().extended).steps[1]
    >>> st.i, st.dim, st.labels[2], len(st.fields)
    (1, 4, 'ad_f g_1', 4)
    """
    labels = tuple(label(p, m) for p in range((upto + 1) * m))

    def build(name: str) -> tuple:
        return fields.upto(upto) if isinstance(fields, SymbolicFields) else tuple(fields)

    return Step("static", i, rank, involutive, labels, symbolic_names=("fields",), build=build)


def bracket_failure(i: int, positions, m: int, fields: SymbolicFields, point, certificate) -> Witness:
    """The Witness of a non-involutive G_i: ``step``, ``pair`` (the two fields' names), ``point``
    (where it was decided), ``certificate`` (the exact rational point, or None), and, built when
    read, ``a``, ``b`` and ``bracket`` as sympy fields.

    Parameters
    ----------
    i : int
    positions : pair of int
        The two fields' positions in G_i.
    m : int
    fields : SymbolicFields
    point : dict
    certificate : dict or None

    Returns
    -------
    Witness

    Examples
    --------
    >>> import fldisc as fd
    >>> w = fd.static_fl_test(fd.examples.paper_example().system).witness
    >>> w.step, w.pair, w.bracket.T
    (0, ('g_1', 'g_2'), Matrix([[0, 0, 0, 1]]))
    """
    @cache
    def objects() -> dict:
        spanning = fields.upto(i)
        a, b = (spanning[p] for p in positions)
        return {"a": a, "b": b, "bracket": sp.ImmutableMatrix(lie_bracket(a, b, fields.x))}

    return Witness("static", "bracket", step=i, pair=tuple(label(p, m) for p in positions), point=point,
                   certificate=certificate, columns=tuple(positions), symbolic_names=("a", "b", "bracket"),
                   build=lambda name: objects()[name])


# --- degree bounds -----------------------------------------------------------------------------

def _degrees(e, symbols: frozenset, memo: dict) -> tuple[int, int]:
    """(a, b) such that e = N/D with polynomials N, D of total degrees ≤ a, ≤ b (by the tree)."""
    if e in memo:
        return memo[e]
    if e.is_Symbol:
        out = (1, 0) if e in symbols else None
    elif e.is_Rational:
        out = (0, 0)
    elif e.is_Add or e.is_Mul:
        parts = [_degrees(a, symbols, memo) for a in e.args]
        if None in parts:
            out = None
        elif e.is_Mul:
            out = (sum(p[0] for p in parts), sum(p[1] for p in parts))
        else:   # Σ N_k/D_k = (Σ N_k Π_(l≠k) D_l) / Π D_l
            den = sum(p[1] for p in parts)
            out = (max(p[0] + den - p[1] for p in parts), den)
    elif e.is_Pow and e.exp.is_Integer:
        base = _degrees(e.base, symbols, memo)
        k = int(e.exp)
        out = None if base is None else (k * base[0], k * base[1]) if k >= 0 else (-k * base[1], -k * base[0])
    else:
        out = None
    memo[e] = out
    return out


def degree_bounds(f, g, symbols) -> tuple[int, int, int] | None:
    """(d_F, d_G, d_q): for a common denominator q of the entries of f and g, bounds on the total
    degrees of the numerators of q·f and q·g, and on deg q; None when an entry is not rational.

    Each entry e_i is N_i/D_i with degree bounds read off its expression tree; q = Π D_i. Then
    ad_f^j g = P_j / q^(2j+1) with deg P_j ≤ d_G + j·e, e = max(d_F + d_q − 1, 0): each bracket
    with f multiplies the denominator by q² and adds at most d_F + d_q − 1 to the numerator.

    Parameters
    ----------
    f : sympy Matrix
    g : sympy Matrix
    symbols : sequence of Symbols
        The variables of the polynomials (states and the parameters left symbolic).

    Returns
    -------
    tuple of int, or None

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> degree_bounds(sp.Matrix([y, x**3]), sp.Matrix([0, 1 / (1 + x)]), [x, y])
    (4, 0, 1)
    """
    syms, memo = frozenset(symbols), {}
    parts = [_degrees(sp.sympify(e), syms, memo) for e in list(f) + list(g)]
    if None in parts:
        return None
    dq = sum(p[1] for p in parts)
    exprs = list(f) + list(g)
    num = [0 if e == 0 else p[0] + dq - p[1] for e, p in zip(exprs, parts)]
    return max(num[:len(f)], default=0), max(num[len(f):], default=0), dq


class Ledger:
    """The union bound of the Schwartz–Zippel lemma over the decisions of one run: each decision
    adds (D/(p − d_q))^c for its degree bound D and the c points it was made at (conditioning
    on the points where the common denominator q does not vanish).

    Parameters
    ----------
    degrees : tuple or None
        :func:`degree_bounds`; None for no bound.
    m, n : int

    Attributes
    ----------
    total : float
        The bound so far.
    count : int
        The decisions counted.

    Examples
    --------
    >>> L = Ledger((2, 0, 0), 1, 3)
    >>> L.rank(0, 2); L.brackets(1, 2, 1, 2)
    >>> L.count, L.total < 1e-12
    (2, True)
    """

    def __init__(self, degrees, m: int, n: int):
        self.degrees, self.m, self.n = degrees, m, n
        self.total = 0.0
        self.count = 0
        self.largest = 0  # the largest degree bound of a decision

    def _field_degree(self, i: int) -> int:
        dF, dG, dq = self.degrees
        return dG + i * max(dF + dq - 1, 0)

    def _add(self, degree: int, points: int) -> None:
        den = self.degrees[2]
        self.total += (degree / (SMALL_PRIME - den)) ** points
        self.count += 1
        self.largest = max(self.largest, degree)

    def rank(self, i: int, points: int) -> None:
        """A rank of G_i, taken as the largest over ``points`` points."""
        if self.degrees is not None:
            self._add(min(self.n, self.m * (i + 1)) * self._field_degree(i), points)

    def brackets(self, i: int, rank: int, pairs: int, points: int) -> None:
        """``pairs`` brackets of G_i's basis found inside at ``points`` points."""
        if self.degrees is not None:
            for _ in range(pairs):
                self._add((rank + 2) * self._field_degree(i) + self.degrees[2], points)

    def text(self) -> str:
        if self.degrees is None:
            return "no degree bound was computed"
        return (f"wrong with probability at most {self.total:.1g} (Schwartz–Zippel, degree ≤ "
                f"{self.largest}, {self.count} decisions)")


# --- the points --------------------------------------------------------------------------------

class Points:
    """The random points of one run, each a :class:`FlowSeries` of order n − 1: uniform in 𝔽_p
    for the modular backend, else random reals (within about 10 % of ``near`` when given).

    Parameters
    ----------
    f, g : sympy Matrix
    x : sequence of Symbols
    generic : sequence of Symbols
        The parameters left symbolic (given random values too).
    near : dict or None
    seed : int

    Attributes
    ----------
    B : Backend
    series : list of FlowSeries

    Raises
    ------
    UndecidedError
        When no drawn point lies in the domain of f and g.

    Examples
    --------
    >>> import fldisc as fd
    >>> s = fd.examples.paper_example().system
    >>> P = Points(s.f, s.g, s.x, [], None)
    >>> P.B.kind, len(P.series)
    ('mod', 2)
    """

    def __init__(self, f, g, x, generic, near, seed: int = 0):
        self.f, self.g, self.x, self.generic = f, g, x, generic
        self.n, self.m = len(x), g.shape[1]
        exprs = list(f) + list(g)
        self.B = choose_backend(exprs, list(x) + list(generic))
        self.near = near
        self.rng = random.Random(seed)
        self.program = FlowSeries.program(list(f), [list(g[:, k]) for k in range(self.m)], x, generic)
        if near is None and self.B.kind != "mod":
            self.near = self._inside_the_domain()
        self.series = [self.fresh() for _ in range(POINTS)]

    def _inside_the_domain(self) -> dict | None:
        """None when the default draws reach the domain of f and g; else a point of that domain
        (found in widening ranges), for the draws to centre on: sqrt(x1 − 20) has no real value at
        the default draws of about ±1."""
        try:
            self.fresh(0)
            return None
        except UndecidedError:
            fields = sp.Matrix(list(self.f) + list(self.g))
            point = domain_points(fields, list(self.x) + list(self.generic), count=1,
                                  what="f and g")[0]
            return {s: point[s] for s in self.x}

    def _value(self, s, center=None):
        B = self.B
        if B.kind == "mod":
            return self.rng.randrange(SMALL_PRIME)
        v = B.arithmetic.random(self.rng, positive=bool(s.is_positive or s.is_nonnegative),
                                center=None if center is None else float(center))
        return -v if (s.is_positive and v <= 0) else v

    def fresh(self, upto: int = -1) -> FlowSeries:
        """A series at a new random point, computed up to order ``upto``."""
        last = None
        near = self.near or {}
        for _ in range(REDRAWS):
            point = [self._value(s, near.get(s)) for s in self.x]
            values = [self._value(s) if self.B.kind == "mod" else
                      self.B.arithmetic.random(self.rng, positive=True) for s in self.generic]
            try:
                return self.series_at(point, values, upto)
            except OutsideDomain as exc:
                last = exc
        raise UndecidedError(f"none of {REDRAWS} random points lies in the domain where f and g are "
                             f"real and finite ({last}); give an operating point `at` inside it")

    def series_at(self, point, values, upto: int, backend: Backend | None = None) -> FlowSeries:
        S = FlowSeries(list(self.f), [list(self.g[:, k]) for k in range(self.m)], self.x, self.generic,
                       backend or self.B, point, values, self.n - 1, program=self.program)
        for _ in range(upto + 1):
            S.advance()
        return S

    def steps(self, i: int, involution: bool) -> list:
        """:func:`~fldisc.pointwise.lie.step_at` at every point (a point that leaves the domain
        is replaced by a fresh one)."""
        out = []
        for k in range(len(self.series)):
            for _ in range(REDRAWS):
                try:
                    out.append(step_at(self.series[k], i, involution))
                    break
                except OutsideDomain:
                    self.series[k] = self.fresh(i - 1)
            else:
                raise UndecidedError(f"the random points keep leaving the domain of the fields at G_{i}")
        return out

    def point_of(self, k: int) -> dict:
        """Point k as {symbol: sympy number} (residues modulo p for the modular backend)."""
        S = self.series[k]
        values = list(S.point) + list(S.values)
        if self.B.kind == "mod":
            values = [sp.Integer(int(v)) for v in values]
        else:
            values = [self.B.arithmetic.to_sympy(v) for v in values]
        return dict(zip(list(self.x) + list(self.generic), values))


def combine(results: list):
    """The generic outcome of one step over the points: the largest rank, the lexicographically
    first greedy basis among the points of that rank, and the first failing pair among them.

    Parameters
    ----------
    results : list of PointStep

    Returns
    -------
    tuple
        (the outcome, the index of its point, how many points agree).

    Examples
    --------
    >>> from fldisc.pointwise.lie import PointStep
    >>> combine([PointStep(0, 1, (0,)), PointStep(0, 2, (0, 1), (0, 1, None))])[1:]
    (1, 1)
    """
    rank = max(r.rank for r in results)
    keep = [k for k, r in enumerate(results) if r.rank == rank]
    basis = min(results[k].basis for k in keep)
    keep = [k for k in keep if results[k].basis == basis]
    fails = [k for k in keep if results[k].failing is not None]
    if fails:
        k = min(fails, key=lambda k: results[k].failing[:2])
        return results[k], k, len(keep)
    return results[keep[0]], keep[0], len(keep)


def certify(points: Points, i: int, positions, rng_seed: int = 7):
    """A small rational point where the bracket of the fields at ``positions`` leaves G_i, found
    in exact rational arithmetic, or None (non-rational data, i > :data:`CERTIFY_UP_TO`, or no
    such point among six tries).

    Parameters
    ----------
    points : Points
    i : int
    positions : pair of int
    rng_seed : int

    Returns
    -------
    dict or None
        {symbol: Rational}.

    Examples
    --------
    >>> import fldisc as fd
    >>> s = fd.examples.paper_example().system
    >>> c = certify(Points(s.f, s.g, s.x, [], None), 0, (0, 1))
    >>> all(v.is_Rational for v in c.values())
    True
    """
    if points.B.kind != "mod" or i > CERTIFY_UP_TO:
        return None
    B = Backend("frac")
    rng = random.Random(rng_seed)
    for _ in range(6):
        point = [B.arithmetic.random(rng, positive=bool(s.is_positive)) for s in points.x]
        values = [B.arithmetic.random(rng, positive=True) for _ in points.generic]
        try:
            S = points.series_at(point, values, i, backend=B)
            res = step_at(S, i, True)
        except (OutsideDomain, OverflowError, ZeroDivisionError):
            continue
        if res.failing is not None and tuple(res.failing[:2]) == tuple(positions):
            syms = list(points.x) + list(points.generic)
            return dict(zip(syms, [sp.Rational(v.numerator, v.denominator) for v in point + values]))
    return None


def rank_at_operating_point(points: Points, point: dict, i: int) -> int:
    """rank G_i at the operating point (x fixed, parameters left symbolic at random values):
    exact rationals when the data are rational and no parameter is left, else the run's backend.

    Parameters
    ----------
    points : Points
    point : dict
        {state: number}.
    i : int

    Returns
    -------
    int

    Raises
    ------
    DomainError
        When the fields are not defined at the point.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> s = fd.examples.paper_example().extended
    >>> P = Points(s.f, s.g, s.x, [], None)
    >>> rank_at_operating_point(P, dict(zip(s.x, [0, 0, -1, 0, 0])), 1)
    3
    """
    generic = points.generic
    if points.B.kind == "mod" and not generic:
        B = Backend("frac")
        xs = [Fraction(int(sp.Rational(point[s]).p), int(sp.Rational(point[s]).q)) for s in points.x]
        vals_list = [[]]
    else:
        B = points.B
        xs = [B.number(point[s]) for s in points.x]
        vals_list = [[points._value(s) if B.kind == "mod" else B.arithmetic.random(points.rng, positive=True)
                      for s in generic] for _ in range(POINTS)]
    best = 0
    for vals in vals_list:
        try:
            S = points.series_at(xs, vals, i, backend=B)
            best = max(best, step_at(S, i, False).rank)
        except OutsideDomain:
            raise DomainError(f"the fields of the static test are not real and finite at "
                              f"{tuple(point.values())}: the point is outside their domain") from None
    return best
