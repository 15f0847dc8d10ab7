"""Errors of a discrete run: global error against a reference, local error of one step against
the exact flow, the observed order, and convergence studies over several step sizes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DimensionError, InvalidInputError
from ..schemes import DiscreteSystem
from .laws import LinearLaw, TrackingLaw
from .loops import simulate
from .references import REF_ATOL, REF_RTOL, exact_step, reference_trajectory
from .trajectory import Trajectory


def global_error(traj: Trajectory, ref: Trajectory, ord=2) -> np.ndarray:
    """‖ξ(t_k) − ξ_k‖ (2-norm by default) on the common grid: shape (K+1,), or (N, K+1) for a batch.

    Parameters
    ----------
    traj, ref : Trajectory
        On the same grid (to 1e-12), with states of the same shape.
    ord : optional
        The norm, as ``numpy.linalg.norm`` takes it (default 2).

    Returns
    -------
    numpy.ndarray
        NaN where either state is NaN (after a failure).

    Raises
    ------
    InvalidInputError
        When an argument is not a Trajectory or the grids differ.
    DimensionError
        When the states have different shapes.

    See Also
    --------
    fldisc.simulate : The closed loop of a scheme.
    fldisc.reference_trajectory : The reference solution of the closed loop.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> a = fd.Trajectory(np.arange(3.0), np.zeros((3, 2)), np.zeros((2, 1)))
    >>> b = fd.Trajectory(np.arange(3.0), np.ones((3, 2)), np.zeros((2, 1)))
    >>> fd.global_error(a, b).round(3).tolist()
    [1.414, 1.414, 1.414]
    """
    if not isinstance(traj, Trajectory) or not isinstance(ref, Trajectory):
        raise InvalidInputError("global_error: pass two Trajectory objects")
    if traj.t.shape != ref.t.shape or not np.allclose(traj.t, ref.t, rtol=1e-12, atol=1e-12):
        raise InvalidInputError(f"global_error: the grids differ ({len(traj.t)} and {len(ref.t)} points"
                                f"{'' if traj.t.shape != ref.t.shape else ', different times'})")
    if traj.x.shape != ref.x.shape:
        raise DimensionError(f"global_error: states of shapes {traj.x.shape} and {ref.x.shape}")
    return np.linalg.norm(traj.x - ref.x, ord=ord, axis=-1)


def local_error(dsys: DiscreteSystem, x0, u, hs, params=None) -> np.ndarray:
    """‖x_1 − x(h)‖∞ for each h in ``hs``: one step of ``dsys`` against the exact flow with u held.

    Parameters
    ----------
    dsys : DiscreteSystem
    x0 : array-like, (n,)
    u : array-like, (m,)
        The input, held (the plant's μ for an extended system).
    hs : iterable of float
        Step sizes.
    params : mapping, optional
        Values of the system's parameters (required when it has any).

    Returns
    -------
    numpy.ndarray, (len(hs),)

    Raises
    ------
    InvalidInputError
        When ``dsys`` is not a DiscreteSystem.
    StepSizeError, DimensionError, NonFiniteError, ParameterError
        When a step, x0, u or the parameters are bad.
    ConvergenceError, SingularPointError, DomainError
        When a step of the scheme (or the exact flow) fails.

    Examples
    --------
    A first-order scheme has local errors O(h²):

    >>> import fldisc as fd
    >>> from fldisc.simulation import local_error, observed_order
    >>> ex = fd.examples.paper_example()
    >>> hs = [0.02, 0.01, 0.005]
    >>> errors = local_error(ex.scheme("euler"), ex.x0, [0.1, -0.1], hs)
    >>> round(observed_order(errors, hs), 1)
    2.0
    """
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"local_error: expected a DiscreteSystem, got {type(dsys).__name__}")
    x0, u = np.asarray(x0, float), np.asarray(u, float)
    return np.array([np.max(np.abs(dsys.step(x0, u, h=h, params=params)
                                   - exact_step(dsys.system, x0, u, h, params))) for h in hs])


def observed_order(errors, hs) -> float:
    """The slope of log(error) against log(h), fitted by least squares.

    For local errors of a method of order p the slope is p + 1; for global errors it is p.

    Parameters
    ----------
    errors : array-like
        Positive finite errors, one per step size.
    hs : array-like
        Positive finite step sizes (at least two).

    Returns
    -------
    float

    Raises
    ------
    InvalidInputError
        When there are fewer than two pairs, the shapes differ, or a value is not positive and
        finite.

    Examples
    --------
    >>> import fldisc as fd
    >>> round(fd.simulation.observed_order([1e-2, 2.5e-3], [0.1, 0.05]), 6)
    2.0
    """
    errors, hs = np.asarray(errors, float), np.asarray(hs, float)
    if errors.shape != hs.shape or errors.size < 2:
        raise InvalidInputError("observed_order: need at least two errors, one per step size")
    if np.any(errors <= 0) or not np.all(np.isfinite(errors)):
        raise InvalidInputError(f"observed_order: errors must be positive and finite, got {errors}")
    if np.any(hs <= 0) or not np.all(np.isfinite(hs)):
        raise InvalidInputError(f"observed_order: step sizes must be positive and finite, got {hs}")
    return float(np.polyfit(np.log(hs), np.log(errors), 1)[0])


@dataclass(frozen=True, eq=False)
class ConvergenceStudy:
    """Global errors max_k ‖ξ(t_k) − ξ_k‖ for each h, against the reference ``loop``, and the
    fitted order (slope of log error against log h).

    Returned by :func:`convergence_study`.

    Parameters
    ----------
    hs : numpy.ndarray
        The step sizes.
    errors : numpy.ndarray
        The maximum global error for each.
    order : float
        :func:`observed_order` of them.
    loop : str
        The reference loop.
    T : float
        The horizon.
    trajectories : tuple of Trajectory, optional
        The discrete runs, one per h.

    Attributes
    ----------
    hs, errors, order, loop, T, trajectories
        As given; the dataclass is frozen.

    Examples
    --------
    >>> import numpy as np
    >>> from fldisc.simulation import ConvergenceStudy
    >>> ConvergenceStudy(np.array([0.1, 0.05]), np.array([0.2, 0.1]), 1.0, "continuous", 1.0)
    ConvergenceStudy(loop='continuous', order=1.000, hs=[0.1, 0.05])
    """

    hs: np.ndarray
    errors: np.ndarray
    order: float
    loop: str
    T: float
    trajectories: tuple = ()

    def __repr__(self):
        return f"ConvergenceStudy(loop={self.loop!r}, order={self.order:.3f}, hs={self.hs.tolist()})"


def controller_for_reference(dsys, controller):
    """The law a reference loop uses for ``controller`` on ``dsys``: a LinearLaw gets the scheme's
    linearization attached (its continuous form is α + βKΦ).

    A TrackingLaw without a linearization gets the scheme's too; any other controller is
    returned as it is.

    Parameters
    ----------
    dsys : DiscreteSystem
    controller : FeedbackLaw, LinearLaw, TrackingLaw or callable

    Returns
    -------
    object
        The controller, with a linearization attached where it needed one.

    Raises
    ------
    InvalidInputError
        When a LinearLaw or TrackingLaw has no linearization and ``dsys`` has none either.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation import controller_for_reference
    >>> ex = fd.examples.paper_example()
    >>> law = controller_for_reference(ex.scheme(), fd.LinearLaw(ex.controller.K))
    >>> law.linearization is ex.linearization
    True
    """
    if isinstance(controller, (LinearLaw, TrackingLaw)) and controller.linearization is None:
        lin = getattr(dsys, "linearization", None)
        if lin is None:
            raise InvalidInputError(f"controller_for_reference: the {type(controller).__name__} has no linearization")
        if isinstance(controller, LinearLaw):
            return controller.bind(lin)
        return TrackingLaw(controller.K, controller.reference, controller.t, lin, controller.params,
                           controller.feedforward)
    return controller


def convergence_study(dsys, x0, controller, hs, T, loop: str = "continuous", *, method="auto",
                      rtol: float = REF_RTOL, atol: float = REF_ATOL, params=None) -> ConvergenceStudy:
    """The maximum global error over [0, T] for each h in ``hs`` against the reference ``loop``, and
    :func:`observed_order` of it.

    Parameters
    ----------
    dsys : DiscreteSystem
    x0 : array-like, (n,)
    controller : FeedbackLaw, LinearLaw, TrackingLaw or callable
    hs : array-like
        At least two step sizes; T must be a multiple of each.
    T : float
        The horizon.
    loop : {"continuous", "sampled", "digital", "replay"}, optional
        The reference (default "continuous").
    method : str, optional
        Passed to :func:`~fldisc.simulate` (default "auto").
    rtol, atol : float, optional
        Tolerances of the reference solutions.
    params : mapping, optional
        Values of the system's parameters.

    Returns
    -------
    ConvergenceStudy

    Raises
    ------
    InvalidInputError
        When fewer than two step sizes are given, or as :func:`~fldisc.simulate` and
        :func:`~fldisc.reference_trajectory` do.
    HorizonError
        When T is not a multiple of some h.
    DivergenceError, LeftDomainError
        When a run or a reference fails.

    Examples
    --------
    The Euler scheme of Example 1 converges with order 1 to the continuous loop:

    >>> import fldisc as fd
    >>> from fldisc.simulation import convergence_study
    >>> ex = fd.examples.paper_example()
    >>> study = convergence_study(ex.scheme("euler"), ex.x0, ex.controller, [0.02, 0.01], T=1.0)
    >>> study.errors.round(4).tolist(), round(study.order, 1)
    ([0.0316, 0.0151], 1.1)
    """
    hs = np.asarray(hs, dtype=float)
    if hs.ndim != 1 or hs.size < 2:
        raise InvalidInputError("convergence_study: give at least two step sizes")
    errors, trajs = [], []
    law = controller_for_reference(dsys, controller)
    for h in hs:
        traj = simulate(dsys, x0, controller, float(h), T, method=method, params=params)
        ref = reference_trajectory(dsys.system, law, x0, traj, loop=loop, rtol=rtol, atol=atol, params=params)
        errors.append(float(np.max(global_error(traj, ref))))
        trajs.append(traj)
    errors = np.array(errors)
    return ConvergenceStudy(hs, errors, observed_order(errors, hs), loop, float(T), tuple(trajs))
