"""Grizzle's test, symbolically: the reference path (``method="symbolic"``).

The scheme is taken in chart form ψ(x_{k+1}) = Q(x_k, u_k) (ψ the identity for the Euler scheme,
ψ = Φ for the scheme of the main theorem), so nothing needs Φ⁻¹: K = ker DQ, and ψ_*(D_{i+1}) is
spanned by DQ·Δ_i. When the reduced row-echelon basis of DQ·Δ_i does not depend on the point of
X × U, it is the same on every fibre of F (no section is needed) and D_{i+1} = Dψ⁻¹·(that basis).
Otherwise a local section σ of F is built with sympy (F(σ(y)) = y at u = u₀) for two values of
u₀, and the two pushed spans must agree. Dimensions are generic ranks (exact rational arithmetic
at several random points, 40-digit floating point where the entries are not rational) and are
confirmed at the operating point when one is given. Brackets are decided exactly by bordered
minors over the polynomials when every entry is a rational function of the coordinates, the step
and the parameters; otherwise (sin, exp, sqrt: sympy's polynomial rings would treat sin θ and
cos θ as independent) by generic ranks at random points.

:class:`SymbolicTrack` holds the symbolic objects of the recursion, computed on demand: the
symbolic path uses it as it goes, and the records of the pointwise path use it when a chapter
asks for Δ_i, D_i or a bracket.
"""

from __future__ import annotations

import sympy as sp

from .._sym import GENERIC_POINTS, generic_rank, random_rational_points, rank_at
from ..budget import Budget
from ..errors import UndecidedError
from ..geometry import Distribution, lie_bracket
from ..verdict import Verdict, Witness
from . import atoms
from .problem import Problem, chart_form
from .records import bracket_witness, grizzle_step


def _kernel_fields(Q, x, u, symbols) -> list[sp.Matrix]:
    """A basis of ker DQ: (−(∂Q/∂x)⁻¹ ∂Q/∂u_j, e_j) when ∂Q/∂x is generically invertible, else
    sympy's nullspace basis (the reduced row-echelon one)."""
    Q, x, u = sp.Matrix(Q), sp.Matrix(x), sp.Matrix(u)
    Qx, Qu = Q.jacobian(x), Q.jacobian(u)
    if generic_rank(Qx, symbols) == len(x):
        top = atoms.solve(Qx, -Qu, symbols)
        fields = [sp.Matrix.vstack(top[:, j], sp.eye(len(u))[:, j]) for j in range(len(u))]
    else:
        fields = sp.Matrix.hstack(Qx, Qu).nullspace(simplify=sp.cancel)
    return [atoms.simplify(f, sp.factor) for f in fields]


def kernel_distribution(dsys) -> Distribution:
    """K = ker DF on X × U for an explicit scheme (or one explicit in a chart, ψ(x⁺) = Q(x, u)).

    Parameters
    ----------
    dsys : DiscreteSystem
        An explicit scheme, e.g. ``fd.euler_discretization(system, h)``.

    Returns
    -------
    Distribution
        On the coordinates (x, u), with the basis K_j = (−(∂Q/∂x)⁻¹ ∂Q/∂u_j, e_j) when ∂Q/∂x is
        generically invertible (always so for one-step schemes with small h), else a nullspace
        basis; entries factored.

    Raises
    ------
    InvalidInputError
        When ``dsys`` is not a DiscreteSystem, or is implicit.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x, u = sp.symbols("x u", real=True)
    >>> h = sp.Symbol("h", positive=True)
    >>> s = fd.ControlAffineSystem([x], [x**2], [[1]], [u])
    >>> fd.kernel_distribution(fd.euler_discretization(s, h)).fields[0].T
    Matrix([[-h/(2*h*x + 1), 1]])
    """
    Q, _ = chart_form(dsys, "kernel_distribution")
    coords = tuple(dsys.x) + tuple(dsys.u)
    params = (dsys.h,) + tuple(dsys.params)
    return Distribution(_kernel_fields(Q, dsys.x, dsys.u, coords + params), coords, params, method="symbolic")


