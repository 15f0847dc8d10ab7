"""Systems that are not affine in the input, dx/dt = F(x, u), and the standard input extension
that makes them affine (paper: the remark after ``dyn_comp`` and the conclusion say the results
hold for general nonlinear systems).

The input extension puts an integrator in front of every input: the input becomes a state and
its rate ν the new input,

    dx/dt = F(x, u),   du/dt = ν,

a :class:`~fldisc.systems.ControlAffineSystem` on (x, u) with f = (F(x, u), 0) and g = (0, I). Its
linearizations, schemes and simulations are those of any control-affine system; the plant sees
u(t) = u_k + (t − t_k)ν_k when ν is held over a step. Holding ν = 0 is the zero-order hold of u.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

import sympy as sp

from ._frozen import Frozen
from ._params import param_values
from ._sym import as_matrix, as_symbols, check_symbols, fresh_symbols
from .errors import DimensionError, InvalidInputError
from .systems import ControlAffineSystem, check_evaluable


class NonlinearSystem(Frozen):
    """dx/dt = F(x, u), all in sympy; F need not be affine in u.

    Parameters
    ----------
    x, u : sequences of sympy Symbols
        States and inputs, disjoint.
    F : column of n sympy expressions
        The right-hand side, in x, u (and ``params``).
    params : sequence of sympy Symbols, optional
        Physical constants (as for :class:`~fldisc.systems.ControlAffineSystem`).
    name : str, optional
        Used in messages.

    Attributes
    ----------
    x, u, params : tuples of sympy Symbols
    F : sympy ImmutableMatrix (n×1)
    name : str

    Raises
    ------
    NotSympyError, ForeignSymbolError, DimensionError, InvalidInputError
        For symbols that are not sympy Symbols, expressions in other symbols, shapes that do not
        match, no state or no input, a symbol used twice, a name that is not a string.
    NotEvaluableError
        When F holds a function with no numeric value (an undefined ``sympy.Function``).

    Notes
    -----
    Equality is structural: two systems are equal when their states, inputs, parameters and F
    are, whatever their ``name`` (a label for messages and figures, excluded deliberately, so
    that the work cached for a system serves every system with the same equations); equal ones
    hash alike.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> q, qd, w = sp.symbols("q qdot Omega", real=True)
    >>> rotor = fd.NonlinearSystem([q, qd], [qd, w**2 - 1], [w], name="rotor")
    >>> rotor.is_affine, rotor.n, rotor.m
    (False, 2, 1)
    """

    def __init__(self, x, F, u, params: Sequence[sp.Symbol] = (), name: str = "system"):
        if not isinstance(name, str):
            raise InvalidInputError(f"NonlinearSystem: name must be a string, got {name!r}")
        self.name = name
        self.x = as_symbols(x, "x (states)", name)
        self.u = as_symbols(u, "u (inputs)", name)
        self.params = as_symbols(params, "params", name)
        clash = (set(self.x) & set(self.u)) | (set(self.params) & (set(self.x) | set(self.u)))
        if clash:
            raise InvalidInputError(f"{name}: symbols used twice among states, inputs and params: {clash}")
        if not self.x:
            raise DimensionError(f"{name}: a system needs at least one state")
        if not self.u:
            raise DimensionError(f"{name}: a control system needs at least one input (m = 0)")
        self.F = as_matrix(F, len(self.x), 1, "F", name)
        check_symbols(self.F, set(self.x) | set(self.u) | set(self.params), "F", name)
        check_evaluable(name, F=self.F)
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
        """F(x, u)."""
        return self.F

    @cached_property
    def is_affine(self) -> bool:
        """Whether F is affine in u (every second derivative in u vanishes identically)."""
        return all(sp.simplify(sp.diff(e, a, b)) == 0 for e in self.F for a in self.u for b in self.u)

    @cached_property
    def symbol_names(self) -> set[str]:
        """The names of every state, input and parameter symbol."""
        return {s.name for s in self.x + self.u + self.params}

    def param_values(self, params, owner: str | None = None) -> tuple[float, ...]:
        """The values of ``self.params`` from a mapping {symbol or name: number}, in order.

        Parameters
        ----------
        params : mapping or None
            {symbol or its name: number} for every parameter (None when there are none).
        owner : str, optional
            Named in the error message (default: the system's name).

        Returns
        -------
        tuple of float

        Raises
        ------
        ParameterError
            A missing, unknown or non-finite value.

        Examples
        --------
        >>> from fldisc.examples.nonaffine import hovering_rotor
        >>> hovering_rotor().system.param_values({"m": 1, "c": 2, "b": 0.5, "g": 9.81})
        (1.0, 2.0, 0.5, 9.81)
        """
        return param_values(self.params, params, owner or self.name)

    def _equations(self) -> tuple:
        return (self.x, self.u, self.params, self.F)

    def __eq__(self, other) -> bool:
        return isinstance(other, NonlinearSystem) and self._equations() == other._equations()

    def __hash__(self) -> int:
        return hash(self._equations())

    def __repr__(self) -> str:
        return f"NonlinearSystem({self.name!r}, n={self.n}, m={self.m})"


class InputExtension(ControlAffineSystem):
    """dx/dt = F(x, u), du/dt = ν: the input extension of a :class:`NonlinearSystem`, a
    control-affine system on (x, u) with input ν.

    Parameters
    ----------
    base : NonlinearSystem
    nu : sequence of m sympy Symbols, optional
        The new inputs (default: fresh symbols nu1, …).
    name : str, optional

    Attributes
    ----------
    base : NonlinearSystem
        The original system; the other attributes are those of a
        :class:`~fldisc.systems.ControlAffineSystem` with states ``base.x + base.u``.

    Raises
    ------
    InvalidInputError
        When ``base`` is not a NonlinearSystem or ``nu`` clashes with its symbols.
    DimensionError
        When ``nu`` does not have m symbols.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x, u = sp.symbols("x u", real=True)
    >>> fd.InputExtension(fd.NonlinearSystem([x], [sp.sin(u)], [u])).rhs.T
    Matrix([[sin(u), nu1]])
    """

    def __init__(self, base: NonlinearSystem, nu=None, name: str | None = None):
        if not isinstance(base, NonlinearSystem):
            raise InvalidInputError(f"input_extension: expected a NonlinearSystem, got {type(base).__name__}")
        n, m = base.n, base.m
        if nu is None:
            nu = fresh_symbols("nu", m, base.symbol_names, real=True)
        nu = as_symbols(nu, "nu (new inputs)", base.name)
        if len(nu) != m:
            raise DimensionError(f"{base.name}: {len(nu)} new inputs ν for m = {m} inputs")
        if set(s.name for s in nu) & base.symbol_names:
            raise InvalidInputError(f"{base.name}: the new inputs {nu} clash with its symbols")
        self.base = base
        f = sp.Matrix.vstack(sp.Matrix(base.F), sp.zeros(m, 1))
        g = sp.Matrix.vstack(sp.zeros(n, m), sp.eye(m))
        super().__init__(x=base.x + base.u, f=f, g=g, u=nu, params=base.params,
                         name=name or f"{base.name} with an integrator on each input")


def input_extension(system: NonlinearSystem, nu=None, name: str | None = None) -> InputExtension:
    """The input extension dx/dt = F(x, u), du/dt = ν of ``system`` (control-affine in ν).

    Parameters
    ----------
    system : NonlinearSystem
    nu : sequence of m sympy Symbols, optional
        The new inputs (default: fresh symbols nu1, …).
    name : str, optional

    Returns
    -------
    InputExtension

    Raises
    ------
    InvalidInputError, DimensionError
        As :class:`InputExtension`.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> q, qd, w = sp.symbols("q qdot Omega", real=True)
    >>> rotor = fd.NonlinearSystem([q, qd], [qd, w**2 - 1], [w], name="rotor")
    >>> ext = fd.input_extension(rotor)
    >>> ext.x, ext.u, ext.f.T, ext.g.T
    ((q, qdot, Omega), (nu1,), Matrix([[qdot, Omega**2 - 1, 0]]), Matrix([[0, 0, 1]]))
    """
    return InputExtension(system, nu, name)


__all__ = ["InputExtension", "NonlinearSystem", "input_extension"]
