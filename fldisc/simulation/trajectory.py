"""Trajectories on the grid t_k = k·h, and the failures a loop reports instead of plotting."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ..errors import DivergenceError, FldiscError, InvalidInputError, LeftDomainError
from ..linearization import Linearization


@dataclass(frozen=True)
class Failure:
    """Where and how a loop failed.

    ``kind``: "diverged" (a state not finite or over the bound) or "left the domain" (a state on
    or across the singular set of Φ, or a step with no solution in the domain). ``k`` and ``t``:
    the step index and time of the offending state, or of the state the failing step started
    from; ``state``: that state; ``last_good``: the step index of the last state kept; ``row``:
    the batch row (None for one trajectory); ``message``: a readable sentence naming all of it.

    Parameters
    ----------
    kind : {"diverged", "left the domain"}
    k : int
    t : float
    state : tuple of float
    row : int or None
    message : str
    last_good : int

    Attributes
    ----------
    kind, k, t, state, row, message, last_good
        As given; the dataclass is frozen.

    Examples
    --------
    Example 1 at h = 0.5, where the gains of the paper make A_h + B_hK unstable:

    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> traj = fd.simulate(ex.scheme(), ex.x0, ex.controller, h=0.5, T=50.0, on_failure="return")
    >>> f = traj.failure
    >>> f.kind, f.k, f.t, f.last_good, f.row
    ('diverged', 8, 4.0, 7, None)
    """

    kind: str
    k: int
    t: float
    state: tuple
    row: int | None
    message: str
    last_good: int

    def error(self) -> FldiscError:
        """The exception to raise: DivergenceError or LeftDomainError, carrying this failure.

        Returns
        -------
        FldiscError
            A :class:`~fldisc.errors.DivergenceError` (kind "diverged") or
            :class:`~fldisc.errors.LeftDomainError`, with the message and the attributes
            ``failure``, ``t``, ``k``, ``state`` (an array) and ``row``.

        Examples
        --------
        >>> from fldisc.simulation.trajectory import domain_failure
        >>> err = domain_failure("demo", 3, 0.3, [1.0, 0.0], None, "v vanishes", 2).error()
        >>> type(err).__name__, err.k, err.state.tolist()
        ('LeftDomainError', 3, [1.0, 0.0])
        """
        cls = DivergenceError if self.kind == "diverged" else LeftDomainError
        err = cls(self.message)
        err.failure, err.t, err.k, err.state, err.row = self, self.t, self.k, np.array(self.state), self.row
        return err


def _readonly(a) -> np.ndarray:
    a = np.asarray(a)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A discrete (or reference) trajectory on the grid t_k = k·h (or every ``stride``-th step).

    ``t``: (L,); ``x``: (L, n), or (N, L, n) for a batch; ``u``: (L−1, m) or (N, L−1, m), the
    control applied from each kept time on (for ``stride`` 1: on [t_k, t_{k+1})). ``failures``
    lists what went wrong (empty if nothing); a failed single trajectory is truncated at its last
    good state, a failed batch row is NaN after its last good state. ``label`` and ``method`` say
    what produced it; ``pv`` holds the parameter values it was computed with. The arrays are
    read-only.

    Parameters
    ----------
    t : array-like, (L,)
        The kept times.
    x : array-like, (L, n) or (N, L, n)
        The states.
    u : array-like, (L − 1, m) or (N, L − 1, m)
        The controls.
    h : float, optional
        The step (None for a reference solution).
    label, method : str, optional
    failures : tuple of Failure, optional
    pv : tuple of float, optional
        Parameter values.
    stride : int, optional
        Every ``stride``-th step is kept (default 1).

    Attributes
    ----------
    t, x, u : numpy.ndarray
        Read-only views.
    h, label, method, failures, pv, stride
        As given; the dataclass is frozen.
    batch : bool
        Whether x holds a batch.
    ok : bool
        Whether nothing failed.
    failure : Failure or None
        The first failure.
    steps : int
        len(t) − 1.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> traj = fd.simulate(ex.scheme(), ex.x0, ex.controller, T=1.0)
    >>> traj.t.shape, traj.x.shape, traj.u.shape, traj.ok, traj.steps
    ((101,), (101, 5), (100, 2), True, 100)
    >>> traj.x[0, 0] = 1.0
    Traceback (most recent call last):
    ...
    ValueError: assignment destination is read-only
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    h: float | None = None
    label: str = ""
    method: str = ""
    failures: tuple = field(default=())
    pv: tuple = ()
    stride: int = 1

    def __post_init__(self):
        for name in ("t", "x", "u"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def batch(self) -> bool:
        """Whether x holds a batch, (N, L, n)."""
        return self.x.ndim == 3

    @property
    def ok(self) -> bool:
        """Whether nothing failed."""
        return not self.failures

    @property
    def failure(self) -> Failure | None:
        """The first failure (earliest step), or None."""
        return self.failures[0] if self.failures else None

    @property
    def steps(self) -> int:
        """The number of kept intervals, len(t) − 1 (the number of steps for ``stride`` 1)."""
        return len(self.t) - 1

    def z(self, lin: Linearization, params=None) -> np.ndarray:
        """Φ(ξ_k) along the trajectory (same leading shape as x); NaN where ξ_k is NaN.
        ``params`` default to the ones the trajectory was computed with.

        Parameters
        ----------
        lin : Linearization
            Gives Φ; its system must have the trajectory's number of states.
        params : mapping, optional
            Values of the system's parameters.

        Returns
        -------
        numpy.ndarray
            Same shape as x.

        Raises
        ------
        InvalidInputError
            When ``lin`` is not a Linearization or its states do not match.
        ParameterError
            When parameters are needed and missing, or bad.

        Examples
        --------
        Under the law of the paper the lifted forward scheme is z_{k+1} = (A_h + B_hK)z_k:

        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> scheme = ex.scheme()
        >>> z = fd.simulate(scheme, ex.x0, ex.controller, T=0.1).z(ex.linearization)
        >>> Ah, Bh = scheme.linear_matrices()
        >>> bool(np.allclose(z[1:], z[:-1] @ (Ah + Bh @ ex.controller.K).T, rtol=0, atol=1e-12))
        True
        """
        if not isinstance(lin, Linearization):
            raise InvalidInputError(f"Trajectory.z: expected a Linearization, got {type(lin).__name__}")
        values = params if params is not None or not self.pv else dict(zip(lin.system.params, self.pv))
        if self.x.shape[-1] != lin.system.n:
            raise InvalidInputError(f"Trajectory.z: states of length {self.x.shape[-1]}, but Φ of "
                                    f"{lin.system.name} takes {lin.system.n}")
        flat = self.x.reshape(-1, self.x.shape[-1])
        with np.errstate(all="ignore"):
            return lin.numeric(values).phi_batch(flat).reshape(self.x.shape)

    def __repr__(self) -> str:
        shape = "×".join(map(str, self.x.shape))
        status = "ok" if self.ok else f"{len(self.failures)} failure(s)"
        return f"Trajectory({self.label!r}, x: {shape}, method={self.method!r}, {status})"


def fmt(v) -> str:
    """A vector as a short readable list.

    Parameters
    ----------
    v : array-like
        Flattened.

    Returns
    -------
    str
        Entries with six significant digits (``%.6g``).

    Examples
    --------
    >>> from fldisc.simulation.trajectory import fmt
    >>> fmt([1.0, 2.5e-7, 1 / 3])
    '[1, 2.5e-07, 0.333333]'
    """
    return "[" + ", ".join(f"{float(a):.6g}" for a in np.ravel(v)) + "]"


def divergence_failure(name, k, t, state, bound, row, what_state="ξ_k") -> Failure:
    """The Failure of a state that is not finite or exceeds ``bound`` in max-norm.

    Parameters
    ----------
    name : str
        The scheme's name, first in the message.
    k : int
        The step index of the offending state (``last_good`` is k − 1).
    t : float
        Its time.
    state : array-like
        The state.
    bound : float
        The divergence bound.
    row : int or None
        The batch row.
    what_state : str, optional
        How the message names the state (default "ξ_k").

    Returns
    -------
    Failure
        kind "diverged".

    Examples
    --------
    >>> import numpy as np
    >>> from fldisc.simulation.trajectory import divergence_failure
    >>> divergence_failure("demo", 3, 0.3, [1.0, np.inf], 1e6, None).message
    'demo: the closed loop diverged at t = 0.3 (step k = 3): the state is not finite; ξ_k = [1, inf]'
    """
    state = np.asarray(state, dtype=float)
    size = float(np.max(np.abs(state))) if np.all(np.isfinite(state)) else math.inf
    what = "is not finite" if not math.isfinite(size) else f"has max-norm {size:.3g} > {bound:.3g}"
    where = "" if row is None else f" (batch row {row})"
    return Failure("diverged", k, float(t), tuple(map(float, state)), row,
                   f"{name}: the closed loop diverged at t = {t:.6g} (step k = {k}){where}: the state "
                   f"{what}; {what_state} = {fmt(state)}", k - 1)


def domain_failure(name, k, t, state, row, why, last_good) -> Failure:
    """The Failure of a loop that left the domain of Φ at step k.

    Parameters
    ----------
    name : str
        The scheme's name, first in the message.
    k : int
        The step index of the state (on the singular set, or where a step had no solution).
    t : float
        Its time.
    state : array-like
        ξ_k.
    row : int or None
        The batch row.
    why : str
        What went wrong, for the message.
    last_good : int
        The step index of the last state kept.

    Returns
    -------
    Failure
        kind "left the domain".

    Examples
    --------
    >>> from fldisc.simulation.trajectory import domain_failure
    >>> domain_failure("demo", 3, 0.3, [1.0, 0.0], 2, "v vanishes", 2).message
    'demo: the closed loop left the domain of Φ at t = 0.3 (step k = 3) (batch row 2): v vanishes; ξ_k = [1, 0]'
    """
    where = "" if row is None else f" (batch row {row})"
    return Failure("left the domain", k, float(t), tuple(map(float, np.asarray(state, float))), row,
                   f"{name}: the closed loop left the domain of Φ at t = {t:.6g} (step k = {k}){where}: "
                   f"{why}; ξ_k = {fmt(state)}", last_good)


def singular_text(lin) -> str:
    """The singular set of ``lin`` as text: {f₁ = 0} ∪ {f₂ = 0} ∪ …, or "(empty)".

    Parameters
    ----------
    lin : Linearization

    Returns
    -------
    str

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.trajectory import singular_text
    >>> singular_text(fd.examples.unicycle().linearization), singular_text(fd.examples.lander().linearization)
    ('{v = 0}', '(empty)')
    """
    return " ∪ ".join(f"{{{sp.sstr(f)} = 0}}" for f in lin.singular_set) or "(empty)"
