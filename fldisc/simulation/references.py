"""Reference solutions by ``scipy.integrate.solve_ivp`` (DOP853, rtol ``REF_RTOL``, atol
``REF_ATOL``) on the grid t_k of a discrete run (paper: Simulation Results).

``loop`` says which loop is integrated:

- ``"continuous"``: the continuous closed loop dξ/dt = F(ξ) + G(ξ)μ(ξ) under the same law (for
  a ``LinearLaw``, its continuous form α + βKΦ);
- ``"sampled"``: μ_k computed from the exact state ξ(t_k), held on [t_k, t_{k+1}) while the
  whole extended system flows exactly (the compensator states too: with an integrator on u₂,
  u₂ = w ramps within each step);
- ``"digital"``: what a digital controller does. The compensator is a discrete recursion,
  w_{k+1} = w_k + h(γ(x_k, w_k) + δ(x_k, w_k)μ_k) (its forward-Euler step, exact for the
  integrator chains of every compensator in the gallery), the plant input
  u_k = α(x_k, w_k) + β(x_k, w_k)μ_k is held on [t_k, t_{k+1}), and only the plant flows;
  for a system without compensator it is the sampled loop;
- ``"replay"``: the system driven open loop by the discrete controls μ_k of a run.
"""

from __future__ import annotations

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from ..errors import DimensionError, DomainError, InvalidInputError, NonFiniteError
from ..flows import (REF_ATOL, REF_RTOL, Paced, Stalled, boundary_text, check_domain, domain_events,
                     exact_step, flow, stall_text)
from ..linearization import FeedbackLaw, Linearization
from ..numeric import compile_matrix
from ..schemes import DiscreteSystem
from ..systems import ControlAffineSystem, ExtendedSystem
from .inputs import check_initial, initial
from .laws import LinearLaw, TrackingLaw
from .loops import DIVERGENCE_FACTOR
from .trajectory import Trajectory, divergence_failure, domain_failure, singular_text

LOOPS = ("continuous", "sampled", "digital", "replay")


class RefLaw:
    """The continuous-time law of a reference loop: gain form (lin, K), a tracking law
    μ = α + β(w(t) + K(Φ − r(t))), or a callable.

    Built by :func:`ref_law`.

    Parameters
    ----------
    lin : Linearization or None
    K : array-like, optional
        The gain (gain form and tracking law).
    fn : callable, optional
        ξ ↦ μ (then ``lin`` only serves the singular-set checks).
    pv : tuple of float, optional
        The parameter values the law carries.
    tracking : TrackingLaw, optional

    Attributes
    ----------
    lin, fn, pv, tracking
        As given.
    K : numpy.ndarray or None
    kv : list of float or None
        K flattened row by row.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.references import ref_law
    >>> ex = fd.examples.paper_example()
    >>> law = ref_law(ex.extended, fd.LinearLaw(ex.controller.K, ex.linearization))
    >>> law(ex.x0, ()).round(3).tolist()
    [-7.236, -1.818]
    """

    def __init__(self, lin: Linearization | None, K=None, fn=None, pv=None, tracking=None):
        self.lin, self.fn, self.pv, self.tracking = lin, fn, pv, tracking
        self.K = None if K is None else np.asarray(K, float)
        self.kv = None if K is None else [float(k) for k in np.ravel(K)]

    def __call__(self, xi, pv, t=0.0) -> np.ndarray:
        """μ at the state ξ and time t.

        Parameters
        ----------
        xi : array-like, (n,)
        pv : sequence of float
            Parameter values.
        t : float, optional
            The time (used by a tracking law only; default 0).

        Returns
        -------
        numpy.ndarray, (m,)
            Not checked for regularity: NaN or inf on the singular set.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> from fldisc.simulation.references import RefLaw
        >>> ex = fd.examples.paper_example()
        >>> RefLaw(ex.linearization, ex.controller.K)(ex.x0, ()).round(3).tolist()
        [-7.236, -1.818]
        >>> RefLaw(None, fn=lambda xi: np.ones(2))(ex.x0, ()).tolist()
        [1.0, 1.0]
        """
        if self.fn is not None:
            return np.asarray(self.fn(xi), dtype=float).reshape(-1)
        xi = np.asarray(xi, float)
        lin, tr = self.lin, self.tracking
        num = lin.numeric(dict(zip(lin.system.params, pv)))
        if tr is None:
            return num.gain_law(xi, self.kv)
        v = tr.feedforward_values(lin, [t])[0] + self.K @ (num.phi(xi) - tr.z_reference(lin, [t])[0])
        return num.feedback(xi, v)


