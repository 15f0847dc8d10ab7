"""Static feedback linearization in continuous time (paper: ``def: static FL``, the dynamic
feedback linearization definition and Example 1).

- :func:`static_fl_test`: the Jakubczyk–Respondek / Hunt–Su–Meyer conditions on the
  distributions G_i = span{ad_f^j g_k : 0 ≤ j ≤ i, 1 ≤ k ≤ m}.
- :func:`linearize_by_outputs`: from linearizing outputs y_1..y_m with vector relative degree
  (r_1, …, r_m), Σ r_j = n, build z = Φ(x) = (y_j, L_f y_j, …, L_f^{r_j−1} y_j)_j and the feedback
  u = α(x) + β(x)v, α = −Γ⁻¹ (L_f^{r_j} y_j)_j, β = Γ⁻¹, with Γ = [L_{g_k} L_f^{r_j−1} y_j] the
  decoupling matrix, so that DΦ(f + g(α + βv)) = AΦ + Bv with (A, B) in Brunovsky form.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property, lru_cache

import numpy as np
import sympy as sp

from ._sym import (GENERIC_POINTS, as_matrix, check_symbols, generic_rank, residual_is_zero,
                   as_point)
from .errors import (ConvergenceError, DimensionError, RelativeDegreeError, SingularDecouplingError,
                     SingularPointError)
from .geometry import Distribution, ad, jacobian, lie_derivative
from .numeric import compile_matrix
from .systems import ControlAffineSystem
from .verdict import Verdict


def static_fl_test(system: ControlAffineSystem, at=None) -> Verdict:
    """Whether ``system`` is locally static feedback linearizable (generically, or near ``at``).

    Conditions (Jakubczyk & Respondek 1980; Hunt, Su & Meyer 1983): each G_i has constant rank,
    G_{n−1} has rank n, and G_i is involutive for i ≤ n − 2. Ranks are generic ranks; with ``at``
    (a point of ℝⁿ) the rank of every G_i is also required to equal its generic rank there, which
    makes the ranks constant near ``at``. ``steps`` holds, for each i, the fields spanning G_i,
    its rank and the involutivity verdict; a failure's witness is the first bracket that leaves
    its G_i.
    """
    x, n = system.x, system.n
    point = None if at is None else as_point(x, at)
    where = "generically" if point is None else f"near {tuple(point.values())}"
    last = [system.g_column(k) for k in range(system.m)]  # ad_f^i g_k, updated in place
    fields = list(last)
    steps = []
    for i in range(n):
        if i > 0:
            last = [sp.ImmutableMatrix(ad(system.f, g, x)) for g in last]
            fields += last
        G = Distribution(fields, x, system.params)
        rank = G.rank()
        step = {"i": i, "fields": tuple(fields), "rank": rank}
        steps.append(step)
        if point is not None and G.rank_at(point) != rank:
            return Verdict(False, f"G_{i} has generic rank {rank} but rank {G.rank_at(point)} at "
                                  f"{tuple(point.values())}: its rank is not constant there",
                           witness=("rank drop", i, point), steps=tuple(steps))
        if i <= n - 2:
            inv = G.is_involutive()
            step["involutive"] = inv
            if not inv:
                w = inv.witness
                return Verdict(False, f"G_{i} is not involutive: the bracket of two of its fields "
                                      f"leaves it (generic rank, {GENERIC_POINTS} random rational points)",
                               witness={"i": i, "a": w.a, "b": w.b, "bracket": w.bracket},
                               steps=tuple(steps))
    if steps[-1]["rank"] < n:
        return Verdict(False, f"G_{n - 1} has rank {steps[-1]['rank']} < n = {n}: not controllable "
                              f"in the sense of the test", witness=("rank", n - 1), steps=tuple(steps))
    return Verdict(True, f"G_0..G_{n - 2} involutive, G_{n - 1} of rank {n} ({where}; generic ranks "
                         f"at {GENERIC_POINTS} random rational points)", steps=tuple(steps))


def brunovsky(degrees: Sequence[int]) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(A, B) of the Brunovsky form with chains of the given lengths, in the order of Φ."""
    n, m = sum(degrees), len(degrees)
    A, B = sp.zeros(n, n), sp.zeros(n, m)
    row = 0
    for j, r in enumerate(degrees):
        for k in range(r - 1):
            A[row + k, row + k + 1] = 1
        B[row + r - 1, j] = 1
        row += r
    return sp.ImmutableMatrix(A), sp.ImmutableMatrix(B)


