"""Exact flows of a control system with its input held: ``solve_ivp`` (DOP853) at the tight
tolerances ``REF_RTOL`` and ``REF_ATOL``, stopped where the flow leaves the system's declared
domain or where its steps shrink without end.

:func:`exact_step` is the flow over one step (the reference of a scheme's local error);
:mod:`fldisc.simulation.references` builds whole reference trajectories on these pieces.
"""

from __future__ import annotations

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from .errors import ConvergenceError, DomainError
from .systems import ControlAffineSystem

#: Tolerances of every reference solution (DOP853).
REF_RTOL, REF_ATOL = 1e-13, 1e-15
#: A solve stops as stalled when, at the pace of its last ``STALL_WINDOW`` right-hand-side
#: evaluations, reaching the end would take more than ``STALL_EVALS`` more (a loop creeping
#: towards the edge of its domain, where solve_ivp's steps shrink without end).
STALL_WINDOW, STALL_EVALS = 2000, 2_000_000


def check_domain(system, X0: np.ndarray, pv, owner) -> None:
    """DomainError when a row of X0 lies outside the declared domain of ``system``.

    Parameters
    ----------
    system : ControlAffineSystem
    X0 : numpy.ndarray, (N, n)
        States, one a row.
    pv : tuple of float
        The parameters' values in the order of ``system.params``.
    owner : str
        Named in the message.

    Returns
    -------
    None

    Raises
    ------
    DomainError
        Naming the first row outside the domain and the condition it breaks.

    Examples
    --------
    >>> import numpy as np, sympy as sp, fldisc as fd
    >>> from fldisc.flows import check_domain
    >>> x, u = sp.Symbol("x", positive=True), sp.Symbol("u", real=True)
    >>> check_domain(fd.ControlAffineSystem([x], [-1], [[1]], [u]), np.array([[-1.0]]), (), "doc")
    Traceback (most recent call last):
    ...
    fldisc.errors.DomainError: doc: the initial condition x0 = [-1.0] is outside the declared domain of system: x > 0 fails (x is declared positive): x = -1
    """
    if not system.domain:
        return
    margins = system.domain_margins(X0, pv)
    ok = np.array([[c.holds(v) for c, v in zip(system.domain, row)] for row in margins])
    bad = np.flatnonzero(~ok.all(axis=1))
    if bad.size:
        r = int(bad[0])
        where = "" if len(X0) == 1 else f" (batch row {r})"
        raise DomainError(f"{owner}: the initial condition{where} x0 = {X0[r].tolist()} is outside the "
                          f"declared domain of {system.name}: {system.domain_message(X0[r], pv)}")


def domain_events(system, pv) -> list:
    """Terminal ``solve_ivp`` events, one per condition of the declared domain of ``system``:
    each vanishes where the trajectory reaches the condition's boundary.

    Parameters
    ----------
    system : ControlAffineSystem
    pv : sequence of float
        The parameters' values in the order of ``system.params``.

    Returns
    -------
    list of callable
        ``event(t, y)``, terminal, direction −1 (leaving the domain).

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> from fldisc.flows import domain_events
    >>> x, u = sp.Symbol("x", positive=True), sp.Symbol("u", real=True)
    >>> drain = fd.ControlAffineSystem([x], [-1], [[1]], [u])
    >>> [ev(0.0, [0.25]) for ev in domain_events(drain, ())]
    [0.25]
    """
    events = []
    for j, c in enumerate(system.domain):
        def ev(_, y, j=j):
            return float(system.domain_margins(y, pv)[0, j])
        ev.terminal, ev.direction = True, -1
        events.append(ev)
    return events


class Stalled(RuntimeError):
    """Raised inside solve_ivp by :class:`Paced`; carries the time ``t`` and the state ``y``
    reached (the callers turn it into a LeftDomainError).

    Examples
    --------
    >>> from fldisc.flows import Stalled
    >>> Stalled(0.5, [1e-9]).t
    0.5
    """

    def __init__(self, t, y):
        super().__init__(t, y)
        self.t, self.y = float(t), np.array(y, dtype=float)


