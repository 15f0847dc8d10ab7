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
    """A numeric step: a positive finite number (StepSizeError otherwise).

    Parameters
    ----------
    h : real number or sympy number
        The step.
    owner : str
        Named in the message.

    Returns
    -------
    float

    Raises
    ------
    StepSizeError
        When h is not a real number (a bool, a string, a symbol), or is not positive and finite.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.schemes import step_value
    >>> step_value(sp.Rational(1, 10), "doc")
    0.1
    >>> step_value(0, "doc")
    Traceback (most recent call last):
    ...
    fldisc.errors.StepSizeError: doc: the step h = 0.0 is not a positive finite number
    """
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
    … when h is taken). Returns (symbol, value or None).

    Parameters
    ----------
    h : sympy Symbol or real number
        A symbol declared ``positive=True``, or a positive finite number.
    owner : str, optional
        Named in messages.
    taken : set of str, optional
        Names the step symbol must avoid (the system's symbols).

    Returns
    -------
    symbol : sympy Symbol
        ``h`` itself, or a fresh positive symbol for a number.
    value : float or None
        The number, or None for a symbolic step.

    Raises
    ------
    StepSizeError
        When a symbol is not declared positive, or a number is not positive and finite.
    SymbolClashError
        When the step symbol's name is in ``taken``.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.schemes import check_step
    >>> check_step(sp.Symbol("dt", positive=True)), check_step(0.1, taken={"h"})
    ((dt, None), (h_, 0.1))
    """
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
    residual : column, optional
        The implicit form: residual(x_k, x_next, aux, u_k) = 0 with unknowns (x_next, aux);
        by default x_next − F.
    x_next : sequence of sympy Symbol, optional
        The next-state unknowns (default: fresh symbols named <x_i>_next).
    aux : sequence of sympy Symbol, optional
        Further unknowns (a base point y), default none.
    guess : column, optional
        The start of Newton's method for the unknowns (default: the explicit-Euler step).
    h_value : float, optional
        The numeric step used when a method is not given one.
    name : str, optional
    tol : float, optional
        Newton's tolerance, relative to 1 + max|x_k| (default 1e-14).
    maxiter : int, optional
        Newton's iteration limit (default 30).

    Attributes
    ----------
    system : ControlAffineSystem
    x, u, params : tuple of sympy Symbol
        The system's states, inputs and parameters.
    h : sympy Symbol
    h_value : float or None
    F : sympy ImmutableMatrix or None
        The explicit map (None for an implicit scheme).
    residual : sympy ImmutableMatrix
    x_next, aux, unknowns : tuple of sympy Symbol
        ``unknowns`` = x_next + aux.
    guess : sympy ImmutableMatrix
    n, m : int
    is_explicit : bool
    chart_form : tuple or None
    name : str

    Raises
    ------
    InvalidInputError
        When ``system`` is not a ControlAffineSystem, or neither F nor a residual is given.
    StepSizeError
        When h is not a positive Symbol, or ``h_value`` is not a positive finite number.
    DimensionError
        When the residual does not have one row per unknown.

    Examples
    --------
    An explicit scheme written by hand:

    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> h = sp.Symbol("h", positive=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
    >>> d = fd.DiscreteSystem(pend, h, F=[x1 + h * x2, x2 + h * (u - sp.sin(x1))], h_value=0.1)
    >>> d.unknowns, d.is_explicit
    ((x1_next, x2_next), True)
    >>> d.step([0.0, 1.0], [0.5]).tolist()
    [0.1, 1.05]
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
        """Number of states."""
        return len(self.x)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return len(self.u)

    @property
    def unknowns(self) -> tuple:
        """The unknowns of one step: x_next, then aux (a base point, for some implicit schemes)."""
        return self.x_next + self.aux

    @property
    def is_explicit(self) -> bool:
        """Whether the scheme has an explicit map F (x_{k+1} = F(x_k, u_k) in the identity chart)."""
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
        or SingularPointError naming the point.

        Parameters
        ----------
        x : array-like, (n,)
            x_k.
        u : array-like, (m,)
            u_k.
        h : float, optional
            The step (default: ``h_value``).
        params : mapping, optional
            Values of the system's parameters (required when it has any).
        start : array-like, optional
            Newton's start for all unknowns.

        Returns
        -------
        numpy.ndarray
            The unknowns in the order of :attr:`unknowns`.

        Raises
        ------
        ConvergenceError
            When Newton's method does not converge.
        SingularPointError
            When the Jacobian of the residual is singular on the way.
        DimensionError, NonFiniteError
            When x or u has the wrong shape or is not finite.
        StepSizeError
            When h is missing for a symbolic step, or is not positive and finite.
        ParameterError
            When ``params`` is missing a value or holds a bad one.

        Examples
        --------
        The implicit midpoint rule: unknowns x_{k+1} and the base point y = (x_k + x_{k+1})/2.

        >>> import numpy as np, sympy as sp, fldisc as fd
        >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
        >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
        >>> mid = fd.induced_scheme(pend, fd.midpoint_map(), 0.1)
        >>> w = mid.solve_step([0.1, 0.0], [0.0])
        >>> mid.unknowns, bool(np.allclose(w[2:], (w[:2] + [0.1, 0.0]) / 2))
        ((x1_next, x2_next, x1_base, x2_base), True)
        """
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
        """x_{k+1} from x_k and u_k (numeric).

        Explicit schemes evaluate F; implicit ones solve the residual by Newton's method (see
        :meth:`solve_step`).

        Parameters
        ----------
        x : array-like, (n,)
            x_k.
        u : array-like, (m,)
            u_k.
        h : float, optional
            The step (default: ``h_value``).
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        numpy.ndarray, (n,)

        Raises
        ------
        DomainError
            When an explicit step is not finite (outside the domain of the scheme).
        ConvergenceError, SingularPointError
            When Newton's method fails on an implicit step.
        DimensionError, NonFiniteError
            When x or u has the wrong shape or is not finite.
        StepSizeError
            When h is missing for a symbolic step, or is not positive and finite.
        ParameterError
            When ``params`` is missing a value or holds a bad one.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
        >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
        >>> euler = fd.euler_discretization(pend, sp.Symbol("dt", positive=True))
        >>> euler.step([0.1, 0.0], [0.0], h=0.1).round(6).tolist()
        [0.1, -0.009983]
        >>> euler.step([0.1, 0.0], [0.0])
        Traceback (most recent call last):
        ...
        fldisc.errors.StepSizeError: Euler scheme of system: h is symbolic here; pass a numeric h
        """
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

    def to_control(self, params=None, name: str | None = None):
        """This scheme as a python-control ``NonlinearIOSystem`` with ``dt = h`` (see
        :func:`fldisc.interop.to_control`).

        Parameters
        ----------
        params : mapping, optional
            Values of the system's parameters (required when it has any).
        name : str, optional
            The name of the I/O system.

        Returns
        -------
        control.NonlinearIOSystem
            Discrete time, ``dt`` = the scheme's numeric step; states x, inputs u.

        Raises
        ------
        ImportError
            When python-control (the optional extra) or :mod:`fldisc.interop` is not available.
        """
        from ..interop import discrete_to_control

        return discrete_to_control(self, params, name)

    def __repr__(self) -> str:
        kind = "explicit" if self.is_explicit else "implicit"
        return f"DiscreteSystem({self.name!r}, {kind}, n={self.n}, m={self.m})"


def euler_discretization(system: ControlAffineSystem, h) -> DiscreteSystem:
    """x_{k+1} = x_k + h(f(x_k) + g(x_k)u_k) (paper: ``uni_dis_eul``).

    ``h`` is a positive sympy Symbol (kept: ``dt`` stays ``dt``) or a positive number.

    Parameters
    ----------
    system : ControlAffineSystem
    h : sympy Symbol or float
        A symbol declared positive, or a positive number (then a fresh symbol named h, or h_
        when a state is called h, with ``h_value`` = the number).

    Returns
    -------
    DiscreteSystem
        Explicit, with F = x + h(f + gu), entries expanded.

    Raises
    ------
    InvalidInputError
        When ``system`` is not a ControlAffineSystem.
    StepSizeError
        When h is not a positive symbol or a positive finite number.
    SymbolClashError
        When the step symbol is also one of the system's symbols.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> alt, vel, thrust = sp.symbols("h v u", real=True)   # a state named h
    >>> lander = fd.ControlAffineSystem([alt, vel], [vel, -1], [[0], [1]], [thrust])
    >>> euler = fd.euler_discretization(lander, 0.01)
    >>> euler.h, euler.step([100, 0], [1]).tolist()
    (h_, [100.0, 0.0])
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
    symbol ``hs`` (``target`` is ψ(x_{k+1}) as an expression when the base point is x_k).

    With P the images of R in its chart ψ and y the base point: when P¹(y, ·) ≡ ψ(y) the base
    point is x_k and ψ(x_{k+1}) = P²(x_k, hX(x_k, u_k)) (explicit in the chart, and explicit
    outright when ψ is the identity); when P²(y, ·) ≡ ψ(y) it is x_{k+1}; otherwise y is a
    further unknown.

    Parameters
    ----------
    system : ControlAffineSystem
    R : DiscretizationMap
        Not checked against the axioms here (see :func:`induced_scheme`).
    hs : sympy Symbol
        The step symbol.

    Returns
    -------
    dict
        ``residual``, ``x_next`` and ``aux`` (the keyword arguments of :class:`DiscreteSystem`);
        when the base point is x_k also ``F`` (None unless ψ is the identity) and ``target``.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> from fldisc.schemes import induced_parts
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
    >>> h = sp.Symbol("h", positive=True)
    >>> sorted(induced_parts(pend, fd.forward_euler_map(), h))
    ['F', 'aux', 'residual', 'target', 'x_next']
    >>> induced_parts(pend, fd.backward_euler_map(), h)["residual"].T
    Matrix([[-h*x2_next - x1 + x1_next, -h*(u - sin(x1_next)) - x2 + x2_next]])
    """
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
    discretization map (checked; NotADiscretizationMapError names the failing axiom).

    Parameters
    ----------
    system : ControlAffineSystem
    R : DiscretizationMap
    h : sympy Symbol or float
        A positive symbol (kept) or a positive number.

    Returns
    -------
    DiscreteSystem
        Explicit for the forward map; implicit otherwise, with the base point as further
        unknowns when it is neither x_k nor x_{k+1} (Newton starts from the Euler step and the
        midpoint of x_k and it).

    Raises
    ------
    NotADiscretizationMapError
        When R violates an axiom on ℝⁿ.
    InvalidInputError
        When ``system`` or R is of the wrong type.
    StepSizeError, SymbolClashError
        When h is not a valid step, or its symbol is one of the system's.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
    >>> back = fd.induced_scheme(pend, fd.backward_euler_map(), 0.1)
    >>> back.is_explicit, back.step([0.1, 0.0], [0.0]).round(6).tolist()
    (False, [0.099012, -0.009885])
    """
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
    A_h = (I − θhA)⁻¹(I + (1 − θ)hA), B_h = (I − θhA)⁻¹hB, in the step symbol ``h`` (default:
    ``sympy.Symbol("h", positive=True)``).

    Parameters
    ----------
    R : AffineMap
        A θ-family map.
    A, B : sympy Matrix or array-like
        n×n and n×m.
    h : sympy Symbol or number, optional
        The step.

    Returns
    -------
    A_h, B_h : sympy ImmutableMatrix
        Entries expanded.

    Raises
    ------
    InvalidInputError
        When R is not an AffineMap.

    Examples
    --------
    >>> import fldisc as fd
    >>> A, B = fd.brunovsky([2])
    >>> Ah, Bh = fd.linear_form(fd.forward_euler_map(), A, B)
    >>> Ah.tolist(), Bh.tolist()
    ([[1, h], [0, 1]], [[0], [h]])
    >>> fd.linear_form(fd.midpoint_map(), A, B)[1].tolist()
    [[h**2/2], [h]]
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
    transform of parameter α = θ — the same formula as :func:`linear_form`.

    Parameters
    ----------
    theta : float
        θ ∈ [0, 1].
    A, B : array-like
        n×n and n×m.
    h : float
        The step.

    Returns
    -------
    A_h, B_h : numpy.ndarray
        (n, n) and (n, m).

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> from fldisc.schemes import linear_form_numeric
    >>> A, B = fd.brunovsky([2])
    >>> Ah, Bh = linear_form_numeric(0.5, np.array(A, float), np.array(B, float), 0.1)
    >>> Ah.round(6).tolist(), Bh.round(6).tolist()
    ([[1.0, 0.1], [0.0, 1.0]], [[0.005], [0.1]])
    """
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

    Parameters
    ----------
    system : ControlAffineSystem
        The (extended) system, F + Gμ.
    lin : Linearization
        A linearization of ``system`` (gives Φ, α, β, A, B).
    R : AffineMap
        The θ-family map on the linear side (forward, backward, midpoint, ``theta_map``).
    h : sympy Symbol or float
        A positive symbol (kept) or a positive number.

    Returns
    -------
    FLScheme
        In z = Φ(ξ) and with its discrete feedback, z_{k+1} = A_h z_k + B_h v_k (see
        :meth:`FLScheme.certificate`).

    Raises
    ------
    InvalidInputError
        When the arguments are of the wrong types, ``lin`` linearizes another system, or R is
        not an :class:`~fldisc.maps.AffineMap`.
    NotADiscretizationMapError
        When R violates an axiom.
    StepSizeError, SymbolClashError
        When h is not a valid step, or its symbol is one of the system's (or v, z).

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
