"""Discrete-time control systems and the schemes discretization maps induce (paper:
``first_desc``, ``main_result``, ``uni_dis_eul``, ``ex1_disc_nonlin``, ``ex1_dlin``).

A map R induces the scheme R⁻¹(x_k, x_{k+1}) = h X_{u_k}(τ(R⁻¹(x_k, x_{k+1}))): writing
y = τ(R⁻¹(x_k, x_{k+1})) for the base point, the unknowns (x_{k+1}, y) solve

    P¹(y, hX(y, u_k)) = ψ(x_k),    P²(y, hX(y, u_k)) = ψ(x_{k+1}),

with P the images of R in its chart ψ (see :mod:`fldisc.maps`). When P¹(y, ·) ≡ ψ(y) the base
point is y = x_k and the scheme is explicit (in the chart); when P²(y, ·) ≡ ψ(y) it is y = x_{k+1}.

The scheme of the main theorem is the scheme induced by the lift (Φ⁻¹ × Φ⁻¹)∘R_Φ∘TΦ of an affine
map R_Φ (θ-family): :class:`~fldisc.schemes.FLScheme`, built by :func:`fl_discretization`.

The step: every scheme keeps its step as a symbol ``h`` (the user's own positive symbol when one
is given, e.g. ``dt``; else a fresh symbol named h, or h_ when a state is called h) and, when a
number was given, its value ``h_value``.
"""

from __future__ import annotations

import math
import numbers
from functools import cached_property

import numpy as np
import sympy as sp

from .._frozen import Frozen
from .._sym import fresh_symbol, residual_is_zero
from ..errors import (DimensionError, DomainError, InvalidInputError, NonFiniteError, StepSizeError,
                      SymbolClashError)
from ..maps import DiscretizationMap, _require_map, require_discretization_map
from ..numeric import compile_matrix, newton
from ..systems import ControlAffineSystem


def step_value(h, owner: str) -> float:
    """A numeric step: a positive finite number (StepSizeError otherwise)."""
    if isinstance(h, sp.Basic) and h.is_number:
        h = float(h)
    if isinstance(h, bool) or not isinstance(h, numbers.Real):
        raise StepSizeError(f"{owner}: the step h must be a positive number, got {h!r}")
    h = float(h)
    if not math.isfinite(h) or h <= 0:
        raise StepSizeError(f"{owner}: the step h = {h} is not a positive finite number")
    return h


def check_step(h, owner: str = "scheme", taken: set[str] = frozenset()) -> tuple[sp.Symbol, float | None]:
    """Validate a step: a positive symbol (kept, and it must not be one of the system's symbols,
    whose names are ``taken``), or a positive finite number (then a fresh symbol named h, or h_,
    … when h is taken). Returns (symbol, value or None)."""
    if isinstance(h, sp.Symbol):
        if h.is_positive is not True:
            raise StepSizeError(f"{owner}: the step symbol {h} must be declared positive=True")
        if h.name in taken:
            raise SymbolClashError(f"{owner}: the step symbol {h} is also a state, input or parameter "
                                   f"of the system; name the step differently (e.g. dt)")
        return h, None
    return fresh_symbol("h", set(taken), positive=True), step_value(h, owner)


def _suffixed(x, suffix: str, taken: set[str]) -> tuple[sp.Symbol, ...]:
    """Symbols named <x_i><suffix> (more underscores while a name is taken)."""
    for k in range(12):
        names = [f"{s.name}{'_' * k}{suffix}" for s in x]
        if not set(names) & taken:
            return tuple(sp.Symbol(nm, real=True) for nm in names)
    raise InvalidInputError("could not name the next-state unknowns")  # pragma: no cover


