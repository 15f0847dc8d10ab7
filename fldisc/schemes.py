"""Discrete-time control systems and the schemes discretization maps induce (paper:
``first_desc``, ``main_result``, ``uni_dis_eul``, ``ex1_disc_nonlin``, ``ex1_dlin``).

A map R induces the scheme R⁻¹(x_k, x_{k+1}) = h X_{u_k}(τ(R⁻¹(x_k, x_{k+1}))): writing
y = τ(R⁻¹(x_k, x_{k+1})) for the base point, the unknowns (x_{k+1}, y) solve

    P¹(y, hX(y, u_k)) = ψ(x_k),    P²(y, hX(y, u_k)) = ψ(x_{k+1}),

with P the images of R in its chart ψ (see :mod:`fldisc.maps`). When P¹(y, ·) ≡ ψ(y) the base
point is y = x_k and the scheme is explicit (in the chart); when P²(y, ·) ≡ ψ(y) it is y = x_{k+1}.

The scheme of the main theorem is the scheme induced by the lift (Φ⁻¹ × Φ⁻¹)∘R_Φ∘TΦ of an affine
map R_Φ (θ-family). In z = Φ(ξ) and with the feedback μ_k = α(y_k) + β(y_k)v_k, *evaluated at the
base point y_k* (not at ξ_k unless θ = 0), it is z_{k+1} = A_h z_k + B_h v_k.
"""

from __future__ import annotations

import math
import numbers
from functools import cached_property

import numpy as np
import sympy as sp

from ._sym import residual_is_zero
from .errors import (ConvergenceError, DimensionError, InvalidInputError, SingularPointError,
                     StepSizeError)
from .maps import AffineMap, DiscretizationMap, LiftedMap, lift_map, require_discretization_map
from .numeric import compile_matrix
from .systems import ControlAffineSystem
from .verdict import Verdict

#: The symbol every scheme uses for its step internally.
H = sp.Symbol("h", positive=True)


def check_step(h, owner: str = "scheme") -> tuple[sp.Symbol, float | None]:
    """Validate a step: a positive symbol, or a positive finite number. Returns (symbol, value)."""
    if isinstance(h, sp.Symbol):
        if h.is_positive is not True:
            raise StepSizeError(f"{owner}: the step symbol {h} must be declared positive=True")
        return h, None
    if isinstance(h, sp.Basic) and h.is_number:
        h = float(h)
    if isinstance(h, bool) or not isinstance(h, numbers.Real):
        raise StepSizeError(f"{owner}: the step h must be a positive number or symbol, got {h!r}")
    if not math.isfinite(h) or h <= 0:
        raise StepSizeError(f"{owner}: the step h = {h} is not a positive finite number")
    return H, float(h)


def _next_symbols(x, suffix: str):
    return tuple(sp.Symbol(f"{s.name}{suffix}", real=True) for s in x)


