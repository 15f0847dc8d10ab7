"""Relative degrees of outputs and the linearization they give (``linearize_by_outputs``)."""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from .. import _singular
from .._frozen import memoized
from .._params import param_point
from .._sym import as_matrix, as_point, check_symbols
from ..budget import Budget
from ..errors import DimensionError, InvalidInputError, RelativeDegreeError, SingularDecouplingError
from ..geometry import lie_derivative
from ..pointwise.generic import generic_rank
from ..systems import ControlAffineSystem
from .formulas import linearizing_formulas
from .static import require_system
from .transform import Linearization

_SINGLE_INPUT = ("a dynamic compensator cannot help a single-input system (it is dynamically feedback "
                 "linearizable only if it is statically so: Charlet, Lévine & Marino 1989)")


def _compensator_hint(system, multi: str) -> str:
    return multi if system.m > 1 else _SINGLE_INPUT


def relative_degree(system: ControlAffineSystem, y, near: dict | None = None, progress=None) -> tuple[int, list]:
    """The relative degree r of a scalar output y and the chain y, L_f y, …, L_f^{r} y.

    r is the smallest k ≥ 1 such that the row L_g L_f^{k−1} y is not identically zero: decided
    at random points (:func:`fldisc.pointwise.generic.generic_rank`: exactly in a prime field for
    rational data, where "identically zero" is wrong with probability at most (D/p)² for a row
    of degree D, p = 2⁶¹ − 1; in 60-digit floating point otherwise, near ``near`` when given).
    Raises RelativeDegreeError if there is none up to n.

    Parameters
    ----------
    system : ControlAffineSystem
    y : sympy expression
        The output, in the states (and parameters).
    near : dict, optional
        An operating point {symbol: number}: the rank tests sample near it.
    progress : None, True, callable or Budget, optional
        Reports after each Lie derivative (see :class:`fldisc.budget.Budget`).

    Returns
    -------
    r : int
    chain : list of sympy expressions
        y, L_f y, …, L_f^r y (r + 1 entries, expanded).

    Raises
    ------
    RelativeDegreeError
        When L_g L_f^k y vanishes identically for every k < n.
    InvalidInputError
        When ``system`` is not a ControlAffineSystem.
    NotSympyError
        When y is not sympy.
    ForeignSymbolError
        When y contains a symbol that is neither a state nor a parameter.
    UndecidedError
        When no sampled point lies in the domain.

    Examples
    --------
    >>> import fldisc as fd
    >>> plant = fd.examples.paper_example().system
    >>> x1, x2, x3, x4 = plant.x
    >>> fd.relative_degree(plant, x1 - x2**2)
    (2, [x1 - x2**2, x2, x3])
    """
    system = require_system(system, "relative_degree")
    x = system.x
    y = as_matrix([y], 1, 1, "the output", system.name)[0]
    check_symbols(y, set(x) | set(system.params), "the output", system.name)
    chain = [sp.expand(y)]
    with Budget(f"relative_degree({y})", progress, total=system.n) as budget:
        for r in range(1, system.n + 1):
            budget.step(f"L_g L_f^{r - 1} of {y}")
            row = sp.Matrix([[lie_derivative(chain[-1], system.g_column(k), x) for k in range(system.m)]])
            chain.append(lie_derivative(chain[-1], system.f, x))
            if generic_rank(row, x + system.params, near=near, what=f"L_g L_f^{r - 1} of {y}") > 0:
                return r, chain
    raise RelativeDegreeError(f"{system.name}: the output {y} has no relative degree ≤ n = {system.n}: "
                              f"L_g L_f^k y vanishes identically for k < n")


