"""The Example record every gallery function returns, and what they share."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..linearization import FeedbackLaw, Linearization
from ..systems import ControlAffineSystem, DynamicCompensator

#: The schemes an Example can build by name (see :meth:`Example.scheme`).
SCHEMES = ("euler", "lifted forward", "lifted backward", "lifted midpoint")


@dataclass(frozen=True, eq=False)
class Example:
    """A worked example: the plant, its compensator (or None), the system that is linearized
    (``extended``: the plant extended by the compensator, or the plant itself), the linearizing
    outputs and the linearization (None for a system that is not feedback linearizable), the
    default parameter values, the operating data of a simulation (initial condition ``x0`` of
    the extended state, step ``h``, horizon ``T``), a stabilizing law ``controller(ξ) → μ``
    (gains by pole placement in z at ``poles`` for the gallery; the paper's own gain, with
    ``poles`` empty, for Example 1), a bibliography key ``reference`` and a one-line
    ``description``. ``notes`` says what a user should conclude when the system is not feedback
    linearizable. Immutable: ``x0`` is read-only, ``params`` a read-only mapping.

    Parameters
    ----------
    name : str
    system : ControlAffineSystem
        The plant.
    compensator : DynamicCompensator or None
    extended : ControlAffineSystem
        The system that is linearized and discretized.
    outputs : tuple
        The linearizing outputs (empty when there are none).
    linearization : Linearization or None
    params : mapping
        Default parameter values {symbol: value}.
    x0 : array-like
        The initial extended state.
    h, T : float
        Step and horizon of the simulation.
    controller : FeedbackLaw or None
    reference : str
        A key of ``book/references.bib``.
    description : str
    poles : tuple, optional
    notes : str, optional
    angles : tuple of sympy Symbol, optional
        The states that are angles (followed continuously, never wrapped).

    Attributes
    ----------
    name, system, compensator, extended, outputs, linearization, h, T, controller, reference, description, poles, notes, angles
        As given; the dataclass is frozen.
    x0 : numpy.ndarray
        Read-only floats.
    params : types.MappingProxyType
        A read-only mapping.
    is_linearizable : bool
        Whether there is a linearization.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.unicycle()
    >>> ex.extended.x, ex.outputs, ex.is_linearizable
    ((x, y, theta, v), (x, y), True)
    >>> ex.x0.flags.writeable, ex.h, ex.T
    (False, 0.05, 5.0)
    """

    name: str
    system: ControlAffineSystem
    compensator: DynamicCompensator | None
    extended: ControlAffineSystem
    outputs: tuple
    linearization: Linearization | None
    params: MappingProxyType
    x0: np.ndarray
    h: float
    T: float
    controller: FeedbackLaw | None
    reference: str
    description: str
    poles: tuple = ()
    notes: str = ""
    angles: tuple = field(default=())

    def __post_init__(self):
        x0 = np.array(self.x0, dtype=float)
        x0.flags.writeable = False
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))

    @property
    def is_linearizable(self) -> bool:
        """Whether the example comes with a linearization (static FL, possibly after a compensator).

        Examples
        --------
        >>> import fldisc as fd
        >>> fd.examples.pvtol().is_linearizable, fd.examples.cart_pole().is_linearizable
        (True, False)
        """
        return self.linearization is not None

    def scheme(self, kind: str = "lifted forward", h=None):
        """The scheme ``kind`` ("euler", "lifted forward", "lifted backward", "lifted midpoint")
        of the extended system at the step ``h`` (default ``self.h``; a positive sympy Symbol
        keeps it symbolic). Built once per (kind, h).

        Parameters
        ----------
        kind : str, optional
            One of ``SCHEMES`` (default "lifted forward"): the Euler scheme, or the scheme of the
            main theorem for the forward, backward or midpoint map.
        h : float or sympy Symbol, optional
            The step (default ``self.h``).

        Returns
        -------
        DiscreteSystem
            An :class:`~fldisc.schemes.FLScheme` for the lifted kinds; remembered on the
            extended system.

        Raises
        ------
        InvalidInputError
            When ``kind`` is unknown, or a lifted scheme is asked of a system without a
            linearization.
        StepSizeError, SymbolClashError
            When h is not a valid step.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.scheme() is ex.scheme("lifted forward", 0.01), ex.scheme("lifted midpoint").theta
        (True, 1/2)
        >>> fd.examples.cart_pole().scheme()
        Traceback (most recent call last):
        ...
        fldisc.errors.InvalidInputError: cart-pole is not feedback linearizable: it has no lifted forward scheme
        """
        from .. import maps
        from ..errors import InvalidInputError
        from ..schemes import euler_discretization, fl_discretization

        if kind not in SCHEMES:
            raise InvalidInputError(f"{self.name}: scheme must be one of {SCHEMES}, got {kind!r}")
        h = self.h if h is None else h
        if kind == "euler":
            return self.extended._memoized(("scheme", kind, h), lambda: euler_discretization(self.extended, h))
        if self.linearization is None:
            raise InvalidInputError(f"{self.name} is not feedback linearizable: it has no {kind} scheme")
        R = {"lifted forward": maps.forward_euler_map, "lifted backward": maps.backward_euler_map,
             "lifted midpoint": maps.midpoint_map}[kind]()
        return self.extended._memoized(("scheme", kind, h),
                                       lambda: fl_discretization(self.extended, self.linearization, R, h))

    def __repr__(self) -> str:
        return f"Example({self.name!r}: {self.description})"


def make_example(name, system, compensator, extended, outputs, params, x0, h, T, poles, reference,
                 description, angles=()) -> Example:
    """An Example of a feedback-linearizable system: linearize by ``outputs`` and place the poles.

    Parameters
    ----------
    name, system, compensator, extended, outputs, params, x0, h, T
        As the fields of :class:`Example`.
    poles : number or sequence
        For :meth:`~fldisc.linearization.Linearization.pole_placement`.
    reference, description : str
    angles : sequence of sympy Symbol, optional

    Returns
    -------
    Example

    Raises
    ------
    RelativeDegreeError, SingularDecouplingError
        When the outputs do not linearize ``extended``.
    InvalidInputError
        When the poles are not n finite numbers closed under conjugation per chain.
    ParameterError
        When a parameter value is missing or bad (a positive parameter given 0).
    SingularPointError, DomainError
        When x0 is not a regular point.

    Examples
    --------
    >>> import sympy as sp
    >>> from fldisc import ControlAffineSystem
    >>> from fldisc.examples._base import make_example
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> pend = ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u], name="pendulum")
    >>> ex = make_example("pendulum", pend, None, pend, (x1,), {}, [0.3, 0.0], 0.05, 5.0, [-1.0, -2.0],
    ...                   "", "a pendulum")
    >>> ex.controller.gain.tolist()
    [[-2.0, -3.0]]
    """
    from ..linearization import linearize_by_outputs

    lin = linearize_by_outputs(extended, list(outputs))
    K = lin.pole_placement(poles)
    controller = lin.controller(K, params if extended.params else None)
    lin.check_regular(x0, params if extended.params else None)
    return Example(name, system, compensator, extended, tuple(outputs), lin, params, x0, h, T, controller,
                   reference, description, tuple(np.ravel(poles).tolist()) if np.ndim(poles) else (poles,),
                   angles=tuple(angles))