class DiscreteSystem:
    """x_{k+1} = F(x_k, u_k), or the implicit residual r(x_k, x_{k+1}, y, u_k) = 0.

    Attributes: ``x``, ``u`` (symbols), ``h`` (the step symbol), ``h_value`` (its number, or None
    when it stays symbolic), ``F`` (explicit right-hand side or None), ``residual`` with
    ``unknowns`` = (x_next symbols, auxiliary symbols y), ``guess`` (explicit-Euler start for
    Newton), ``system`` (the continuous system it discretizes), ``name``.
    """

    def __init__(self, system: ControlAffineSystem, h, *, F=None, residual=None, x_next=None,
                 aux=(), guess=None, name="discrete system", tol=1e-14, maxiter=30):
        self.system = system
        self.name = name
        self.h, self.h_value = check_step(h, name)
        self.x, self.u, self.params = system.x, system.u, system.params
        self.x_next = tuple(x_next) if x_next is not None else _next_symbols(self.x, "_next")
        self.aux = tuple(aux)
        self.F = None if F is None else sp.ImmutableMatrix(F)
        if residual is None:
            if self.F is None:
                raise InvalidInputError(f"{name}: give an explicit map F or an implicit residual")
            residual = sp.Matrix(self.x_next) - self.F
        self.residual = sp.ImmutableMatrix(residual)
        if self.residual.rows != len(self.unknowns):
            raise DimensionError(f"{name}: residual has {self.residual.rows} rows for "
                                 f"{len(self.unknowns)} unknowns")
        if guess is None:
            euler = sp.Matrix(self.x) + self.h * system.rhs
            guess = sp.Matrix.vstack(euler, *([sp.Matrix(self.x)] if self.aux else []))
        self.guess = sp.ImmutableMatrix(guess)
        self.tol, self.maxiter = tol, maxiter

    @property
    def n(self) -> int:
        return len(self.x)

    @property
    def m(self) -> int:
        return len(self.u)

    @property
    def unknowns(self) -> tuple:
        return self.x_next + self.aux

    @property
    def is_explicit(self) -> bool:
        return self.F is not None

    @property
    def chart_form(self) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix] | None:
        """(Q, ψ) with ψ(x_{k+1}) = Q(x_k, u_k) and ψ a local diffeomorphism of X, when the
        scheme is explicit in a chart; None for implicit schemes. Here ψ is the identity."""
        if self.F is None:
            return None
        return self.F, sp.ImmutableMatrix(self.x)

    def _groups(self):
        return (self.x, self.u, (self.h,), self.params)

    @cached_property
    def _F_fun(self):
        return compile_matrix(self.F, *self._groups())

    @cached_property
    def _newton_funs(self):
        groups = (self.unknowns,) + self._groups()
        J = self.residual.jacobian(sp.Matrix(self.unknowns))
        return (compile_matrix(self.residual, *groups), compile_matrix(J, *groups),
                compile_matrix(self.guess, *self._groups()))

    def _h(self, h):
        if h is None:
            if self.h_value is None:
                raise StepSizeError(f"{self.name}: h is symbolic here; pass a numeric h")
            return self.h_value
        return check_step(h, self.name)[1]

    def solve_step(self, x, u, h=None, params=(), start=None) -> np.ndarray:
        """All unknowns (x_{k+1}, y) of one step, by Newton's method on the residual (analytic
        Jacobian; from ``start``, by default the explicit-Euler guess). Raises ConvergenceError
        naming the point."""
        hv = self._h(h)
        x, u = np.asarray(x, float), np.asarray(u, float)
        res, jac, guess = self._newton_funs
        w = guess(x, u, (hv,), params)[:, 0] if start is None else np.array(start, dtype=float)
        scale = 1.0 + float(np.max(np.abs(x)))
        for _ in range(self.maxiter):
            r = res(w, x, u, (hv,), params)[:, 0]
            if not np.all(np.isfinite(r)):
                break
            size = float(np.max(np.abs(r)))
            if size <= self.tol * scale:
                return w
            try:
                dw = np.linalg.solve(jac(w, x, u, (hv,), params), r)
            except np.linalg.LinAlgError:
                raise SingularPointError(f"{self.name}: singular Newton Jacobian at x_k = {x.tolist()}, "
                                         f"u_k = {u.tolist()}, h = {hv}")
            w = w - dw
            # At machine precision the residual stops shrinking: accept a stagnated tiny update.
            if np.max(np.abs(dw)) <= 1e-15 * (1.0 + np.max(np.abs(w))) and size <= 1e-9 * scale:
                return w
        raise ConvergenceError(f"{self.name}: the implicit step from x_k = {x.tolist()} with "
                               f"u_k = {u.tolist()}, h = {hv} did not converge in {self.maxiter} "
                               f"Newton steps (tolerance {self.tol})")

    def step(self, x, u, h=None, params=()) -> np.ndarray:
        """x_{k+1} from x_k and u_k (numeric)."""
        if self.is_explicit:
            out = self._F_fun(np.asarray(x, float), np.asarray(u, float), (self._h(h),), params)[:, 0]
            if not np.all(np.isfinite(out)):
                raise SingularPointError(f"{self.name}: the step from x_k = {list(x)} with u_k = "
                                         f"{list(u)} is not finite")
            return out
        return self.solve_step(x, u, h, params)[: self.n]

    def __repr__(self) -> str:
        kind = "explicit" if self.is_explicit else "implicit"
        return f"DiscreteSystem({self.name!r}, {kind}, n={self.n}, m={self.m})"


def euler_discretization(system: ControlAffineSystem, h) -> DiscreteSystem:
    """x_{k+1} = x_k + h(f(x_k) + g(x_k)u_k) (paper: ``uni_dis_eul``)."""
    F = sp.Matrix(system.x) + H * system.rhs
    return DiscreteSystem(system, h, F=F.applyfunc(sp.expand), name=f"Euler scheme of {system.name}")


def _subs(expr, old, new):
    return sp.Matrix(expr).subs(dict(zip(old, new)), simultaneous=True)


def _images_on_field(system, R: DiscretizationMap, y):
    """P¹, P² at (y, hX(y, u)), and ψ(y), for base-point symbols y."""
    X = _subs(system.rhs, system.x, y)
    P1, P2 = R.images(sp.Matrix(y), H * X)
    return P1, P2, R.chart(sp.Matrix(y))


