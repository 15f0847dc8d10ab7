"""The verdict of the pointwise path: the recursion over the chains, the check at the operating
point, and the witness of a failure."""

from __future__ import annotations

import random
from fractions import Fraction

import numpy as np
import sympy as sp

from .._sym import simplify_zero
from ..budget import Budget
from ..errors import UndecidedError
from ..verdict import Verdict, Witness
from ..pointwise.arith import ModPrime, OutsideDomain, Rationals, Reals, schwartz_zippel_bound
from .pointwise import (CHAINS, Chain, PointwiseRun, Programs, column_sizes, choose_arithmetic, generic_values,
                        newton_path, sympy_point)
from .problem import Problem
from .records import bracket_witness, grizzle_step
from .symbolic import SymbolicTrack

SECTION = ("pointwise: the 1-jet of D_(i+1) at the image of the chain point, through a section σ of F "
           "that solves ψ(F(σ(y))) = ψ(y) for the first n independent columns of DQ (the states when "
           "∂Q/∂x is invertible, else some inputs in place of dependent states) with the other "
           "coordinates held; Dσ = [A⁻¹; 0]·Dψ with A those columns of DQ; σ itself is never formed")

#: What a verdict decided in floating point says about its guarantee.
FLOAT_NO_BOUND = ("no probability bound is claimed: in floating point a rank is a comparison of "
                  "residuals with a tolerance")


def guarantee(A) -> str:
    """The guarantee of the decisions made so far in arithmetic ``A``, for a verdict's reason.

    Parameters
    ----------
    A : Arithmetic

    Returns
    -------
    str

    Examples
    --------
    >>> from fldisc.pointwise.arith import ModPrime, Reals
    >>> A = ModPrime()
    >>> guarantee(A)
    'exact: no decision rested on a value found zero'
    >>> x = A.random(random.Random(0))
    >>> A.is_zero(x - x)
    True
    >>> guarantee(A)
    'wrong with probability at most 9e-19 (Schwartz–Zippel, degree ≤ 2, 1 decisions)'
    >>> "no probability bound" in guarantee(Reals())
    True
    """
    if isinstance(A, ModPrime):
        bound, D, N = schwartz_zippel_bound(A.zero_heights)
        if N == 0:
            return "exact: no decision rested on a value found zero"
        return f"wrong with probability at most {bound:.1g} (Schwartz–Zippel, degree ≤ {D}, {N} decisions)"
    return FLOAT_NO_BOUND