class Paced:
    """A right-hand side that raises :class:`Stalled` when solve_ivp's pace would need more
    than ``STALL_EVALS`` further evaluations to reach ``t_end``: every solve ends in bounded
    time.

    Parameters
    ----------
    fun : callable
        (t, y) ↦ dy/dt.
    t_end : float
        The end of the integration.

    Attributes
    ----------
    fun, t_end
        As given.
    calls : int
        Evaluations so far.
    last : float or None
        The time at the start of the current window.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.integrate import solve_ivp
    >>> from fldisc.flows import Paced, Stalled
    >>> try:   # dy/dt = -1/y from y = 1 reaches y = 0 at t = 1/2 and creeps there
    ...     solve_ivp(Paced(lambda t, y: -1 / y, 1.0), (0, 1), [1.0], rtol=1e-13, atol=1e-15)
    ... except Stalled as exc:
    ...     print(round(exc.t, 6))
    0.5
    """

    def __init__(self, fun, t_end: float):
        self.fun, self.t_end, self.calls, self.last = fun, float(t_end), 0, None

    def __call__(self, t, y):
        """dy/dt at (t, y), after the pace check.

        Parameters
        ----------
        t : float
        y : numpy.ndarray

        Returns
        -------
        What ``fun`` returns.

        Raises
        ------
        RuntimeError
            A :class:`Stalled`, when the pace of the last window would need more than
            ``STALL_EVALS`` evaluations.

        Examples
        --------
        >>> from fldisc.flows import Paced
        >>> Paced(lambda t, y: -y, 1.0)(0.0, 2.0)
        -2.0
        """
        self.calls += 1
        if self.calls % STALL_WINDOW == 0:
            if self.last is not None:
                dt = abs(t - self.last)
                if dt == 0 or abs(self.t_end - t) / dt * STALL_WINDOW > STALL_EVALS:
                    raise Stalled(t, y)
            self.last = t
        return self.fun(t, y)


def stall_text(system, pv, y, factors=()) -> str:
    """What a stalled solve was approaching: the smallest margins of the domain (and the given
    factors), as a sentence with ``{t}`` left for the time.

    Parameters
    ----------
    system : ControlAffineSystem
    pv : tuple of float
        The parameters' values in the order of ``system.params``.
    y : numpy.ndarray, (n,)
        The state reached.
    factors : sequence of (sympy expression, float), optional
        Further quantities and their values at y (the factors of a singular set).

    Returns
    -------
    str

    Examples
    --------
    >>> import numpy as np, sympy as sp, fldisc as fd
    >>> from fldisc.flows import stall_text
    >>> x, u = sp.Symbol("x", positive=True), sp.Symbol("u", real=True)
    >>> drain = fd.ControlAffineSystem([x], [-1], [[1]], [u])
    >>> stall_text(drain, (), np.array([1e-9])).format(t=0.5)[-17:]
    '(there x = 1e-09)'
    """
    parts = [f"{sp.sstr(c.expr)} = {v:.3g}" for c, v in zip(system.domain, system.domain_margins(y, pv)[0])]
    parts += [f"{sp.sstr(f)} = {v:.3g}" for f, v in factors]
    where = f" (there {', '.join(parts)})" if parts else ""
    return (f"solve_ivp's steps shrink without end at t = {{t:.6g}}: the loop creeps towards the edge of "
            f"its domain or the singular set{where}")


def boundary_text(system, j: int) -> str:
    """The sentence for a flow that reaches the boundary of the j-th condition of the declared
    domain of ``system``.

    Parameters
    ----------
    system : ControlAffineSystem
    j : int
        Which condition of ``system.domain``.

    Returns
    -------
    str

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> from fldisc.flows import boundary_text
    >>> x, u = sp.Symbol("x", positive=True), sp.Symbol("u", real=True)
    >>> boundary_text(fd.ControlAffineSystem([x], [-1], [[1]], [u]), 0)
    'reaches the boundary x = 0 of its declared domain x > 0 (x is declared positive)'
    """
    c = system.domain[j]
    return f"reaches the boundary {sp.sstr(c.expr)} = 0 of its declared domain {c.text} ({c.reason})"


