"""Grizzle's test decided at points: the default path (``method="pointwise"``).

Every requirement of the recursion is a statement about values and *first* derivatives of the
spanning fields at a point: ranks need values, and whether [a, b] lies in Δ_i + K needs a, b and
their derivatives. The first derivatives of D_(i+1) at y = F(p) follow from those of Δ_i at p and
the second derivatives of F at p, through a section σ of F through p: it solves F(σ(y')) = y' for
the first n independent columns of DF at p (the states when ∂F/∂x is invertible; some inputs in
place of dependent states otherwise, as for the augmented AB2 scheme, whose state block is
singular) with the other coordinates held, so Dσ = [A⁻¹; 0] with A those columns of DF — the
section itself is never formed. First-order jets
therefore propagate along a *chain* of points, chosen forwards so that no equation has to be
solved: a random point p_0 = (x_0, u_0), then x_1 = F(p_0) with a random input u_1, and so on
(for a scheme in a chart, ψ(x_(i+1)) = Q(p_i) is solved by Newton's method). The image of a
random point is not a uniform random point; what is random is the tuple ω of values drawn along
the chain (p_0, the inputs u_1, u_2, …, h and the generic parameters), and every quantity at
step i is a rational function of ω. Because F is a submersion, ω ↦ p_i is dominant, so a
function that is not identically zero in p_i is not identically zero in ω either, and the
Schwartz–Zippel lemma applies to it as a function of ω, whose degree grows along the chain. In
the prime field the code tracks a bound on that degree for every value and states the union
bound over its zero decisions in the verdict (:func:`~fldisc.pointwise.arith.schwartz_zippel_bound`).

At step i, with p = p_i, Q's jets (value, Jacobian DQ, Hessian) at p, and the 1-jet (V, dV) of a
basis of D_i at x_i:

- K: the rref nullspace basis of DQ (pivots P, free columns f): v_P = −A⁻¹ DQ_f with A = DQ_P;
  its derivative ∂_j v_P = −A⁻¹ (∂_j DQ) v;
- Δ_i = [∂_u, (V; 0)] and S_i = Δ_i + K; dimensions are ranks at p (greedy basis, in order);
- involutivity: for basis fields a, b of S_i, [a, b](p) = (∂b)a − (∂a)b must lie in S_i(p);
- push-forward: W = DQ·Δ_i, its canonical basis C = W_s (W_s[R, :])⁻¹ (R the pivot rows: the
  reduced row-echelon basis the symbolic path also uses), ∂C = (∂W_s − C ∂W_s[R, :]) (W_s[R, :])⁻¹;
- D_(i+1) at y with ψ(y) = Q(p): V' = Dψ(y)⁻¹ C and ∂V' = Dψ(y)⁻¹ (∂C·Dσ − ∂(Dψ)·V'), with the
  section's derivative Dσ = [A⁻¹; 0]·Dψ(y), A the pivot columns P of DQ and the zero rows on the
  free columns (not (∂Q/∂x)⁻¹, which need not exist: for the augmented AB2 scheme P holds
  inputs).

The bases are the ones the symbolic path builds, so the records and the witness name the same
fields. The dimensions and the first failing bracket are the generic ones unless a value that
is not identically zero vanishes at the chain's points (the bound above); two independent chains
are run and the generic (largest) ranks kept. Exact modular arithmetic is
used when the scheme is explicit and rational, else mpmath floating point (see
:mod:`fldisc.pointwise.arith`). The approach — generic ranks by exact evaluation at random points
of a rational map, justified by Schwartz–Zippel — is the one of the probabilistic algorithms for
accessibility and linearizability tests in computer algebra :cite:`schwartz1980fast,zippel1979probabilistic`;
the recursion is Grizzle's :cite:`grizzle1986feedback` as the paper's appendix applies it.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..errors import UndecidedError
from ..pointwise.arith import Arithmetic, ModPrime, OutsideDomain, Rationals, Reals
from ..pointwise.jets import JetProgram, is_rational_program
from ..pointwise.tracked import ModPrimeArrays
from .problem import Problem

#: Independent chains of random points per test.
CHAINS = 2
#: Fresh starts a chain may take when it leaves the domain of the scheme.
RESTARTS = 40


class Programs:
    """The compiled jets of Q (order 2), of ψ (order 2 for the derivative of Dψ, order 1 for
    Newton) in one arithmetic."""

    def __init__(self, pb: Problem, arithmetic: Arithmetic):
        self.A = arithmetic
        self.Q = JetProgram(list(pb.Q), pb.coords, pb.generic, arithmetic, 2, "Q")
        self.identity = pb.psi_is_identity
        if not self.identity:
            self.psi = JetProgram(list(pb.psi), pb.x, pb.generic, arithmetic, 2, "psi")
            self.psi1 = JetProgram(list(pb.psi), pb.x, pb.generic, arithmetic, 1, "psi1")
        self.Q1 = JetProgram(list(pb.Q), pb.coords, pb.generic, arithmetic, 1, "Q1")


def choose_arithmetic(pb: Problem) -> Arithmetic:
    if pb.psi_is_identity and is_rational_program(list(pb.Q), pb.symbols):
        return ModPrimeArrays()
    return Reals()


@dataclass
class PointStep:
    """What one chain found at one step."""

    rank_DF: int
    dims: tuple = ()          # (dim Δ, dim Δ + K, dim K)
    basis: tuple = ()         # greedy basis of S = Δ + K (column indices)
    failing: tuple | None = None  # (column a, column b, bracket value)
    dim_next: int = 0
    point: dict | None = None


def generic_values(pb: Problem, A: Arithmetic, rng: random.Random, shrink: float = 1.0) -> list:
    """Random values of the generic symbols (h, then the parameters left symbolic) in ``A``: h
    small (in floating point so that Newton's method for ψ⁻¹ converges, in rationals so that a
    witness point reads well), the others random, positive where assumed or in floating point."""
    out = []
    for s in pb.generic:
        if s == pb.dsys.h and isinstance(A, Reals):
            out.append(A.ctx.mpf(rng.uniform(0.05, 0.3) * shrink))
        elif s == pb.dsys.h and isinstance(A, Rationals):
            out.append(Fraction(rng.randint(1, 30), 100))
        else:
            out.append(A.random(rng, positive=bool(s.is_positive) or isinstance(A, Reals)))
    return out


class Chain:
    """One chain of random points p_0, p_1, … with its samples of h and the parameters."""

    #: In floating point, a chain whose coordinates or fields grow beyond these sizes is restarted
    #: (a polynomial vector field can blow up along the chain; precision would be lost).
    MAX_COORD, MAX_FIELD = 1e4, 1e10

    def __init__(self, pb: Problem, progs: Programs, seed: int, shrink: float = 1.0):
        self.pb, self.progs, self.A = pb, progs, progs.A
        self.seed = seed
        self.shrink = shrink
        self.rng = random.Random(seed)
        op = pb.op or {}
        self.g = generic_values(pb, self.A, self.rng, shrink)
        self.p = [self._sample(s, op.get(s)) for s in pb.coords]
        n = pb.n
        self.V = self.A.zeros(n, 0)
        self.dV = self.A.zeros(n, 0, n)
        #: in floating point, the size of the terms dV was formed from (see :meth:`_sizes`)
        self.dV_size = self.A.number(0) if isinstance(self.A, Reals) else None

    def _sample(self, s, center):
        A = self.A
        if isinstance(A, Reals):
            v = A.random(self.rng, positive=bool(s.is_positive or s.is_nonnegative),
                         center=None if center is None else float(center))
            if center is None:
                v = v * self.shrink
            if s.is_positive and v <= 0:
                v = -v
            return v
        return A.random(self.rng, positive=bool(s.is_positive))

    def point_dict(self) -> dict:
        pb = self.pb
        return dict(zip(pb.coords + pb.generic, list(self.p) + list(self.g)))

    def step(self, i: int) -> PointStep:
        """Decide step i at p_i and move to p_(i+1); OutsideDomain when the point is unusable."""
        pb, A = self.pb, self.A
        n, m, N = pb.n, pb.m, pb.n + pb.m
        vals, J, H = self.progs.Q(self.p, self.g)
        Q0, Q1, Q2 = A.array(vals), A.array(J), A.array(H)
        piv = A.independent_columns(Q1)
        if len(piv) < n:
            return PointStep(rank_DF=len(piv), point=self.point_dict())
        free = [k for k in range(N) if k not in piv]
        Apiv = Q1[:, piv]
        # the kernel K (rref nullspace basis) and its derivative
        Ainv = A.solve(Apiv, A.eye(n))
        K = A.zeros(N, len(free))
        top = Ainv @ Q1[:, free]
        for c, f in enumerate(free):
            K[f, c] = A.number(1)
            for r, pr in enumerate(piv):
                K[pr, c] = -top[r, c]
        dK = A.zeros(N, len(free), N)
        block = Ainv @ (Q2.transpose(2, 0, 1) @ K)       # block[j] = A⁻¹ (∂_j DQ) K
        dK[piv] = -block.transpose(1, 2, 0)
        # Δ_i = [∂_u, (V; 0)] with its derivative
        d = self.V.shape[1]
        Delta = A.zeros(N, m + d)
        dDelta = A.zeros(N, m + d, N)
        for j in range(m):
            Delta[n + j, j] = A.number(1)
        Delta[:n, m:] = self.V
        dDelta[:n, m:, :n] = self.dV
        S = np.concatenate([Delta, K], axis=1)
        dS = np.concatenate([dDelta, dK], axis=1)
        dims = (len(A.independent_columns(Delta, "columns")), None, len(free))
        basis = A.independent_columns(S, "columns")
        dims = (dims[0], len(basis), dims[2])
        out = PointStep(rank_DF=len(piv), dims=dims, basis=tuple(basis), point=self.point_dict())
        size = self._sizes(Q1, Q2, Ainv, K)
        scale = (max(size["dK"], self.dV_size, A.norm(dS.ravel()))
                 * max(A.norm(S[:, c]) for c in range(S.shape[1])) if size else None)
        out.failing = self._first_failing_bracket(S, dS, basis, m, d, scale)
        if out.failing is not None:
            return out
        # push forward: W = DQ Δ and its canonical basis C with derivative
        W = Q1 @ Delta
        ref = column_sizes(A, Q1, Delta)
        R = A.independent_rows(W, ref)
        sel = A.independent_columns(W, ref)
        out.dim_next = len(R)
        if len(R) != len(sel):
            raise OutsideDomain("the row and column ranks of DQ·Δ differ at this point (precision)")
        if len(R) == n or len(R) <= d:
            return out
        Ws = W[:, sel]
        M = A.solve(Ws[R, :], A.eye(len(R)))
        C = Ws @ M
        # ∂W_s = D²Q[·, Δ_s] + DQ ∂Δ_s, using the structure of Δ (unit vectors ∂_u, then (V; 0))
        dWs = A.zeros(n, len(sel), N)
        Q2x = Q2[:, :n, :].transpose(2, 0, 1)             # Q2x[j] = ∂_j of DQ's state block
        for k, c in enumerate(sel):
            if c < m:
                dWs[:, k, :] = Q2[:, n + c, :]
                continue
            cols = (Q2x @ self.V[:, c - m]).T                # (∂_j DQ_x) v, for every j
            dWs[:, k, :n] = cols[:, :n] + Q1[:, :n] @ self.dV[:, c - m, :]
            dWs[:, k, n:] = cols[:, n:]
        X = dWs.transpose(2, 0, 1)                           # X[j] = ∂_j W_s
        dC = ((X - C @ X[:, R, :]) @ M).transpose(1, 2, 0)
        # the next point y (ψ(y) = Q(p)) and D_(i+1) there
        y, G, G2 = self._next_state(Q0)
        Rinv = A.zeros(N, n)
        Rinv[piv, :] = Ainv
        Dsig = Rinv @ G
        Ginv = A.eye(n) if self.progs.identity else A.solve(G, A.eye(n))
        V = Ginv @ C
        rhs = dC @ Dsig - (G2.transpose(2, 0, 1) @ V).transpose(1, 2, 0)
        dV = (Ginv @ rhs.transpose(2, 0, 1)).transpose(1, 2, 0)
        if size:
            size["V"], size["C"], size["M"] = A.norm(self.V.ravel()), A.norm(C.ravel()), A.norm(M.ravel())
            self.dV_size = self._next_dV_size(size, Dsig, Ginv, G2)
        if isinstance(A, Reals) and (max(abs(e) for e in y) > self.MAX_COORD
                                     or max(abs(e) for e in dV.ravel()) > self.MAX_FIELD
                                     or max(abs(e) for e in V.ravel()) > self.MAX_FIELD):
            raise OutsideDomain("the chain of points grew too large (a polynomial field blows up)")
        self.V, self.dV = V, dV
        u_op = [(pb.op or {}).get(s) for s in pb.u]
        self.p = list(y) + [self._sample(s, c) for s, c in zip(pb.u, u_op)]
        return out

    def _sizes(self, Q1, Q2, Ainv, K) -> dict | None:
        """In floating point, the sizes (Frobenius norms) of the terms the derivatives of the
        fields are formed from, or None in exact arithmetic. A derivative that vanishes
        identically is computed as rounding noise of its terms, not as 0 — for a kernel field
        that does not depend on u, ∂_u K = −A⁻¹ (∂_u DQ) K cancels to about 10⁻⁶⁰·‖A⁻¹‖‖D²Q‖‖K‖ —
        so its own norm is no scale for deciding that a bracket formed from it is rounding
        noise: the sizes of the terms are. ``"dK"`` bounds the terms of dK."""
        A = self.A
        if not isinstance(A, Reals):
            return None
        q1, q2 = A.norm(Q1.ravel()), A.norm(Q2.ravel())
        return dict(Q1=q1, Q2=q2, dK=A.norm(Ainv.ravel()) * q2 * A.norm(K.ravel()))

    def _next_dV_size(self, size: dict, Dsig, Ginv, G2):
        """The size of the terms of dV at the next point: the bounds of :meth:`_sizes` carried
        through ∂W_s = D²Q[·, Δ_s] + DQ ∂Δ_s, ∂C = (∂W_s − C ∂W_s[R, :]) (W_s[R, :])⁻¹ and
        ∂V' = Dψ⁻¹ (∂C·Dσ − ∂(Dψ)·V') (submultiplicative norms, so each is an upper bound)."""
        A = self.A
        g = A.norm(Ginv.ravel())
        dW = size["Q2"] * (size["V"] + A.ctx.sqrt(self.pb.m)) + size["Q1"] * self.dV_size
        dC = dW * (1 + size["C"]) * size["M"]
        return g * (dC * A.norm(Dsig.ravel()) + A.norm(G2.ravel()) * g * size["C"])

    def _first_failing_bracket(self, S, dS, basis, m: int, d: int, scale=None):
        """The first pair of basis fields (in order) whose bracket leaves span S, or None. The
        columns of S are m unit vectors ∂_u (zero derivative), d fields (V; 0) with x-derivatives
        only, then the kernel fields; the products skip the structural zeros. The brackets of
        all pairs are formed at once, and tested in order. ``scale`` (floating point) is the size
        of a bracket's terms at this step, ‖terms of dS‖·max‖S_c‖: a bracket below ``tol`` times
        it is rounding noise, a genuine one is far above it."""
        A = self.A
        n = S.shape[0] - m
        B = S[:, basis]
        pairs = [(basis[a], basis[b]) for a in range(len(basis)) for b in range(a + 1, len(basis))]
        if not pairs:
            return None
        full = dS @ S                                        # full[:, cb, ca] = D(field cb)·(field ca)
        states = dS[:, :, :n] @ S[:n, :]
        zero = A.zeros(S.shape[0])

        def along(cb, ca):  # D(field cb)·(field ca)
            if cb < m:
                return zero
            if ca < m:
                return dS[:, cb, n + ca]
            return states[:, cb, ca] if ca < m + d else full[:, cb, ca]

        brackets = np.stack([along(cb, ca) - along(ca, cb) for ca, cb in pairs], axis=1)
        first = A.first_outside(B, brackets, scale=scale)
        return None if first is None else (*pairs[first], brackets[:, first])

    def _next_state(self, Q0):
        """y with ψ(y) = Q0 (y = Q0 for the identity chart), with Dψ(y) and its derivative."""
        A, pb = self.A, self.pb
        n = pb.n
        if self.progs.identity:
            return list(Q0), A.eye(n), A.zeros(n, n, n)
        if not isinstance(A, Reals):  # pragma: no cover - exact arithmetic is only used for ψ = id
            raise OutsideDomain("a chart needs Newton's method, which exact arithmetic does not have")
        y = newton_path(A, lambda z: self.progs.psi1(list(z), self.g), np.array(self.p[:n], dtype=object), Q0)
        vals, J, H = self.progs.psi(list(y), self.g)
        return list(y), A.array(J), A.array(H)


def column_sizes(A: Arithmetic, Q1, Delta):
    """Reference sizes of the columns of DQ·Δ (‖DQ‖·‖Δ_c‖): a pushed column that cancels to
    rounding noise — a field of Δ in the kernel — counts as zero. None in exact arithmetic."""
    if not isinstance(A, Reals):
        return None
    q = A.norm(Q1.ravel())
    return [q * A.norm(Delta[:, c]) for c in range(Delta.shape[1])]


def newton_path(A: Reals, fun, start, target, pieces: int = 4):
    """y with fun(y)[0] = target, following the branch through ``start``: Newton's method along
    the homotopy fun(y) = fun(start) + t (target − fun(start)), t = 1/pieces, 2/pieces, …, 1
    (halving a piece where Newton fails), so that the solution is the one that moves continuously
    from ``start`` — for a scheme in a chart, the x_(k+1) that tends to x_k as h → 0."""
    ctx = A.ctx
    y = np.array(start, dtype=object)
    f0 = A.array(fun(y)[0])
    t, dt = ctx.mpf(0), ctx.mpf(1) / pieces
    loose = ctx.mpf(10) ** -12
    while t < 1:
        t_next = min(t + dt, ctx.mpf(1))
        goal = f0 + (A.array(target) - f0) * t_next
        z = _newton(A, fun, y, goal, loose if t_next < 1 else None)
        if z is None:
            dt /= 2
            if dt < ctx.mpf(1) / 256:
                raise OutsideDomain("Newton's method for ψ(y) = Q(p) did not converge along the path")
            continue
        y, t = z, t_next
    return y


def _newton(A: Reals, fun, y, goal, tol=None, iterations: int = 40):
    ctx = A.ctx
    tol = ctx.mpf(10) ** (-(A.dps - 8)) if tol is None else tol
    for _ in range(iterations):
        vals, J, _ = fun(y)
        J, r = A.array(J), (A.array(vals) - goal).reshape(-1, 1)
        try:
            if J.shape[0] == J.shape[1]:
                step = A.solve(J, r)[:, 0]
            else:       # more unknowns than equations: the least-norm step Jᵀ(JJᵀ)⁻¹r
                step = (J.T @ A.solve(J @ J.T, r))[:, 0]
        except OutsideDomain:
            return None
        y = y - step
        if max(abs(e) for e in step) <= tol * (1 + max(abs(e) for e in y)):
            return y
    return None


def _combine(results: list[PointStep]) -> tuple[PointStep, list[int]]:
    """The generic outcome of one step over the chains, and the chains that agree with it.

    Ranks are lower semicontinuous, so the generic ones are the largest; the generic greedy basis
    is the lexicographically first; a bracket that leaves S at a chain point of generic rank
    leaves it generically, and the first such pair over the chains is the generic first pair.
    """
    key = max(results, key=lambda r: (r.rank_DF, r.dims))
    keep = [k for k, r in enumerate(results) if (r.rank_DF, r.dims) == (key.rank_DF, key.dims)]
    for k, r in enumerate(results):
        if k not in keep and any(a > b for a, b in zip((r.rank_DF,) + r.dims, (key.rank_DF,) + key.dims)):
            raise UndecidedError("the chains of random points disagree on the dimensions (a rank decision "
                                 "is numerically unstable here); use method='symbolic'")
    first_basis = min(results[k].basis for k in keep)
    keep = [k for k in keep if results[k].basis == first_basis]
    fails = [(results[k].failing[:2], k) for k in keep if results[k].failing is not None]
    if fails:
        pair, k = min(fails)
        return results[k], [k]
    dim_next = max(results[k].dim_next for k in keep)
    keep = [k for k in keep if results[k].dim_next == dim_next]
    return results[keep[0]], keep


class PointwiseRun:
    """Runs the chains in lockstep, restarting a chain that leaves the domain."""

    def __init__(self, pb: Problem, progs: Programs, chains: int = CHAINS, seed: int = 0):
        self.pb, self.progs = pb, progs
        self.seeds = [seed + 1000 * k for k in range(chains)]
        self.restarts = -chains  # the first start of each chain is not a restart
        self.chains = [self._fresh(k) for k in range(chains)]
        self.history: list[list[PointStep]] = [[] for _ in range(chains)]

    def _fresh(self, k: int, upto: int = 0) -> Chain:
        """A chain that has done steps 0 … upto − 1 (replayed after a restart)."""
        last = None
        for attempt in range(RESTARTS):
            self.seeds[k] += 1
            self.restarts += 1
            chain = Chain(self.pb, self.progs, self.seeds[k], shrink=0.85 ** min(max(self.restarts, 0), 20))
            try:
                hist = [chain.step(j) for j in range(upto)]
            except OutsideDomain as exc:
                last = exc
                continue
            if upto:
                self.history[k] = hist
            return chain
        raise UndecidedError(f"{self.pb.name}: no chain of random points stays in the domain of the scheme "
                             f"({last}); give an operating point `at` inside the domain") from None

    def step(self, i: int) -> tuple[PointStep, list[int]]:
        """Step i on every chain; the generic outcome, and the chains that agree with it. A chain
        whose point was special (lower ranks) is replaced by a fresh one for the next steps."""
        results = []
        for k in range(len(self.chains)):
            for attempt in range(RESTARTS):
                try:
                    res = self.chains[k].step(i)
                    break
                except OutsideDomain:
                    self.chains[k] = self._fresh(k, upto=i)
            else:
                raise UndecidedError(f"{self.pb.name}: the chains of random points keep leaving the domain "
                                     f"at step {i}")
            self.history[k].append(res)
            results.append(res)
        res, keep = _combine(results)
        if res.failing is None and res.dim_next not in (self.pb.n,):
            for k in range(len(self.chains)):
                if k not in keep:
                    self.chains[k] = self._fresh(k, upto=i + 1)
        return res, keep


def sympy_point(A: Arithmetic, point: dict) -> dict:
    return {s: A.to_sympy(v) for s, v in point.items()}