class OperatingPoint:
    """Ranks of Δ_i, Δ_i + K and K at the operating point (x, u) = (at, u0), h generic.

    D_i(at) needs a point over ``at`` and D_(i−1) there, and so on: a backward chain of
    preimages (x_(j+1), u_(j+1)) with Q(x_(j+1), u_(j+1)) = ψ(x_j). At an equilibrium
    (Q(at, u0) = ψ(at) for every h) the chain stays at (at, u0) and the arithmetic is the test's
    own (exact for rational schemes); otherwise each preimage is found in floating point by
    least-norm Newton steps from (x_j, u_j) in both the state and the input: with u held at u0 a
    preimage need not exist (maglev: the current decays too fast for a generic h), and D_i does
    not depend on which preimage is used once the test's requirements hold."""

    def __init__(self, pb: Problem, progs: Programs):
        self.pb = pb
        op = pb.op
        at = [op[s] for s in pb.x]
        resid = (sp.Matrix(pb.Q).xreplace(op) - sp.Matrix(pb.psi).xreplace(dict(zip(pb.x, at))))
        self.equilibrium = all(simplify_zero(e) == 0 for e in resid)
        rational = all(v.is_Rational for v in op.values())
        if (self.equilibrium and rational) or isinstance(progs.A, Reals):
            self.progs = progs
        else:
            self.progs = Programs(pb, Reals())
        self.g = generic_values(pb, self.progs.A, random.Random(4242))
        self.u0 = [self._number(op[s]) for s in pb.u]
        self.points = [[self._number(v) for v in at] + self.u0]   # (x_j, u_j), j = 0, 1, …

    @property
    def where(self) -> str:
        return "(" + ", ".join(f"{s} = {v}" for s, v in self.pb.op.items()) + ")"

    def _number(self, v):
        A = self.progs.A
        if v.is_Rational:
            return A.number(Fraction(int(v.p), int(v.q)))
        return A.ctx.mpf(str(sp.N(v, A.dps + 10)))

    def _preimage(self, j: int):
        """(x_(j+1), u_(j+1)) with Q(x_(j+1), u_(j+1)) = ψ(x_j) (Newton from (x_j, u_j))."""
        pb, A = self.pb, self.progs.A
        if self.equilibrium:
            return self.points[0]
        target = A.array(self._psi(self.points[j][:pb.n])[0])

        def fun(z):
            vals, J, _ = self.progs.Q1(list(z), self.g)
            return vals, J, None

        try:
            return list(newton_path(A, fun, np.array(self.points[j], dtype=object), target))
        except OutsideDomain:
            raise UndecidedError(f"{pb.name}: no preimage of the operating point {self.where} under the scheme "
                                 f"was found (Newton's method did not converge); the ranks there cannot be "
                                 f"confirmed")

    def _psi(self, x):
        A = self.progs.A
        if self.progs.identity:
            return list(x), A.eye(self.pb.n)
        vals, J, _ = self.progs.psi1(list(x), self.g)
        return vals, A.array(J)

    def _D(self, i: int, j: int):
        """The values of D_i at x_j (columns), from D_(i−1) at x_(j+1)."""
        pb, A = self.pb, self.progs.A
        n = pb.n
        if i == 0:
            return A.zeros(n, 0)
        while len(self.points) <= j + 1:
            self.points.append(self._preimage(len(self.points) - 1))
        prev = self._D(i - 1, j + 1)
        _, J, _ = self.progs.Q1(list(self.points[j + 1]), self.g)
        Q1, Delta = A.array(J), self._delta(prev)
        W = Q1 @ Delta
        cols = A.independent_columns(W, column_sizes(A, Q1, Delta))
        _, G = self._psi(self.points[j][:n])
        return A.solve(G, W[:, cols]) if cols else A.zeros(n, 0)

    def _delta(self, D):
        pb, A = self.pb, self.progs.A
        n, m = pb.n, pb.m
        out = A.zeros(n + m, m + D.shape[1])
        for k in range(m):
            out[n + k, k] = A.number(1)
        out[:n, m:] = D
        return out

    def ranks(self, i: int) -> tuple[int, int, int]:
        A = self.progs.A
        n = self.pb.n
        try:
            Delta = self._delta(self._D(i, 0))
            _, J, _ = self.progs.Q1(list(self.points[0]), self.g)
        except OutsideDomain as exc:
            raise UndecidedError(f"{self.pb.name}: the scheme is not defined at the operating point "
                                 f"{self.where} ({exc})")
        Q1 = A.array(J)
        piv = A.independent_columns(Q1)
        dim_K = Q1.shape[1] - len(piv)
        free = [k for k in range(Q1.shape[1]) if k not in piv]
        K = A.zeros(Q1.shape[1], len(free))
        if free:
            top = A.solve(Q1[:, piv], Q1[:, free]) if len(piv) == n else None
            for c, f in enumerate(free):
                K[f, c] = A.number(1)
                if top is not None:
                    for r, pr in enumerate(piv):
                        K[pr, c] = -top[r, c]
        r_delta = len(A.independent_columns(Delta, "columns"))
        r_sum = len(A.independent_columns(np.concatenate([Delta, K], axis=1), "columns"))
        return r_delta, r_sum, dim_K


