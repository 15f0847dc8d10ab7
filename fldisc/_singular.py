"""The singular set of a linearization: where DΦ or the decoupling matrix Γ is singular.

det DΦ · det Γ is factored; a factor enters the singular set only if it can vanish at some real
state: factors that never vanish (exp(x), √(1 + x²), sin²θ + cos²θ = 1, 1 + tan²φ = 1/cos²φ, a
state declared positive) are left out, and factors in the parameters alone are reported apart
(a parameter value that makes one vanish makes Φ singular everywhere). Points where Φ is not
real and finite (a square root of a negative level, a pole of tan) are outside the domain, which
is a different failure from lying on the singular set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.optimize import minimize

from ._sym import domain_points
from .errors import DomainError, SingularPointError, UndecidedError
from .pointwise.generic import generic_rank

#: A factor s of the singular set vanishes at x when |s(x)| ≤ SINGULAR_TOL · (1 + ‖x‖∞).
SINGULAR_TOL = 1e-10


@dataclass(frozen=True)
class SingularSet:
    """The factors that can vanish at some state, and the factors in the parameters alone."""

    factors: tuple
    parameter_factors: tuple


def _numerator(expr) -> sp.Expr:
    if expr.has(sp.sin, sp.cos, sp.tan, sp.cot, sp.sec, sp.csc):
        expr = sp.trigsimp(expr)
    return sp.fraction(sp.together(expr))[0]


def _factors(expr) -> list[sp.Expr]:
    """The multiplicative factors of the numerator of ``expr`` (bases of positive powers)."""
    num = _numerator(sp.cancel(sp.together(expr)) if not expr.has(sp.Piecewise) else expr)
    try:
        num = sp.factor(num)
    except (sp.PolynomialError, NotImplementedError):  # pragma: no cover - factor is robust
        pass
    out = []
    for a in sp.Mul.make_args(num):
        base, e = a.as_base_exp()
        if e.is_positive is False:
            continue  # a denominator: a boundary of the domain, not a zero
        out.append(base)
    return out


def _can_vanish(fac: sp.Expr, system) -> bool:
    """Whether the factor may be zero at some real point of its domain.

    First by sympy's assumptions (a factor known positive, negative or nonzero cannot vanish;
    trigonometric identities are simplified first); then numerically, with the parameters at
    random admissible values: a sign change over random points of the domain, or a point where
    a local minimization of the factor's square reaches zero, says it can vanish."""
    if not fac.free_symbols:
        return False
    num = _numerator(fac)
    if not num.free_symbols:
        return False
    if num.is_positive or num.is_negative or num.is_zero is False:
        return False
    if num.free_symbols <= set(system.params):
        return True
    return _vanishes_numerically(num, system)


def _vanishes_numerically(expr: sp.Expr, system) -> bool:
    syms = sorted(expr.free_symbols, key=str)
    states = [s for s in syms if s not in system.params]
    try:
        points = domain_points(sp.Matrix([expr]), syms, 200, seed=17, what=str(expr))
    except UndecidedError:
        return True
    values = [float(sp.N(expr.xreplace(p))) for p in points]
    if min(values) < 0 < max(values) or 0.0 in values:
        return True
    fun = sp.lambdify(states, expr, "math")
    bounds = [(0, None) if (s.is_positive or s.is_nonnegative) else (None, 0) if (s.is_negative or s.is_nonpositive)
              else (None, None) for s in states]
    for p in points[:6]:
        fixed = {s: p[s] for s in syms if s not in states}
        f = sp.lambdify(states, expr.xreplace(fixed), "math") if fixed else fun
        start = [float(p[s]) for s in states]
        scale = 1.0 + abs(float(sp.N(expr.xreplace(p))))

        def obj(z):
            try:
                return (f(*z) / scale) ** 2
            except (ValueError, ZeroDivisionError, OverflowError):
                return 1e300
        res = minimize(obj, start, method="L-BFGS-B", bounds=bounds)
        if res.fun <= 1e-16:
            return True
    return False