def _induced_parts(system, R):
    """The residual, unknowns and explicit form of the scheme R induces on ``system``."""
    x = sp.Matrix(system.x)
    xn = _next_symbols(system.x, "_next")
    y = _next_symbols(system.x, "_base")
    P1, P2, psi_y = _images_on_field(system, R, y)
    psi_x, psi_xn = R.chart(x), _subs(R.chart(x), system.x, xn)
    base_is_start = residual_is_zero(P1 - psi_y)[0]
    base_is_end = not base_is_start and residual_is_zero(P2 - psi_y)[0]
    identity_chart = residual_is_zero(psi_x - x)[0]
    if base_is_start:
        target = _subs(P2, y, system.x)  # ψ(x_{k+1}) = P²(x_k, hX(x_k, u_k))
        F = target if identity_chart else None
        return dict(F=F, residual=psi_xn - target, x_next=xn, aux=(), target=target)
    if base_is_end:
        return dict(residual=_subs(P1, y, xn) - psi_x, x_next=xn, aux=())
    return dict(residual=sp.Matrix.vstack(P1 - psi_x, P2 - psi_xn), x_next=xn, aux=y)


def induced_scheme(system: ControlAffineSystem, R: DiscretizationMap, h) -> DiscreteSystem:
    """The scheme R induces on dx/dt = f + gu (paper: ``first_desc``); R must be a
    discretization map (checked; NotADiscretizationMapError names the failing axiom)."""
    require_discretization_map(R, system.n)
    name = f"scheme of {system.name} induced by the {R.name}"
    parts = _induced_parts(system, R)
    parts.pop("target", None)
    guess = None
    if parts["aux"]:
        euler = sp.Matrix(system.x) + H * system.rhs
        guess = sp.Matrix.vstack(euler, (sp.Matrix(system.x) + euler) / 2)
    return DiscreteSystem(system, h, guess=guess, name=name, **parts)