class DiscreteSystem(Frozen):
    """x_{k+1} = F(x_k, u_k), or the implicit residual r(x_k, x_{k+1}, y, u_k) = 0.

    Parameters
    ----------
    system : ControlAffineSystem
        The continuous system it discretizes.
    h : sympy Symbol (positive)
        The step symbol the expressions are written in.
    F : column, optional
        The explicit right-hand side in (x, u, h, params).
    residual, x_next, aux : optional
        The implicit form: residual(x_k, x_next, aux, u_k) = 0 with unknowns (x_next, aux).
    guess : column, optional
        The start of Newton's method for the unknowns (default: the explicit-Euler step).
    h_value : float, optional
        The numeric step used when a method is not given one.
    name : str
    tol, maxiter : Newton's tolerance (relative) and iteration limit.

    Attributes: ``x``, ``u``, ``params``, ``h``, ``h_value``, ``F`` (or None), ``residual``,
    ``unknowns`` = (x_next, aux), ``guess``, ``system``, ``name``. Immutable.
    """

    def __init__(self, system: ControlAffineSystem, h, *, F=None, residual=None, x_next=None,
                 aux=(), guess=None, h_value=None, name="discrete system", tol=1e-14, maxiter=30):
        if not isinstance(system, ControlAffineSystem):
            raise InvalidInputError(f"DiscreteSystem: expected a ControlAffineSystem, got {type(system).__name__}")
        if not isinstance(h, sp.Symbol) or h.is_positive is not True:
            raise StepSizeError(f"{name}: the step must be a positive sympy Symbol, got {h!r}")
        self.system = system
        self.name = name
        self.h = h
        self.h_value = None if h_value is None else step_value(h_value, name)
        self.x, self.u, self.params = system.x, system.u, system.params
        taken = system.symbol_names | {h.name}
        self.x_next = tuple(x_next) if x_next is not None else _suffixed(self.x, "_next", taken)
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
        self._init_more()
        self._freeze()

    def _init_more(self) -> None:
        """Subclasses set their own attributes here, before the object is frozen."""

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

    def _h(self, h) -> float:
        if h is None:
            if self.h_value is None:
                raise StepSizeError(f"{self.name}: h is symbolic here; pass a numeric h")
            return self.h_value
        return step_value(h, self.name)

    def _args(self, x, u, h, params):
        """(x, u, h, parameter values) checked: shapes, finiteness, step, params."""
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if x.shape != (self.n,) or u.shape != (self.m,):
            raise DimensionError(f"{self.name}: x_k of shape {x.shape} and u_k of shape {u.shape}, "
                                 f"expected ({self.n},) and ({self.m},)")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
            raise NonFiniteError(f"{self.name}: x_k = {x.tolist()}, u_k = {u.tolist()} is not finite")
        return x, u, self._h(h), self.system.param_values(params, self.name)

    def solve_step(self, x, u, h=None, params=None, start=None) -> np.ndarray:
        """All unknowns (x_{k+1}, y) of one step, by Newton's method on the residual (analytic
        Jacobian; from ``start``, by default the explicit-Euler guess). Raises ConvergenceError
        or SingularPointError naming the point."""
        return self._solve(*self._args(x, u, h, params), start)

    def _solve(self, x, u, hv, pv, start=None, admissible=None) -> np.ndarray:
        res, jac, guess = self._newton_funs
        w = guess(x, u, (hv,), pv)[:, 0] if start is None else np.array(start, dtype=float)
        with np.errstate(all="ignore"):
            return newton(lambda w: res(w, x, u, (hv,), pv), lambda w: jac(w, x, u, (hv,), pv), w,
                          tol=self.tol, maxiter=self.maxiter if admissible is None else 8 * self.maxiter,
                          scale=1.0 + float(np.max(np.abs(x))), admissible=admissible,
                          what=f"{self.name}: the step from x_k = {x.tolist()} with u_k = {u.tolist()}, "
                               f"h = {hv}")

    def step(self, x, u, h=None, params=None) -> np.ndarray:
        """x_{k+1} from x_k and u_k (numeric)."""
        return self._step(*self._args(x, u, h, params))

    def _step(self, x, u, hv, pv) -> np.ndarray:
        if self.is_explicit:
            with np.errstate(all="ignore"):
                out = self._F_fun(x, u, (hv,), pv)[:, 0]
            if not np.all(np.isfinite(out)):
                raise DomainError(f"{self.name}: the step from x_k = {x.tolist()} with u_k = "
                                  f"{u.tolist()} is not finite (outside the domain of the scheme)")
            return out
        return self._solve(x, u, hv, pv)[: self.n]

    def to_control(self, params=None, name: str | None = None, h=None):
        """This scheme as a python-control ``NonlinearIOSystem`` with ``dt = h`` (the scheme's
        numeric step unless ``h`` is given; see :func:`fldisc.interop.discrete_to_control`; an
        implicit scheme's update solves its step by Newton's method)."""
        from ..interop import discrete_to_control

        return discrete_to_control(self, params, name, h)

    def __repr__(self) -> str:
        kind = "explicit" if self.is_explicit else "implicit"
        return f"DiscreteSystem({self.name!r}, {kind}, n={self.n}, m={self.m})"


def euler_discretization(system: ControlAffineSystem, h) -> DiscreteSystem:
    """x_{k+1} = x_k + h(f(x_k) + g(x_k)u_k) (paper: ``uni_dis_eul``).

    ``h`` is a positive sympy Symbol (kept: ``dt`` stays ``dt``) or a positive number.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> alt, vel, thrust = sp.symbols("h v u", real=True)   # a state named h
    >>> lander = fd.ControlAffineSystem([alt, vel], [vel, -1], [[0], [1]], [thrust])
    >>> fd.euler_discretization(lander, 0.01).step([100, 0], [1]).tolist()
    [100.0, 0.0]
    """
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"euler_discretization: expected a ControlAffineSystem, got {type(system).__name__}")
    hs, hv = check_step(h, "euler_discretization", system.symbol_names)
    F = sp.Matrix(system.x) + hs * system.rhs
    return DiscreteSystem(system, hs, F=F.applyfunc(sp.expand), h_value=hv,
                          name=f"Euler scheme of {system.name}")


def _subs(expr, old, new):
    return sp.Matrix(expr).subs(dict(zip(old, new)), simultaneous=True)


