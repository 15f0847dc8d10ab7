"""The Example record every gallery function returns, and what they share."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import sympy as sp

from .. import maps
from .._frozen import Memo
from ..errors import (DimensionError, DomainError, HorizonError, InvalidInputError, NonFiniteError,
                      StepSizeError)
from ..linearization import FeedbackLaw, Linearization, linearize_by_outputs
from ..schemes import euler_discretization, fl_discretization
from ..systems import ControlAffineSystem, DynamicCompensator, ExtendedSystem, extend
from ..systems_general import InputExtension

#: How many argument values each gallery function remembers its Example for (least recently
#: used first out; :func:`fldisc.clear_caches` forgets them all).
FACTORY_CACHE = 8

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

    See Also
    --------
    fldisc.examples.make_example : An Example of one's own system.
    fldisc.examples.gallery : The gallery of examples.
    fldisc.widgets.explorer : The live explorer of an example.

    Notes
    -----
    Equality is identity: an example holds the schemes and laws built for it, and two built
    separately are different objects even from equal inputs (their systems compare equal).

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
    _memo: Memo = field(default_factory=Memo, init=False, repr=False, compare=False)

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
            An :class:`~fldisc.schemes.FLScheme` for the lifted kinds; remembered on this
            Example.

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
        if kind not in SCHEMES:
            raise InvalidInputError(f"{self.name}: scheme must be one of {SCHEMES}, got {kind!r}")
        h = self.h if h is None else h
        if kind == "euler":
            return self._memo.get(("scheme", kind, h), lambda: euler_discretization(self.extended, h))
        if self.linearization is None:
            raise InvalidInputError(f"{self.name} is not feedback linearizable: it has no {kind} scheme")
        R = {"lifted forward": maps.forward_euler_map, "lifted backward": maps.backward_euler_map,
             "lifted midpoint": maps.midpoint_map}[kind]()
        return self._memo.get(("scheme", kind, h),
                              lambda: fl_discretization(self.linearization, R, h))

    def __repr__(self) -> str:
        return f"Example({self.name!r}: {self.description})"


def _plant_and_extension(system, compensator, owner: str):
    """(plant, compensator, extended system) from a plant and a compensator, an extended system,
    an input extension or a plain system."""
    if isinstance(system, ExtendedSystem):
        if compensator is not None and compensator is not system.compensator:
            raise InvalidInputError(f"{owner}: {system.name} is already extended by "
                                    f"{system.compensator.name}; give the plant with the compensator, "
                                    f"or the extended system alone")
        return system.base, system.compensator, system
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"{owner}: expected a ControlAffineSystem (or one extended by fd.extend) "
                                f"as the system, got {type(system).__name__} {system!r:.80}")
    if compensator is not None:
        return system, compensator, extend(system, compensator)
    if isinstance(system, InputExtension):
        return system.base, None, system
    return system, None, system


def _positive(value, what: str, error, owner: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise error(f"{owner}: {what} must be a positive number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise error(f"{owner}: {what} = {value} is not a positive finite number")
    return value


def _step_and_horizon(h, T, owner: str) -> tuple[float, float]:
    h = _positive(h, "the step h", StepSizeError, owner)
    T = _positive(T, "the horizon T", HorizonError, owner)
    steps = round(T / h)
    if steps < 1 or abs(steps * h - T) > 1e-9 * T:
        raise HorizonError(f"{owner}: the horizon T = {T} is not a multiple of the step h = {h} "
                           f"(T/h = {T / h:.6g}); choose T = k·h")
    return h, T


def _initial_state(x0, ext: ControlAffineSystem, owner: str) -> np.ndarray:
    """x0 as n finite floats that respect the sign assumptions of the states."""
    try:
        x = np.array(x0, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: x0 must be {ext.n} numbers, got {x0!r}") from None
    if x.shape != (ext.n,):
        raise DimensionError(f"{owner}: x0 has {x.size} coordinates, {ext.name} has {ext.n} states "
                             f"({', '.join(map(str, ext.x))})")
    if not np.all(np.isfinite(x)):
        raise NonFiniteError(f"{owner}: x0 = {x.tolist()} is not finite")
    for s, v in zip(ext.x, x):
        for declared, ok in (("positive", v > 0), ("nonnegative", v >= 0), ("negative", v < 0)):
            if getattr(s, f"is_{declared}") and not ok:
                raise DomainError(f"{owner}: x0 gives the state {s} the value {v}, but {s} is declared "
                                  f"{declared}")
    return x


def _controller(lin: Linearization, poles, gain, params: dict, owner: str):
    """(law, poles as a tuple) from exactly one of ``poles`` and ``gain``."""
    if (poles is None) == (gain is None):
        raise InvalidInputError(f"{owner}: give exactly one of poles= (placed chain by chain in z) "
                                f"and gain= (the m × n matrix K of v = Kz)")
    if gain is None:
        K = lin.pole_placement(poles)
        poles = tuple(np.ravel(poles).tolist()) if np.ndim(poles) else (poles,)
    else:
        K, poles = gain, ()
    return lin.controller(K, params or None), poles


def make_example(system, outputs, x0, *, compensator=None, params=None, h: float = 0.01, T: float = 5.0,
                 poles=None, gain=None, name: str | None = None, description: str | None = None,
                 reference: str = "", angles=()) -> Example:
    """An :class:`Example` of your own system, ready for the explorers and the schemes.

    Linearizes the system (extended by ``compensator`` when one is given) by ``outputs``, builds
    the law v = Kz (K by pole placement in z, or given), and checks every field: the initial
    state must be a regular point inside the declared domain, every parameter needs a value, T
    must be a multiple of h.

    Parameters
    ----------
    system : ControlAffineSystem
        The plant; or a system already extended by :func:`fldisc.extend` (then no
        ``compensator``), or an input extension of a non-affine plant.
    outputs : sequence of sympy expressions
        Linearizing outputs of the extended system, one per input.
    x0 : sequence of n floats
        The initial state of the extended system (plant states, then compensator states).
    compensator : DynamicCompensator, optional
        Put in front of the plant's inputs.
    params : mapping, optional
        {parameter or its name: value} for every declared parameter (none when there are none).
    h, T : float, optional
        Step and horizon of the simulations (defaults 0.01 and 5); T must be a multiple of h.
    poles : number or sequence of n numbers, optional
        Closed-loop poles in z, chain by chain (see
        :meth:`~fldisc.linearization.Linearization.pole_placement`).
    gain : array-like, (m, n), optional
        The gain K of v = Kz instead of ``poles`` (give exactly one of them).
    name : str, optional
        Default: the name of the system.
    description : str, optional
        One line (default: the outputs that linearize it).
    reference : str, optional
        A key of ``book/references.bib``, if any.
    angles : sequence of sympy Symbol, optional
        States that are angles (followed continuously, never wrapped).

    Returns
    -------
    Example

    Raises
    ------
    InvalidInputError
        When ``system`` is not a system, both or neither of ``poles`` and ``gain`` are given,
        the poles are not n finite numbers closed under conjugation per chain, or an angle is
        not a state.
    RelativeDegreeError, SingularDecouplingError
        When the outputs do not linearize the extended system (the message says what to try).
    DimensionError
        When x0, the outputs or the gain have the wrong length or shape.
    NonFiniteError
        When x0 or the gain is not finite.
    ParameterError
        When a parameter value is missing, unknown or breaks the parameter's assumption.
    StepSizeError, HorizonError
        When h or T is not a positive finite number, or T is not a multiple of h.
    DomainError
        When x0 breaks a state's sign assumption or lies outside the domain of Φ.
    SingularPointError
        When x0 lies on the singular set.

    See Also
    --------
    fldisc.examples.gallery : The gallery of example systems.
    fldisc.widgets.explorer : The live explorer of an example.
    fldisc.widgets.static_explorer : The kernel-free explorer of an example.

    Examples
    --------
    A pendulum with a gain b on its torque, kept as a parameter:

    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> b = sp.Symbol("b", positive=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [b]], [u],
    ...                               params=[b], name="pendulum")
    >>> ex = fd.examples.make_example(pend, [x1], [0.3, 0.0], params={"b": 2.0},
    ...                               h=0.05, T=5.0, poles=[-1, -2])
    >>> ex.controller.K.tolist(), dict(ex.params)
    ([[-2.0, -3.0]], {b: 2.0})
    >>> fd.examples.make_example(pend, [x1], [0.3, 0.0], poles=[-1, -2])
    Traceback (most recent call last):
    ...
    fldisc.errors.ParameterError: make_example: no value for the parameter(s) b; ...
    """
    owner = "make_example"
    plant, comp, ext = _plant_and_extension(system, compensator, owner)
    h, T = _step_and_horizon(h, T, owner)
    values = dict(zip(ext.params, ext.param_values(params, owner)))
    x = _initial_state(x0, ext, owner)
    for a in angles:
        if a not in ext.x:
            raise InvalidInputError(f"{owner}: the angle {a} is not a state of {ext.name} ({ext.x})")
    if isinstance(outputs, sp.Expr):
        outputs = [outputs]
    lin = linearize_by_outputs(ext, list(outputs), at=x.tolist(), params=values or None)
    law, poles = _controller(lin, poles, gain, values, owner)
    name = ext.name if name is None else name
    if description is None:
        description = f"{name}, linearized by the outputs {list(lin.outputs)}"
    return Example(name, plant, comp, ext, tuple(lin.outputs), lin, values, x, h, T, law, reference,
                   description, poles, angles=tuple(angles))
