"""python-control interop: fldisc's systems, schemes and control laws as
``control.NonlinearIOSystem`` objects (python-control is an optional dependency).

- :func:`to_control`: a system or a scheme, whichever it is given;
- :func:`continuous_to_control`: dx/dt = f(x) + g(x)u as a continuous-time system (``dt = 0``);
- :func:`discrete_to_control`: a scheme x_{k+1} = F(x_k, u_k) as a discrete-time system with
  ``dt = h``; for an implicit scheme (every lifted scheme, and any scheme a map induces with a
  base point other than x_k) the update function solves the step by the scheme's own Newton
  iteration, exactly as ``DiscreteSystem.step`` does;
- :func:`law_to_control`: a controller of :func:`fldisc.simulate` (a ``FeedbackLaw``, a
  ``LinearLaw``, a ``TrackingLaw`` or a callable ξ ↦ μ) as a static system from the state to the
  input, sampled with ``dt = h``, applied exactly as ``fd.simulate`` applies it (through the
  scheme's own discrete linearizing feedback where ``simulate`` does so);
- :func:`closed_loop`: the two in one system without inputs whose outputs are the states (its
  update function applies the law, then steps the scheme), for ``control.input_output_response``.

Inside ``control.interconnect``, python-control first evaluates every static block with its
internal inputs at zero, so the law of :func:`law_to_control` is evaluated once at ξ = 0 before
the states reach it; for a linearization that is singular at ξ = 0 (the unicycle, v = 0) that
raises SingularPointError, and :func:`closed_loop` is the way to close the loop.

Every system's states are named after the state symbols and its inputs after the input symbols
(``mu1``, ``mu2`` for an extended system), and its outputs are its states. Parameter values are
given as in every numeric entry point of fldisc, ``params={symbol or name: value}``; they become
the python-control system's ``params`` (by name), so ``input_output_response(..., params=...)``
can change them later. python-control is imported only when one of these functions is called;
without it they raise :class:`~fldisc.errors.MissingDependencyError`.

Examples
--------
>>> import numpy as np, control, fldisc as fd
>>> ex = fd.examples.paper_example()
>>> scheme = ex.scheme("lifted forward")
>>> loop = fd.interop.closed_loop(scheme, ex.controller)
>>> traj = fd.simulate(scheme, ex.x0, ex.controller, T=1.0)
>>> resp = control.input_output_response(loop, traj.t, 0, initial_state=ex.x0)
>>> bool(np.max(np.abs(resp.states.T - traj.x)) < 1e-10)
True
"""

from __future__ import annotations

import numpy as np

from .errors import InvalidInputError, MissingDependencyError, StepSizeError
from .schemes import DiscreteSystem, FLScheme, step_value
from .simulation.laws import loop_params, resolve, uses_scheme_feedback
from .systems import ControlAffineSystem

#: What to run when python-control is missing.
INSTALL_HINT = "pip install control (or pip install -e '.[test]', which installs it)"


def _control():
    """The python-control module, or MissingDependencyError saying how to install it."""
    try:
        import control
    except ImportError as exc:
        raise MissingDependencyError(f"fldisc.interop needs python-control, which is not installed: "
                                     f"{INSTALL_HINT}") from exc
    return control


def _names(symbols) -> list[str]:
    return [s.name for s in symbols]


def _param_defaults(system: ControlAffineSystem, params, owner: str) -> dict:
    """{name: value} of the system's parameters (ParameterError names a missing or bad one)."""
    return dict(zip(_names(system.params), system.param_values(params, owner)))


def _pv(system: ControlAffineSystem, defaults: dict, p) -> tuple:
    """The parameter values of one call: python-control's ``params`` over the defaults."""
    if not system.params:
        return ()
    if not p:
        return tuple(defaults.values())
    merged = {**defaults, **{k: v for k, v in p.items() if k in defaults}}
    return system.param_values(merged, system.name)


def _call_params(defaults: dict, p) -> dict:
    """{name: value} of one call: python-control's ``params`` over the defaults."""
    if not p:
        return defaults
    return {**defaults, **{k: v for k, v in p.items() if k in defaults}}


def _step_of(dsys: DiscreteSystem, h, owner: str) -> float:
    if h is not None:
        return step_value(h, owner)
    if dsys.h_value is None:
        raise StepSizeError(f"{owner}: {dsys.name} has a symbolic step; pass h (the sampling period)")
    return dsys.h_value


