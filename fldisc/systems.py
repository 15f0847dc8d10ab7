"""Control-affine systems, dynamic compensators and the extended system (paper: ``ctssys``,
``dyn_comp``, ``ext_sys``).

A :class:`ControlAffineSystem` is dx/dt = f(x) + g(x)u with x ∈ ℝⁿ, u ∈ ℝᵐ and the columns of g
generically independent. A :class:`DynamicCompensator` is dw/dt = γ(x, w) + δ(x, w)μ,
u = α(x, w) + β(x, w)μ; :func:`extend` composes the two into the control-affine system
dξ/dt = F(ξ) + G(ξ)μ on ξ = (x, w).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

import numpy as np
import sympy as sp

from ._frozen import Frozen
from ._params import param_values
from ._sym import as_matrix, as_symbols, check_symbols, generic_rank
from .domain import DomainCondition, domain_conditions
from .errors import DimensionError, InvalidInputError, NotEvaluableError, NotSympyError
from .numeric import compile_batch, compile_matrix, compile_scalar, unevaluable


class ControlAffineSystem(Frozen):
    """dx/dt = f(x) + g(x)u, all in sympy (paper: ``ctssys``).

    Parameters
    ----------
    x : sequence of sympy Symbol
        The n states, distinct.
    f : sympy Matrix or list
        The drift: a column (or flat list) of n expressions in x (and ``params``).
    g : sympy Matrix or nested list
        The n×m input matrix, expressions in x (and ``params``); its columns must be generically
        independent.
    u : sequence of sympy Symbol
        The m inputs, distinct and disjoint from x.
    params : sequence of sympy Symbol, optional
        Further symbols the expressions may contain (physical constants); they are treated as
        generic values in every rank test, and every numeric entry point takes their values as
        ``params={symbol or name: value}``.
    name : str, optional
        Used in messages (default ``"system"``).
    abstract : bool, optional
        True for a system that holds undefined functions on purpose (a generic vector field
        ``X(x)``), for symbolic work only (schemes, their residuals): the check that every
        function has a numeric value is skipped, and a numeric call on it raises
        NotEvaluableError. Default False.

    Attributes
    ----------
    x, u, params : tuple of sympy Symbol
        States, inputs and parameters, in the order given.
    f, g : sympy ImmutableMatrix
        The drift (n×1) and the input matrix (n×m).
    n, m : int
        Numbers of states and inputs.
    rhs : sympy ImmutableMatrix
        f(x) + g(x)u.
    name : str
    abstract : bool

    Raises
    ------
    NotSympyError
        When x, u or params are not sympy Symbols, or f, g are neither sympy nor lists.
    InvalidInputError
        When ``name`` is not a string, a symbol is repeated or used twice among states, inputs and
        parameters, or an entry holds I, NaN or an infinity.
    NonFiniteError
        When f or g holds a non-finite float.
    DimensionError
        When n = 0 or m = 0, f or g has the wrong shape, or the columns of g are not
        independent (generic rank < m).
    ForeignSymbolError
        When f or g contains a symbol that is neither a state nor a declared parameter.
    NotEvaluableError
        When f or g holds a function with no numeric value (an undefined
        ``sympy.Function("phi")(x1)``, DiracDelta); the message names it. Not raised for an
        ``abstract`` system.
    UndecidedError
        When no sampled point lies in the domain of g, so its rank cannot be decided.

    Notes
    -----
    The object is immutable. Symbol assumptions matter: a state declared ``positive=True`` (a
    tank level) is sampled at positive values in every rank test.

    Equality is structural: two systems (of this class or a subclass: ExtendedSystem,
    InputExtension) are equal when their states, inputs, parameters, f and g are, whatever their
    ``name`` (a label for messages and figures, excluded deliberately, so that the work cached
    for a system serves every system with the same equations); equal ones hash alike.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u, b = sp.symbols("x1 x2 u b", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [b]], [u], params=[b])
    >>> pend.n, pend.m, pend.params
    (2, 1, (b,))
    >>> pend.rhs.T
    Matrix([[x2, b*u - sin(x1)]])

    A symbol that is not declared is refused:

    >>> fd.ControlAffineSystem([x1, x2], [x2, -b * sp.sin(x1)], [[0], [1]], [u])
    Traceback (most recent call last):
    ...
    fldisc.errors.ForeignSymbolError: system: f contains symbols that are not states, inputs or parameters: b
    """

    def __init__(self, x, f, g, u, params: Sequence[sp.Symbol] = (), name: str = "system", *,
                 abstract: bool = False):
        if not isinstance(name, str):
            raise InvalidInputError(f"ControlAffineSystem: name must be a string, got {name!r}")
        self.name = name
        self.x = as_symbols(x, "x (states)", name)
        self.u = as_symbols(u, "u (inputs)", name)
        self.params = as_symbols(params, "params", name)
        clash = (set(self.x) & set(self.u)) | (set(self.params) & (set(self.x) | set(self.u)))
        if clash:
            raise InvalidInputError(f"{name}: symbols used twice among states, inputs and params: {clash}")
        n, m = len(self.x), len(self.u)
        if n == 0:
            raise DimensionError(f"{name}: a system needs at least one state")
        if m == 0:
            raise DimensionError(f"{name}: a control system needs at least one input (m = 0)")
        self.f = as_matrix(f, n, 1, "f", name)
        self.g = as_matrix(g, n, m, "g", name)
        allowed = set(self.x) | set(self.params)
        check_symbols(self.f, allowed, "f", name)
        check_symbols(self.g, allowed, "g", name)
        self.abstract = bool(abstract)
        if not self.abstract:
            check_evaluable(name, f=self.f, g=self.g)
        rank = generic_rank(self.g, self.x + self.params, what=f"{name}: g")
        if rank < m:
            raise DimensionError(
                f"{name}: the columns of g are not independent (generic rank {rank} < m = {m})")
        self._freeze()

    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.x)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return len(self.u)

    @property
    def rhs(self) -> sp.ImmutableMatrix:
        """The right-hand side f(x) + g(x)u."""
        return sp.ImmutableMatrix(self.f + self.g * sp.Matrix(self.u))

    def param_values(self, params, owner: str | None = None) -> tuple[float, ...]:
        """The values of ``self.params`` from a mapping {symbol or name: number}, in order.

        Parameters
        ----------
        params : mapping or None
            {symbol or its name: real number}; None (or ``{}``) only when the system declares no
            parameters.
        owner : str, optional
            Named in error messages (default: the system's name).

        Returns
        -------
        tuple of float
            One value per declared parameter, in the order of ``self.params``.

        Raises
        ------
        ParameterError
            When a value is missing, a key names no parameter, a parameter is given twice, or a
            value is not a finite real number or breaks the symbol's sign assumption.

        Examples
        --------
        >>> import fldisc as fd
        >>> car = fd.examples.kinematic_car().system
        >>> car.params, car.param_values({"L": 2.5})
        ((L,), (2.5,))
        >>> car.param_values({"L": 0})
        Traceback (most recent call last):
        ...
        fldisc.errors.ParameterError: kinematic car: the parameter L is declared positive, got 0.0
        """
        return param_values(self.params, params, owner or self.name)

    @cached_property
    def symbol_names(self) -> set[str]:
        """The names of every state, input and parameter symbol (fldisc's own symbols avoid them)."""
        return {s.name for s in self.x + self.u + self.params}

    @cached_property
    def rhs_scalar(self):
        """(x, u, values) ↦ f(x) + g(x)u as a list of n floats, in pure Python (``math``: no
        array per call, for the right-hand side of an ODE solver); ``values`` are the
        parameters' values in the order of ``params`` (as :meth:`param_values` gives them).

        Examples
        --------
        >>> import fldisc as fd
        >>> car = fd.examples.kinematic_car().system
        >>> car.rhs_scalar([0.0, 0.0, 0.0, 0.0], [1.0, 0.5], car.param_values({"L": 2.0}))
        [1.0, 0.0, 0.0, 0.5]
        """
        return compile_scalar(self.rhs, self.x, self.u, self.params)

    @cached_property
    def rhs_numeric(self):
        """(x, u, values) ↦ f(x) + g(x)u as an (n, 1) numpy array; ``values`` as for
        :attr:`rhs_scalar`.

        Examples
        --------
        >>> import fldisc as fd
        >>> car = fd.examples.kinematic_car().system
        >>> car.rhs_numeric([0.0, 0.0, 0.0, 0.0], [1.0, 0.5], (2.0,)).ravel().tolist()
        [1.0, 0.0, 0.0, 0.5]
        """
        return compile_matrix(self.rhs, self.x, self.u, self.params)

    @cached_property
    def domain(self) -> tuple[DomainCondition, ...]:
        """The declared domain: the states' sign assumptions and the arguments of even roots and
        logarithms in f and g (see :func:`domain_conditions`); empty for a system on ℝⁿ.

        Examples
        --------
        >>> import fldisc as fd
        >>> [c.text for c in fd.examples.paper_example().system.domain]
        []
        """
        return domain_conditions(list(self.f) + list(self.g), self.x)

    @cached_property
    def _domain_fun(self):
        return compile_batch(sp.Matrix([c.expr for c in self.domain]), self.x, self.params)

    def domain_margins(self, points, values) -> np.ndarray:
        """The values of the domain's expressions at ``points`` (positive inside).

        Parameters
        ----------
        points : array-like, (N, n) or (n,)
            States.
        values : sequence of float
            The parameters' values in the order of ``params`` (as :meth:`param_values` gives).

        Returns
        -------
        numpy.ndarray, (N, len(domain))

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x = sp.Symbol("x", positive=True)
        >>> u = sp.Symbol("u", real=True)
        >>> tank = fd.ControlAffineSystem([x], [-sp.sqrt(x)], [[1]], [u], name="tank")
        >>> tank.domain_margins([[2.0], [-1.0]], ()).tolist()
        [[2.0], [-1.0]]
        """
        X = np.atleast_2d(np.asarray(points, dtype=float))
        if not self.domain:
            return np.empty((len(X), 0))
        with np.errstate(all="ignore"):
            return self._domain_fun(X, values)

    def domain_message(self, point, values) -> str | None:
        """None when ``point`` lies in the declared domain, else a sentence naming the first
        condition that fails, its origin and the value (the fast form of
        :meth:`domain_violation`, with the parameters' values in order).

        Parameters
        ----------
        point : array-like, (n,)
        values : sequence of float
            The parameters' values in the order of ``params``.

        Returns
        -------
        str or None

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x = sp.Symbol("x", positive=True)
        >>> u = sp.Symbol("u", real=True)
        >>> tank = fd.ControlAffineSystem([x], [-sp.sqrt(x)], [[1]], [u], name="tank")
        >>> tank.domain_message([-0.6], ())
        'x > 0 fails (x is declared positive): x = -0.6'
        """
        if not self.domain:
            return None
        margins = self.domain_margins(point, values)[0]
        for c, value in zip(self.domain, margins):
            if not c.holds(value):
                return f"{c.text} fails ({c.reason}): {sp.sstr(c.expr)} = {value:.6g}"
        return None

    def domain_violation(self, point, params=None) -> str | None:
        """None when ``point`` lies in the declared domain (see :attr:`domain`), else a sentence
        that names the failing condition, where it comes from and its value.

        Parameters
        ----------
        point : array-like, (n,)
            A state.
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        str or None

        Raises
        ------
        DimensionError
            When ``point`` does not have n entries.
        ParameterError
            When ``params`` is missing a value or holds a bad one.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> x1 = sp.Symbol("x1", positive=True)
        >>> x2, u = sp.symbols("x2 u", real=True)
        >>> s = fd.ControlAffineSystem([x1, x2], [x2, 1 / x1], [[0], [1]], [u], name="pole")
        >>> s.domain_violation([0.5, 0.0]) is None
        True
        >>> s.domain_violation([-0.6, 0.0])
        'x1 > 0 fails (x1 is declared positive): x1 = -0.6'
        """
        x = np.asarray(point, dtype=float).reshape(-1)
        if x.shape != (self.n,):
            raise DimensionError(f"{self.name}: the point has shape {np.shape(point)}, expected ({self.n},)")
        return self.domain_message(x, self.param_values(params))

    def g_column(self, i: int) -> sp.ImmutableMatrix:
        """The input vector field g_i (0-based).

        Parameters
        ----------
        i : int
            Column index, 0 ≤ i < m (negative indices count from the end, as in sympy).

        Returns
        -------
        sympy ImmutableMatrix
            The n×1 column g[:, i].

        Raises
        ------
        IndexError
            When ``i`` is out of range.

        Examples
        --------
        >>> import fldisc as fd
        >>> fd.examples.paper_example().system.g_column(1).T
        Matrix([[2*x2*x4, x4, 0, x3 + 1]])
        """
        return sp.ImmutableMatrix(self.g[:, i])

    @property
    def key(self) -> tuple:
        """A hashable identity used for caching symbolic work."""
        return (self.x, self.u, self.params, self.f, self.g)

    def __eq__(self, other) -> bool:
        return isinstance(other, ControlAffineSystem) and self.key == other.key

    def __hash__(self) -> int:
        return hash(self.key)

    def __repr__(self) -> str:
        return f"ControlAffineSystem({self.name!r}, n={self.n}, m={self.m})"


def check_evaluable(name: str, **parts) -> None:
    """Raise NotEvaluableError naming the functions of the matrices ``parts`` (keyword: the
    part's name in the message) that have no numeric value.

    Parameters
    ----------
    name : str
        The system's name, first in the message.
    **parts : sympy Matrix
        E.g. ``f=…, g=…``.

    Raises
    ------
    NotEvaluableError
        When an entry holds an undefined Function, DiracDelta or another function numpy and
        scipy cannot evaluate.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc.systems import check_evaluable
    >>> x = sp.Symbol("x")
    >>> check_evaluable("demo", f=sp.Matrix([sp.besselj(0, x)]))
    >>> check_evaluable("demo", f=sp.Matrix([sp.Function("phi")(x)]))
    Traceback (most recent call last):
    ...
    fldisc.errors.NotEvaluableError: demo: f holds phi(x), which fldisc cannot evaluate numerically ...
    """
    for what, mat in parts.items():
        bad = unevaluable(list(mat))
        if bad:
            raise NotEvaluableError(f"{name}: {what} holds {', '.join(map(str, bad))}, which fldisc cannot "
                                    f"evaluate numerically (every rank test and simulation needs values); "
                                    f"give each function a formula, or make its value a parameter")


class DynamicCompensator(Frozen):
    """dw/dt = γ(x, w) + δ(x, w)μ, u = α(x, w) + β(x, w)μ (paper: ``dyn_comp``).

    w has q components, μ has p components; γ is q×1, δ is q×p, α is m×1, β is m×p, with m the
    number of inputs of the plant. The state x of the plant is bound by :func:`extend`, which
    checks that the expressions use only (x, w).

    Parameters
    ----------
    w : sequence of sympy Symbol
        The q compensator states (q = 0 is allowed: a static feedback).
    gamma, delta : sympy Matrix or list
        γ (q×1) and δ (q×p); ignored when q = 0.
    alpha, beta : sympy Matrix or list
        α (m×1, also as a flat list) and β (m×p).
    mu : sequence of sympy Symbol
        The p ≥ 1 new inputs, disjoint from w.
    name : str, optional
        Used in messages (default ``"compensator"``).

    Attributes
    ----------
    w, mu : tuple of sympy Symbol
    gamma, delta, alpha, beta : sympy ImmutableMatrix
    q : int
        Number of compensator states.
    name : str

    Raises
    ------
    NotSympyError
        When w or mu are not Symbols, or alpha (or another matrix) is neither sympy nor a list.
    InvalidInputError
        When w and mu share a symbol, or a symbol is repeated.
    DimensionError
        When p = 0 or a matrix has the wrong shape.

    Notes
    -----
    Equality is structural: two compensators are equal when their w, μ, γ, δ, α and β are,
    whatever their ``name`` (a label for messages and figures, excluded deliberately, so that
    equal equations are one compensator); equal ones hash alike.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> w, mu = sp.symbols("w mu", real=True)
    >>> comp = fd.DynamicCompensator([w], gamma=[0], delta=[[1]], alpha=[w], beta=[[0]], mu=[mu])
    >>> comp.q, comp.alpha.T
    (1, Matrix([[w]]))
    """

    def __init__(self, w, gamma, delta, alpha, beta, mu, name: str = "compensator"):
        self.name = name
        self.w = as_symbols(w, "w (compensator states)", name)
        self.mu = as_symbols(mu, "mu (new inputs)", name)
        if set(self.w) & set(self.mu):
            raise InvalidInputError(f"{name}: w and mu share symbols {set(self.w) & set(self.mu)}")
        q, p = len(self.w), len(self.mu)
        if p == 0:
            raise DimensionError(f"{name}: the compensator needs at least one new input μ")
        self.gamma = as_matrix(gamma, q, 1, "gamma", name) if q else sp.ImmutableMatrix(0, 1, [])
        self.delta = as_matrix(delta, q, p, "delta", name) if q else sp.ImmutableMatrix(0, p, [])
        if not isinstance(alpha, (sp.MatrixBase, list, tuple)):
            raise NotSympyError(f"{name}: alpha must be a sympy Matrix or a list, got {type(alpha).__name__}")
        try:
            alpha_m = sp.Matrix(alpha) if not isinstance(alpha, sp.MatrixBase) else alpha
            m = alpha_m.shape[0] if alpha_m.shape[1] == 1 else alpha_m.shape[1]
        except (TypeError, ValueError, sp.SympifyError):  # let as_matrix say what is wrong
            m = len(alpha)
        self.alpha = as_matrix(alpha, m, 1, "alpha", name)
        self.beta = as_matrix(beta, m, p, "beta", name)
        self._freeze()

    @property
    def q(self) -> int:
        """Number of compensator states."""
        return len(self.w)

    def _equations(self) -> tuple:
        return (self.w, self.mu, self.gamma, self.delta, self.alpha, self.beta)

    def __eq__(self, other) -> bool:
        return isinstance(other, DynamicCompensator) and self._equations() == other._equations()

    def __hash__(self) -> int:
        return hash(self._equations())

    def __repr__(self) -> str:
        return f"DynamicCompensator({self.name!r}, q={self.q}, inputs={len(self.mu)})"


class ExtendedSystem(ControlAffineSystem):
    """The extended system (paper: ``ext_sys``) on ξ = (x, w) with input μ.

    F = (f + gα, γ), G = (gβ, δ). It is a :class:`ControlAffineSystem`; it also remembers the
    plant (``base``) and the compensator, so that the plant input u = α + βμ can be recovered.
    Built by :func:`extend`.

    Parameters
    ----------
    base : ControlAffineSystem
        The plant dx/dt = f(x) + g(x)u.
    compensator : DynamicCompensator
        Its α must have m rows (one per plant input).

    Attributes
    ----------
    base : ControlAffineSystem
    compensator : DynamicCompensator
    x : tuple of sympy Symbol
        ξ = (x, w).
    u : tuple of sympy Symbol
        The new inputs μ.
    f, g : sympy ImmutableMatrix
        F and G, entries expanded.
    plant_input : sympy ImmutableMatrix
        u = α + βμ in (ξ, μ).

    Raises
    ------
    InvalidInputError
        When the arguments are not a system and a compensator, or the compensator's symbols
        clash with the plant's.
    DimensionError
        When α does not have m rows.
    ForeignSymbolError
        When γ, δ, α or β contain symbols other than (x, w) and the plant's parameters.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> ext = ex.extended
    >>> ext.x, ext.u
    ((x1, x2, x3, x4, w), (mu1, mu2))
    >>> ext.plant_input.T
    Matrix([[mu1, w]])
    """

    def __init__(self, base: ControlAffineSystem, compensator: DynamicCompensator):
        if not isinstance(base, ControlAffineSystem):
            raise InvalidInputError(f"extend: the first argument must be a ControlAffineSystem, got "
                                    f"{type(base).__name__}")
        if not isinstance(compensator, DynamicCompensator):
            raise InvalidInputError(f"extend: the second argument must be a DynamicCompensator, got "
                                    f"{type(compensator).__name__}")
        c = compensator
        if c.alpha.rows != base.m:
            raise DimensionError(
                f"{c.name}: alpha has {c.alpha.rows} rows but {base.name} has m = {base.m} inputs")
        clash = set(c.w) & (set(base.x) | set(base.u) | set(base.params))
        if clash or set(c.mu) & (set(base.x) | set(base.params)):
            raise InvalidInputError(f"{c.name}: symbols clash with {base.name}: {clash or set(c.mu)}")
        allowed = set(base.x) | set(c.w) | set(base.params)
        for what in ("gamma", "delta", "alpha", "beta"):
            check_symbols(getattr(c, what), allowed, what, c.name)
        F = sp.Matrix.vstack(base.f + base.g * c.alpha, sp.Matrix(c.gamma))
        G = sp.Matrix.vstack(base.g * c.beta, sp.Matrix(c.delta))
        self.base = base
        self.compensator = c
        super().__init__(x=base.x + c.w, f=F.applyfunc(sp.expand), g=G.applyfunc(sp.expand),
                         u=c.mu, params=base.params, name=f"{base.name} extended by {c.name}")

    @property
    def plant_input(self) -> sp.ImmutableMatrix:
        """u = α(x, w) + β(x, w)μ as an expression in (ξ, μ) (an m×1 matrix)."""
        c = self.compensator
        return sp.ImmutableMatrix(c.alpha + c.beta * sp.Matrix(c.mu))


def extend(system: ControlAffineSystem, compensator: DynamicCompensator) -> ExtendedSystem:
    """The extended system of ``system`` under ``compensator`` (paper: ``ext_sys``).

    dξ/dt = F(ξ) + G(ξ)μ on ξ = (x, w), with F = (f + gα, γ) and G = (gβ, δ).

    Parameters
    ----------
    system : ControlAffineSystem
        The plant.
    compensator : DynamicCompensator
        Its expressions may use the plant's states and parameters and its own states w.

    Returns
    -------
    ExtendedSystem

    Raises
    ------
    InvalidInputError
        When the arguments are of the wrong types or their symbols clash.
    DimensionError
        When α does not have one row per plant input, or G has dependent columns.
    ForeignSymbolError
        When the compensator uses symbols outside (x, w) and the plant's parameters.

    Examples
    --------
    An integrator on the input of a pendulum (u = w, dw/dt = μ):

    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u, w, mu = sp.symbols("x1 x2 u w mu", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u], name="pendulum")
    >>> comp = fd.DynamicCompensator([w], [0], [[1]], [w], [[0]], [mu], name="integrator")
    >>> ext = fd.extend(pend, comp)
    >>> ext.x, ext.f.T, ext.g.T
    ((x1, x2, w), Matrix([[x2, w - sin(x1), 0]]), Matrix([[0, 0, 1]]))
    """
    return ExtendedSystem(system, compensator)
