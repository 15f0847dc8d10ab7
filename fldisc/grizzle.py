"""Grizzle's discrete-time feedback-linearizability test, symbolically (paper: Appendix).

For x_{k+1} = F(x_k, u_k) on X × U (n states, m inputs), as the paper's appendix applies it:

- K = ker DF, a distribution on X × U;
- Δ₀ = span{∂/∂u₁, …, ∂/∂u_m};
- for i = 0, 1, …: Δ_i + K must be involutive and Δ_i ∩ K of constant dimension; then
  D_{i+1} = F_*(Δ_i) is a well-defined distribution on X and Δ_{i+1} = Δ₀ ⊕ D_{i+1}(x);
- feedback linearizable iff every requirement holds and the sequence reaches D_i = TX.

The exact wording of Grizzle's 1986 theorem was not available to us; this is the recursion the
appendix applies, and it is cross-checked against the linear case, where D_i = Im[B, …, A^{i−1}B].

The scheme is taken in chart form ψ(x_{k+1}) = Q(x_k, u_k) (ψ the identity for the Euler scheme,
ψ = Φ for the scheme of the main theorem), so nothing needs Φ⁻¹: K = ker DQ, and ψ_*(D_{i+1}) is
spanned by DQ·Δ_i. When the reduced row-echelon basis of DQ·Δ_i does not depend on the point of
X × U, it is the same on every fibre of F (no section is needed) and D_{i+1} = Dψ⁻¹·(that basis).
Otherwise a local section σ of F is built with sympy (F(σ(y)) = y at u = u₀) for two values of
u₀, and the two pushed spans must agree. Rank decisions are generic (exact rational arithmetic at
several random points) and are confirmed at the operating point when one is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ._sym import GENERIC_POINTS, generic_rank, random_rational_points, rank_at, rref_rows, solve_rational
from .errors import InvalidInputError, UndecidedError
from .geometry import Distribution
from .schemes import DiscreteSystem
from .verdict import Verdict


@dataclass
class GrizzleStep:
    """What step i of the recursion computed (fields as columns on X × U or on X)."""

    i: int
    Delta: Distribution
    Delta_labels: tuple
    D: tuple = ()
    dim_Delta: int = 0
    dim_sum: int = 0
    dim_intersection: int = 0
    sum_involutive: Verdict | None = None
    D_next: tuple = ()
    dim_D_next: int = 0
    section: str = ""


def _chart_form(dsys: DiscreteSystem):
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"grizzle_test: expected a DiscreteSystem, got {type(dsys).__name__}")
    form = dsys.chart_form
    if form is None:
        raise InvalidInputError(
            f"grizzle_test: {dsys.name} is implicit; the test needs x_(k+1) = F(x_k, u_k) explicitly "
            f"(or in a chart, ψ(x_(k+1)) = Q(x_k, u_k))")
    return form


def kernel_distribution(dsys: DiscreteSystem) -> Distribution:
    """K = ker DF on X × U, with the basis K_j = (−(∂Q/∂x)⁻¹ ∂Q/∂u_j, e_j) when ∂Q/∂x is
    generically invertible (always so for one-step schemes with small h), else a nullspace basis."""
    Q, _ = _chart_form(dsys)
    x, u = sp.Matrix(dsys.x), sp.Matrix(dsys.u)
    coords = tuple(dsys.x) + tuple(dsys.u)
    params = (dsys.h,) + tuple(dsys.params)
    Qx, Qu = sp.Matrix(Q).jacobian(x), sp.Matrix(Q).jacobian(u)
    if generic_rank(Qx, coords + params) == dsys.n:
        top = solve_rational(Qx, -Qu)
        fields = [sp.Matrix.vstack(top[:, j], sp.eye(dsys.m)[:, j]) for j in range(dsys.m)]
    else:
        fields = sp.Matrix.hstack(Qx, Qu).nullspace(simplify=sp.cancel)
    return Distribution([f.applyfunc(sp.factor) for f in fields], coords, params)


def _canonical_columns(P: sp.Matrix) -> list[sp.Matrix]:
    """A canonical basis of the column span of P: the nonzero rows of rref(Pᵀ), as columns."""
    return [row.T.applyfunc(sp.cancel) for row in rref_rows(P.T)]


def _witness_point(S: Distribution, bracket, symbols, rank: int):
    """A rational point where S has its generic rank and the bracket leaves S, with its value."""
    for point in random_rational_points(symbols, 12, seed=7):
        if rank_at(S.matrix, point) == rank and rank_at(S.matrix.row_join(bracket), point) > rank:
            return point, sp.Matrix(bracket).subs(point)
    return None, None


def grizzle_test(dsys: DiscreteSystem, at=None, u0=None) -> Verdict:
    """Grizzle's test on ``dsys`` (h stays a symbol). ``at`` is an operating state where ranks are
    confirmed (and the branch of a section is chosen), ``u0`` an operating input (default 0).

    Returns a Verdict whose ``steps`` are :class:`GrizzleStep` records and whose ``witness``, on
    failure, is a dict with the step, the two fields, their bracket, a rational point where the
    bracket leaves Δ_i + K and its value there.
    """
    Q, psi = _chart_form(dsys)
    n, m = dsys.n, dsys.m
    x, u = tuple(dsys.x), tuple(dsys.u)
    coords, params = x + u, (dsys.h,) + tuple(dsys.params)
    symbols = coords + params
    DQ = sp.Matrix(Q).jacobian(sp.Matrix(coords))
    rank_DF = generic_rank(DQ, symbols)
    if rank_DF < 0:
        raise UndecidedError(f"{dsys.name}: the rank of DF could not be decided at any sampled point")
    if rank_DF < n:
        return Verdict(False, f"{dsys.name}: F is not a submersion (generic rank DF = {rank_DF} < n = {n}); "
                              f"a feedback-linearizable system is one (rank[A B] = n for a controllable "
                              f"pair), so it is not feedback linearizable", witness=("rank DF", rank_DF))
    K = kernel_distribution(dsys)
    op = None
    if at is not None:
        u_op = [0] * m if u0 is None else list(u0)
        op = dict(zip(coords, [sp.nsimplify(c) for c in list(at) + u_op]))
    Dpsi = sp.Matrix(psi).jacobian(sp.Matrix(x))
    d0 = [sp.Matrix.vstack(sp.zeros(n, 1), sp.eye(m)[:, j]) for j in range(m)]
    labels0 = tuple(f"∂/∂{s}" for s in u)
    Delta, labels, D_prev = Distribution(d0, coords, params), labels0, []
    steps = []
    how = (f"dimensions by exact row reduction over the rational functions and generic ranks at "
           f"{GENERIC_POINTS} random rational points; brackets decided exactly by bordered minors "
           f"where the entries are rational functions")
    for i in range(n + 1):
        step = GrizzleStep(i=i, Delta=Delta, Delta_labels=labels, D=tuple(D_prev))
        steps.append(step)
        S = Delta + K
        S_labels = labels + tuple(f"K{j + 1}" for j in range(len(K)))
        step.dim_Delta, step.dim_sum = Delta.rank(), S.rank()
        step.dim_intersection = step.dim_Delta + K.rank() - step.dim_sum
        if op is not None:
            for name, dist, r in (("Δ", Delta, step.dim_Delta), ("Δ + K", S, step.dim_sum), ("K", K, m)):
                r_op = generic_rank(dist.matrix.subs(op), params)  # at the point, h still generic
                if r_op != r:
                    return Verdict(False, f"{dsys.name}: at step {i}, {name} has rank {r_op} at the "
                                          f"operating point instead of its generic rank {r}: the dimension "
                                          f"of Δ_{i} ∩ K is not constant there",
                                   witness={"step": i, "point": op}, steps=tuple(steps))
        inv = S.is_involutive(symbolic=True)
        step.sum_involutive = inv
        if not inv:
            w = inv.witness
            idx = S.basis_indices()
            point, value = _witness_point(S, w.bracket, symbols, step.dim_sum)
            witness = {"step": i, "fields": (S_labels[idx[w.i]], S_labels[idx[w.j]]), "a": w.a, "b": w.b,
                       "bracket": w.bracket, "point": point, "value": value}
            return Verdict(False, f"{dsys.name} is not feedback linearizable: at step {i}, Δ_{i} + K is not "
                                  f"involutive: [{witness['fields'][0]}, {witness['fields'][1]}] leaves it ({inv.reason}; "
                                  f"a rational point where it does is in the witness)",
                           witness=witness, steps=tuple(steps))
        cols, step.section = _push_forward(dsys, Q, psi, Delta, op)
        D_next = [sp.ImmutableMatrix(c.applyfunc(sp.factor)) for c in _in_chart(Dpsi, cols)]
        step.D_next, step.dim_D_next = tuple(D_next), len(D_next)
        if len(D_next) == n:
            return Verdict(True, f"{dsys.name} is feedback linearizable: Δ_j + K involutive with constant "
                                 f"Δ_j ∩ K for j ≤ {i}, and D_{i + 1} = TX ({how}"
                                 f"{'; confirmed at the operating point' if op is not None else ''})",
                           steps=tuple(steps))
        if len(D_next) <= len(D_prev):
            return Verdict(False, f"{dsys.name} is not feedback linearizable: the sequence stops growing at "
                                  f"dim D_{i + 1} = {len(D_next)} < n = {n}",
                           witness={"step": i, "dim": len(D_next)}, steps=tuple(steps))
        lifted = [sp.Matrix.vstack(sp.Matrix(d), sp.zeros(m, 1)) for d in D_next]
        Delta = Distribution(d0 + lifted, coords, params)
        labels = labels0 + tuple(f"D{i + 1},{j + 1}" for j in range(len(D_next)))
        D_prev = D_next
    raise AssertionError("unreachable: the dimensions grow at every step")  # pragma: no cover


def _in_chart(Dpsi: sp.Matrix, cols) -> list[sp.Matrix]:
    """Fields d with Dψ·d = c for each chart column c (d = c when ψ is the identity)."""
    if not cols:
        return []
    if Dpsi == sp.eye(Dpsi.rows):
        return list(cols)
    sol = solve_rational(Dpsi, sp.Matrix.hstack(*cols))
    return [sol[:, j] for j in range(sol.cols)]


def _push_forward(dsys, Q, psi, Delta: Distribution, op):
    """A basis of ψ_*(F_*(Δ)) in the chart, and how it was made (no section, or a section)."""
    coords = tuple(dsys.x) + tuple(dsys.u)
    P = sp.Matrix(Q).jacobian(sp.Matrix(coords)) * Delta.matrix
    cols = _canonical_columns(P)
    if not any(c.free_symbols & set(coords) for c in cols):
        return cols, "constant in the chart on X × U: the same on every fibre, no section needed"
    return _push_with_section(dsys, Q, psi, cols, op)


def _push_with_section(dsys, Q, psi, cols, op):
    """Evaluate the pushed span through a section σ(y) = (x(y), u₀) of ψ∘F = Q, for two u₀."""
    x, u = tuple(dsys.x), tuple(dsys.u)
    ys = sp.symbols(f"y1:{dsys.n + 1}", real=True)
    target = sp.Matrix(psi).subs(dict(zip(x, ys)), simultaneous=True)
    spans = []
    for u0 in (0, sp.Rational(1, 3)):
        eqs = list(sp.Matrix(Q).subs({s: u0 for s in u}) - target)
        sols = sp.solve(eqs, list(x), dict=True)
        if not sols:
            raise UndecidedError(f"{dsys.name}: the pushed span depends on the point and sympy finds no "
                                 f"section of F (u₀ = {u0}) to express it on X")
        sol = sols[0]
        if op is not None and len(sols) > 1:
            y_op = sp.Matrix(Q).subs(op)
            sol = next((s for s in sols if all(abs(complex(sp.N(s[xi].subs(dict(zip(ys, y_op))))) - complex(op[xi]))
                                               < 1e-9 for xi in x)), sols[0])
        sigma = {**{xi: sol[xi] for xi in x}, **{s: u0 for s in u}}
        spans.append([c.subs(sigma, simultaneous=True).subs(dict(zip(ys, x))).applyfunc(sp.cancel) for c in cols])
    a, b = sp.Matrix.hstack(*spans[0]), sp.Matrix.hstack(*spans[1])
    syms = tuple(dsys.x) + (dsys.h,) + tuple(dsys.params)
    r = generic_rank(a, syms)
    if generic_rank(a.row_join(b), syms) != r or generic_rank(b, syms) != r:
        raise UndecidedError(f"{dsys.name}: the pushed span depends on the section (u₀ = 0 vs 1/3): "
                             f"Δ + K is not projectable, which the involutivity check should have caught")
    # the columns are expressed in the chart coordinates ψ(y); return them as fields at y
    return spans[0], "through a section σ(y) = (x(y), u₀), the same for u₀ = 0 and u₀ = 1/3"