def _factor_key(expr):
    """Normalise an expression up to a constant factor and sign, for de-duplication."""
    e = sp.factor(expr)
    _, terms = e.as_coeff_Mul()
    return sp.expand(terms), terms


class Linearization:
    """z = Φ(x) and u = α(x) + β(x)v that turn ``system`` into dz/dt = Az + Bv.

    Built by :func:`linearize_by_outputs`. Attributes: ``system``, ``outputs``,
    ``relative_degrees``, ``phi`` (n×1), ``jacobian`` (DΦ), ``decoupling_matrix`` (Γ),
    ``alpha`` (m×1), ``beta`` (m×m), ``A``, ``B``, ``v`` (symbols of the new input),
    ``feedback`` (α + βv), ``singular_set`` (expressions whose zeros are the points where DΦ or Γ
    is singular), ``z`` (symbols of the linear coordinates).
    """

    def __init__(self, system, outputs, degrees, phi, gamma, alpha, beta):
        self.system = system
        self.outputs = tuple(outputs)
        self.relative_degrees = tuple(degrees)
        self.phi = sp.ImmutableMatrix(phi)
        self.decoupling_matrix = sp.ImmutableMatrix(gamma)
        self.alpha = sp.ImmutableMatrix(alpha)
        self.beta = sp.ImmutableMatrix(beta)
        self.A, self.B = brunovsky(degrees)
        self.v = sp.symbols(f"v1:{system.m + 1}", real=True)
        self.z = sp.symbols(f"z1:{system.n + 1}", real=True)

    @cached_property
    def jacobian(self) -> sp.ImmutableMatrix:
        """DΦ."""
        return sp.ImmutableMatrix(jacobian(self.phi, self.system.x))

    @cached_property
    def feedback(self) -> sp.ImmutableMatrix:
        """u = α(x) + β(x)v as an expression in (x, v)."""
        return sp.ImmutableMatrix((self.alpha + self.beta * sp.Matrix(self.v)).applyfunc(sp.cancel))

    @cached_property
    def singular_set(self) -> tuple[sp.Expr, ...]:
        """Factors whose zeros form the singular set: det DΦ = 0 together with det Γ = 0."""
        seen, out = set(), []
        for det in (self.jacobian.det(), self.decoupling_matrix.det()):
            num, _ = sp.fraction(sp.cancel(det))
            _, factors = sp.factor_list(num)
            for fac, _mult in factors:
                if not fac.free_symbols:
                    continue
                key, terms = _factor_key(fac)
                if key not in seen and sp.expand(-key) not in seen:
                    seen.add(key)
                    out.append(terms)
        return tuple(out)

    def verify(self) -> Verdict:
        """DΦ(f + g(α + βv)) − (AΦ + Bv), simplified entry by entry; holds iff it is zero."""
        s = self.system
        lhs = self.jacobian * (s.f + s.g * self.feedback)
        rhs = self.A * self.phi + self.B * sp.Matrix(self.v)
        zero, res = residual_is_zero(lhs - rhs)
        if zero:
            return Verdict(True, "DΦ(f + g(α + βv)) − (AΦ + Bv) simplifies to zero (symbolic)",
                           steps=(("residual", sp.ImmutableMatrix(res)),))
        return Verdict(False, "the residual DΦ(f + g(α + βv)) − (AΦ + Bv) does not simplify to zero",
                       witness=sp.ImmutableMatrix(res), steps=(("residual", sp.ImmutableMatrix(res)),))

    # --- numeric side -------------------------------------------------------------------------
    @cached_property
    def _phi_fun(self):
        return compile_matrix(self.phi, self.system.x, self.system.params)

    @cached_property
    def _dphi_fun(self):
        return compile_matrix(self.jacobian, self.system.x, self.system.params)

    @cached_property
    def _singular_fun(self):
        dets = sp.Matrix([self.jacobian.det(), self.decoupling_matrix.det()])
        return compile_matrix(dets, self.system.x, self.system.params)

    def phi_numeric(self, x, params=()) -> np.ndarray:
        """Φ(x) as a float array."""
        return self._phi_fun(np.asarray(x, float), params)[:, 0]

    def check_regular(self, x, params=(), rtol: float = 1e-10) -> None:
        """Raise SingularPointError if ``x`` lies (numerically) on the singular set."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.system.n,):
            raise DimensionError(f"{self.system.name}: point of shape {x.shape}, expected ({self.system.n},)")
        if not np.all(np.isfinite(x)):
            raise SingularPointError(f"{self.system.name}: the point {x.tolist()} is not finite")
        det_phi, det_gamma = self._singular_fun(x, params)[:, 0]
        scale = 1.0 + float(np.max(np.abs(x)))
        for name, d in (("det DΦ", det_phi), ("det Γ (decoupling matrix)", det_gamma)):
            if not np.isfinite(d) or abs(d) <= rtol * scale:
                raise SingularPointError(
                    f"{self.system.name}: {name} = {d:.3g} at x = {x.tolist()}: the point lies on the "
                    f"singular set {{{', '.join(f'{e} = 0' for e in self.singular_set)}}}")

    def inverse(self, z, guess, params=(), tol: float = 1e-13, maxiter: int = 50) -> np.ndarray:
        """Φ⁻¹(z) by Newton's method from ``guess``: the branch of the inverse through ``guess``.

        Raises SingularPointError if DΦ is singular along the way and ConvergenceError if the
        iteration does not reach ``tol`` (relative) within ``maxiter`` steps.
        """
        z = np.asarray(z, dtype=float)
        x = np.array(guess, dtype=float)
        self.check_regular(x, params)
        for it in range(maxiter + 1):
            r = self._phi_fun(x, params)[:, 0] - z
            if np.max(np.abs(r)) <= tol * (1.0 + np.max(np.abs(z))):
                return x
            if it == maxiter:  # the last iterate is checked too, and maxiter = 0 is allowed
                break
            J = self._dphi_fun(x, params)
            try:
                x = x - np.linalg.solve(J, r)
            except np.linalg.LinAlgError:
                raise SingularPointError(f"{self.system.name}: DΦ is singular at x = {x.tolist()} "
                                         f"while inverting Φ at z = {z.tolist()}")
            if not np.all(np.isfinite(x)):
                break
        raise ConvergenceError(f"{self.system.name}: Newton for Φ⁻¹(z), z = {z.tolist()}, from guess "
                               f"{np.asarray(guess).tolist()} did not converge in {maxiter} steps "
                               f"(residual {np.max(np.abs(r)):.3g})")

    def inverse_expr(self, at) -> sp.ImmutableMatrix | None:
        """The closed-form Φ⁻¹(z) (in the symbols ``self.z``) on the branch through ``at``, or
        None when sympy finds no closed form. The branch is the solution that maps Φ(at) back to
        ``at``; among several, an error is raised if none does.
        """
        return _inverse_expr(self, tuple(sp.nsimplify(a) for a in at))

    def controller(self, K, params=()):
        """The state feedback μ(x) = α(x) + β(x)·K·Φ(x) (v = Kz) as a :class:`FeedbackLaw`;
        ``params`` are the values of the system's parameters, if it has any."""
        return FeedbackLaw(self, K, params)

    def __repr__(self) -> str:
        return (f"Linearization({self.system.name!r}, outputs={list(self.outputs)}, "
                f"relative degrees={self.relative_degrees})")