def ref_law(system, controller) -> RefLaw:
    """The reference form of a controller (a LinearLaw in its continuous form).

    Parameters
    ----------
    system : ControlAffineSystem
        The system the law must be for.
    controller : FeedbackLaw, LinearLaw, TrackingLaw or callable

    Returns
    -------
    RefLaw

    Raises
    ------
    InvalidInputError
        When a LinearLaw or TrackingLaw has no linearization, the law is for another system, or
        the controller is of no known kind.
    ParameterError
        When the law's parameters are bad.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.references import ref_law
    >>> ex = fd.examples.paper_example()
    >>> ref_law(ex.extended, ex.controller).kv[:3]
    [-10.0, -10.0, -10.0]
    >>> ref_law(ex.extended, fd.LinearLaw(ex.controller.K))
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: reference_trajectory: a LinearLaw needs its linearization ...
    """
    if isinstance(controller, TrackingLaw):
        lin = controller.linearization
        if lin is None:
            raise InvalidInputError("reference_trajectory: a TrackingLaw needs its linearization "
                                    "(TrackingLaw(K, reference, t, linearization=lin))")
        pv = None if controller.params is None else lin.system.param_values(controller.params)
        return RefLaw(lin, controller.K, pv=pv, tracking=controller)
    if isinstance(controller, LinearLaw):
        if controller.linearization is None:
            raise InvalidInputError("reference_trajectory: a LinearLaw needs its linearization "
                                    "(LinearLaw(K, lin) or law.bind(lin)) for its continuous form α + βKΦ")
        lin, K = controller.linearization, controller.K
        pv = None if controller.params is None else lin.system.param_values(controller.params)
    elif isinstance(controller, FeedbackLaw):
        lin, K, pv = controller.linearization, controller.K, controller.pv if system.params else None
    elif callable(controller):
        lin = getattr(controller, "linearization", None)
        return RefLaw(lin if isinstance(lin, Linearization) else None, fn=controller)
    else:
        raise InvalidInputError(f"reference_trajectory: the controller must be a FeedbackLaw, a LinearLaw "
                                f"or a callable, got {controller!r}")
    if lin.system != system:
        raise InvalidInputError(f"reference_trajectory: the law is for {lin.system.name}, not {system.name}")
    return RefLaw(lin, K, pv=pv)


def _stall_text(system, lin, pv, y, signs) -> str:
    """What a stalled loop was approaching: the smallest margins of the domain and the factors."""
    factors = ()
    if lin is not None and signs is not None and signs.shape[1]:
        facs = lin.numeric(dict(zip(lin.system.params, pv))).factors(y[None, :])[0]
        factors = tuple(zip(lin.singular_set, facs))
    return stall_text(system, pv, y, factors)


