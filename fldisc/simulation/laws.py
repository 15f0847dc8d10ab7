"""Control laws of a closed loop and how a loop reads them.

``simulate(dsys, x0, controller, h, T)`` accepts

- a :class:`~fldisc.linearization.FeedbackLaw` (``lin.controller(K)``, e.g.
  ``paper_example().controller``): the state feedback μ_k = α(ξ_k) + β(ξ_k)KΦ(ξ_k), evaluated at
  the current state, on whatever scheme it is given;
- a :class:`LinearLaw` ``LinearLaw(K)``: the linear law v_k = Kz_k, z_k = Φ(ξ_k), applied
  *through the scheme's own discrete linearizing feedback*. On an FL scheme that is
  :meth:`~fldisc.schemes.FLScheme.feedback` (μ_k = α(y_k) + β(y_k)v_k at the base point y_k,
  which is ξ_k for the forward map), so that z_{k+1} = (A_h + B_hK)z_k exactly; on any other
  scheme it is the continuous law α(ξ_k) + β(ξ_k)v_k;
- any callable ξ ↦ μ (evaluated point by point, by the honest loop).

For the forward map the first two coincide.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy as sp

from .._frozen import Frozen
from ..errors import InvalidInputError, ParameterError
from ..linearization import FeedbackLaw, Linearization, gain_array
from ..schemes import DiscreteSystem, FLScheme


from .tracking import TrackingLaw


class LinearLaw(Frozen):
    """The linear law v = Kz in the linear coordinates z = Φ(ξ), applied through a scheme's own
    discrete linearizing feedback (see the module docstring).

    Called with a state, it returns the continuous law μ = α(ξ) + β(ξ)KΦ(ξ) (needs the
    linearization).

    Parameters
    ----------
    K : array-like, m×n
        The gain (numbers).
    linearization : Linearization, optional
        May be omitted when the law is used on an FL scheme (it then takes the scheme's).
    params : mapping, optional
        Parameter values, for calling the law with a state.

    Attributes
    ----------
    K : numpy.ndarray
        The gain, read-only floats (as :attr:`FeedbackLaw.K <fldisc.FeedbackLaw>`: in fldisc a
        law's ``K`` is always its numeric gain).
    linearization : Linearization or None
    params : mapping or None
        As given.

    Raises
    ------
    InvalidInputError
        When ``linearization`` is not a Linearization, or K is not numeric.
    DimensionError, NonFiniteError
        When K is not a finite matrix (m×n when a linearization is given).
    ParameterError
        When the linearization's system has parameters and ``params`` is given but bad, or it
        has none and ``params`` is not empty.

    See Also
    --------
    fldisc.FeedbackLaw : The linearizing feedback with a linear law v = Kz.
    fldisc.simulate : The closed loop of a scheme.

    Notes
    -----
    Equality is structural, as for every law of fldisc (see :class:`~fldisc.FeedbackLaw`): two
    laws are equal when their gains ``K`` and parameters are equal and their linearization is
    the same object (or both have none).

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> law = fd.LinearLaw(ex.controller.K, ex.linearization)
    >>> bool((law(ex.x0) == ex.controller(ex.x0)).all())
    True

    On the lifted midpoint scheme it acts through the scheme's feedback at the base point, so
    that z_{k+1} = (A_h + B_hK)z_k exactly:

    >>> import numpy as np
    >>> mid = ex.scheme("lifted midpoint")
    >>> z = fd.simulate(mid, ex.x0, fd.LinearLaw(ex.controller.K), T=0.05).z(ex.linearization)
    >>> Ah, Bh = mid.linear_matrices()
    >>> bool(np.allclose(z[1:], z[:-1] @ (Ah + Bh @ law.K).T, rtol=0, atol=1e-12))
    True
    """

    def __init__(self, K, linearization: Linearization | None = None, params=None):
        if linearization is not None and not isinstance(linearization, Linearization):
            raise InvalidInputError(f"LinearLaw: linearization must be a Linearization, got {linearization!r}")
        shape = (None, None) if linearization is None else (linearization.system.m, linearization.system.n)
        self.K = gain_array(K, *shape)
        self.linearization = linearization
        self.params = params
        if linearization is not None and (params is not None or not linearization.system.params):
            linearization.system.param_values(params, "LinearLaw")
        self._freeze()

    @classmethod
    def of(cls, law: FeedbackLaw) -> "LinearLaw":
        """The LinearLaw with the gain, linearization and parameters of a FeedbackLaw.

        Parameters
        ----------
        law : FeedbackLaw

        Returns
        -------
        LinearLaw

        Raises
        ------
        AttributeError
            When ``law`` has no ``K``, ``linearization`` and ``params`` (not a law).

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> fd.LinearLaw.of(ex.controller) == fd.LinearLaw(ex.controller.K, ex.linearization)
        True
        """
        return cls(law.K, law.linearization, law.params or None)

    def bind(self, linearization: Linearization) -> "LinearLaw":
        """The same gain with a linearization attached.

        Parameters
        ----------
        linearization : Linearization

        Returns
        -------
        LinearLaw
            A new law (this one is immutable), with the same K and params.

        Raises
        ------
        InvalidInputError, DimensionError
            When ``linearization`` is not one, or K does not fit its m×n.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> law = fd.LinearLaw(ex.controller.K)
        >>> law.linearization is None, law.bind(ex.linearization).linearization is ex.linearization
        (True, True)
        """
        return LinearLaw(self.K, linearization, self.params)

    def continuous(self) -> FeedbackLaw:
        """The continuous-time law μ(ξ) = α(ξ) + β(ξ)KΦ(ξ) as a FeedbackLaw.

        Returns
        -------
        FeedbackLaw
            Built once (K made exact with ``nsimplify``).

        Raises
        ------
        InvalidInputError
            When no linearization is attached.
        ParameterError
            When the system has parameters and the law has no (or bad) values for them.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> law = fd.LinearLaw(ex.controller.K, ex.linearization).continuous()
        >>> law.expr == ex.controller.expr
        True
        """
        if self.linearization is None:
            raise InvalidInputError("LinearLaw.continuous: no linearization attached (use bind(lin))")
        return self._continuous

    @cached_property
    def _continuous(self) -> FeedbackLaw:
        return self.linearization.controller(sp.Matrix(self.K.tolist()).applyfunc(sp.nsimplify), self.params)

    def __call__(self, xi) -> np.ndarray:
        """The continuous law μ(ξ) = α(ξ) + β(ξ)KΦ(ξ) at a regular state.

        Parameters
        ----------
        xi : array-like, (n,)

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        InvalidInputError
            When no linearization is attached.
        SingularPointError, DomainError
            When ξ is not a regular point.
        DimensionError, NonFiniteError, ParameterError
            When ξ or the parameters are malformed.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> fd.LinearLaw(ex.controller.K, ex.linearization)(ex.x0).round(3).tolist()
        [-7.236, -1.818]
        """
        if self.linearization is None:
            raise InvalidInputError("LinearLaw: no linearization attached (use bind(lin)) to evaluate μ(ξ)")
        return self.continuous()(xi)

    def __eq__(self, other) -> bool:
        return (isinstance(other, LinearLaw) and np.array_equal(self.K, other.K)
                and self.linearization is other.linearization and self.params == other.params)

    def __hash__(self) -> int:
        return hash((self.K.tobytes(), self.K.shape, id(self.linearization)))

    def __repr__(self) -> str:
        return f"LinearLaw(v = K z, K = {self.K.tolist()})"


@dataclass(frozen=True)
class Law:
    """A controller, normalised for the loops: kind "gain" (μ = α + βKΦ with K numeric; through
    the scheme's feedback when ``through_scheme``) or "callable".

    Built by :func:`resolve`.

    Parameters
    ----------
    kind : {"gain", "callable"}
    lin : Linearization, optional
    K : numpy.ndarray, optional
        The gain, (m, n).
    fn : callable, optional
        ξ ↦ μ, for kind "callable".
    through_scheme : bool, optional
        Whether v = Kz is applied through the FL scheme's own feedback.
    pv : tuple of float, optional
        The parameter values the law carries (None: none given).
    tracking : TrackingLaw, optional
        The law it came from, for v_k = Kz_k + c_k.
    offsets : numpy.ndarray, optional
        c_k on the loop's grid, (K, m), set by the loop.

    Attributes
    ----------
    kind, lin, K, fn, through_scheme, pv, tracking, offsets
        As given; the dataclass is frozen.
    kv : numpy.ndarray
        K flattened row by row (contiguous floats), as the C loops take it.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.laws import resolve
    >>> ex = fd.examples.paper_example()
    >>> law = resolve(ex.scheme(), ex.controller)
    >>> law.kind, law.through_scheme, law.kv.shape
    ('gain', False, (10,))
    """

    kind: str
    lin: Linearization | None = None
    K: np.ndarray | None = None
    fn: object = None
    through_scheme: bool = False
    pv: tuple | None = None  # parameter values the law carries (None: none given)
    tracking: "TrackingLaw | None" = None  # a tracking law: v_k = K z_k + c_k
    offsets: np.ndarray | None = None      # c_k on the loop's grid, (K, m), set by the loop

    @property
    def kv(self) -> np.ndarray:
        """K flattened row by row, as contiguous floats."""
        return np.ascontiguousarray(self.K, dtype=float).ravel()


def resolve(dsys: DiscreteSystem, controller, owner: str = "simulate") -> Law:
    """The normalised law of ``controller`` on ``dsys`` (InvalidInputError when it does not fit).

    A LinearLaw or TrackingLaw takes its own linearization, else the FL scheme's, and acts
    through the scheme's feedback when that linearization is the scheme's; a FeedbackLaw is the
    continuous law evaluated at ξ_k; any other callable is kept as it is.

    Parameters
    ----------
    dsys : DiscreteSystem
    controller : FeedbackLaw, LinearLaw, TrackingLaw or callable
    owner : str, optional
        Named in messages (default "simulate").

    Returns
    -------
    Law

    Raises
    ------
    InvalidInputError
        When a LinearLaw or TrackingLaw has no linearization and ``dsys`` is not an FL scheme,
        the law's linearization is of another system, or the controller is of no known kind.
    DimensionError, NonFiniteError
        When the gain does not fit m×n or is not finite.
    ParameterError
        When the law's parameters are bad.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.laws import resolve
    >>> ex = fd.examples.paper_example()
    >>> law = fd.LinearLaw(ex.controller.K)
    >>> resolve(ex.scheme("lifted midpoint"), law).through_scheme
    True
    >>> resolve(ex.scheme("euler"), law)
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: simulate: LinearLaw(...) needs a linearization on Euler scheme of ...
    """
    scheme_lin = dsys.linearization if isinstance(dsys, FLScheme) else None
    system = dsys.system
    if isinstance(controller, LinearLaw):
        lin = controller.linearization or scheme_lin
        if lin is None:
            raise InvalidInputError(f"{owner}: {controller!r} needs a linearization on {dsys.name} "
                                    f"(LinearLaw(K, lin) or law.bind(lin))")
        if lin.system != system:
            raise InvalidInputError(f"{owner}: the law's linearization is of {lin.system.name}, the "
                                    f"scheme discretizes {system.name}")
        K = gain_array(controller.K, lin.system.m, lin.system.n)
        pv = None if controller.params is None else system.param_values(controller.params, owner)
        return Law("gain", lin, K, through_scheme=scheme_lin is lin, pv=pv)
    if isinstance(controller, TrackingLaw):
        lin = controller.linearization or scheme_lin
        if lin is None:
            raise InvalidInputError(f"{owner}: {controller!r} needs a linearization on {dsys.name}")
        if lin.system != system:
            raise InvalidInputError(f"{owner}: the law's linearization is of {lin.system.name}, the "
                                    f"scheme discretizes {system.name}")
        K = gain_array(controller.K, lin.system.m, lin.system.n, "TrackingLaw")
        pv = None if controller.params is None else system.param_values(controller.params, owner)
        return Law("gain", lin, K, through_scheme=scheme_lin is lin, pv=pv, tracking=controller)
    if isinstance(controller, FeedbackLaw):
        lin = controller.linearization
        if lin.system != system:
            raise InvalidInputError(f"{owner}: the feedback law is for {lin.system.name}, the scheme "
                                    f"discretizes {system.name}")
        return Law("gain", lin, controller.K, pv=controller.pv if system.params else None)
    if callable(controller):
        lin = getattr(controller, "linearization", None)
        return Law("callable", lin if isinstance(lin, Linearization) else None, fn=controller)
    raise InvalidInputError(f"{owner}: the controller must be a FeedbackLaw, a LinearLaw or a "
                            f"callable ξ ↦ μ, got {controller!r}")


def loop_params(system, law: Law, params, owner: str) -> tuple:
    """The parameter values of a loop: from ``params`` (a mapping), else the law's own; both
    given and different is an error.

    Parameters
    ----------
    system : ControlAffineSystem
    law : Law
    params : mapping or None
    owner : str
        Named in messages.

    Returns
    -------
    tuple of float

    Raises
    ------
    ParameterError
        When ``params`` is bad, differs from the law's own values, or is missing while the
        system has parameters and the law carries none.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.laws import loop_params, resolve
    >>> ex = fd.examples.flexible_joint()
    >>> scheme = ex.scheme()
    >>> loop_params(scheme.system, resolve(scheme, ex.controller), None, "doc")
    (1.0, 1.0, 20.0, 5.0)
    """
    if params is not None:
        pv = system.param_values(params, owner)
        if law.pv is not None and law.pv != pv:
            raise ParameterError(f"{owner}: params {dict(zip(system.params, pv))} differ from the law's "
                                 f"{dict(zip(system.params, law.pv))}")
        return pv
    if law.pv is not None:
        return law.pv
    return system.param_values(None, owner)


def theta_of(dsys) -> float:
    """θ of an FL scheme's map (0 for any other scheme).

    Parameters
    ----------
    dsys : DiscreteSystem

    Returns
    -------
    float

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.laws import theta_of
    >>> ex = fd.examples.paper_example()
    >>> theta_of(ex.scheme("lifted midpoint")), theta_of(ex.scheme("euler"))
    (0.5, 0.0)
    """
    return float(dsys.theta) if isinstance(dsys, FLScheme) else 0.0


def uses_scheme_feedback(dsys, law: Law) -> bool:
    """Whether μ_k is the scheme's feedback at a base point other than ξ_k (θ ≠ 0).

    Parameters
    ----------
    dsys : DiscreteSystem
    law : Law

    Returns
    -------
    bool

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.laws import resolve, uses_scheme_feedback
    >>> ex = fd.examples.paper_example()
    >>> law = fd.LinearLaw(ex.controller.K)
    >>> [uses_scheme_feedback(s, resolve(s, law)) for s in (ex.scheme(), ex.scheme("lifted midpoint"))]
    [False, True]
    """
    return law.through_scheme and theta_of(dsys) != 0