@lru_cache(maxsize=64)
def _inverse_expr(lin: Linearization, at: tuple):
    s = lin.system
    eqs = [sp.Eq(p, zi) for p, zi in zip(lin.phi, lin.z)]
    sols = sp.solve(eqs, list(s.x), dict=True)
    if not sols:
        return None
    # A closed form may have a removable singularity at ``at`` (Example 1: a 0/0 at z4 = 0), so
    # the branch is also tried at nearby points; it must map Φ(p) back to p.
    probes = [tuple(at)] + [tuple(a + sp.Rational(k, 1000) for a in at) for k in (1, -1, 3)]
    for sol in sols:
        if set(sol) != set(s.x):
            continue
        cand = sp.ImmutableMatrix([sol[xi] for xi in s.x])
        for p in probes:
            z0 = dict(zip(lin.z, lin.phi.subs(dict(zip(s.x, p)))))
            try:
                back = [complex(sp.N(c.subs(z0))) for c in cand]
            except (TypeError, ZeroDivisionError):
                continue
            if not all(np.isfinite(b) for b in back):
                continue
            if all(abs(b - complex(a)) < 1e-9 for b, a in zip(back, p)):
                return cand
            break  # finite but elsewhere: another branch
    raise SingularPointError(f"{s.name}: no branch of the closed-form Φ⁻¹ passes through {at}")