def to_control(obj, params=None, name: str | None = None, h=None):
    """A system or a scheme of fldisc as a python-control ``NonlinearIOSystem``: a
    :class:`~fldisc.ControlAffineSystem` in continuous time (``dt = 0``, by
    :func:`continuous_to_control`), a :class:`~fldisc.DiscreteSystem` in discrete time
    (``dt = h``, by :func:`discrete_to_control`).

    Parameters
    ----------
    obj : ControlAffineSystem or DiscreteSystem
    params : mapping, optional
        Values of the parameters (required when there are any).
    name : str, optional
        The python-control system's name (default: the name of ``obj``).
    h : float, optional
        For a scheme only: the sampling period (default: the scheme's numeric step; required
        for a symbolic one).

    Returns
    -------
    control.NonlinearIOSystem
        States and outputs named after the states of ``obj``, inputs after its inputs.

    Raises
    ------
    MissingDependencyError
        When python-control is not installed.
    InvalidInputError
        When ``obj`` is neither a system nor a scheme, or ``h`` is given for a system.
    ParameterError, StepSizeError

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.flexible_joint()
    >>> plant = fd.interop.to_control(ex.system, params=ex.params)
    >>> plant.dt, plant.state_labels, plant.input_labels
    (0, ['q1', 'omega1', 'q2', 'omega2'], ['u'])
    >>> fd.interop.to_control(ex.scheme("euler"), params=ex.params).dt
    0.01
    """
    if isinstance(obj, DiscreteSystem):
        return discrete_to_control(obj, params, name, h)
    if isinstance(obj, ControlAffineSystem):
        if h is not None:
            raise InvalidInputError(f"to_control: {obj.name} is a continuous-time system; h applies "
                                    f"to a scheme only")
        return continuous_to_control(obj, params, name)
    raise InvalidInputError(f"to_control: expected a ControlAffineSystem or a DiscreteSystem, got "
                            f"{type(obj).__name__} {obj!r:.80}")


def continuous_to_control(system: ControlAffineSystem, params=None, name: str | None = None):
    """dx/dt = f(x) + g(x)u as a continuous-time ``control.NonlinearIOSystem`` (``dt = 0``).

    Parameters
    ----------
    system : ControlAffineSystem
    params : mapping, optional
        Values of the system's parameters (required when it has any).
    name : str, optional
        The python-control system's name (default: the system's name).

    Returns
    -------
    control.NonlinearIOSystem
        States and outputs named after ``system.x``, inputs after ``system.u``.

    Raises
    ------
    MissingDependencyError
        python-control is not installed.
    InvalidInputError, ParameterError

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
    >>> io = fd.interop.continuous_to_control(pend)
    >>> io.dt, io.updfcn(0.0, [0.0, 1.0], [2.0], {}).tolist()
    (0, [1.0, 2.0])
    """
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"continuous_to_control: expected a ControlAffineSystem, got "
                                f"{type(system).__name__}")
    ct = _control()
    defaults = _param_defaults(system, params, f"{system.name}: to_control")
    rhs = system.rhs_numeric

    def update(t, x, u, p):
        return rhs(np.asarray(x, float), np.asarray(u, float), _pv(system, defaults, p))[:, 0]

    return ct.nlsys(update, None, inputs=_names(system.u), outputs=_names(system.x), states=_names(system.x),
                    dt=0, name=name or system.name, params=defaults)


def discrete_to_control(dsys: DiscreteSystem, params=None, name: str | None = None, h=None):
    """The scheme x_{k+1} = F(x_k, u_k) as a discrete-time ``control.NonlinearIOSystem``,
    ``dt = h``: its update function is one step of the scheme (``DiscreteSystem.step``: Newton's
    method on the residual for an implicit scheme).

    Parameters
    ----------
    dsys : DiscreteSystem
    params : mapping, optional
        Values of the system's parameters (required when it has any).
    name : str, optional
    h : float, optional
        The sampling period (default: the scheme's numeric step; required for a symbolic one).

    Returns
    -------
    control.NonlinearIOSystem
        ``dt = h``; states and outputs named after ``dsys.x``, inputs after ``dsys.u``.

    Raises
    ------
    MissingDependencyError, InvalidInputError, ParameterError, StepSizeError
    """
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"discrete_to_control: expected a DiscreteSystem, got {type(dsys).__name__}")
    ct = _control()
    hv = _step_of(dsys, h, f"{dsys.name}: to_control")
    system = dsys.system
    defaults = _param_defaults(system, params, f"{dsys.name}: to_control")

    def update(t, x, u, p):
        return dsys.numeric(_call_params(defaults, p), hv).step(np.asarray(x, float), np.asarray(u, float))

    return ct.nlsys(update, None, inputs=_names(dsys.u), outputs=_names(dsys.x), states=_names(dsys.x),
                    dt=hv, name=name or dsys.name, params=defaults)