def _witness_point(pb: Problem, i: int, pair: tuple, chain_point, A):
    """(point, value, how) for a bracket that leaves Δ_i + K: a rational point when the scheme is
    rational and the chain's numbers stay small, else a floating-point one."""
    candidates = []
    if isinstance(A, ModPrime):
        candidates = [Rationals(), Reals()]
    elif chain_point is not None:
        return chain_point
    for arith in candidates:
        progs = Programs(pb, arith)
        for t in range(6):
            chain = Chain(pb, progs, 7919 + t)
            try:
                for j in range(i):
                    chain.step(j)
                res = chain.step(i)
            except (OutsideDomain, OverflowError):
                continue
            if res.failing is not None and res.failing[:2] == pair:
                return (sympy_point(arith, res.point), sp.Matrix([arith.to_sympy(v) for v in res.failing[2]]),
                        arith.description)
    return None, None, "no real point found (the decision was made in the prime field)"


def _bracket_certificate(A, dims, i: int) -> str:
    """What a failing bracket at the chain point certifies. In exact arithmetic the bracket is
    independent of the basis of Δ_i + K there; if that basis has dim Δ_i + dim K fields, the
    most Δ_i + K can have anywhere, the rank of [Δ_i + K, bracket] at the point exceeds
    every generic dimension of Δ_i + K, so the bracket leaves it generically: an exact
    certificate of this step's failure, given Δ_i from the earlier steps (whose zero decisions
    carry the bound)."""
    if not isinstance(A, ModPrime):
        return FLOAT_NO_BOUND
    dim_Delta, dim_sum, dim_K = dims
    if dim_sum == dim_Delta + dim_K:
        return (f"exact certificate: at the chain point Δ_{i} + K has its largest possible dimension "
                f"dim Δ_{i} + m = {dim_sum} and the bracket is independent of it; Δ_{i} itself rests on "
                f"the earlier steps, {guarantee(A)}")
    return (f"the bracket is independent of Δ_{i} + K at the chain point, whose dimension "
            f"{dim_sum} < dim Δ_{i} + m = {dim_Delta + dim_K} is a generic rank: {guarantee(A)}")


