"""Discrete-time control systems x_{k+1} = F(x_k, u_k), explicit or implicit, and their step.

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

from .._frozen import Frozen, Memo
from .._params import ParameterValues
from .._sym import fresh_symbol
from ..errors import (DimensionError, DomainError, InvalidInputError, NonFiniteError, StepSizeError,
                      SymbolClashError)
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
    whose names are ``taken``), or a positive finite number (then a fresh symbol named h, or ``h_``,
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


#: How many (parameter values, step) pairs :meth:`DiscreteSystem.numeric` keeps.
NUMERIC_CACHE_SIZE = 32


def suffixed(x, suffix: str, taken: set[str]) -> tuple[sp.Symbol, ...]:
    """Symbols named <x_i><suffix>, with more underscores while a name is taken.

    Parameters
    ----------
    x : sequence of sympy Symbol
    suffix : str
    taken : set of str
        Names to avoid.

    Returns
    -------
    tuple of sympy Symbol
        Real symbols, one per entry of x.

    Raises
    ------
    InvalidInputError
        When no free names are found.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.schemes.discrete import suffixed
    >>> suffixed(sp.symbols("x y"), "_next", {"x_next"})
    (x__next, y__next)
    """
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

    Notes
    -----
    Equality is identity: a discrete system (every scheme of fldisc is one) holds work derived
    from its inputs (compiled callables, caches), and two built separately are different objects
    even from equal inputs.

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
        self.x_next = tuple(x_next) if x_next is not None else suffixed(self.x, "_next", taken)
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
        self._numeric_memo = Memo(maxsize=NUMERIC_CACHE_SIZE)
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

    def step_size(self, h=None) -> float:
        """The numeric step: ``h`` checked, or the scheme's ``h_value`` when h is None.

        Parameters
        ----------
        h : float, optional
            A step (default: ``h_value``).

        Returns
        -------
        float

        Raises
        ------
        StepSizeError
            When h is None and the step is symbolic, or h is not a positive finite number.

        Examples
        --------
        >>> import fldisc as fd
        >>> euler = fd.examples.paper_example().scheme("euler")
        >>> euler.step_size(), euler.step_size(0.5)
        (0.01, 0.5)
        """
        if h is None:
            if self.h_value is None:
                raise StepSizeError(f"{self.name}: h is symbolic here; pass a numeric h")
            return self.h_value
        return step_value(h, self.name)

    def _xu(self, x, u):
        """(x, u) as float arrays, checked: shapes and finiteness."""
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if x.shape != (self.n,) or u.shape != (self.m,):
            raise DimensionError(f"{self.name}: x_k of shape {x.shape} and u_k of shape {u.shape}, "
                                 f"expected ({self.n},) and ({self.m},)")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
            raise NonFiniteError(f"{self.name}: x_k = {x.tolist()}, u_k = {u.tolist()} is not finite")
        return x, u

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
        x, u = self._xu(x, u)
        return self.numeric(params, self.step_size(h)).solve(x, u, start)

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
        x, u = self._xu(x, u)
        return self.numeric(params, self.step_size(h)).step(x, u)

    def numeric(self, params=None, h=None) -> "SchemeNumeric":
        """The scheme's numeric side bound to parameter values and a step: the step, Newton's
        solve and (for the feedback-linearizable schemes) the discrete feedback as float
        callables (see :class:`SchemeNumeric`).

        Kept per (parameter values, step) (the last ``NUMERIC_CACHE_SIZE``); thread-safe.

        Parameters
        ----------
        params : mapping, optional
            Values of the system's parameters (required when it has any).
        h : float, optional
            The step (default: ``h_value``; None for a symbolic step leaves ``h`` None, and
            only what needs no step can then be evaluated).

        Returns
        -------
        SchemeNumeric
            Of the scheme's own kind (:meth:`numeric_type`).

        Raises
        ------
        ParameterError
            When ``params`` is missing a value or holds a bad one.
        StepSizeError
            When h is not a positive finite number.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = ex.scheme("euler").numeric()
        >>> num.h, num.values, num is ex.scheme("euler").numeric()
        (0.01, ParameterValues(), True)
        >>> num.step(ex.x0, np.zeros(2)).round(4).tolist()
        [0.5024, 0.201, 0.1, 0.2, 0.0]
        """
        values = ParameterValues(self.params, self.system.param_values(params, self.name))
        hv = self.h_value if h is None else step_value(h, self.name)
        return self._numeric_memo.get((values, hv), lambda: self.numeric_type(self, values, hv))

    @property
    def numeric_type(self) -> type:
        """The :class:`SchemeNumeric` class of this kind of scheme."""
        return SchemeNumeric

    def __repr__(self) -> str:
        kind = "explicit" if self.is_explicit else "implicit"
        return f"DiscreteSystem({self.name!r}, {kind}, n={self.n}, m={self.m})"


class SchemeNumeric(Frozen):
    """A scheme bound to parameter values and a numeric step: its step and Newton's solve as
    float callables.

    Get it from :meth:`DiscreteSystem.numeric`. The methods take float arrays of the right
    shape and do not check them (they are the inner loop of simulations); the scheme's public
    :meth:`DiscreteSystem.step` checks its arguments and calls them. Immutable.

    Parameters
    ----------
    scheme : DiscreteSystem
    values : tuple of float
        The parameter values, checked.
    h : float or None
        The step, checked (None: a symbolic step without a value).

    Attributes
    ----------
    scheme : DiscreteSystem
    system : ControlAffineSystem
    values : tuple of float
        The parameter values (a named tuple of floats in the order of ``system.params``).
    h : float or None
        The step.
    n, m : int
        Numbers of states and inputs.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> mid = ex.scheme("lifted midpoint").numeric()
    >>> w = mid.solve(ex.x0, np.zeros(2))
    >>> w.shape, bool(abs(mid.step(ex.x0, np.zeros(2)) - w[:5]).max() < 1e-14)
    ((10,), True)
    """

    def __init__(self, scheme: DiscreteSystem, values, h):
        self.scheme = scheme
        self.system = scheme.system
        self.values = values
        self.h = h
        self.n, self.m = scheme.n, scheme.m
        self._hs = (h,)
        self._freeze()

    def _need_h(self) -> None:
        if self.h is None:
            raise StepSizeError(f"{self.scheme.name}: h is symbolic here; pass a numeric h")

    def solve(self, x, u, start=None, admissible=None) -> np.ndarray:
        """All unknowns (x_{k+1}, then the auxiliary ones) of one step, by Newton's method on the
        residual (analytic Jacobian).

        Parameters
        ----------
        x : numpy.ndarray, (n,)
            x_k (floats; not checked).
        u : numpy.ndarray, (m,)
            u_k.
        start : array-like, optional
            Newton's start for all unknowns (default: the scheme's guess, the explicit-Euler
            step).
        admissible : callable, optional
            w ↦ bool: the iteration is damped to stay where it holds (and may take eight times
            more iterations).

        Returns
        -------
        numpy.ndarray
            The unknowns in the order of ``scheme.unknowns``.

        Raises
        ------
        StepSizeError
            When the step is symbolic and no h was given.
        ConvergenceError, SingularPointError
            When Newton's method fails.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.scheme("lifted backward").numeric().solve(ex.x0, np.zeros(2)).shape
        (5,)
        """
        self._need_h()
        d, hs, pv = self.scheme, self._hs, self.values
        res, jac, guess = d._newton_funs
        w = guess(x, u, hs, pv)[:, 0] if start is None else np.array(start, dtype=float)
        with np.errstate(all="ignore"):
            return newton(lambda w: res(w, x, u, hs, pv), lambda w: jac(w, x, u, hs, pv), w,
                          tol=d.tol, maxiter=d.maxiter if admissible is None else 8 * d.maxiter,
                          scale=1.0 + float(np.max(np.abs(x))), admissible=admissible,
                          what=f"{d.name}: the step from x_k = {x.tolist()} with u_k = {u.tolist()}, "
                               f"h = {self.h}")

    def step(self, x, u) -> np.ndarray:
        """x_{k+1} from x_k and u_k: F evaluated (explicit schemes) or the residual solved by
        Newton's method from the scheme's guess (implicit ones).

        Parameters
        ----------
        x : numpy.ndarray, (n,)
            x_k (floats; not checked).
        u : numpy.ndarray, (m,)
            u_k.

        Returns
        -------
        numpy.ndarray, (n,)

        Raises
        ------
        StepSizeError
            When the step is symbolic and no h was given.
        DomainError
            When an explicit step is not finite (outside the domain of the scheme).
        ConvergenceError, SingularPointError
            When Newton's method fails on an implicit step.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.scheme("euler").numeric(h=0.1).step(ex.x0, np.array([1.0, 0.0])).round(3).tolist()
        [0.524, 0.21, 0.2, 0.2, 0.0]
        """
        d = self.scheme
        if not d.is_explicit:
            return self.solve(x, u)[: self.n]
        self._need_h()
        with np.errstate(all="ignore"):
            out = d._F_fun(x, u, self._hs, self.values)[:, 0]
        if not np.all(np.isfinite(out)):
            raise DomainError(f"{d.name}: the step from x_k = {x.tolist()} with u_k = "
                              f"{u.tolist()} is not finite (outside the domain of the scheme)")
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.scheme.name!r}, {self.values!r}, h={self.h})"
