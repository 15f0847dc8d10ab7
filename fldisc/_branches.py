"""Closed-form branches of Φ⁻¹, where they are cheap: by elimination, one unknown at a time.

Repeatedly, an equation Φ_i(x) − z_i = 0 that holds a single remaining unknown and is a
polynomial of degree ≤ 2 in it is solved (one branch, or two — the ± of the square root), or an
equation linear in an unknown whose coefficient involves no remaining unknown eliminates that
unknown. The work is bounded by the number of equations (no Gröbner bases, no general solve);
when neither step applies, Φ has no cheap closed form and None is returned. It starts Newton's
method when it must find the preimage in a given component of the regular set (a large step of
an unstable loop can land far from the previous state), and to print Φ⁻¹ for reading
(:func:`branch_through`); every candidate is checked.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ._sym import random_rational_points
from .errors import SingularPointError


def _solve_one(eq, unknown):
    """The roots of an equation polynomial of degree ≤ 2 in ``unknown`` (None otherwise). The
    coefficients come from derivatives, so nothing is expanded."""
    if sp.diff(eq, unknown, 3) != 0:
        return None
    a = sp.diff(eq, unknown, 2) / 2
    b = sp.diff(eq, unknown).xreplace({unknown: 0})
    c = eq.xreplace({unknown: 0})
    if unknown in (a.free_symbols | b.free_symbols | c.free_symbols):
        return None
    if a == 0:
        return None if b == 0 else [-c / b]
    root = sp.sqrt(b**2 - 4 * a * c)
    return [(-b + root) / (2 * a), (-b - root) / (2 * a)]


def _eliminable(eq, unknown, remaining):
    """The value of ``unknown`` from an equation linear in it with a coefficient free of the
    remaining unknowns (None otherwise)."""
    if sp.diff(eq, unknown, 2) != 0:
        return None
    coeff = sp.diff(eq, unknown)
    if coeff == 0 or unknown in coeff.free_symbols or coeff.free_symbols & remaining:
        return None
    return -eq.xreplace({unknown: 0}) / coeff


def closed_form_branches(phi, x, z, max_branches: int = 8):
    """Every closed-form branch x = b(z) of Φ(x) = z found by the elimination above (a list of
    tuples of expressions in ``z``), or None when there is no cheap closed form."""
    partial = [({}, [sp.sympify(p) - zi for p, zi in zip(phi, z)])]
    remaining = set(x)
    order = []
    while remaining:
        sol, eqs = partial[0]
        choice = None
        for eq in eqs:
            unk = eq.free_symbols & remaining
            if len(unk) == 1:
                u = next(iter(unk))
                roots = _solve_one(eq, u)
                if roots is not None:
                    choice = ("roots", u, eq)
                    break
        if choice is None:
            for eq in eqs:
                for u in sorted(eq.free_symbols & remaining, key=str):
                    if _eliminable(eq, u, remaining - {u}) is not None:
                        choice = ("eliminate", u, eq)
                        break
                if choice:
                    break
        if choice is None:
            return None
        kind, u, eq0 = choice
        index = eqs.index(eq0)
        new = []
        for sol, eqs in partial:
            eq = eqs[index]
            values = _solve_one(eq, u) if kind == "roots" else [_eliminable(eq, u, remaining - {u})]
            if values is None or None in values:
                return None
            for val in values:
                rest = [e.xreplace({u: val}) for j, e in enumerate(eqs) if j != index]
                new.append(({**{k: v.xreplace({u: val}) for k, v in sol.items()}, u: val}, rest))
        if len(new) > max_branches:
            return None
        partial = new
        remaining.discard(u)
        order.append(u)
    return [tuple(sol[xi] for xi in x) for sol, _ in partial]



def branch_through(lin, at: tuple):
    """The closed-form branch of Φ⁻¹ (in the symbols ``lin.z``) that maps Φ(at) back to ``at``:
    among the cheap branches above, else among those ``sympy.solve`` finds; None when there is
    no closed form; SingularPointError when no branch passes through ``at``. A branch may have a
    removable singularity at ``at`` (Example 1: a 0/0 at z4 = 0), so it is also tried at nearby
    points. For reading: simulations follow Φ⁻¹ by Newton's method."""
    s = lin.system
    try:  # sympy's own forms read best; the elimination above is the fallback
        sols = sp.solve([sp.Eq(p, zi) for p, zi in zip(lin.phi, lin.z)], list(s.x), dict=True)
        cands = [tuple(sol[xi] for xi in s.x) for sol in sols if set(sol) == set(s.x)]
    except (NotImplementedError, ValueError, TypeError):
        cands = []
    cands = cands or closed_form_branches(lin.phi, s.x, lin.z)
    if not cands:
        return None
    probes = [tuple(at)] + [tuple(a + sp.Rational(k, 1000) for a in at) for k in (1, -1, 3)]
    generic = random_rational_points(s.params, 1, seed=5)[0]  # parameters at generic values
    for cand in cands:
        for p in probes:
            z0 = dict(zip(lin.z, lin.phi.xreplace({**dict(zip(s.x, p)), **generic})))
            try:
                back = [complex(sp.N(c.xreplace({**z0, **generic}))) for c in cand]
            except (TypeError, ZeroDivisionError):
                continue
            if not all(np.isfinite(b) for b in back):
                continue
            if all(abs(b - complex(a)) < 1e-9 for b, a in zip(back, p)):
                return sp.ImmutableMatrix(cand)
            break  # finite but elsewhere: another branch
    raise SingularPointError(f"{s.name}: no branch of the closed-form Φ⁻¹ passes through {at}")