def induced_parts(system, R: DiscretizationMap, hs: sp.Symbol) -> dict:
    """The residual, unknowns and explicit form of the scheme R induces on ``system`` with step
    symbol ``hs`` (``target`` is ψ(x_{k+1}) as an expression when the base point is x_k)."""
    taken = system.symbol_names | {hs.name}
    x = sp.Matrix(system.x)
    xn = _suffixed(system.x, "_next", taken)
    y = _suffixed(system.x, "_base", taken)
    X = _subs(system.rhs, system.x, y)
    P1, P2 = R.images(sp.Matrix(y), hs * X)
    psi_y = R.chart(sp.Matrix(y))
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
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"induced_scheme: expected a ControlAffineSystem, got {type(system).__name__}")
    _require_map(R, "induced_scheme")
    require_discretization_map(R, system.n)
    hs, hv = check_step(h, "induced_scheme", system.symbol_names)
    name = f"scheme of {system.name} induced by the {R.name}"
    parts = induced_parts(system, R, hs)
    parts.pop("target", None)
    guess = None
    if parts["aux"]:
        euler = sp.Matrix(system.x) + hs * system.rhs
        guess = sp.Matrix.vstack(euler, (sp.Matrix(system.x) + euler) / 2)
    return DiscreteSystem(system, hs, guess=guess, h_value=hv, name=name, **parts)


def linear_form(R, A, B, h=None) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(A_h, B_h) of the scheme the θ-map R induces on dz/dt = Az + Bv:
    A_h = (I − θhA)⁻¹(I + (1 − θ)hA), B_h = (I − θhA)⁻¹hB, in the step symbol ``h`` (default: a
    fresh positive symbol named h).

    Examples
    --------
    >>> import fldisc as fd
    >>> A, B = fd.brunovsky([2])
    >>> Ah, Bh = fd.linear_form(fd.forward_euler_map(), A, B)
    >>> Ah.tolist(), Bh.tolist()
    ([[1, h], [0, 1]], [[0], [h]])
    """
    from ..maps import AffineMap

    if not isinstance(R, AffineMap):
        raise InvalidInputError(f"linear_form: needs a θ-family map (AffineMap), got {R!r}")
    A, B = sp.Matrix(A), sp.Matrix(B)
    if h is None:
        h = sp.Symbol("h", positive=True)
    theta = R.theta
    M = (sp.eye(A.rows) - theta * h * A).inv()
    return (sp.ImmutableMatrix((M * (sp.eye(A.rows) + (1 - theta) * h * A)).applyfunc(sp.expand)),
            sp.ImmutableMatrix((M * h * B).applyfunc(sp.expand)))


def linear_form_numeric(theta: float, A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_h, B_h) numerically, by ``scipy.signal.cont2discrete`` with the generalized bilinear
    transform of parameter α = θ — the same formula as :func:`linear_form`."""
    from scipy.signal import cont2discrete

    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape
    Ad, Bd, *_ = cont2discrete((A, B, np.zeros((1, n)), np.zeros((1, m))), float(h), method="gbt",
                               alpha=float(theta))
    return Ad, Bd


def fl_discretization(system: ControlAffineSystem, lin, R: DiscretizationMap, h):
    """The scheme of the main theorem: the scheme induced on ``system`` by the lift
    (Φ⁻¹ × Φ⁻¹)∘R∘TΦ of the θ-family map R on the linear coordinates of ``lin`` (an
    :class:`~fldisc.schemes.FLScheme`).

    For the forward map it is ξ_{k+1} = Φ⁻¹(Φ(ξ_k) + h DΦ(ξ_k)(F(ξ_k) + G(ξ_k)μ_k))
    (paper: ``ex1_disc_nonlin``), solved numerically for ξ_{k+1} by Newton on Φ.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> scheme = fd.fl_discretization(ex.extended, ex.linearization, fd.forward_euler_map(), 0.01)
    >>> bool(scheme.certificate(at=ex.x0))
    True
    """
    from ..linearization import Linearization
    from ..maps import AffineMap, lift_map
    from .fl import FLScheme

    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"fl_discretization: expected a ControlAffineSystem, got {type(system).__name__}")
    if not isinstance(lin, Linearization):
        raise InvalidInputError(f"fl_discretization: expected a Linearization as the second argument, got "
                                f"{type(lin).__name__}")
    _require_map(R, "fl_discretization")
    if lin.system != system:
        raise InvalidInputError(f"fl_discretization: the linearization is of {lin.system.name}, "
                                f"not of {system.name}")
    if not isinstance(R, AffineMap):
        raise InvalidInputError(
            f"fl_discretization: the main theorem needs a map on the linear side whose induced "
            f"scheme of dz/dt = Az + Bv is linear; fldisc builds it for the θ-family "
            f"(forward, backward, midpoint, theta_map), not for {R!r}")
    require_discretization_map(R, system.n)
    hs, hv = check_step(h, "fl_discretization", system.symbol_names | {s.name for s in lin.v + lin.z})
    lifted = lift_map(R, lin)
    name = f"FL scheme of {system.name} ({R.name} lifted through Φ)"
    return FLScheme(system, lin, R, lifted, hs, hv, induced_parts(system, lifted, hs), name)