def linear_form(R: AffineMap, A, B, h=H) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(A_h, B_h) of the scheme the θ-map R induces on dz/dt = Az + Bv:
    A_h = (I − θhA)⁻¹(I + (1 − θ)hA), B_h = (I − θhA)⁻¹hB."""
    A, B = sp.Matrix(A), sp.Matrix(B)
    theta = R.theta
    M = (sp.eye(A.rows) - theta * h * A).inv()
    return (sp.ImmutableMatrix((M * (sp.eye(A.rows) + (1 - theta) * h * A)).applyfunc(sp.expand)),
            sp.ImmutableMatrix((M * h * B).applyfunc(sp.expand)))


class FLScheme(DiscreteSystem):
    """The feedback-linearizable scheme of the main theorem (paper: ``main_result``).

    Extra attributes: ``linearization``, ``inner_map`` (R_Φ), ``lifted_map``, ``linear_form``
    = (A_h, B_h) with h symbolic, and the discrete linearizing feedback
    :meth:`feedback` (ξ_k, v_k) ↦ μ_k = α(y_k) + β(y_k)v_k, where the base point y_k solves
    Φ(y_k) = (I − θhA)⁻¹(Φ(ξ_k) + θhBv_k). For θ = 0 (forward map) y_k = ξ_k and the feedback is
    the paper's μ_k = α(ξ_k) + β(ξ_k)v_k; for θ ≠ 0 that formula is not exact (see
    :meth:`certificate` with ``feedback="paper"``).
    """

    def __init__(self, system, lin, R: AffineMap, lifted: LiftedMap, h, parts, name):
        self.linearization = lin
        self.inner_map = R
        self.lifted_map = lifted
        self._target = parts.pop("target", None)
        guess = None
        if parts["aux"]:
            euler = sp.Matrix(system.x) + H * system.rhs
            guess = sp.Matrix.vstack(euler, sp.Matrix(system.x) + R.theta * (euler - sp.Matrix(system.x)))
        super().__init__(system, h, guess=guess, name=name, **parts)
        self.linear_form = linear_form(R, lin.A, lin.B)

    @property
    def theta(self):
        return self.inner_map.theta

    # --- the discrete feedback ----------------------------------------------------------------
    @cached_property
    def _base_z(self):
        """ζ(z_k, v_k) = (I − θhA)⁻¹(z_k + θhBv_k): Φ of the base point, compiled."""
        lin = self.linearization
        M = (sp.eye(self.n) - self.theta * H * sp.Matrix(lin.A)).inv()
        zeta = M * (sp.Matrix(lin.z) + self.theta * H * sp.Matrix(lin.B) * sp.Matrix(lin.v))
        return compile_matrix(zeta.applyfunc(sp.expand), lin.z, lin.v, (H,))

    @cached_property
    def _law(self):
        lin = self.linearization
        return compile_matrix(lin.feedback, self.x, lin.v, self.params)

    def base_point(self, xi, v, h=None, params=()) -> np.ndarray:
        """y_k = Φ⁻¹((I − θhA)⁻¹(Φ(ξ_k) + θhBv_k)), the point where the scheme evaluates F + Gμ."""
        lin = self.linearization
        xi = np.asarray(xi, float)
        if self.theta == 0:
            return xi
        zeta = self._base_z(lin.phi_numeric(xi, params), np.asarray(v, float), (self._h(h),))[:, 0]
        return lin.inverse(zeta, guess=xi, params=params)

    def feedback(self, xi, v, h=None, params=()) -> np.ndarray:
        """μ_k = α(y_k) + β(y_k)v_k: the input that makes z_{k+1} = A_h z_k + B_h v_k exactly."""
        y = self.base_point(xi, v, h, params)
        self.linearization.check_regular(y, params)
        return self._law(y, np.asarray(v, float), params)[:, 0]

    def paper_feedback(self, xi, v, params=()) -> np.ndarray:
        """μ_k = α(ξ_k) + β(ξ_k)v_k, the feedback as the paper states it for every map."""
        self.linearization.check_regular(np.asarray(xi, float), params)
        return self._law(np.asarray(xi, float), np.asarray(v, float), params)[:, 0]

    def explicit_form(self, at) -> sp.ImmutableMatrix | None:
        """For the forward map, ξ_{k+1} = Φ⁻¹(Φ(ξ_k) + h DΦ(ξ_k)(F + Gμ_k)) in closed form, on the
        branch of Φ⁻¹ through ``at`` (None when sympy finds no closed-form Φ⁻¹ or θ ≠ 0)."""
        if self._target is None:
            return None
        inv = self.linearization.inverse_expr(at)
        if inv is None:
            return None
        return sp.ImmutableMatrix(_subs(inv, self.linearization.z, self._target))

    @property
    def chart_form(self):
        """(Q, Φ) with Φ(ξ_{k+1}) = Q(ξ_k, μ_k), for the forward map; None otherwise."""
        if self._target is None:
            return None
        return sp.ImmutableMatrix(self._target), self.linearization.phi

    @property
    def image_form(self) -> sp.ImmutableMatrix | None:
        """Φ(ξ_{k+1}) as an expression in (ξ_k, μ_k), for the forward map (paper: ``ex1_disc_nonlin``)."""
        return self._target

    # --- the certificate ----------------------------------------------------------------------
    def certificate(self, at=None, feedback=None, samples: int = 5, h_value: float | None = None,
                    seed: int = 0, radius: float = 0.1) -> Verdict:
        """Check that z_{k+1} = A_h z_k + B_h v_k under the discrete feedback.

        Symbolic part (with ``feedback=None``, h a symbol): with μ = α(y) + β(y)v and ζ = Φ(y),
        the images of the lifted map along the field, P^i(y, hX(y, μ)), simplify to
        ζ + a h(Aζ + Bv) and ζ + b h(Aζ + Bv) (a = −θ, b = 1 − θ); eliminating ζ then gives
        z_{k+1} − (A_h z_k + B_h v_k) ≡ 0.

        Numeric part: at ``samples`` random points within ``radius`` of ``at`` (default: the origin,
        if regular) and random v, one step is solved (Newton where implicit) with the feedback
        (ours, ``"paper"`` for μ_k = α(ξ_k) + β(ξ_k)v_k, or a callable (ξ, v) → μ), and
        Φ(ξ_{k+1}) is compared with A_h Φ(ξ_k) + B_h v_k; it must agree to 1e-12 (relative).
        """
        steps = []
        which, law = self._certificate_law(feedback)
        symbolic_ok = True
        if feedback is None:
            symbolic_ok, sym_steps = self._symbolic_certificate()
            steps += sym_steps
        num_ok, worst, worst_point = self._numeric_certificate(at, law, samples, h_value, seed, radius)
        steps.append(("numeric: max relative |Φ(ξ⁺) − (A_h z + B_h v)|", worst))
        if symbolic_ok and num_ok:
            how = "symbolically and " if feedback is None else ""
            return Verdict(True, f"{self.name}: with {which}, z_(k+1) = A_h z_k + B_h v_k holds {how}"
                                 f"numerically (max relative residual {worst:.1e} at {samples} points)",
                           steps=tuple(steps))
        return Verdict(False, f"{self.name}: with {which}, z_(k+1) ≠ A_h z_k + B_h v_k "
                              f"(max relative residual {worst:.1e})", witness=worst_point, steps=tuple(steps))

    def _certificate_law(self, feedback):
        """(label, law (ξ, v, h) ↦ μ) for the feedback a certificate is asked to check."""
        if feedback is None:
            return "μ = α(y_k) + β(y_k)v_k", lambda xi, v, h: self.feedback(xi, v, h=h)
        if isinstance(feedback, str) and feedback == "paper":
            return "the paper's μ = α(ξ_k) + β(ξ_k)v_k", lambda xi, v, h: self.paper_feedback(xi, v)
        if callable(feedback):
            return "the given feedback", lambda xi, v, h: feedback(xi, v)
        raise InvalidInputError(f"{self.name}: feedback must be None, 'paper' or a callable (ξ, v) → μ, "
                                f"got {feedback!r}")

    def _symbolic_certificate(self):
        lin, R, system = self.linearization, self.inner_map, self.system
        mu = lin.feedback
        X = system.f + system.g * mu
        zeta = lin.phi
        P1, P2 = R.images(zeta, H * lin.jacobian * X)
        lin_rhs = sp.Matrix(lin.A) * zeta + sp.Matrix(lin.B) * sp.Matrix(lin.v)
        ok1, r1 = residual_is_zero(P1 - (zeta + R.a * H * lin_rhs))
        ok2, r2 = residual_is_zero(P2 - (zeta + R.b * H * lin_rhs))
        Z = sp.Matrix(lin.z)
        V = sp.Matrix(lin.v)
        lin_z = sp.Matrix(lin.A) * Z + sp.Matrix(lin.B) * V
        zk, zn = Z + R.a * H * lin_z, Z + R.b * H * lin_z
        Ah, Bh = self.linear_form
        ok3, r3 = residual_is_zero(zn - (sp.Matrix(Ah) * zk + sp.Matrix(Bh) * V))
        steps = [("symbolic: P¹ − (ζ + a h(Aζ + Bv)) with ζ = Φ(y)", r1),
                 ("symbolic: P² − (ζ + b h(Aζ + Bv))", r2),
                 ("symbolic: z_(k+1) − (A_h z_k + B_h v_k) after eliminating ζ", r3)]
        return ok1 and ok2 and ok3, steps

    def _numeric_certificate(self, at, law, samples, h_value, seed, radius):
        lin = self.linearization
        rng = np.random.default_rng(seed)
        center = np.zeros(self.n) if at is None else np.asarray(at, float)
        hv = h_value or self.h_value or 1e-2
        Ah, Bh = (np.array(M.subs(H, hv), dtype=float) for M in self.linear_form)
        worst, worst_point = 0.0, None
        for _ in range(samples):
            xi = center + radius * rng.standard_normal(self.n)
            v = rng.standard_normal(self.m)
            mu = law(xi, v, hv)
            xn = self.step(xi, mu, h=hv)
            z, zn = lin.phi_numeric(xi), lin.phi_numeric(xn)
            err = float(np.max(np.abs(zn - (Ah @ z + Bh @ v))) / (1 + np.max(np.abs(zn))))
            if err > worst:
                worst, worst_point = err, {"xi": xi, "v": v, "h": hv}
        return worst <= 1e-12, worst, worst_point


def fl_discretization(system: ControlAffineSystem, lin, R: DiscretizationMap, h) -> FLScheme:
    """The scheme of the main theorem: the scheme induced on ``system`` by the lift
    (Φ⁻¹ × Φ⁻¹)∘R∘TΦ of the θ-family map R on the linear coordinates of ``lin``.

    For the forward map it is ξ_{k+1} = Φ⁻¹(Φ(ξ_k) + h DΦ(ξ_k)(F(ξ_k) + G(ξ_k)μ_k))
    (paper: ``ex1_disc_nonlin``), solved numerically for ξ_{k+1} by Newton on Φ, and in closed
    form by :meth:`FLScheme.explicit_form`.
    """
    if lin.system != system:
        raise InvalidInputError(f"fl_discretization: the linearization is of {lin.system.name}, "
                                f"not of {system.name}")
    if not isinstance(R, AffineMap):
        raise InvalidInputError(
            f"fl_discretization: the main theorem needs a map on the linear side whose induced "
            f"scheme of dz/dt = Az + Bv is linear; fldisc builds it for the θ-family "
            f"(forward, backward, midpoint, theta_map), not for {R!r}")
    require_discretization_map(R, system.n)
    lifted = lift_map(R, lin)
    name = f"FL scheme of {system.name} ({R.name} lifted through Φ)"
    return FLScheme(system, lin, R, lifted, h, _induced_parts(system, lifted), name)