def _key(expr):
    """An expression up to a constant factor and sign, for de-duplication."""
    _, terms = sp.factor_terms(expr).as_coeff_Mul()
    return sp.expand(terms)


def singular_set(det_phi, det_gamma, system) -> SingularSet:
    """Split the factors of det DΦ and det Γ into state factors that can vanish and parameter
    factors (see the module docstring)."""
    params = set(system.params)
    seen, state, par = set(), [], []
    for det in (det_phi, det_gamma):
        for fac in _factors(sp.sympify(det)):
            if not _can_vanish(fac, system):
                continue
            key = _key(fac)
            if key in seen or sp.expand(-key) in seen:
                continue
            seen.add(key)
            _, terms = fac.as_coeff_Mul()
            (par if fac.free_symbols <= params else state).append(terms)
    return SingularSet(tuple(state), tuple(par))


def describe(lin) -> str:
    """The singular set as text: {s1 = 0} ∪ {s2 = 0}, or "(empty)"."""
    return " ∪ ".join(f"{{{sp.sstr(f)} = 0}}" for f in lin.singular_set) or "(empty)"


def check_point(lin, x: np.ndarray, pv: tuple, fun) -> None:
    """Raise DomainError or SingularPointError unless ``x`` is a regular point of ``lin``
    (``fun`` evaluates Φ, det DΦ, det Γ, the factors and the parameter factors)."""
    name, n = lin.system.name, lin.system.n
    with np.errstate(all="ignore"):
        vals = fun(x, pv)[:, 0]
    phi, dets = vals[:n], vals[n:n + 2]
    nf = len(lin.singular_set)
    facs, pfacs = vals[n + 2:n + 2 + nf], vals[n + 2 + nf:]
    if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(dets))):
        what = "Φ" if not np.all(np.isfinite(phi)) else "DΦ or the decoupling matrix"
        raise DomainError(f"{name}: {what} is not real and finite at x = {x.tolist()}: the point is "
                          f"outside the domain of Φ")
    for expr, val in zip(lin.singular_parameters, pfacs):
        if abs(val) <= SINGULAR_TOL:
            raise SingularPointError(f"{name}: the parameter factor {sp.sstr(expr)} vanishes for "
                                     f"the given parameter values: Φ is singular at every state")
    scale = 1.0 + float(np.max(np.abs(x)))
    for expr, val in zip(lin.singular_set, facs):
        if not abs(val) > SINGULAR_TOL * scale:
            raise SingularPointError(f"{name}: {sp.sstr(expr)} = {val:.3g} at x = {x.tolist()}: the "
                                     f"point lies on the singular set {describe(lin)}")
    if dets[0] == 0.0 or dets[1] == 0.0:
        which = "det DΦ" if dets[0] == 0.0 else "det Γ (decoupling matrix)"
        raise SingularPointError(f"{name}: {which} = 0 at x = {x.tolist()}: the point is singular")


def check_point_generic(lin, point: dict) -> None:
    """With the parameters left symbolic: raise SingularPointError when a factor of the singular
    set vanishes at ``point`` for every value of the parameters.

    "For every value" is decided at random parameter values (:func:`fldisc.pointwise.generic.
    generic_rank` of the factor as a 1×1 matrix): exactly in a prime field when the factor is
    rational in the parameters (a nonzero factor of degree D vanishes at both points with
    probability at most (D/p)², p = 2⁶¹ − 1), in 60-digit floating point otherwise."""
    for expr in lin.singular_set:
        value = sp.Matrix([expr.xreplace(point)])
        if generic_rank(value, list(lin.system.params), what=f"the factor {sp.sstr(expr)}") == 0:
            raise SingularPointError(f"{lin.system.name}: {sp.sstr(expr)} = 0 at {tuple(point.values())} for "
                                     f"every parameter value: the point lies on the singular set {describe(lin)}")