def linearize_by_outputs(system: ControlAffineSystem, outputs: Sequence, at=None, params=None, progress=None,
                         timeout=None) -> Linearization:
    """The static feedback linearization of ``system`` with the given linearizing outputs.

    Parameters
    ----------
    system : ControlAffineSystem
    outputs : sequence of m sympy expressions in the states (and parameters)
    at : sequence of n numbers, optional
        An operating point: relative degrees are decided near it, and it must be regular.
    params : mapping, optional
        Parameter values for the check at ``at``.
    progress : None, True, callable or Budget, optional
        Reports at each relative degree, the decoupling matrix and the formulas (see
        :class:`fldisc.budget.Budget`); a callable may raise to stop the call.
    timeout : float, optional
        Seconds allowed; TimeLimitError names the step reached.

    Returns
    -------
    Linearization
        Remembered on the system: the relative degrees once per outputs and operating point
        (``at`` and ``params``), the linearization once per outputs and relative degrees.

    Raises
    ------
    RelativeDegreeError
        When the outputs have no vector relative degree, or the degrees do not add up to n (the
        message gives the degrees and says what to try).
    SingularDecouplingError
        When the decoupling matrix Γ is singular everywhere.
    SingularPointError, DomainError
        When ``at`` lies on the singular set or outside the domain of Φ.
    InvalidInputError
        When ``system`` is not a ControlAffineSystem or ``outputs`` is not a list.
    DimensionError
        When there is not one output per input, or ``at`` has the wrong length.
    ForeignSymbolError
        When an output contains symbols that are neither states nor parameters.
    ParameterError
        When ``params`` is missing a value or holds a bad one.
    TimeLimitError
        When ``timeout`` runs out.

    See Also
    --------
    fldisc.Linearization : The linearizing coordinates and feedback of a system.
    fldisc.FeedbackLaw : The linearizing feedback with a linear law v = Kz.
    fldisc.static_fl_test : Static feedback linearizability of a continuous-time system.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
    >>> lin = fd.linearize_by_outputs(pend, [x1])
    >>> lin.phi.T, lin.feedback.T
    (Matrix([[x1, x2]]), Matrix([[v1 + sin(x1)]]))

    The plant of Example 1 needs its compensator: its outputs do not reach n = 4.

    >>> ex = fd.examples.paper_example()
    >>> fd.linearize_by_outputs(ex.system, list(ex.outputs))
    Traceback (most recent call last):
    ...
    fldisc.errors.RelativeDegreeError: Example 1: the outputs [x1 - x2**2, x4] have relative degrees [2, 1], ...
    """
    system = require_system(system, "linearize_by_outputs")
    if isinstance(outputs, sp.MatrixBase):
        outputs = list(outputs)
    if isinstance(outputs, sp.Expr) and system.m == 1:
        outputs = [outputs]
    if not isinstance(outputs, (list, tuple)):
        raise InvalidInputError(f"linearize_by_outputs: outputs must be a list of {system.m} expressions "
                                f"in the states of {system.name}, got {type(outputs).__name__}")
    ys = as_matrix(list(outputs), len(outputs), 1, "outputs", system.name)
    if len(ys) != system.m:
        raise DimensionError(f"{system.name}: {len(ys)} outputs given for m = {system.m} inputs; "
                             f"linearizing outputs come one per input")
    check_symbols(ys, set(system.x) | set(system.params), "outputs", system.name)
    point = None if at is None else as_point(system.x, at, "at", "linearize_by_outputs")
    pp = param_point(system.params, params, "linearize_by_outputs")
    near = None if point is None else {**point, **pp}
    ys = tuple(ys)
    where = None if near is None else tuple(near.items())
    with Budget(f"linearize_by_outputs({system.name})", progress, timeout, total=len(ys) + 2) as budget:
        degrees = memoized(system, ("relative degrees", ys, where), lambda: _degrees(system, ys, near, budget))
        budget.step("Φ, α and β")
        lin = memoized(system, ("linearization", ys, degrees), lambda: _linearization(system, ys, degrees))
    if point is not None:
        if pp or not system.params:
            lin.check_regular(at, params)
        else:  # parameters generic: the point must be regular for generic parameter values
            _singular.check_point_generic(lin, point)
    return lin


def _degrees(system: ControlAffineSystem, ys: tuple, near, budget: Budget) -> tuple[int, ...]:
    """The relative degrees of the outputs (decided near ``near``, generically when it is None),
    or the error that says why they do not linearize the system."""
    x = system.x
    degrees, chains = [], []
    for y in ys:
        budget.step(f"relative degree of {y}")
        r, chain = relative_degree(system, y, near, progress=budget)
        degrees.append(r)
        chains.append(chain)
    if sum(degrees) != system.n:
        raise RelativeDegreeError(
            f"{system.name}: the outputs {list(ys)} have relative degrees {degrees}, which add up to "
            f"{sum(degrees)} ≠ n = {system.n}: they do not linearize the whole state. Try outputs of "
            f"higher relative degree (static_fl_test tells whether any exist), or "
            + _compensator_hint(system, "a dynamic compensator (integrators on the inputs) and linearize "
                                        "the extended system"))
    gamma = sp.Matrix([[lie_derivative(chain[r - 1], system.g_column(k), x) for k in range(system.m)]
                       for chain, r in zip(chains, degrees)])
    budget.step("the decoupling matrix")
    if generic_rank(gamma, x + system.params, near=near, what="the decoupling matrix") < system.m:
        raise SingularDecouplingError(
            f"{system.name}: the decoupling matrix Γ = {gamma.tolist()} of the outputs {list(ys)} "
            f"is singular everywhere (det Γ ≡ 0): no vector relative degree; "
            + _compensator_hint(system, "a dynamic compensator (an integrator on an input) may help"))
    return tuple(degrees)


def _linearization(system: ControlAffineSystem, ys: tuple, degrees: tuple) -> Linearization:
    phi, gamma, alpha, beta = linearizing_formulas(system, ys, degrees)
    return Linearization(system, ys, degrees, phi, gamma, alpha, beta)