def reference_trajectory(sys, controller, x0, t, loop: str = "continuous", *, controls=None,
                         rtol: float = REF_RTOL, atol: float = REF_ATOL, params=None) -> Trajectory:
    """A reference solution on the grid ``t`` (see the module docstring for ``loop``).

    Parameters
    ----------
    sys : ControlAffineSystem or DiscreteSystem
        The continuous system (of a scheme, its system).
    controller : FeedbackLaw, LinearLaw or callable
    x0 : array-like, (n,) or (N, n)
    t : grid or Trajectory
        A Trajectory gives its grid and, for "replay", its controls (and its parameter values).
    loop : {"continuous", "sampled", "digital", "replay"}
    controls : array-like, (len(t) − 1, m), optional
        The controls μ_k to replay (default: those of a Trajectory given as ``t``).
    rtol, atol : float, optional
        The tolerances of ``solve_ivp`` (default ``REF_RTOL``, ``REF_ATOL``).
    params : mapping, optional
        Parameter values (default: the law's own, else those of a Trajectory given as ``t``).

    Returns
    -------
    Trajectory
        ``h`` None, ``label`` "reference: <loop> loop", ``u`` the law along the reference (for
        the continuous loop, μ(ξ(t_k))); a batch for a batch of x0.

    Raises
    ------
    LeftDomainError, DivergenceError
        When the reference reaches the singular set or blows up (naming the time and state).
    InvalidInputError
        A bad ``sys``, ``loop``, grid or controller, or "replay" without controls.
    DimensionError, NonFiniteError
        x0 or the controls of the wrong shape or not finite.
    SingularPointError, DomainError
        x0 on the singular set, or outside the domain of Φ.
    ConvergenceError
        When ``solve_ivp`` fails on a step of a piecewise loop.
    ParameterError
        Missing or bad parameter values.

    See Also
    --------
    fldisc.simulate : The closed loop of a scheme.
    fldisc.global_error : The error of a trajectory against a reference.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> scheme = fd.euler_discretization(ex.extended, ex.h)
    >>> traj = fd.simulate(scheme, ex.x0, ex.controller, T=1.0)
    >>> ref = fd.reference_trajectory(ex.extended, ex.controller, ex.x0, traj)
    >>> bool(fd.global_error(traj, ref).max() < 0.02)
    True

    Replaying the discrete controls open loop on the exact flow:

    >>> replay = fd.reference_trajectory(ex.extended, None, ex.x0, traj, loop="replay")
    >>> replay.label, bool((replay.u == traj.u).all())
    ('reference: replay loop', True)
    """
    if isinstance(sys, DiscreteSystem):
        sys = sys.system
    if not isinstance(sys, ControlAffineSystem):
        raise InvalidInputError(f"reference_trajectory: sys must be a ControlAffineSystem, got {sys!r}")
    if loop not in LOOPS:
        raise InvalidInputError(f"reference_trajectory: loop must be one of {LOOPS}, got {loop!r}")
    pv_traj = ()
    if isinstance(t, Trajectory):
        if loop == "replay" and controls is None:
            controls = t.u
        pv_traj = t.pv
        t = t.t
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InvalidInputError("reference_trajectory: t must be an increasing 1-D grid of at least two "
                                "finite times")
    X0 = initial(x0, sys.n, "reference_trajectory")
    law = None if loop == "replay" else ref_law(sys, controller)
    if params is not None:
        pv = sys.param_values(params, "reference_trajectory")
    elif law is not None and law.pv is not None:
        pv = law.pv
    elif pv_traj:
        pv = pv_traj
    else:
        pv = sys.param_values(None, "reference_trajectory")
    if X0.ndim == 2:
        cs = [None] * len(X0) if controls is None else list(np.asarray(controls, float))
        refs = [reference_trajectory(sys, controller, X0[i], t, loop, controls=cs[i], rtol=rtol, atol=atol,
                                     params=dict(zip(sys.params, pv))) for i in range(len(X0))]
        return Trajectory(t, np.stack([r.x for r in refs]), np.stack([r.u for r in refs]), None,
                          refs[0].label, refs[0].method, pv=pv)
    if loop == "replay":
        controls = _replay_controls(controls, t, sys)
        check_domain(sys, X0[None, :], pv, "reference_trajectory")
        signs = None
    else:
        signs = check_initial(sys, law.lin, X0[None, :], pv, "reference_trajectory")
    method = f"solve_ivp DOP853, rtol={rtol:g}, atol={atol:g}"
    if loop == "continuous":
        x, u = _continuous(sys, law, signs, X0, t, rtol, atol, pv)
    else:
        x, u = _piecewise(sys, law, signs, X0, t, loop, controls, rtol, atol, pv)
    return Trajectory(t, x, u, None, f"reference: {loop} loop", method, pv=pv)


def _replay_controls(controls, t, sys):
    if controls is None:
        raise InvalidInputError("reference_trajectory: loop='replay' needs the discrete controls "
                                "(controls=traj.u, or pass the Trajectory as t)")
    controls = np.asarray(controls, dtype=float)
    if controls.shape != (len(t) - 1, sys.m):
        raise DimensionError(f"reference_trajectory: controls of shape {controls.shape}, expected "
                             f"({len(t) - 1}, {sys.m}) for {len(t)} times")
    if not np.all(np.isfinite(controls)):
        k = int(np.argwhere(~np.isfinite(controls))[0][0])
        raise NonFiniteError(f"reference_trajectory: the control μ_{k} = {controls[k].tolist()} is not finite")
    return controls


def _fail(sys, kind, k, t, state, why):
    name = f"reference ({sys.name})"
    if kind == "diverged":
        f = divergence_failure(name, k, t, state, DIVERGENCE_FACTOR, None)
    else:
        f = domain_failure(name, k, t, state, None, why, k - 1)
    raise f.error()