def _canonical_columns(P: sp.Matrix, symbols) -> list[sp.Matrix]:
    """A canonical basis of the column span of P: the nonzero rows of rref(Pᵀ), as columns."""
    return [atoms.simplify(row.T, sp.cancel) for row in atoms.rref_rows(P.T, symbols)]


def _is_rational(mat, symbols) -> bool:
    return all(sp.sympify(e).is_rational_function(*symbols) for e in mat)


class SymbolicTrack:
    """The symbolic objects of the recursion for one Problem, each computed once, on demand:
    ``K``, ``delta(i)`` (Δ_i), ``fields(i)`` (the fields of D_i on X), ``labels(i)``."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self._fields: dict[int, tuple] = {0: ()}
        self._sections: dict[int, str] = {}
        self._K = None

    @property
    def K(self) -> Distribution:
        if self._K is None:
            pb = self.problem
            self._K = Distribution(_kernel_fields(pb.Q, pb.x, pb.u, pb.symbols), pb.coords, pb.generic,
                                   method="symbolic")
        return self._K

    def labels(self, i: int) -> tuple:
        base = tuple(f"∂/∂{s}" for s in self.problem.u)
        return base + tuple(f"D{i},{j + 1}" for j in range(len(self.fields(i)))) if i else base

    def delta(self, i: int) -> Distribution:
        pb = self.problem
        n, m = pb.n, pb.m
        d0 = [sp.Matrix.vstack(sp.zeros(n, 1), sp.eye(m)[:, j]) for j in range(m)]
        lifted = [sp.Matrix.vstack(sp.Matrix(d), sp.zeros(m, 1)) for d in self.fields(i)]
        return Distribution(d0 + lifted, pb.coords, pb.generic, method="symbolic")

    def fields(self, i: int) -> tuple:
        """The fields of D_i (D_0 = 0), pushing Δ_(i−1) forward when not yet done."""
        if i not in self._fields:
            prev = self.delta(i - 1)
            cols, section = _push_forward(self.problem, prev)
            Dpsi = sp.Matrix(self.problem.psi).jacobian(sp.Matrix(self.problem.x))
            self._fields[i] = tuple(sp.ImmutableMatrix(atoms.simplify(c, sp.factor))
                                    for c in _in_chart(Dpsi, cols, self.problem.symbols))
            self._sections[i] = section
        return self._fields[i]

    def section(self, i: int) -> str:
        self.fields(i)
        return self._sections.get(i, "")

    def bracket_part(self, i: int, ca: int, cb: int, key: str):
        """Field ``a`` or ``b`` (columns ca, cb of Δ_i + K) or their ``bracket``."""
        S = self.delta(i) + self.K
        a, b = S.fields[ca], S.fields[cb]
        if key == "a":
            return a
        if key == "b":
            return b
        return sp.ImmutableMatrix(lie_bracket(a, b, self.problem.coords))


def _witness_point(S: Distribution, bracket, symbols, rank: int):
    """A rational point where S has its generic rank and the bracket leaves S, with its value."""
    for point in random_rational_points(symbols, 12, seed=7):
        try:
            if rank_at(S.matrix, point) == rank and rank_at(S.matrix.row_join(bracket), point) > rank:
                return point, sp.Matrix(bracket).subs(point)
        except (UndecidedError, ValueError):
            continue
    return None, None


def symbolic_test(pb: Problem, progress=None, timeout=None) -> Verdict:
    """Grizzle's test computed symbolically (see the module docstring); the reference path.

    Parameters
    ----------
    pb : Problem
        From :func:`~fldisc.grizzle.problem.prepare`.
    progress : None, True, callable or Budget
        See :class:`fldisc.budget.Budget`.
    timeout : float, optional
        Seconds allowed (TimeLimitError names the step reached).

    Returns
    -------
    Verdict
        As :func:`~fldisc.grizzle.grizzle_test` describes; the records hold the symbolic objects.

    Raises
    ------
    UndecidedError
        A rank cannot be decided at any sampled point, or sympy finds no section of F.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> from fldisc.grizzle.problem import prepare
    >>> ex = fd.examples.paper_example()
    >>> v = symbolic_test(prepare(ex.scheme("euler", sp.Symbol("h", positive=True))))
    >>> bool(v), v.witness.pair, v.steps[1].labels
    (False, ('D1,1', 'K1'), ('∂/∂mu1', '∂/∂mu2', 'D1,1', 'D1,2'))
    """
    with Budget(f"grizzle_test (symbolic) {pb.name}", progress, timeout, total=pb.n + 1) as report:
        return _symbolic_run(pb, report)


def _symbolic_run(pb: Problem, report: Budget) -> Verdict:
    n, m = pb.n, pb.m
    coords, params, symbols = pb.coords, pb.generic, pb.symbols
    report.step("rank of DF", 0)
    DQ = sp.Matrix(pb.Q).jacobian(sp.Matrix(coords))
    rank_DF = generic_rank(DQ, symbols)
    if rank_DF < n:
        return Verdict(False, f"{pb.name}: F is not a submersion (generic rank DF = {rank_DF} < n = {n}); "
                              f"a feedback-linearizable system is one (rank[A B] = n for a controllable "
                              f"pair), so it is not feedback linearizable",
                       witness=Witness("grizzle", "rank DF", dim=rank_DF))
    track = SymbolicTrack(pb)
    report.step("the kernel K = ker DF", 0)
    K = track.K
    op = pb.op
    steps = []
    how = (f"symbolic path: dimensions by exact row reduction over the rational functions and generic "
           f"ranks at {GENERIC_POINTS} random rational points; brackets decided exactly by bordered minors "
           f"where the entries are rational functions, else by generic ranks")
    for i in range(n + 1):
        report.step(f"step {i}: Δ_{i} + K", i)
        Delta, labels = track.delta(i), track.labels(i)
        step_data = dict(i=i, labels=labels)
        known = {"Delta": Delta, "D": track.fields(i)}
        S = Delta + K
        S_labels = labels + tuple(f"K{j + 1}" for j in range(len(K)))
        dim_Delta, dim_sum = Delta.rank(), S.rank()
        step_data.update(dim=dim_Delta, dim_sum=dim_sum, dim_intersection=dim_Delta + K.rank() - dim_sum)
        if op is not None:
            for name, dist, r in (("Δ", Delta, dim_Delta), ("Δ + K", S, dim_sum), ("K", K, m)):
                r_op = generic_rank(dist.matrix.subs(op), params)  # at the point, h still generic
                if r_op != r:
                    steps.append(grizzle_step(**step_data, known={**known, "D_next": ()}))
                    return Verdict(False, f"{pb.name}: at step {i}, {name} has rank {r_op} at the operating "
                                          f"point instead of its generic rank {r}: the dimension of "
                                          f"Δ_{i} ∩ K is not constant there",
                                   witness=Witness("grizzle", "rank drop", step=i, point=op, dim=r_op),
                                   steps=tuple(steps))
        report.step(f"step {i}: brackets of Δ_{i} + K", i)
        inv = S.is_involutive(symbolic=_is_rational(S.matrix, symbols))
        if not inv:
            steps.append(grizzle_step(**step_data, involutive=inv, known={**known, "D_next": ()}))
            w = inv.witness
            idx = S.basis_indices()
            point, value = _witness_point(S, w.bracket, symbols, dim_sum)
            witness = bracket_witness(i, (S_labels[idx[w.i]], S_labels[idx[w.j]]), point, value,
                                      "exact rational arithmetic at a random rational point",
                                      {"a": w.a, "b": w.b, "bracket": w.bracket}.__getitem__,
                                      columns=(idx[w.i], idx[w.j]))
            return Verdict(False, f"{pb.name} is not feedback linearizable: at step {i}, Δ_{i} + K is not "
                                  f"involutive: [{witness.pair[0]}, {witness.pair[1]}] leaves it "
                                  f"({inv.reason}; a rational point where it does is in the witness)",
                           witness=witness, steps=tuple(steps))
        report.step(f"step {i}: pushing Δ_{i} forward", i)
        D_next = track.fields(i + 1)
        steps.append(grizzle_step(**step_data, involutive=inv, dim_next=len(D_next),
                                  section=track.section(i + 1), known={**known, "D_next": D_next}))
        if len(D_next) == n:
            return Verdict(True, f"{pb.name} is feedback linearizable: Δ_j + K involutive with constant "
                                 f"Δ_j ∩ K for j ≤ {i}, and D_{i + 1} = TX ({how}"
                                 f"{'; confirmed at the operating point' if op is not None else ''})",
                           steps=tuple(steps))
        if len(D_next) <= len(track.fields(i)):
            return Verdict(False, f"{pb.name} is not feedback linearizable: the sequence stops growing at "
                                  f"dim D_{i + 1} = {len(D_next)} < n = {n}",
                           witness=Witness("grizzle", "stops growing", step=i, dim=len(D_next)),
                           steps=tuple(steps))
    raise AssertionError("unreachable: the dimensions grow at every step")  # pragma: no cover


def _in_chart(Dpsi: sp.Matrix, cols, symbols) -> list[sp.Matrix]:
    """Fields d with Dψ·d = c for each chart column c (d = c when ψ is the identity)."""
    if not cols:
        return []
    if Dpsi == sp.eye(Dpsi.rows):
        return list(cols)
    sol = atoms.solve(Dpsi, sp.Matrix.hstack(*cols), symbols)
    return [sol[:, j] for j in range(sol.cols)]


def _push_forward(pb: Problem, Delta: Distribution):
    """A basis of ψ_*(F_*(Δ)) in the chart, and how it was made (no section, or a section)."""
    P = sp.Matrix(pb.Q).jacobian(sp.Matrix(pb.coords)) * Delta.matrix
    cols = _canonical_columns(P, pb.symbols)
    if not any(c.free_symbols & set(pb.coords) for c in cols):
        return cols, "constant in the chart on X × U: the same on every fibre, no section needed"
    return _push_with_section(pb, cols)


def _push_with_section(pb: Problem, cols):
    """Evaluate the pushed span through a section σ(y) = (x(y), u₀) of ψ∘F = Q, for two u₀."""
    x, u = pb.x, pb.u
    ys = sp.symbols(f"y1:{pb.n + 1}", real=True)
    target = sp.Matrix(pb.psi).subs(dict(zip(x, ys)), simultaneous=True)
    spans = []
    op = pb.op
    for u0 in (0, sp.Rational(1, 3)):
        eqs = list(sp.Matrix(pb.Q).subs({s: u0 for s in u}) - target)
        sols = sp.solve(eqs, list(x), dict=True)
        if not sols:
            raise UndecidedError(f"{pb.name}: the pushed span depends on the point and sympy finds no "
                                 f"section of F (u₀ = {u0}) to express it on X")
        sol = sols[0]
        if op is not None and len(sols) > 1:
            y_op = sp.Matrix(pb.Q).subs(op)
            sol = next((s for s in sols if all(abs(complex(sp.N(s[xi].subs(dict(zip(ys, y_op))))) - complex(op[xi]))
                                               < 1e-9 for xi in x)), sols[0])
        sigma = {**{xi: sol[xi] for xi in x}, **{s: u0 for s in u}}
        spans.append([c.subs(sigma, simultaneous=True).subs(dict(zip(ys, x))).applyfunc(sp.cancel) for c in cols])
    a, b = sp.Matrix.hstack(*spans[0]), sp.Matrix.hstack(*spans[1])
    syms = pb.x + pb.generic
    r = generic_rank(a, syms)
    if generic_rank(a.row_join(b), syms) != r or generic_rank(b, syms) != r:
        raise UndecidedError(f"{pb.name}: the pushed span depends on the section (u₀ = 0 vs 1/3): "
                             f"Δ + K is not projectable, which the involutivity check should have caught")
    return spans[0], "through a section σ(y) = (x(y), u₀), the same for u₀ = 0 and u₀ = 1/3"