def flow(system, x0, u, t0, t1, pv, rtol, atol):
    """The flow of dx/dt = f(x) + g(x)u with u held, from x(t0) = x0 to t1 (DOP853), stopped
    where it leaves the declared domain or stalls.

    Parameters
    ----------
    system : ControlAffineSystem
    x0 : numpy.ndarray, (n,)
    u : tuple of float, (m,)
        The input, held.
    t0, t1 : float
        The interval (t1 < t0 flows backwards).
    pv : tuple of float
        The parameters' values in the order of ``system.params``.
    rtol, atol : float
        The tolerances of ``solve_ivp``.

    Returns
    -------
    (numpy.ndarray, None) or (numpy.ndarray, (float, numpy.ndarray, str))
        x(t1) and None; or the state where the flow left the domain (or stalled) and (t, that
        state, a text saying what happened, with ``{t}`` for the time when it stalled).

    Raises
    ------
    ConvergenceError
        When ``solve_ivp`` fails.

    Examples
    --------
    >>> import numpy as np, sympy as sp, fldisc as fd
    >>> from fldisc.flows import flow
    >>> x, u = sp.Symbol("x", positive=True), sp.Symbol("u", real=True)
    >>> drain = fd.ControlAffineSystem([x], [-1], [[1]], [u])
    >>> end, hit = flow(drain, np.array([0.25]), (0.0,), 0.0, 1.0, (), 1e-10, 1e-12)
    >>> round(hit[0], 6), hit[2]
    (0.25, 'reaches the boundary x = 0 of its declared domain x > 0 (x is declared positive)')
    """
    rhs = system.rhs_scalar
    events = domain_events(system, pv)
    try:
        with np.errstate(all="ignore"):
            sol = solve_ivp(Paced(lambda _, y: rhs(y.tolist(), u, pv), t1), (t0, t1), x0, method="DOP853",
                            rtol=rtol, atol=atol, events=events or None)
    except Stalled as exc:
        return exc.y, (exc.t, exc.y, stall_text(system, pv, exc.y).format(t=exc.t))
    for j, (tt, yy) in enumerate(zip(sol.t_events or [], sol.y_events or [])):
        if len(tt):
            return yy[0], (float(tt[0]), yy[0], boundary_text(system, j))
    if not sol.success:
        raise ConvergenceError(f"{system.name}: the exact flow from {list(x0)} with u = {list(u)} failed: "
                               f"{sol.message}")
    return sol.y[:, -1], None


def exact_step(system: ControlAffineSystem, x0, u, h: float, params=None) -> np.ndarray:
    """x(h) for dx/dt = f(x) + g(x)u with u held constant and x(0) = x0 (DOP853, tight tolerances).

    Parameters
    ----------
    system : ControlAffineSystem
    x0 : array-like, (n,)
    u : array-like, (m,)
        The input, held on [0, h].
    h : float
        The time to flow.
    params : mapping, optional
        Values of the system's parameters (required when it has any).

    Returns
    -------
    numpy.ndarray, (n,)
        Computed with rtol ``REF_RTOL`` and atol ``REF_ATOL``.

    Raises
    ------
    ConvergenceError
        When ``solve_ivp`` fails.
    ParameterError
        When ``params`` is missing a value or holds a bad one.

    Examples
    --------
    A double integrator under u = 1 for one second:

    >>> import sympy as sp, fldisc as fd
    >>> from fldisc.flows import exact_step
    >>> p, v, u = sp.symbols("p v u", real=True)
    >>> double = fd.ControlAffineSystem([p, v], [v, 0], [[0], [1]], [u])
    >>> exact_step(double, [0.0, 0.0], [1.0], 1.0).round(12).tolist()
    [0.5, 1.0]
    """
    pv = system.param_values(params, "exact_step")
    x0 = np.asarray(x0, float)
    check_domain(system, x0[None, :], pv, "exact_step")
    end, hit = flow(system, x0, tuple(map(float, u)), 0.0, float(h), pv, REF_RTOL, REF_ATOL)
    if hit is not None:
        raise DomainError(f"exact_step: the flow of {system.name} from {x0.tolist()} {hit[2]} at t = {hit[0]:.6g}")
    return end


__all__ = ["Paced", "REF_ATOL", "REF_RTOL", "STALL_EVALS", "STALL_WINDOW", "Stalled", "boundary_text",
           "check_domain", "domain_events", "exact_step", "flow", "stall_text"]