def _law_function(dsys: DiscreteSystem, controller, hv: float, owner: str):
    """(t, ξ, params) ↦ μ: the controller as ``fd.simulate`` applies it on ``dsys`` at the step
    hv, with ``params`` the parameter values {name: value} of the call."""
    law = resolve(dsys, controller, owner)
    if law.kind == "callable":
        def apply(t, xi, params):
            mu = np.asarray(law.fn(xi), dtype=float).reshape(-1)
            if mu.shape != (dsys.m,):
                raise InvalidInputError(f"{owner}: the controller returned shape {mu.shape}, expected ({dsys.m},)")
            return mu
        return law, apply
    lin, K, tracking = law.lin, law.K, law.tracking
    scheme = dsys if isinstance(dsys, FLScheme) else None

    def v_of(t, xi, num):
        v = K @ num.phi(xi)
        if tracking is not None:
            v = v + tracking.offsets(lin, [t], scheme, hv)[0]
        return v

    if uses_scheme_feedback(dsys, law):      # θ ≠ 0: the feedback at the scheme's base point
        def apply(t, xi, params):
            num = dsys.numeric(params, hv)
            return num.feedback(xi, v_of(t, xi, num.lin))
    elif tracking is None:                    # μ = α + βKΦ at ξ_k
        def apply(t, xi, params):
            num = lin.numeric(params)
            num.check_regular(xi)
            return num.gain_law(xi, law.kv)
    else:
        def apply(t, xi, params):
            num = lin.numeric(params)
            num.check_regular(xi)
            return num.feedback(xi, v_of(t, xi, num))
    return law, apply


def law_to_control(dsys: DiscreteSystem, controller, params=None, name: str | None = None, h=None):
    """A controller of ``fd.simulate`` as a static discrete-time ``control.NonlinearIOSystem``
    (no states) with input the state ξ of ``dsys`` and output μ, sampled with ``dt = h``.

    Connected to :func:`discrete_to_control` by ``control.interconnect`` (signals match by
    name), it closes the loop; see the module docstring for the one case where
    :func:`closed_loop` is needed instead. The law is applied as ``fd.simulate`` applies it on
    ``dsys``: a ``FeedbackLaw`` as
    μ = α(ξ) + β(ξ)KΦ(ξ); a ``LinearLaw`` or ``TrackingLaw`` through the scheme's own discrete
    linearizing feedback (at the base point of a θ-map, θ ≠ 0); a callable as it is. A
    ``TrackingLaw`` reads the time t that python-control passes (t_k = kh on the grid).

    Raises
    ------
    MissingDependencyError, InvalidInputError, ParameterError, StepSizeError
    """
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"law_to_control: expected a DiscreteSystem, got {type(dsys).__name__}")
    ct = _control()
    owner = f"{dsys.name}: law_to_control"
    hv = _step_of(dsys, h, owner)
    law, apply = _law_function(dsys, controller, hv, owner)
    system = dsys.system
    pv0 = loop_params(system, law, params, owner)
    defaults = dict(zip(_names(system.params), pv0))

    def output(t, x, u, p):
        return apply(float(t), np.asarray(u, float), _call_params(defaults, p))

    return ct.nlsys(None, output, inputs=_names(dsys.x), outputs=_names(dsys.u), dt=hv,
                    name=name or f"law on {dsys.name}", params=defaults)


def closed_loop(dsys: DiscreteSystem, controller, params=None, name: str | None = None, h=None):
    """The closed loop ξ_{k+1} = step(ξ_k, μ(t_k, ξ_k)) as one discrete-time
    ``control.NonlinearIOSystem`` (``dt = h``) without inputs, whose outputs are the states: its
    update function applies the controller as :func:`law_to_control` does and then takes one step
    of the scheme as :func:`discrete_to_control` does. ``control.input_output_response(loop,
    traj.t, 0, initial_state=x0)`` then reproduces ``fd.simulate(dsys, x0, controller, h, T)``.

    Raises
    ------
    MissingDependencyError, InvalidInputError, ParameterError, StepSizeError
    """
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"closed_loop: expected a DiscreteSystem, got {type(dsys).__name__}")
    ct = _control()
    owner = f"{dsys.name}: closed_loop"
    hv = _step_of(dsys, h, owner)
    law, apply = _law_function(dsys, controller, hv, owner)
    system = dsys.system
    defaults = dict(zip(_names(system.params), loop_params(system, law, params, owner)))

    def update(t, x, u, p):
        xi, call = np.asarray(x, float), _call_params(defaults, p)
        return dsys.numeric(call, hv).step(xi, apply(float(t), xi, call))

    return ct.nlsys(update, None, inputs=0, outputs=_names(dsys.x), states=_names(dsys.x), dt=hv,
                    name=name or f"closed loop of {dsys.name}", params=defaults)


__all__ = ["INSTALL_HINT", "closed_loop", "continuous_to_control", "discrete_to_control", "law_to_control",
           "to_control"]
