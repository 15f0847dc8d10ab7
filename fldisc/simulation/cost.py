"""Accuracy per cost: the error of a closed-loop run against a reference loop, and the wall time
of :func:`~fldisc.simulation.simulate` that produced it, for several schemes and step sizes.

The times are measured with :func:`time.perf_counter` around ``simulate`` alone, after one
warm-up run (which pays for compiling the scheme's functions), as the smallest of ``repeats``
runs, all in the same process; only their ratios mean anything, and only on one machine. Every
scheme runs by the same loop (``method``, by default the honest loop "step"), so the ratios
compare the schemes, not the implementations. Two-step schemes
(:class:`~fldisc.schemes.TwoStepScheme`) start from ``scheme.start(x0, μ_0)`` and are
compared on their current state ξ_k.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from ..schemes import DiscreteSystem
from .loops import simulate
from .references import REF_ATOL, REF_RTOL, reference_trajectory


@dataclass(frozen=True, eq=False)
class WorkPrecision:
    """Errors and wall times of closed-loop runs, for several schemes and step sizes (built by
    :func:`work_precision`).

    Parameters
    ----------
    hs : numpy.ndarray
    errors, times : mappings {label: numpy.ndarray}
    loop : str
    T : float
    method : str
    repeats : int
    system : str, optional

    Attributes
    ----------
    hs : numpy.ndarray
        The step sizes.
    errors : mapping
        {label: max over the grid of ‖ξ_k − ξ(t_k)‖₂ against the reference ``loop``, per step}.
    times : mapping
        {label: wall time in seconds of ``simulate``, per step}.
    loop, T, method, repeats, system
        The reference loop, the horizon, the loop every run used, the number of timed runs, the
        system's name.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> fd.simulation.WorkPrecision(np.array([0.1]), {"a": np.array([1e-3])}, {"a": np.array([0.2])},
    ...                             "sampled", 1.0, "step", 1, "demo")
    WorkPrecision('demo', schemes=['a'], hs=[0.1], loop='sampled')
    """

    hs: np.ndarray
    errors: Mapping
    times: Mapping
    loop: str
    T: float
    method: str
    repeats: int
    system: str = ""

    def __repr__(self) -> str:
        return (f"WorkPrecision({self.system!r}, schemes={list(self.errors)}, hs={self.hs.tolist()}, "
                f"loop={self.loop!r})")


def _base(scheme):
    return getattr(scheme, "base", scheme.system)


def work_precision(schemes: Mapping, x0, controller, hs, T, *, loop: str = "sampled", method: str = "step",
                   repeats: int = 3, params=None, name: str = "") -> WorkPrecision:
    """Error against wall time for every scheme in ``schemes`` ({label: DiscreteSystem}, all of
    the same system) and every step in ``hs``, under the same ``controller`` (a law ξ ↦ μ
    evaluated at the scheme's current state).

    The reference (``reference_trajectory`` of the system with this controller, one per step
    size, shared by all schemes) is the sampled-data loop by default: the law evaluated at the
    exact state at t_k and μ_k held, which is what the schemes model.

    Parameters
    ----------
    schemes : mapping {label: DiscreteSystem}
    x0 : array-like, (n,)
        The initial state of the system.
    controller : callable ξ ↦ μ
        The law (a FeedbackLaw, for instance).
    hs : sequence of float
    T : float
        The horizon (a multiple of every step).
    loop : str
        The reference loop of :func:`~fldisc.simulation.reference_trajectory`.
    method : str
        The loop of :func:`~fldisc.simulation.simulate` every run uses.
    repeats : int
        The number of timed runs (the smallest time is kept).
    params : mapping, optional
    name : str, optional
        The name of the study (default: the system's).

    Returns
    -------
    WorkPrecision

    Raises
    ------
    InvalidInputError
        For an empty mapping, a value that is not a scheme, schemes of different systems, bad
        step sizes or a bad ``repeats``.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> s = {"Euler": fd.euler_discretization(ex.extended, 0.1)}
    >>> wp = fd.simulation.work_precision(s, ex.x0, ex.controller, [0.1, 0.05], 0.2, repeats=1)
    >>> wp.errors["Euler"].shape, bool((wp.times["Euler"] > 0).all())
    ((2,), True)
    """
    if not isinstance(schemes, Mapping) or not schemes:
        raise InvalidInputError("work_precision: schemes must be a non-empty mapping {label: scheme}")
    for label, s in schemes.items():
        if not isinstance(s, DiscreteSystem):
            raise InvalidInputError(f"work_precision: {label!r} is not a DiscreteSystem: {s!r}")
    bases = {id(_base(s)): _base(s) for s in schemes.values()}
    if len(bases) != 1:
        raise InvalidInputError("work_precision: all schemes must discretize the same system")
    system = next(iter(bases.values()))
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise InvalidInputError(f"work_precision: repeats must be a positive integer, got {repeats!r}")
    hs = np.asarray(hs, dtype=float)
    if hs.ndim != 1 or hs.size < 1 or not np.all(np.isfinite(hs)) or np.any(hs <= 0):
        raise InvalidInputError(f"work_precision: hs must be positive step sizes, got {hs}")
    x0 = np.asarray(x0, dtype=float)
    mu0 = np.asarray(controller(x0), dtype=float)
    errors = {label: np.empty(len(hs)) for label in schemes}
    times = {label: np.empty(len(hs)) for label in schemes}
    for i, h in enumerate(hs):
        ref = None
        for label, s in schemes.items():
            two = getattr(s, "is_two_step", False)
            start = s.start(x0, mu0, h=h, params=params) if two else x0
            law = s.on_current(controller) if two else controller

            def run():
                return simulate(s, start, law, float(h), T, method=method, params=params)

            traj = run()  # warm-up: compiles what the scheme needs
            best = np.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                traj = run()
                best = min(best, time.perf_counter() - t0)
            if ref is None:
                ref = reference_trajectory(system, controller, x0, traj.t, loop=loop, rtol=REF_RTOL,
                                           atol=REF_ATOL, params=params)
            x = s.current(traj) if two else traj.x
            errors[label][i] = float(np.max(np.linalg.norm(x - ref.x, axis=-1)))
            times[label][i] = best
    for d in (errors, times):
        for a in d.values():
            a.flags.writeable = False
    return WorkPrecision(hs, errors, times, loop, float(T), method, repeats, name or system.name)


__all__ = ["WorkPrecision", "work_precision"]
