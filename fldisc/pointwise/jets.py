"""Second-order jets (value, gradient, Hessian) of sympy expressions at a point, exactly.

The pointwise test needs, at each point of a chain, the values and the first and second
derivatives of the scheme's chart map Q (and of the chart ψ). Differentiating Q twice with sympy
and simplifying is what made the symbolic test slow; here the derivatives are never formed as
expressions. Instead the expressions are split into common subexpressions (``sympy.cse``) and
straight-line Python code is generated that propagates truncated Taylor expansions of order two
through every elementary operation — forward-mode automatic differentiation, with the
structurally zero partial derivatives left out at generation time :cite:`griewank2008evaluating`.
The code runs in any :class:`~fldisc.pointwise.arith.Arithmetic`: elements of a prime field,
exact rationals, or mpmath floats; the derivatives are as exact as the arithmetic.

Propagation rules (for an entry a with partials a_j, a_jk, and likewise b):

- a ± b: partials add;
- a·b: (ab)_j = a_j b + a b_j, (ab)_jk = a_jk b + a_j b_k + a_k b_j + a b_jk;
- φ(a) for a function of one argument: φ(a)_j = φ'(a) a_j, φ(a)_jk = φ'(a) a_jk + φ''(a) a_j a_k,
  with φ' and φ'' from sympy (a power a^q is φ(t) = t^q).
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import sympy as sp

from ..errors import InvalidInputError
from .arith import PRIME, Arithmetic, OutsideDomain, inverse_mod
from .tracked import ModPrimeArrays, TrackedArray


def is_rational_program(exprs, symbols) -> bool:
    """Whether every expression is a rational function of ``symbols`` with rational
    coefficients (then exact arithmetic in a prime field can evaluate it).

    Parameters
    ----------
    exprs : iterable of sympy expressions
    symbols : iterable of sympy Symbols

    Returns
    -------
    bool

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> is_rational_program([x**2 / (1 + y), sp.Rational(1, 3) * x], [x, y]), is_rational_program([sp.sin(x)], [x])
    (True, False)
    """
    syms = set(symbols)
    for e in exprs:
        e = sp.sympify(e)
        if e.free_symbols - syms:
            return False
        for node in sp.preorder_traversal(e):
            if isinstance(node, (sp.Symbol, sp.Integer, sp.Rational)):
                continue
            if isinstance(node, (sp.Add, sp.Mul)):
                continue
            if isinstance(node, sp.Pow) and node.exp.is_Integer:
                continue
            return False
    return True


class _Emitter:
    """Generates the straight-line code. An entry is a code string, or None for a structural
    zero; ONE marks a structural one (a coordinate's own partial)."""

    ONE = "1"

    def __init__(self, coords, params, order: int):
        self.coords = tuple(coords)
        self.index = {s: j for j, s in enumerate(self.coords)}
        self.params = tuple(params)
        self.order = order
        self.lines: list[str] = []
        self.count = itertools.count()
        self.constants: dict[str, tuple] = {}
        self.funcs: set[str] = set()
        self.memo: dict = {}
        self.pairs = [(j, k) for j in range(len(self.coords)) for k in range(j, len(self.coords))]

    def tmp(self, code: str) -> str:
        if code == self.ONE or code.isidentifier():
            return code
        name = f"t{next(self.count)}"
        self.lines.append(f"{name} = {code}")
        return name

    # --- jets: (value, {j: d_j}, {(j, k): d_jk}) ------------------------------------------------
    def const(self, e) -> str:
        if e.is_Integer:
            return f"({int(e)})" if e < 0 else str(int(e))
        if e.is_Rational:
            key = f"_q{len(self.constants)}"
            self.constants[key] = ("q", int(e.p), int(e.q))
            return key
        key = f"_f{len(self.constants)}"
        self.constants[key] = ("f", str(sp.N(e, 80)))
        return key

    def jet(self, e):
        if e in self.memo:
            return self.memo[e]
        out = self._jet(e)
        self.memo[e] = out
        return out

    def _jet(self, e):
        if e.is_Number or e.is_NumberSymbol:
            return self.const(e), {}, {}
        if e.is_Symbol:
            if e in self.index:
                return f"X{self.index[e]}", {self.index[e]: self.ONE}, {}
            if e in self.params:
                return f"P{self.params.index(e)}", {}, {}
            raise InvalidInputError(f"the expression {e} has a symbol that is neither a coordinate nor a "
                                    f"parameter")
        if e.is_Add:
            return self._add([self.jet(a) for a in e.args])
        if e.is_Mul:
            args = [self.jet(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = self._mul(out, a)
            return out
        if e.is_Pow:
            base, ex = e.args
            if ex.free_symbols & (set(self.coords) | set(self.params)):
                return self.jet(sp.exp(ex * sp.log(base)))
            return self._unary(e, base)
        if isinstance(e, sp.Function) and len(e.args) == 1:
            return self._unary(e, e.args[0])
        raise InvalidInputError(f"the pointwise test cannot differentiate {e.func.__name__} "
                                f"(functions of one argument, powers, sums and products are supported); "
                                f"use method='symbolic'")

    def _add(self, jets):
        val = self.tmp(" + ".join(j[0] for j in jets))
        d, dd = {}, {}
        if self.order >= 1:
            for idx in sorted({k for j in jets for k in j[1]}):
                terms = [j[1][idx] for j in jets if idx in j[1]]
                d[idx] = self.tmp(" + ".join(terms))
        if self.order >= 2:
            for idx in sorted({k for j in jets for k in j[2]}):
                dd[idx] = self.tmp(" + ".join(j[2][idx] for j in jets if idx in j[2]))
        return val, d, dd

    @staticmethod
    def _prod(a: str, b: str) -> str:
        if a == "1":
            return b
        if b == "1":
            return a
        return f"{a}*{b}"

    def _mul(self, A, B):
        a, ad, add = A
        b, bd, bdd = B
        val = self.tmp(self._prod(a, b))
        d, dd = {}, {}
        if self.order >= 1:
            for j in sorted(set(ad) | set(bd)):
                terms = []
                if j in ad:
                    terms.append(self._prod(ad[j], b))
                if j in bd:
                    terms.append(self._prod(a, bd[j]))
                d[j] = self.tmp(" + ".join(terms))
        if self.order >= 2:
            keys = set(add) | set(bdd)
            keys |= {(min(j, k), max(j, k)) for j in ad for k in bd}
            for j, k in sorted(keys):
                terms = []
                if (j, k) in add:
                    terms.append(self._prod(add[(j, k)], b))
                if (j, k) in bdd:
                    terms.append(self._prod(a, bdd[(j, k)]))
                cross = []
                if j in ad and k in bd:
                    cross.append(self._prod(ad[j], bd[k]))
                if k in ad and j in bd and j != k:
                    cross.append(self._prod(ad[k], bd[j]))
                if j == k and cross:
                    terms.append(f"2*{cross[0]}")
                else:
                    terms.extend(cross)
                dd[(j, k)] = self.tmp(" + ".join(terms))
        return val, d, dd

    def _value_code(self, e, t: sp.Symbol, tname: str) -> str:
        """Code for a value-only expression in one variable t (the argument of a function)."""
        sub = _Emitter((), (), 0)
        sub.count = self.count
        sub.constants = self.constants
        sub.funcs = self.funcs
        sub.lines = self.lines
        sub.memo = {t: (tname, {}, {})}
        return sub.jet(e)[0]

    def _unary(self, e, arg):
        a, ad, add = self.jet(arg)
        t = sp.Dummy("t")
        phi = t ** e.exp if e.is_Pow else e.func(t)
        val = self._call(e, a, phi, t)
        if self.order == 0 or not ad:
            return val, {}, {}
        d1 = sp.diff(phi, t)
        f1 = self._value_code(d1, t, a)
        d = {j: self.tmp(self._prod(f1, aj)) for j, aj in ad.items()}
        dd = {}
        if self.order >= 2:
            f2 = self._value_code(sp.diff(d1, t), t, a)
            keys = set(add) | {(min(j, k), max(j, k)) for j in ad for k in ad}
            for j, k in sorted(keys):
                terms = []
                if (j, k) in add:
                    terms.append(self._prod(f1, add[(j, k)]))
                if j in ad and k in ad and f2 != "0":
                    terms.append(self._prod(f2, self._prod(ad[j], ad[k])))
                if terms:
                    dd[(j, k)] = self.tmp(" + ".join(terms))
        return val, d, dd

    def _call(self, e, a: str, phi, t) -> str:
        if e.is_Pow:
            ex = e.exp
            if ex.is_Integer:
                return self.tmp(f"{a}**({int(ex)})")
            if ex == sp.Rational(1, 2):
                self.funcs.add("sqrt")
                return self.tmp(f"sqrt({a})")
            return self.tmp(f"_pow({a}, {self.const(ex)})")
        name = type(e).__name__.lower()
        self.funcs.add(name)
        return self.tmp(f"{name}({a})")


class _Untracked(ValueError):
    """A line the tracked translation does not carry (it is then run on numbers)."""


def _factor(token: str) -> tuple[str, bool]:
    """(height code, whether it is the constant zero for certain) of a name or an int literal;
    a name's constant-zero test is in the height code of the product."""
    if token.isidentifier():
        return token, False
    try:
        value = int(token.strip("()"))
    except ValueError:
        raise _Untracked(token) from None
    return "", value % PRIME == 0


def _tracked_height(code: str) -> str:
    """The height code of one generated expression — a sum of products of names and int
    literals, or a name to an int power — by the rules of
    :class:`~fldisc.pointwise.arith.TrackedModP`: a sum adds heights, a product adds them
    unless a factor is the constant zero (then 0), a k-th power multiplies by |k|."""
    if "**" in code:
        base, k = code.split("**")
        if not base.isidentifier():
            raise _Untracked(code)
        return f"{abs(int(k.strip('()')))}*h_{base}"
    terms = []
    for term in code.split(" + "):
        names, zero = [], False
        for token in term.split("*"):
            name, z = _factor(token)
            zero |= z
            if name:
                names.append(name)
        if zero or not names:
            continue
        if len(names) == 1:
            terms.append(f"h_{names[0]}")
        else:
            terms.append(f"_m({', '.join(f'{a}, h_{a}' for a in names)})")
    return " + ".join(terms) or "0"


def _product_height(*pairs) -> int:
    """The height of a product of (residue, height) pairs: 0 when a factor is the constant
    zero, else the sum of the heights."""
    total = 0
    for k in range(0, len(pairs), 2):
        if pairs[k] == 0 == pairs[k + 1]:
            return 0
        total += pairs[k + 1]
    return total


def _tracked_source(name: str, n: int, params: int, lines, rows, order: int, constants) -> str:
    """The straight-line code of a :class:`JetProgram` on residues and heights: each value t is
    a reduced int with its height h_t, and the function returns three TrackedArray parts."""
    def expr(code: str):
        if "**" in code:  # a power of a name: negative ones through the inverse (OutsideDomain at 0)
            base, k = code.split("**")
            k = int(k.strip("()"))
            value = f"pow(_inv({base}), {-k}, _P)" if k < 0 else f"pow({base}, {k}, _P)"
            return value, _tracked_height(code)
        return f"({code}) % _P", _tracked_height(code)

    head = [f"def {name}_jet(X, P):"]
    for prefix, count, src in (("X", n, "X"), ("P", params, "P")):
        if count:
            names = ", ".join(f"{prefix}{j}" for j in range(count)) + ("," if count == 1 else "")
            hnames = ", ".join(f"h_{prefix}{j}" for j in range(count)) + ("," if count == 1 else "")
            head += [f"    {names} = [e.v for e in {src}]", f"    {hnames} = [e.d for e in {src}]"]
    head += [f"    h_{key} = 0" for key in constants] + ["    h__Z = 0"]
    body = []
    for line in lines:
        target, code = line.split(" = ", 1)
        v, h = expr(code)
        body += [f"    {target} = {v}", f"    h_{target} = {h}"]

    def table(entries):
        pairs = [expr(e) for e in entries]
        return "[" + ", ".join(p[0] for p in pairs) + "]", "[" + ", ".join(p[1] for p in pairs) + "]"

    parts = [table([r[0] for r in rows])]
    if order >= 1:
        parts.append(table([e for r in rows for e in r[1]]))
    if order >= 2:
        parts.append(table([e for r in rows for row in r[2] for e in row]))
    ret = ", ".join(f"({v}, {h})" for v, h in parts)
    return "\n".join(head + body + [f"    return [{ret}]"])


class JetProgram:
    """The value (order 0), Jacobian (order ≥ 1) and Hessian (order 2) of ``exprs`` with respect
    to ``coords``, compiled for one arithmetic; parameters are numbers passed at each call.

    Parameters
    ----------
    exprs : sequence of sympy expressions
    coords : sequence of Symbols
        The variables of the derivatives.
    params : sequence of Symbols
        Further symbols, given as numbers at each call (not differentiated).
    arithmetic : Arithmetic
    order : {0, 1, 2}
    name : str
        The name of the generated function (in tracebacks).

    Returns
    -------
    A callable ``program(cvals, pvals)`` → (values, J, H) as nested lists: values[i],
    J[i][j] = ∂e_i/∂c_j, H[i][j][k] = ∂²e_i/∂c_j∂c_k (None for orders not computed).

    Raises
    ------
    InvalidInputError
        At construction, for a function the arithmetic cannot evaluate (a function of several
        arguments, or anything non-rational in exact arithmetic).
    OutsideDomain
        At a call, where an expression is not defined (a pole, the root of a negative number).

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.pointwise.arith import Rationals
    >>> x, y, c = sp.symbols("x y c")
    >>> A = Rationals()
    >>> vals, J, H = JetProgram([c * x**2 * y], [x, y], [c], A)([A.number(2), A.number(3)], [A.number(5)])
    >>> [int(v) for v in vals], [[int(v) for v in row] for row in J], [[int(v) for v in row] for row in H[0]]
    ([60], [[60, 20]], [[30, 20], [20, 0]])
    """

    def __init__(self, exprs, coords, params, arithmetic: Arithmetic, order: int = 2, name: str = "Q"):
        self.coords, self.params, self.order = tuple(coords), tuple(params), order
        self.size = len(exprs)
        self.arithmetic = arithmetic
        em = _Emitter(coords, params, order)
        reps, reduced = sp.cse([sp.sympify(e) for e in exprs], symbols=sp.numbered_symbols("_cse"))
        for s, sub in reps:
            em.memo[s] = em.jet(sub)
        outs = [em.jet(e) for e in reduced]
        n = len(self.coords)
        zero = "_Z"
        rows = []
        for val, d, dd in outs:
            grad = [d.get(j, zero) for j in range(n)] if order >= 1 else []
            hess = []
            if order >= 2:
                for j in range(n):
                    hess.append([dd.get((min(j, k), max(j, k)), zero) for k in range(n)])
            rows.append((val, grad, hess))
        head = [f"def {name}_jet(X, P):"]
        if n:
            head.append(f"    {', '.join(f'X{j}' for j in range(n))}{',' if n == 1 else ''} = X")
        if self.params:
            head.append(f"    {', '.join(f'P{j}' for j in range(len(self.params)))}"
                        f"{',' if len(self.params) == 1 else ''} = P")
        body = [f"    {line}" for line in em.lines]
        vals = "[" + ", ".join(r[0] for r in rows) + "]"
        jac = "[" + ", ".join("[" + ", ".join(r[1]) + "]" for r in rows) + "]" if order >= 1 else "None"
        hes = ("[" + ", ".join("[" + ", ".join("[" + ", ".join(row) + "]" for row in r[2]) + "]" for r in rows)
               + "]") if order >= 2 else "None"
        tail = [f"    return {vals}, {jac}, {hes}"]
        self.source = "\n".join(head + body + tail)
        self.tracked = False
        if isinstance(arithmetic, ModPrimeArrays):
            try:
                self.source = _tracked_source(name, n, len(self.params), em.lines, rows, order, em.constants)
                self.tracked = True
            except _Untracked:
                pass
        namespace = {"_Z": arithmetic.number(0)}
        if self.tracked:
            namespace.update(_Z=0, _P=PRIME, _inv=inverse_mod, _m=_product_height)
        for key, spec in em.constants.items():
            if spec[0] == "q":
                namespace[key] = arithmetic.number(Fraction(spec[1], spec[2]))
            else:
                namespace[key] = arithmetic.float_constant(spec[1])
            if self.tracked:
                namespace[key] = namespace[key].v
        funcs = arithmetic.functions()
        for f in em.funcs:
            if f not in funcs:
                raise InvalidInputError(f"the pointwise test cannot evaluate the function {f} in "
                                        f"{arithmetic.name} arithmetic; use method='symbolic'")
            namespace[f] = funcs[f]
        namespace["_pow"] = funcs.get("_pow", lambda a, q: a ** q)
        exec(compile(self.source, f"<jets of {name}>", "exec"), namespace)
        self._fun = namespace[f"{name}_jet"]
        self.lines = len(em.lines)

    def __call__(self, cvals, pvals):
        A = self.arithmetic
        if self.tracked:
            return self._call_tracked(cvals, pvals)
        try:
            vals, J, H = self._fun(list(cvals), list(pvals))
        except (ZeroDivisionError, ValueError, TypeError, OverflowError) as exc:
            if isinstance(exc, OverflowError) and A.name == "rational":
                raise
            raise OutsideDomain(f"not defined at this point ({exc})") from None
        vals = [A.check(v) for v in vals]
        if J is not None:
            J = [[A.check(v) for v in row] for row in J]
        if H is not None:
            H = [[[A.check(v) for v in row] for row in M] for M in H]
        return vals, J, H

    def _call_tracked(self, cvals, pvals):
        """(values, J, H) as TrackedArrays, from the code on residues and heights."""
        A = self.arithmetic
        try:
            parts = self._fun([A.check(v) for v in cvals], [A.check(v) for v in pvals])
        except ZeroDivisionError as exc:  # pragma: no cover - _inv raises OutsideDomain
            raise OutsideDomain(f"not defined at this point ({exc})") from None
        n, m = len(self.coords), self.size
        shapes = [(m,), (m, n), (m, n, n)]
        out = [TrackedArray(np.array(v, dtype=object).reshape(shape), np.array(h, dtype=object).reshape(shape))
               for (v, h), shape in zip(parts, shapes)]
        return tuple(out + [None] * (3 - len(out)))