def _continuous(sys, law: RefLaw, signs, x0, t, rtol, atol, pv):
    if law.fn is None and law.tracking is None:
        rhs, kv = law.lin.numeric(dict(zip(sys.params, pv))).closed_rhs, law.kv

        def fun(_, y):
            return rhs(y.tolist(), kv)
    else:
        open_rhs = sys.rhs_scalar

        def fun(t, y):
            return open_rhs(y.tolist(), tuple(map(float, law(y, pv, t))), pv)
    events = []
    bound = DIVERGENCE_FACTOR * max(1.0, float(np.max(np.abs(x0))))
    lin = law.lin
    if lin is not None and signs is not None and signs.shape[1]:
        factors = lin.numeric(dict(zip(lin.system.params, pv))).factors
        for j in range(signs.shape[1]):
            def ev(_, y, j=j):
                return float(factors(y[None, :])[0, j] * signs[0, j])
            ev.terminal = True
            events.append(ev)

    first_domain = len(events)
    events += domain_events(sys, pv)

    def blow(_, y):
        return bound - float(np.max(np.abs(y)))
    blow.terminal = True
    events.append(blow)
    try:
        with np.errstate(all="ignore"):
            sol = solve_ivp(Paced(fun, t[-1]), (t[0], t[-1]), x0, method="DOP853", t_eval=t, rtol=rtol, atol=atol,
                            events=events)
    except Stalled as exc:
        why = _stall_text(sys, lin, pv, exc.y, signs).format(t=exc.t)
        _fail(sys, "domain", int(np.searchsorted(t, exc.t)), exc.t, exc.y, f"the continuous loop stalls: {why}")
    if sol.status != 0:
        te, ye, kind = (sol.t[-1], sol.y[:, -1], "diverged") if sol.y.size else (t[0], x0, "diverged")
        why = f"the continuous loop reached the singular set {singular_text(lin) if lin is not None else ''}"
        for j, (tt, yy) in enumerate(zip(sol.t_events, sol.y_events)):
            if len(tt):
                te, ye = tt[0], yy[0]
                kind = "diverged" if j == len(events) - 1 else "domain"
                if first_domain <= j < len(events) - 1:
                    why = f"the continuous loop {boundary_text(sys, j - first_domain)}"
                break
        k = int(np.searchsorted(t, te))
        _fail(sys, kind, k, te, ye, f"{why} ({sol.message})")
    x = sol.y.T
    u = np.array([law(xk, pv, tk) for xk, tk in zip(x[:-1], t[:-1])])
    return x, u


def _digital_parts(sys):
    """(plant, plant-input function, compensator step) of an extended system, else None."""
    if not isinstance(sys, ExtendedSystem):
        return None
    c, plant = sys.compensator, sys.base
    u_fun = compile_matrix(sys.plant_input, sys.x, sys.u, sys.params)
    w_rate = compile_matrix(c.gamma + c.delta * sp.Matrix(c.mu), sys.x, sys.u, sys.params) if c.q else None
    return plant, u_fun, w_rate


def _piecewise(sys, law, signs, x0, t, loop, controls, rtol, atol, pv):
    K = len(t) - 1
    x = np.empty((K + 1, sys.n))
    u = np.empty((K, sys.m))
    x[0] = x0
    bound = DIVERGENCE_FACTOR * max(1.0, float(np.max(np.abs(x0))))
    check = loop != "replay" and law.lin is not None and signs is not None and signs.shape[1]
    factors = law.lin.numeric(dict(zip(law.lin.system.params, pv))).factors if check else None
    digital = _digital_parts(sys) if loop == "digital" else None
    for k in range(K):
        xi = x[k]
        if loop == "replay":
            mu = controls[k]
        else:
            with np.errstate(all="ignore"):
                mu = law(xi, pv, t[k])
            if not np.all(np.isfinite(mu)):
                _fail(sys, "domain", k, t[k], xi, f"the sampled law is not finite there (μ = {mu.tolist()})")
        u[k] = mu
        if digital is None:
            x[k + 1], hit = flow(sys, xi, tuple(map(float, mu)), t[k], t[k + 1], pv, rtol, atol)
        else:
            plant, u_fun, w_rate = digital
            nx = plant.n
            uk = tuple(map(float, u_fun(xi, mu, pv)[:, 0]))
            x[k + 1, :nx], hit = flow(plant, xi[:nx], uk, t[k], t[k + 1], plant.param_values(
                dict(zip(sys.params, pv)), "reference_trajectory"), rtol, atol)
        if hit is not None:
            te, ye, text = hit
            state = ye if digital is None else np.concatenate([ye, xi[len(ye):]])
            _fail(sys, "domain", k + 1, te, state, f"the {loop} loop {text}")
        if digital is not None:
            if w_rate is not None:
                x[k + 1, nx:] = xi[nx:] + (t[k + 1] - t[k]) * w_rate(xi, mu, pv)[:, 0]
        if not np.all(np.isfinite(x[k + 1])) or np.max(np.abs(x[k + 1])) > bound:
            _fail(sys, "diverged", k + 1, t[k + 1], x[k + 1], "")
        if check:
            S = factors(x[k + 1][None, :])[0, :signs.shape[1]]
            if not np.all(S * signs[0] > 0):
                _fail(sys, "domain", k + 1, t[k + 1], x[k + 1],
                      f"the {loop} loop reached the singular set {singular_text(law.lin)}")
    return x, u
