"""The fields ad_f^k g and their Jacobians at a point, from Taylor series of the flow of f.

For a vector field f with flow Φ_t and a field g, the pull-back

    W(t) = DΦ_t(p)⁻¹ g(Φ_t(p)) = Σ_k t^k/k! ad_f^k g(p)      ([a, b] = Db·a − Da·b)

(differentiate at t = 0: −Df·g + Dg·f = ad_f g, and W' = Φ_t^*[f, g]). So the values of every
ad_f^k g at p, k < K, and their Jacobians there, are the first K Taylor coefficients in t of
W and of its gradient in p — no ad field is ever formed as an expression. They are computed by
Taylor-mode automatic differentiation :cite:`griewank2008evaluating`: the straight-line program
of f and g (``sympy.cse``) is run on truncated power series in t whose coefficients are
second-order jets in p (value, gradient, Hessian), x(t) = Φ_t(p) is built order by order from
x_(k+1) = f(x(t))_k / (k + 1), M(t) = DΦ_t(p) is the gradient part of x(t) and its own gradient
the Hessian part, and W = M⁻¹ G, G = g(x(t)), follows from M_0 = I by

    W_k = G_k − Σ_(1 ≤ j ≤ k) M_j W_(k−j).

Cost: one pass over the program per order, each series product a convolution of jets, so
O(P K² n²) for a program of P operations — linear in the size of f, where the symbolic ad
fields grow with every bracket.

Three backends (:class:`Backend`): integers modulo the prime p = 2²⁶ − 5 in int64 numpy arrays
(rational data; exact and vectorized), ``fractions.Fraction`` (exact rational points, for
certificates), and mpmath floating point (everything else: sin, cos, exp, log, real powers).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import sympy as sp

from .arith import OutsideDomain, Rationals, Reals

#: The prime of the modular backend (the largest below 2²⁶): a product of two residues is below
#: 2⁵², so sums of up to 2¹¹ products fit in a signed 64-bit integer (numpy contracts in C).
SMALL_PRIME = 2**26 - 5

_REWRITES = {
    sp.tan: lambda a: sp.sin(a) / sp.cos(a),
    sp.cot: lambda a: sp.cos(a) / sp.sin(a),
    sp.sec: lambda a: 1 / sp.cos(a),
    sp.csc: lambda a: 1 / sp.sin(a),
    sp.sinh: lambda a: (sp.exp(a) - sp.exp(-a)) / 2,
    sp.cosh: lambda a: (sp.exp(a) + sp.exp(-a)) / 2,
    sp.tanh: lambda a: (sp.exp(2 * a) - 1) / (sp.exp(2 * a) + 1),
}


class Unsupported(ValueError):
    """An expression the series cannot carry (a function other than exp, log, sin, cos and
    powers, or a non-rational one in exact arithmetic); the caller decides symbolically."""


class Backend:
    """Numbers of one kind: residues modulo :data:`SMALL_PRIME`, fractions, or mpmath reals.

    Parameters
    ----------
    kind : {"mod", "frac", "float"}
    dps : int, optional
        Digits of the float backend (default 60).

    Attributes
    ----------
    kind, exact, dtype
        The kind, whether it is exact, and the numpy dtype of its arrays.
    arithmetic : Arithmetic or None
        The arithmetic of :mod:`fldisc.pointwise.arith` used for its linear algebra.

    Examples
    --------
    >>> B = Backend("mod")
    >>> B.number(1) == B.product(B.number(2), B.inv(2))
    True
    """

    def __init__(self, kind: str, dps: int = 60):
        self.kind = kind
        self.exact = kind != "float"
        #: The arithmetic of :mod:`~fldisc.pointwise.arith` for the linear algebra (None: modular).
        self.arithmetic = Reals(dps) if kind == "float" else Rationals() if kind == "frac" else None
        self.ctx = self.arithmetic.ctx if kind == "float" else None
        self.dtype = np.int64 if kind == "mod" else object

    def number(self, q):
        """A sympy or Python number (rational, or any real for the float backend)."""
        if self.kind == "mod":
            q = sp.Rational(q)
            return (int(q.p) % SMALL_PRIME) * pow(int(q.q), SMALL_PRIME - 2, SMALL_PRIME) % SMALL_PRIME
        if self.kind == "frac":
            q = sp.Rational(q)
            return Fraction(int(q.p), int(q.q))
        if isinstance(q, sp.Basic):
            return self.ctx.mpf(str(sp.N(q, self.ctx.dps + 10)))
        return self.ctx.mpf(q)

    def zeros(self, *shape):
        if self.kind == "mod":
            return np.zeros(shape, dtype=np.int64)
        out = np.empty(shape, dtype=object)
        out.fill(Fraction(0) if self.kind == "frac" else self.ctx.mpf(0))
        return out

    def red(self, a):
        """Reduce (the modular backend); the identity otherwise."""
        return a % SMALL_PRIME if self.kind == "mod" else a

    def inv(self, v):
        if self.kind == "mod":
            v = int(v) % SMALL_PRIME
            if v == 0:
                raise OutsideDomain("division by zero at this point")
            return pow(v, SMALL_PRIME - 2, SMALL_PRIME)
        if v == 0:
            raise OutsideDomain("division by zero at this point")
        return 1 / v

    def is_zero(self, v) -> bool:
        return int(v) % SMALL_PRIME == 0 if self.kind == "mod" else v == 0

    def unary(self, name: str, v, r=None):
        """(φ(v), φ'(v), φ''(v)) for φ = exp, log, sin, cos or t ↦ t^r."""
        if name == "pow":
            return self._exact_pow(v, r) if self.exact else self._real_pow(v, r)
        if self.kind != "float":
            raise Unsupported(f"{name} has no value in exact arithmetic")
        c = self.ctx
        if name == "exp":
            e = c.exp(v)
            return e, e, e
        if name == "log":
            if v <= 0:
                raise OutsideDomain("the logarithm of a non-positive number")
            return c.log(v), 1 / v, -1 / (v * v)
        if name == "sin":
            return c.sin(v), c.cos(v), -c.sin(v)
        if name == "cos":
            return c.cos(v), -c.sin(v), -c.cos(v)
        raise Unsupported(name)  # pragma: no cover - the compiler admits no other name

    def product(self, *factors):
        """The product of numbers of the backend (and integers), reduced."""
        out = 1
        for x in factors:
            out = self.red(out * x)
        return out

    def _exact_pow(self, v, r):
        """v^r, r·v^(r−1), r(r−1)·v^(r−2) for a negative integer r."""
        if not (r.is_Integer and r < 0):  # pragma: no cover - positive powers are products
            raise Unsupported(f"the power {r} has no value in exact arithmetic")
        r = int(r)
        iv = self.inv(v)
        p0 = self.product(*([iv] * -r))
        return p0, self.product(self.scalar(r), p0, iv), self.product(self.scalar(r * (r - 1)), p0, iv, iv)

    def _real_pow(self, v, r):
        c = self.ctx
        r = c.mpf(r.p) / r.q if isinstance(r, sp.Rational) else c.mpf(r)
        if v == 0 or (v < 0 and not c.isint(r)):
            raise OutsideDomain("a power that is not real at this point")
        p0 = c.power(v, r)
        return p0, r * p0 / v, r * (r - 1) * p0 / (v * v)

    def scalar(self, q):
        """A coefficient (an integer or a fraction of integers) of the recurrences."""
        if self.kind == "mod":
            q = Fraction(q)
            return q.numerator % SMALL_PRIME * pow(q.denominator, SMALL_PRIME - 2, SMALL_PRIME) % SMALL_PRIME
        if self.kind == "frac":
            return Fraction(q)
        q = Fraction(q)
        return self.ctx.mpf(q.numerator) / q.denominator


def choose_backend(exprs, symbols) -> Backend:
    """The modular backend when every expression is a rational function of ``symbols`` with
    rational coefficients, else 60-digit floating point.

    Parameters
    ----------
    exprs : iterable of sympy expressions
    symbols : iterable of Symbols

    Returns
    -------
    Backend

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> choose_backend([x / (1 + x)], [x]).kind, choose_backend([sp.sqrt(x)], [x]).kind
    ('mod', 'float')
    """
    syms = set(symbols)
    for e in exprs:
        for node in sp.preorder_traversal(sp.sympify(e)):
            if node.is_Symbol:
                if node not in syms:
                    return Backend("float")
            elif isinstance(node, (sp.Add, sp.Mul)) or node.is_Rational:
                continue
            elif node.is_Pow and node.exp.is_Integer:
                continue
            else:
                return Backend("float")
    return Backend("mod")


# --- the program -------------------------------------------------------------------------------

class Program:
    """The straight-line program of a list of expressions in ``coords`` and ``params``.

    Nodes are tuples: ("x", j), ("p", j), ("c", number), ("add", ids), ("mul", a, b),
    ("pow", a, r) for a power that is not a positive integer, ("exp", a), ("log", a),
    ("sin", a), ("cos", a) (a sine brings its cosine, and conversely). tan, cot, sec, csc,
    sinh, cosh and tanh are rewritten in these first.

    Parameters
    ----------
    exprs : sequence of sympy expressions
    coords, params : sequences of Symbols

    Attributes
    ----------
    nodes : list of tuple
    outputs : list of int
        The node of each expression.
    states : list of int
        The node of each coordinate (the first nodes).

    Raises
    ------
    Unsupported
        For anything else (another function, a symbol that is neither a state nor a parameter).

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> P = Program([x * y + sp.sin(x)], [x, y], [])
    >>> sorted({node[0] for node in P.nodes})
    ['add', 'cos', 'mul', 'sin', 'x']
    """

    def __init__(self, exprs, coords, params):
        self.coords, self.params = tuple(coords), tuple(params)
        self.nodes: list[tuple] = []
        self.memo: dict = {}
        self.states = [self._add(("x", j)) for j in range(len(self.coords))]  # first: x_k comes first
        exprs = [self._rewrite(sp.sympify(e)) for e in exprs]
        reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_w"))
        for s, sub in reps:
            self.memo[s] = self._node(sub)
        self.outputs = [self._node(e) for e in reduced]

    @staticmethod
    def _rewrite(e):
        for fun, rule in _REWRITES.items():
            if e.has(fun):
                e = e.replace(fun, rule)
        return e

    def _add(self, node) -> int:
        key = node
        if key in self.memo:
            return self.memo[key]
        self.nodes.append(node)
        self.memo[key] = len(self.nodes) - 1
        return len(self.nodes) - 1

    def _node(self, e) -> int:
        if e in self.memo:
            return self.memo[e]
        out = self._build(e)
        self.memo[e] = out
        return out

    def _build(self, e) -> int:
        if e.is_Symbol:
            if e in self.coords:
                return self._add(("x", self.coords.index(e)))
            if e in self.params:
                return self._add(("p", self.params.index(e)))
            raise Unsupported(f"the symbol {e} is neither a state nor a parameter")
        if e.is_Number or e.is_NumberSymbol:
            if not e.is_real or not e.is_finite:
                raise Unsupported(f"the constant {e} is not a finite real number")
            return self._add(("c", e))
        if e.is_Add:
            return self._add(("add", tuple(self._node(a) for a in e.args)))
        if e.is_Mul:
            ids = [self._node(a) for a in e.args]
            out = ids[0]
            for b in ids[1:]:
                out = self._add(("mul", out, b))
            return out
        if e.is_Pow:
            base, ex = e.args
            if ex.free_symbols:
                return self._node(sp.exp(ex * sp.log(base)))
            if ex.is_Integer and ex > 0:
                return self._power(self._node(base), int(ex))
            if not ex.is_Rational:
                raise Unsupported(f"the power {e} has an irrational exponent")
            if ex.is_Integer:   # a negative integer: (1/base)^k
                inv = self._add(("pow", self._node(base), sp.Integer(-1)))
                return self._power(inv, int(-ex))
            return self._add(("pow", self._node(base), ex))
        if isinstance(e, (sp.sin, sp.cos)):  # each carries the other: s' = a'c, c' = −a's
            a = self._node(e.args[0])
            pair = {kind: self._add((kind, a)) for kind in ("sin", "cos")}
            return pair[type(e).__name__]
        if isinstance(e, (sp.exp, sp.log)):
            return self._add((type(e).__name__, self._node(e.args[0])))
        raise Unsupported(f"{type(e).__name__} (the series carry sums, products, powers, exp, log, "
                          f"sin and cos)")

    def _power(self, a: int, k: int) -> int:
        if k == 1:
            return a
        half = self._power(a, k // 2)
        sq = self._add(("mul", half, half))
        return self._add(("mul", sq, a)) if k % 2 else sq


# --- series of jets ----------------------------------------------------------------------------

class _Series:
    """Coefficients 0..K of one node: values (K+1,), gradients (K+1, n), Hessians (K+1, n, n);
    ``const`` marks a constant (only the value of order 0)."""

    __slots__ = ("a", "v", "g", "H", "const", "inverse")

    def __init__(self, B: Backend, K: int, n: int, const: bool = False):
        self.a = B.zeros(K + 1, 1 + n + n * n)  # per order: value, gradient, Hessian (flat)
        self.v, self.g, self.H = self.a[:, 0], self.a[:, 1:n + 1], self.a[:, n + 1:].reshape(K + 1, n, n)
        self.const = const
        self.inverse = None  # 1/v_0 as a jet, for the recurrences of powers and logarithms


class FlowSeries:
    """Taylor series in t of x(t) = Φ_t(p), of G = g(x(t)) and of W = DΦ_t(p)⁻¹ G, order by order.

    Parameters
    ----------
    f : sequence of n sympy expressions
        The drift.
    g : sequence of columns (each n sympy expressions)
        The input fields.
    coords, params : sequences of Symbols
        States, and the symbols given numbers at the point.
    backend : Backend
    point, values : sequences of numbers of the backend
        p, and the parameters' values.
    K : int
        The highest order wanted (the fields ad_f^k g for k ≤ K).
    program : Program, optional
        :meth:`program` of the same data, built once for several points.

    Raises
    ------
    Unsupported
        For an expression the series cannot carry.
    OutsideDomain
        Where an expression is not defined at the point (a pole, the log of a negative number).

    Examples
    --------
    The pendulum f = (x2, −sin x1), g = (0, 1): ad_f g = (−1, 0), ad_f² g = (0, −cos x1).

    >>> import sympy as sp
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> B = Backend("float", dps=30)
    >>> s = FlowSeries([x2, -sp.sin(x1)], [[0, 1]], [x1, x2], [], B, [B.number(0), B.number(0)], [], 2)
    >>> [[float(c) for c in s.field(k, 0)[0]] for k in range(3)]
    [[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]
    """

    def __init__(self, f, g, coords, params, backend: Backend, point, values, K: int, program=None):
        self.B, self.n, self.K = backend, len(coords), K
        self.m = len(g)
        self.prog = program if program is not None else self.program(f, g, coords, params)
        self.point, self.values = list(point), list(values)
        self.series = [self._start(node) for node in self.prog.nodes]
        self.order = -1  # the highest order computed
        self.W = [[None] * (K + 1) for _ in range(self.m)]  # (value (n,), Jacobian (n, n))

    @staticmethod
    def program(f, g, coords, params) -> Program:
        """The program of f and the columns of g, in the order the series expect (to share it
        between several points)."""
        return Program(list(f) + [e for c in g for e in c], coords, params)

    def _start(self, node) -> _Series:
        B, K, n = self.B, self.K, self.n
        kind = node[0]
        if kind in ("c", "p"):
            s = _Series(B, K, n, const=True)
            s.v[0] = B.number(node[1]) if kind == "c" else self.values[node[1]]
            return s
        return _Series(B, K, n)

    # -- one order --------------------------------------------------------------------------
    def advance(self) -> int:
        """Compute the next order k of every series, and of W; return k."""
        k = self.order + 1
        if k > self.K:
            raise ValueError("the series are complete")  # pragma: no cover - callers stop at K
        B, n = self.B, self.n
        for idx, node in enumerate(self.prog.nodes):
            kind = node[0]
            s = self.series[idx]
            if kind in ("c", "p"):
                continue
            if kind == "x":
                self._state(s, node[1], k)
            elif kind == "add":
                terms = [self.series[a] for a in node[1] if k == 0 or not self.series[a].const]
                if terms:
                    s.v[k] = B.red(sum(t.v[k] for t in terms))
                    s.g[k] = B.red(sum(t.g[k] for t in terms))
                    s.H[k] = B.red(sum(t.H[k] for t in terms))
            elif kind == "mul":
                self._set(s, k, self._conv(self.series[node[1]], self.series[node[2]], k, 0))
            else:
                self._nonlinear(s, node, k)
        self.order = k
        self._pullback(k)
        return k

    def _state(self, s: _Series, j: int, k: int) -> None:
        B = self.B
        if k == 0:
            s.v[0] = self.point[j]
            s.g[0, j] = 1 if B.kind != "float" else B.ctx.mpf(1)
            return
        F = self.series[self.prog.outputs[j]]
        c = B.scalar(Fraction(1, k))
        s.v[k], s.g[k], s.H[k] = B.red(F.v[k - 1] * c), B.red(F.g[k - 1] * c), B.red(F.H[k - 1] * c)

    @staticmethod
    def _set(s: _Series, k: int, jet) -> None:
        s.v[k], s.g[k], s.H[k] = jet

    def _conv(self, a: _Series, b: _Series, k: int, j0: int, weights=None, upto=None):
        """Σ_(j0 ≤ j ≤ upto) w_j a_j ⊛ b_(k−j), with ⊛ the product of jets (upto defaults to k).

        The contractions over j run in C: with residues below 2²⁶ a product is below 2⁵², and
        sums of up to 2¹¹ of them fit in int64 before the one reduction."""
        B = self.B
        hi = k if upto is None else upto
        if a.const:
            hi = min(hi, 0)
        lo = max(j0, k - (0 if b.const else k))
        if lo > hi:
            return B.zeros(), B.zeros(self.n), B.zeros(self.n, self.n)
        n = self.n
        A = a.a[lo:hi + 1]
        Bj = b.a[k - hi:k - lo + 1][::-1]   # b_(k−j) for j = lo … hi
        if weights is not None:
            w = np.array([B.scalar(weights(j)) for j in range(lo, hi + 1)], dtype=B.dtype)
            A = B.red(A * w[:, None])
        av, bv = A[:, 0], Bj[:, 0]
        flat = av @ Bj + bv @ A      # a_0 b + b_0 a, with the value counted twice
        cross = A[:, 1:n + 1].T @ Bj[:, 1:n + 1]
        out = B.red(flat)
        out[0] = B.red(av @ bv)
        out[n + 1:] = B.red(out[n + 1:] + (cross + cross.T).ravel())
        return out[0], out[1:n + 1], out[n + 1:].reshape(n, n)

    def _jet_unary(self, a: _Series, phi) -> tuple:
        """(φ(a_0) as a jet) from φ, φ', φ'' at the value of a_0."""
        B = self.B
        p0, p1, p2 = phi
        g = B.red(a.g[0] * p1)
        H = B.red(B.red(a.H[0] * p1) + B.red(B.red(np.multiply.outer(a.g[0], a.g[0])) * p2))
        return p0, g, H

    def _jmul(self, x, y):
        """The product of two jets (value, gradient, Hessian)."""
        B = self.B
        (xv, xg, xH), (yv, yg, yH) = x, y
        outer = B.red(np.multiply.outer(xg, yg))
        return (B.red(xv * yv), B.red(B.red(xg * yv) + B.red(yg * xv)),
                B.red(B.red(xH * yv) + B.red(yH * xv) + B.red(outer + outer.T)))

    def _scale(self, x, c):
        B = self.B
        return tuple(B.red(part * c) for part in x)

    def _nonlinear(self, s: _Series, node, k: int) -> None:
        B = self.B
        kind, a = node[0], self.series[node[1]]
        if kind in ("sin", "cos"):
            self._sincos(s, node, k)
            return
        if k == 0:
            r = node[2] if kind == "pow" else None
            self._set(s, 0, self._jet_unary(a, B.unary(kind, a.v[0], r)))
            if kind in ("pow", "log"):  # 1/a_0 as a jet, for the recurrences
                s.inverse = self._jet_unary(a, B.unary("pow", a.v[0], sp.Integer(-1)) if B.kind != "float"
                                            else self._real_inverse(a.v[0]))
            return
        if a.const:
            return
        inv = s.inverse
        if kind == "exp":   # e_k = (1/k) Σ_(1 ≤ j ≤ k) j a_j e_(k−j)
            jet = self._scale(self._conv(a, s, k, 1, weights=lambda j: j), B.scalar(Fraction(1, k)))
        elif kind == "pow":  # k a_0 c_k = Σ_(1 ≤ j ≤ k) ((r + 1) j − k) a_j c_(k−j)
            r = Fraction(int(node[2].p), int(node[2].q))
            acc = self._conv(a, s, k, 1, weights=lambda j: (r + 1) * j - k)
            jet = self._scale(self._jmul(inv, acc), B.scalar(Fraction(1, k)))
        else:                # log: l_k = (a_k − (1/k) Σ_(1 ≤ j ≤ k−1) j l_j a_(k−j)) / a_0
            acc = self._conv(s, a, k, 1, weights=lambda j: j, upto=k - 1)
            diff = tuple(B.red(x - y) for x, y in zip((a.v[k], a.g[k], a.H[k]),
                                                      self._scale(acc, B.scalar(Fraction(1, k)))))
            jet = self._jmul(inv, diff)
        self._set(s, k, jet)

    def _real_inverse(self, v):
        if v == 0:
            raise OutsideDomain("division by zero at this point")
        return 1 / v, -1 / (v * v), 2 / (v * v * v)

    def _sincos(self, s: _Series, node, k: int) -> None:
        """sin and cos of the same argument (both in the program), through each other."""
        B = self.B
        a = self.series[node[1]]
        if k == 0:
            self._set(s, 0, self._jet_unary(a, B.unary(node[0], a.v[0])))
            return
        if a.const:
            return
        other = self.series[self.prog.memo[("cos" if node[0] == "sin" else "sin", node[1])]]
        sign = 1 if node[0] == "sin" else -1
        jet = self._scale(self._conv(a, other, k, 1, weights=lambda j: sign * j), B.scalar(Fraction(1, k)))
        self._set(s, k, jet)

    # -- the pull-back W = M⁻¹ G ---------------------------------------------------------------
    def _pullback(self, k: int) -> None:
        B, n = self.B, self.n
        X = [self.series[idx] for idx in self.prog.states]
        M = [self._gradients(X, j) for j in range(1, k + 1)]
        for col in range(self.m):
            Gk = self._column(col, k)
            v, D = Gk
            for j in range(1, k + 1):
                Mj, dMj = M[j - 1]
                wv, wD = self.W[col][k - j]
                v = B.red(v - B.red(Mj @ wv))
                D = B.red(D - B.red(np.tensordot(wv, dMj, (0, 1))) - B.red(Mj @ wD))
            self.W[col][k] = (v, D)

    def _gradients(self, X, j):
        """M_j (n×n: the gradient of x_j) and its gradient (n×n×n: the Hessian of x_j)."""
        B, n = self.B, self.n
        Mj, dMj = B.zeros(n, n), B.zeros(n, n, n)
        for c, s in enumerate(X):
            Mj[c], dMj[c] = s.g[j], s.H[j]
        return Mj, dMj

    def _column(self, col: int, k: int):
        """The k-th coefficient of g_col(x(t)): values (n,) and Jacobian (n, n)."""
        B, n = self.B, self.n
        v, D = B.zeros(n), B.zeros(n, n)
        for c in range(n):
            s = self.series[self.prog.outputs[n + col * n + c]]
            if s.const and k > 0:
                continue
            v[c], D[c] = s.v[k], s.g[k]
        return v, D

    def field(self, k: int, col: int):
        """ad_f^k g_col at p and its Jacobian there (k! times the k-th coefficient of W)."""
        while self.order < k:
            self.advance()
        v, D = self.W[col][k]
        c = self.B.scalar(math.factorial(k))
        return self.B.red(v * c), self.B.red(D * c)