class FeedbackLaw:
    """μ(x) = α(x) + β(x)·K·Φ(x): the linearizing feedback with the linear law v = Kz.

    Calling it with a state (array of length n) returns the input (array of length m). ``expr``
    is the symbolic law in x.
    """

    def __init__(self, lin: Linearization, K, params=()):
        self.linearization = lin
        s = lin.system
        self.K = as_matrix(K, s.m, s.n, "K (gain)", "FeedbackLaw")
        self.expr = sp.ImmutableMatrix(
            lin.feedback.subs(dict(zip(lin.v, self.K * lin.phi))).applyfunc(sp.cancel))
        self._fun = compile_matrix(self.expr, s.x, s.params)
        if len(params) != len(s.params):
            raise DimensionError(f"FeedbackLaw: {s.name} has parameters {s.params}, got values {params}")
        self._params = tuple(params)

    def __call__(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        self.linearization.check_regular(x, self._params)
        return self._fun(x, self._params)[:, 0]

    def __repr__(self) -> str:
        return f"FeedbackLaw(v = K z, K = {self.K.tolist()})"


def relative_degree(system: ControlAffineSystem, y) -> tuple[int, list]:
    """The relative degree r of a scalar output y and the chain y, L_f y, …, L_f^{r} y.

    r is the smallest k ≥ 1 such that the row L_g L_f^{k−1} y is not identically zero
    (generically). Raises RelativeDegreeError if there is none up to n.
    """
    x = system.x
    chain = [sp.expand(y)]
    for r in range(1, system.n + 1):
        row = sp.Matrix([[lie_derivative(chain[-1], system.g_column(k), x) for k in range(system.m)]])
        if generic_rank(row, x + system.params) > 0:
            chain.append(lie_derivative(chain[-1], system.f, x))
            return r, chain
        chain.append(lie_derivative(chain[-1], system.f, x))
    raise RelativeDegreeError(f"{system.name}: the output {y} has no relative degree ≤ n = {system.n}: "
                              f"L_g L_f^k y vanishes identically for k < n")


def linearize_by_outputs(system: ControlAffineSystem, outputs: Sequence, at=None) -> Linearization:
    """The static feedback linearization of ``system`` with the given linearizing outputs.

    ``outputs`` are m expressions in the states. Requires a vector relative degree (r_1..r_m)
    with Σ r_j = n and a decoupling matrix Γ that is generically invertible (and invertible at
    ``at``, when given). Raises RelativeDegreeError, SingularDecouplingError or SingularPointError
    otherwise, naming the outputs and the point.
    """
    if isinstance(outputs, sp.MatrixBase):
        outputs = list(outputs)
    ys = as_matrix(list(outputs), len(outputs), 1, "outputs", system.name)
    if len(ys) != system.m:
        raise DimensionError(f"{system.name}: {len(ys)} outputs given for m = {system.m} inputs; "
                             f"linearizing outputs come one per input")
    check_symbols(ys, set(system.x) | set(system.params), "outputs", system.name)
    lin = _linearize(system, system.name, tuple(ys))
    if at is not None:
        lin.check_regular(at)
    return lin


@lru_cache(maxsize=64)
def _linearize(system: ControlAffineSystem, name: str, ys: tuple) -> Linearization:
    """Cached on the system, its name (so messages name the right system) and the outputs."""
    x = system.x
    degrees, chains = [], []
    for y in ys:
        r, chain = relative_degree(system, y)
        degrees.append(r)
        chains.append(chain)
    if sum(degrees) != system.n:
        raise RelativeDegreeError(
            f"{system.name}: the outputs {list(ys)} have relative degrees {degrees}, which add up to "
            f"{sum(degrees)} ≠ n = {system.n}: they do not linearize the whole state")
    gamma = sp.Matrix([[lie_derivative(chain[r - 1], system.g_column(k), x) for k in range(system.m)]
                       for chain, r in zip(chains, degrees)])
    if generic_rank(gamma, x + system.params) < system.m:
        raise SingularDecouplingError(
            f"{system.name}: the decoupling matrix Γ = {gamma.tolist()} of the outputs {list(ys)} "
            f"is singular everywhere (det Γ ≡ 0): no vector relative degree")
    phi = sp.Matrix([c for chain, r in zip(chains, degrees) for c in chain[:r]])
    drift = sp.Matrix([chain[r] for chain, r in zip(chains, degrees)])
    beta = gamma.inv(method="ADJ").applyfunc(sp.cancel)
    alpha = (-beta * drift).applyfunc(sp.cancel)
    return Linearization(system, ys, degrees, phi, gamma, alpha, beta)
