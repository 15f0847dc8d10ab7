"""Control-affine systems, dynamic compensators and the extended system (paper: ``ctssys``,
``dyn_comp``, ``ext_sys``).

A :class:`ControlAffineSystem` is dx/dt = f(x) + g(x)u with x ∈ ℝⁿ, u ∈ ℝᵐ and the columns of g
generically independent. A :class:`DynamicCompensator` is dw/dt = γ(x, w) + δ(x, w)μ,
u = α(x, w) + β(x, w)μ; :func:`extend` composes the two into the control-affine system
dξ/dt = F(ξ) + G(ξ)μ on ξ = (x, w).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from functools import cached_property

from ._frozen import Frozen
from ._params import param_values
from ._sym import as_matrix, as_symbols, check_symbols, generic_rank
from .errors import DimensionError, InvalidInputError, NotSympyError


class ControlAffineSystem(Frozen):
    """dx/dt = f(x) + g(x)u, all in sympy.

    Parameters
    ----------
    x, u : sequences of sympy Symbols (states, inputs), disjoint.
    f : column of n expressions in x (and ``params``).
    g : n×m matrix of expressions in x (and ``params``).
    params : further symbols the expressions may contain (physical constants); they are treated
        as generic values in every rank test, and every numeric entry point takes their values
        as ``params={symbol or name: value}``.
    name : used in messages.

    The object is immutable. Symbol assumptions matter: a state declared ``positive=True`` (a
    tank level) is sampled at positive values in every rank test.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u, b = sp.symbols("x1 x2 u b", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [b]], [u], params=[b])
    >>> pend.n, pend.m, pend.params
    (2, 1, (b,))
    >>> pend.rhs.T
    Matrix([[x2, b*u - sin(x1)]])
    """

    def __init__(self, x, f, g, u, params: Sequence[sp.Symbol] = (), name: str = "system"):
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
        """The values of ``self.params`` from a mapping {symbol or name: number}, in order
        (ParameterError names a missing, unknown or non-finite one)."""
        return param_values(self.params, params, owner or self.name)

    @cached_property
    def symbol_names(self) -> set[str]:
        """The names of every state, input and parameter symbol (fldisc's own symbols avoid them)."""
        return {s.name for s in self.x + self.u + self.params}

    @cached_property
    def _rhs_scalar(self):
        """(x, u, params) ↦ f(x) + g(x)u as a list of floats (pure Python: reference solutions)."""
        from .numeric import compile_scalar

        return compile_scalar(self.rhs, self.x, self.u, self.params)

    @cached_property
    def _rhs_fun(self):
        """(x, u, params) ↦ f(x) + g(x)u as an (n, 1) array."""
        from .numeric import compile_matrix

        return compile_matrix(self.rhs, self.x, self.u, self.params)

    def to_control(self, params=None, name: str | None = None):
        """This system as a continuous-time python-control ``NonlinearIOSystem`` (``dt = 0``;
        see :func:`fldisc.interop.continuous_to_control`)."""
        from .interop import continuous_to_control

        return continuous_to_control(self, params, name)

    def g_column(self, i: int) -> sp.ImmutableMatrix:
        """The input vector field g_i (0-based)."""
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


class DynamicCompensator(Frozen):
    """dw/dt = γ(x, w) + δ(x, w)μ, u = α(x, w) + β(x, w)μ (paper: ``dyn_comp``).

    w has q components, μ has p components; γ is q×1, δ is q×p, α is m×1, β is m×p, with m the
    number of inputs of the plant. The state x of the plant is bound by :func:`extend`, which
    checks that the expressions use only (x, w).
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

    def __repr__(self) -> str:
        return f"DynamicCompensator({self.name!r}, q={self.q}, inputs={len(self.mu)})"


class ExtendedSystem(ControlAffineSystem):
    """The extended system (paper: ``ext_sys``) on ξ = (x, w) with input μ.

    F = (f + gα, γ), G = (gβ, δ). It is a :class:`ControlAffineSystem`; it also remembers the
    plant (``base``) and the compensator, so that the plant input u = α + βμ can be recovered.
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
        """u = α(x, w) + β(x, w)μ as an expression in (ξ, μ)."""
        c = self.compensator
        return sp.ImmutableMatrix(c.alpha + c.beta * sp.Matrix(c.mu))


def extend(system: ControlAffineSystem, compensator: DynamicCompensator) -> ExtendedSystem:
    """The extended system of ``system`` under ``compensator`` (paper: ``ext_sys``)."""
    return ExtendedSystem(system, compensator)
