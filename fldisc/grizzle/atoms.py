"""Exact linear algebra for the symbolic path when the entries hold sin, cos, exp, sqrt.

sympy's fraction-field arithmetic falls back to its slow EX domain as soon as an entry is not a
rational function (the kernel of the kinematic car's lifted scheme took minutes). Here each
function atom (sin θ, cos θ, √x₁, e^{x₁}, …) is first replaced by a fresh symbol, the solve or the
row reduction runs over the rational functions of the coordinates *and* those symbols, and the
atoms are put back. Rational operations never need the relations between atoms (sin² + cos² = 1),
so the result is correct unless a pivot is a nonzero polynomial in the atoms that vanishes as a
function; every result is therefore checked at random points (45-digit floating point) and the
slow EX computation is used when the check fails.
"""

from __future__ import annotations

import sympy as sp
from sympy.polys.matrices import DomainMatrix

from .._sym import domain_points, rank_at, rref_rows as _rref_rows, solve_rational as _solve_rational


def _atoms(exprs) -> list:
    found = set()
    for e in exprs:
        e = sp.sympify(e)
        found |= e.atoms(sp.Function)
        found |= {p for p in e.atoms(sp.Pow) if not p.exp.is_Integer}
    return sorted(found, key=sp.count_ops, reverse=True)


def _freeze(mats):
    atoms = _atoms([e for M in mats for e in M])
    if not atoms:
        return mats, {}
    names = {a: sp.Dummy(f"a{k}") for k, a in enumerate(atoms)}
    return [sp.Matrix(M).xreplace(names) for M in mats], {v: k for k, v in names.items()}


def _thaw(M, back):
    return sp.Matrix(M).xreplace(back) if back else sp.Matrix(M)


def _numerically_zero(M, symbols) -> bool:
    M = sp.Matrix(M)
    if not M.free_symbols:
        return all(abs(complex(sp.N(e, 45))) < 1e-25 for e in M)
    for p in domain_points(M, list(symbols), count=2, seed=3, what="a symbolic check"):
        vals = [complex(sp.N(e.xreplace(p), 45)) for e in M]
        if max(abs(v) for v in vals) > 1e-25:
            return False
    return True


def _solve_fraction_free(A, B):
    """A⁻¹B by fraction-free elimination over the polynomials (each row of [A B] first scaled by
    the lcm of its denominators): no gcd until the one cancellation per entry at the end, which
    is much faster than sympy's fraction-field elimination. None when the entries are not
    rational functions."""
    M = sp.Matrix(A).row_join(sp.Matrix(B))
    rows = []
    for i in range(M.rows):
        nd = [sp.fraction(sp.cancel(e)) for e in M.row(i)]
        lcm = sp.lcm([d for _, d in nd]) if nd else sp.S.One
        rows.append([sp.cancel(nu * lcm / de) for nu, de in nd])
    dM = DomainMatrix.from_Matrix(sp.Matrix(rows))
    K = dM.domain
    if not (K.is_ZZ or K.is_QQ or K.is_PolynomialRing):
        return None
    dA, dB = dM[:, :A.cols], dM[:, A.cols:]
    num, den = dA.solve_den(dB)
    return num.to_Matrix() / K.to_sympy(den)


def solve(A, B, symbols, cleanup=sp.cancel) -> sp.Matrix:
    """A⁻¹B (A square, generically invertible), entries simplified by ``cleanup``."""
    (Af, Bf), back = _freeze([A, B])
    X = _solve_fraction_free(Af, Bf)
    if X is None:
        return _solve_rational(A, B).applyfunc(cleanup)
    X = _thaw(X.applyfunc(cleanup), back)
    if not back or _numerically_zero(sp.Matrix(A) * X - sp.Matrix(B), symbols):
        return X
    return _solve_rational(A, B).applyfunc(cleanup)  # pragma: no cover - a relation between atoms


def rref_rows(M, symbols) -> list[sp.Matrix]:
    """The nonzero rows of the reduced row-echelon form of M (see :func:`fldisc._sym.rref_rows`)."""
    (Mf,), back = _freeze([M])
    if not back:
        return _rref_rows(M)
    rows = [_thaw(r, back) for r in _rref_rows(Mf)]
    R = sp.Matrix.vstack(*rows) if rows else sp.zeros(0, M.cols)
    pts = domain_points(sp.Matrix(M).col_join(R), list(symbols), count=2, seed=5, what="a symbolic check")
    if all(rank_at(M, p) == len(rows) == rank_at(sp.Matrix(M).col_join(R), p) for p in pts):
        return rows
    return _rref_rows(M)  # pragma: no cover - a relation between atoms


def simplify(M, how=sp.factor) -> sp.Matrix:
    """``how`` (factor or cancel) applied to every entry, with the atoms frozen (fast)."""
    (Mf,), back = _freeze([M])
    return _thaw(sp.Matrix(Mf).applyfunc(how), back)