def pointwise_test(pb: Problem, progress=None, chains: int = CHAINS, seed: int = 0,
                   timeout=None) -> Verdict:
    """Grizzle's test decided along chains of random points (see :mod:`fldisc.grizzle.pointwise`).

    Parameters
    ----------
    pb : Problem
        From :func:`~fldisc.grizzle.problem.prepare`.
    progress : None, True, callable or Budget
        See :class:`fldisc.budget.Budget`.
    timeout : float, optional
        Seconds allowed (TimeLimitError names the step reached).
    chains : int
        Independent chains of random points (default 2).
    seed : int
        The seed of the first chain (the others follow from it): the verdict is reproducible.

    Returns
    -------
    Verdict
        As :func:`~fldisc.grizzle.grizzle_test` describes.

    Raises
    ------
    UndecidedError
        No chain of points stays in the domain of the scheme, or the chains disagree on a rank.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> from fldisc.grizzle.problem import prepare
    >>> ex = fd.examples.unicycle()
    >>> v = pointwise_test(prepare(ex.scheme("euler", sp.Symbol("h", positive=True))))
    >>> bool(v), [s.dim_next for s in v.steps], "60-digit floating point" in v.reason
    (True, [2, 4], True)
    """
    n = pb.n
    with Budget(f"grizzle_test {pb.name}", progress, timeout, total=n + 1) as report:
        report.step("compiling the jets of the scheme", 0)
        A = choose_arithmetic(pb)
        progs = Programs(pb, A)
        run = PointwiseRun(pb, progs, chains, seed)
        track = SymbolicTrack(pb)
        opcheck = OperatingPoint(pb, progs) if pb.op is not None else None
        how = f"pointwise path: {A.description}; {chains} independent chains of points, generic ranks kept"
        steps = []
        dim_prev = 0
        for i in range(n + 1):
            report.step(f"step {i}: Δ_{i} + K at the chain points", i)
            res, keep = run.step(i)
            if i == 0 and res.rank_DF < n:
                return Verdict(False, f"{pb.name}: F is not a submersion (generic rank DF = {res.rank_DF} < n = {n}); "
                                      f"a feedback-linearizable system is one (rank[A B] = n for a controllable "
                                      f"pair), so it is not feedback linearizable ({how}; {guarantee(A)})",
                               witness=Witness("grizzle", "rank DF", dim=res.rank_DF))
            dim_Delta, dim_sum, dim_K = res.dims
            labels = tuple(f"∂/∂{s}" for s in pb.u) + tuple(f"D{i},{j + 1}" for j in range(dim_prev))
            S_labels = labels + tuple(f"K{j + 1}" for j in range(dim_K))
            point = sympy_point(A, res.point) if not isinstance(A, ModPrime) else dict(res.point)
            data = dict(i=i, labels=labels, dim=dim_Delta, dim_sum=dim_sum,
                        dim_intersection=dim_Delta + dim_K - dim_sum, point=point, track=track)
            if opcheck is not None:
                r_op = opcheck.ranks(i)
                for name, r, r0 in zip(("Δ", "Δ + K", "K"), (dim_Delta, dim_sum, dim_K), r_op):
                    if r0 != r:
                        steps.append(grizzle_step(**data))
                        return Verdict(False, f"{pb.name}: at step {i}, {name} has rank {r0} at the operating "
                                              f"point {opcheck.where} instead of its generic rank {r}: the dimension of "
                                              f"Δ_{i} ∩ K is not constant there ({how}; {guarantee(A)})",
                                       witness=Witness("grizzle", "rank drop", step=i, point=pb.op, dim=r0),
                                       steps=tuple(steps))
            if res.failing is not None:
                ca, cb, _ = res.failing
                fields = (S_labels[ca], S_labels[cb])
                chain_pt = None
                if isinstance(A, Reals):
                    chain_pt = (point, sp.Matrix([A.to_sympy(v) for v in res.failing[2]]), A.description)
                report.step(f"step {i}: a real point for the witness", i)
                wpoint, value, wdesc = _witness_point(pb, i, (ca, cb), chain_pt, A)
                a_pos, b_pos = res.basis.index(ca), res.basis.index(cb)
                exact = _bracket_certificate(A, res.dims, i)
                inv = Verdict(False, f"[X{a_pos}, X{b_pos}] is not in the distribution ({how}; {exact})")
                steps.append(grizzle_step(**data, involutive=inv))
                witness = bracket_witness(i, fields, wpoint, value, wdesc,
                                          lambda key, i=i, ca=ca, cb=cb: track.bracket_part(i, ca, cb, key),
                                          columns=(ca, cb))
                return Verdict(False, f"{pb.name} is not feedback linearizable: at step {i}, Δ_{i} + K is not "
                                      f"involutive: [{fields[0]}, {fields[1]}] leaves it ({how}; a point where it "
                                      f"does is in the witness; {exact})", witness=witness, steps=tuple(steps))
            r = len(res.basis)
            inv = Verdict(True, f"all {r * (r - 1) // 2} brackets of a basis of {r} fields lie in Δ_{i} + K at "
                                f"the chain points ({how})")
            steps.append(grizzle_step(**data, involutive=inv, dim_next=res.dim_next, section=SECTION))
            if res.dim_next == n:
                return Verdict(True, f"{pb.name} is feedback linearizable: Δ_j + K involutive with constant "
                                     f"Δ_j ∩ K for j ≤ {i}, and D_{i + 1} = TX ({how}"
                                     f"{'; confirmed at the operating point' if opcheck is not None else ''}; {guarantee(A)})",
                               steps=tuple(steps))
            if res.dim_next <= dim_prev:
                return Verdict(False, f"{pb.name} is not feedback linearizable: the sequence stops growing at "
                                      f"dim D_{i + 1} = {res.dim_next} < n = {n} ({how}; {guarantee(A)})",
                               witness=Witness("grizzle", "stops growing", step=i, dim=res.dim_next),
                               steps=tuple(steps))
            dim_prev = res.dim_next
        raise AssertionError("unreachable: the dimensions grow at every step")  # pragma: no cover
