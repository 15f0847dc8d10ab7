"""The digital loop: a discrete controller on the continuous plant (the sampled-data loop as it
runs on a computer).

At each sampling time t_k = kh the controller reads the state ξ_k = (x_k, w_k) — the plant's
state x_k and its own compensator state w_k — and computes μ_k *exactly as* ``simulate``
computes it on the scheme it is given (a ``LinearLaw`` through the scheme's own discrete
linearizing feedback, a ``FeedbackLaw`` at ξ_k, a ``TrackingLaw`` with its offsets). Then, unlike
``simulate``, the next state is not the scheme's prediction but what the plant does:

- the plant input u_k = α_c(ξ_k) + β_c(ξ_k)μ_k of the compensator is held on [t_k, t_{k+1}) while
  the continuous plant dx/dt = f(x) + g(x)u_k flows;
- the compensator is a discrete recursion, its forward-Euler step
  w_{k+1} = w_k + h(γ(ξ_k) + δ(ξ_k)μ_k) — exact for the integrator chains of every compensator of
  the gallery (for the paper's Example 1, w_{k+1} = w_k + hμ²_k).

This is the loop ``reference_trajectory(…, loop="digital")`` integrates with ``solve_ivp`` per
step (and, for a system without compensator, the sampled loop). :func:`digital_loop` runs it
for one initial state or a batch, in generated C: the plant is integrated over each held step by
the explicit 8th-order Runge–Kutta method of Dormand and Prince (:mod:`fldisc.simulation.dop853`)
with a fixed number of substeps (each at most :data:`MAX_SUBSTEP`); the tests check it against
the ``solve_ivp`` reference. It runs on the loop driver of ``simulate``
(:mod:`fldisc.simulation.driver`): where C cannot take a step (a base point's Newton solve fails
or lands in another component of the regular set) that step is taken in Python, and the
method ``"step"`` takes every step in Python.

:func:`zoh_step` is the exact one-step map of this loop (the plant's zero-order-hold map with the
compensator's recursion) and :func:`prediction_error` a scheme's one-step error against it.
"""

from __future__ import annotations

import ctypes
import math
import warnings
from dataclasses import dataclass, fields as dataclass_fields
from importlib.resources import files

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from .._frozen import memoized
from ..errors import (CompilationError, CompilationWarning, ConvergenceError, DimensionError, DomainError,
                      InvalidInputError, NonFiniteError, SingularPointError)
from ..numeric import compile_scalar
from ..numeric.ccode import c_function, cached_source, generating
from ..numeric.toolchain import build
from ..schemes import DiscreteSystem, euler_discretization, step_value
from ..systems import ControlAffineSystem, ExtendedSystem
from . import dop853
from .cabi import INT, StepArgs, fill, header
from .driver import DIVERGENCE_FACTOR, LoopContext, finish, open_run, run_compiled, run_python, state_check
from .kernel import LoopLibrary, factor_exprs, param_array, remembered_build, shared_functions, shared_inputs
from .laws import Law, theta_of, uses_scheme_feedback
from .loops import honest_control
from .references import REF_ATOL, REF_RTOL
from .trajectory import Trajectory, domain_failure

#: The longest substep of the plant's integrator within one held step: a step h is split into
#: ⌈h / MAX_SUBSTEP⌉ substeps.
MAX_SUBSTEP = 0.01
DIGITAL_METHODS = ("auto", "compiled", "step")


# --- the plant and its integrator --------------------------------------------------------------

def tableau() -> tuple[np.ndarray, np.ndarray]:
    """(A, b) of the explicit 8th-order Runge–Kutta method of Dormand and Prince (12 stages,
    :mod:`fldisc.simulation.dop853`): y_{n+1} = y_n + Δ Σ b_i k_i, k_i = f(y_n + Δ Σ_{j<i} A_ij k_j).

    Returns
    -------
    A : numpy.ndarray, (12, 12), read-only
    b : numpy.ndarray, (12,), read-only

    Examples
    --------
    >>> from fldisc.simulation.digital import tableau
    >>> A, b = tableau()
    >>> A.shape, round(float(b.sum()), 14)
    ((12, 12), 1.0)
    """
    return dop853.A, dop853.B


def substeps_for(h: float, max_substep: float = MAX_SUBSTEP) -> int:
    """⌈h / max_substep⌉: the number of integrator substeps in a held step of length h.

    Parameters
    ----------
    h : float
    max_substep : float, optional
        Default :data:`MAX_SUBSTEP`.

    Returns
    -------
    int

    Examples
    --------
    >>> from fldisc.simulation.digital import substeps_for
    >>> substeps_for(0.05), substeps_for(0.01), substeps_for(0.001)
    (5, 1, 1)
    """
    return max(1, int(math.ceil(h / max_substep - 1e-9)))


@dataclass(frozen=True)
class Plant:
    """The pieces of the digital loop of a system: its plant, the plant input u(ξ, μ) and the
    compensator's rate γ + δμ (None without compensator)."""

    system: ControlAffineSystem
    plant: ControlAffineSystem
    u_expr: sp.ImmutableMatrix
    rate: sp.ImmutableMatrix | None

    @property
    def nx(self) -> int:
        return self.plant.n


def plant_of(system: ControlAffineSystem) -> Plant:
    """The plant, plant input and compensator rate of ``system`` (an extended system, or a plain
    one: then u = μ and there is no compensator)."""
    def make():
        if isinstance(system, ExtendedSystem) and system.compensator.q:
            c = system.compensator
            return Plant(system, system.base, system.plant_input,
                         sp.ImmutableMatrix(c.gamma + c.delta * sp.Matrix(c.mu)))
        if isinstance(system, ExtendedSystem):
            return Plant(system, system.base, system.plant_input, None)
        return Plant(system, system, sp.ImmutableMatrix(system.u), None)
    return memoized(system, ("digital plant",), make)


def plant_callables(p: Plant):
    """(u(ξ, μ), the compensator's rate or None) of a plant as pure-Python callables
    (:func:`~fldisc.numeric.compile_scalar`), compiled once and remembered on its system.

    Parameters
    ----------
    p : Plant

    Returns
    -------
    tuple of callable (the second None without compensator)

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.digital import plant_callables, plant_of
    >>> ex = fd.examples.paper_example()
    >>> u_fun, rate = plant_callables(plant_of(ex.extended))
    >>> rate(list(ex.x0), [1.0, 2.0], ())
    [2.0]
    """
    def make():
        s = p.system
        u_fun = compile_scalar(p.u_expr, s.x, s.u, s.params)
        rate = None if p.rate is None else compile_scalar(p.rate, s.x, s.u, s.params)
        return u_fun, rate
    return memoized(p.system, ("digital python parts",), make)


def _flow_python(p: Plant, x, u, h, sub, pv) -> np.ndarray:
    """The plant over one held step by the same Runge–Kutta method as the C loop (numpy)."""
    rhs = p.plant.rhs_scalar
    A, b = dop853.A, dop853.B
    y = np.array(x, dtype=float)
    dt = h / sub
    u = tuple(map(float, u))
    k = np.empty((len(b), len(y)))
    for _ in range(sub):
        k[0] = rhs(y.tolist(), u, pv)
        for i in range(1, len(b)):
            k[i] = rhs((y + dt * (A[i, :i] @ k[:i])).tolist(), u, pv)
        y = y + dt * (b @ k)
    return y


def _step_python(p: Plant, xi, mu, h, sub, pv) -> np.ndarray:
    u_fun, rate = plant_callables(p)
    nx = p.nx
    out = np.array(xi, dtype=float)
    with np.errstate(all="ignore"):
        u = u_fun(xi.tolist(), list(map(float, mu)), pv)
        out[:nx] = _flow_python(p, xi[:nx], u, h, sub, pv)
        if rate is not None:
            out[nx:] = xi[nx:] + h * np.asarray(rate(xi.tolist(), list(map(float, mu)), pv), float)
    return out


# --- the generated C ---------------------------------------------------------------------------

class DigitalKernel(LoopLibrary):
    """The digital loop of a system with the linearization ``lin`` in generated C (see
    ``digital.c``): the functions shared with :class:`~fldisc.simulation.kernel.Kernel` (Φ, DΦ,
    the factors of the singular set, the feedback of ``lin``), the plant's right-hand side, the
    plant input and the compensator's rate. Built once per linearization; its one loop is
    ``"digital"`` (see :meth:`~fldisc.simulation.kernel.LoopLibrary.arguments`).

    Parameters
    ----------
    lin : Linearization

    Attributes
    ----------
    n, m, nd, nb, n_params, lib
        As for :class:`~fldisc.simulation.kernel.Kernel`.

    Raises
    ------
    CompilerUnavailable, CompilationError
        As for :class:`~fldisc.simulation.kernel.Kernel`.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.digital import kernel_of
    >>> ex = fd.examples.paper_example()
    >>> kernel = kernel_of(ex.linearization)
    >>> round(float(kernel.step(ex.x0, [1.0, 2.0], 0.1, 10, ())[4]), 12)   # w + h μ²
    0.2
    """

    ENTRIES = {"digital": ("digital_loop_rows", ("base_p", "base_pb"))}
    owner = "the compiled digital loop"

    def __init__(self, lin):
        s = lin.system
        with generating(f"the digital loop of {s.name}"):
            source = DigitalKernel._source_of(lin)
        self.lib = lib = build(source, "digital")
        self._declare(lib)
        lib.digital_step.restype = ctypes.c_long
        lib.digital_step.argtypes = [ctypes.POINTER(StepArgs)]
        self.n, self.m, self.nd = s.n, s.m, len(s.domain)
        self.nb = max(len(factor_exprs(lin)), 1)
        self.n_params = max(len(s.params), 1)

    @staticmethod
    def _source_of(lin) -> str:
        s = lin.system
        p = plant_of(s)
        inputs = ("digital", *shared_inputs(lin), tuple(s.u), tuple(p.plant.x), tuple(p.plant.u),
                  tuple(p.plant.params), p.plant.rhs, p.u_expr, p.rate, dop853.A.tobytes().hex(),
                  dop853.B.tobytes().hex())
        generated = cached_source("digital", inputs, lambda: DigitalKernel._generate(lin, p))
        return "\n\n".join([header(), generated] + [files("fldisc.simulation").joinpath(f).read_text()
                                                      for f in ("common.c", "digital.c")])

    @staticmethod
    def _generate(lin, p: Plant) -> str:
        s = lin.system
        A, b = dop853.A, dop853.B
        x, mu, par = s.x, s.u, s.params
        rows = ",\n".join("    {" + ", ".join(repr(float(a)) for a in row) + "}" for row in A)
        parts = [
            f"#define NX {p.nx}\n#define MP {p.plant.m}\n#define RK_S {len(b)}",
            f"static const double RK_A[RK_S][RK_S] = {{\n{rows}}};",
            "static const double RK_B[RK_S] = {" + ", ".join(repr(float(v)) for v in b) + "};",
            shared_functions(lin),
            c_function("plant_input", [("x", x), ("u", mu), ("p", par)], list(p.u_expr)),
            c_function("plant_rhs", [("x", p.plant.x), ("u", p.plant.u), ("p", p.plant.params)], list(p.plant.rhs)),
        ]
        if p.rate is not None:
            parts.append(c_function("comp_rate", [("x", x), ("u", mu), ("p", par)], list(p.rate)))
        return "\n\n".join(parts)

    def step(self, xi, mu, h, sub, params) -> np.ndarray:
        """One held step ξ_k ↦ ξ_{k+1} under μ_k in C (for tests).

        Parameters
        ----------
        xi, mu : array-like
            ξ_k (n,) and μ_k (m,).
        h : float
        sub : int
            Integrator substeps.
        params : sequence of float

        Returns
        -------
        numpy.ndarray
            ξ_{k+1}; not finite where the plant's flow is not.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> kernel = kernel_of(ex.linearization)
        >>> kernel.step(ex.x0, [0.0, 0.0], 0.1, 10, ()).shape
        (5,)
        """
        fields = dict(substeps=int(sub), h=float(h), x=np.ascontiguousarray(xi, dtype=float),
                      mu=np.ascontiguousarray(mu, dtype=float), params=param_array(params),
                      x_next=np.empty(self.n), status=np.zeros(1, dtype=INT))
        args = fill(StepArgs, "DigitalKernel.step", {"N": self.n, "M": self.m, "P": self.n_params}, fields)
        self.lib.digital_step(ctypes.byref(args))
        return fields["x_next"]


# --- the exact one-step map and a scheme's error against it -------------------------------------

def zoh_step(system, xi, mu, h, params=None, *, rtol: float = REF_RTOL, atol: float = REF_ATOL) -> np.ndarray:
    """ξ_{k+1} of the digital loop from ξ_k under μ_k: the plant flows exactly (``solve_ivp``,
    DOP853, tight tolerances) with u_k = α_c(ξ_k) + β_c(ξ_k)μ_k held, the compensator takes its
    recursion w_{k+1} = w_k + h(γ + δμ_k). For a system without compensator it is the exact
    flow with μ held.

    Parameters
    ----------
    system : ControlAffineSystem or DiscreteSystem
        The (extended) system, or a scheme of it.
    xi, mu : array-like
        The state ξ_k (n,) and the input μ_k (m,).
    h : float
        The step.
    params : mapping, optional

    Returns
    -------
    numpy.ndarray
        ξ_{k+1}, shape (n,).

    Raises
    ------
    DimensionError, NonFiniteError, StepSizeError, ParameterError
        Bad input. ConvergenceError when the plant's flow fails.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> xn = fd.simulation.zoh_step(ex.extended, ex.x0, [1.0, 2.0], 0.1)
    >>> round(float(xn[4]), 12), round(float(xn[2]), 12)      # w + h μ², x3 + h μ¹
    (0.2, 0.2)
    """
    system = _continuous(system, "zoh_step")
    x, u, hv, pv = _one_step_args(system, xi, mu, h, params, "zoh_step")
    p = plant_of(system)
    u_fun, rate = plant_callables(p)
    nx = p.nx
    uk = tuple(map(float, u_fun(x.tolist(), u.tolist(), pv)))
    rhs = p.plant.rhs_scalar
    with np.errstate(all="ignore"):
        sol = solve_ivp(lambda _, y: rhs(y.tolist(), uk, pv), (0.0, hv), x[:nx], method="DOP853", rtol=rtol,
                        atol=atol)
    if not sol.success:
        raise ConvergenceError(f"zoh_step: the plant's flow from {x[:nx].tolist()} with u = {list(uk)} "
                               f"failed: {sol.message}")
    out = x.copy()
    out[:nx] = sol.y[:, -1]
    if rate is not None:
        out[nx:] = x[nx:] + hv * np.asarray(rate(x.tolist(), u.tolist(), pv), float)
    return out


def prediction_error(dsys: DiscreteSystem, xi, mu, hs, params=None) -> np.ndarray:
    """A scheme's one-step error against the digital loop's exact step (:func:`zoh_step`).

    Parameters
    ----------
    dsys : DiscreteSystem
        The scheme (the model).
    xi, mu : array-like
        The state ξ_k and the input μ_k, the same for the scheme and the plant.
    hs : array-like
        The steps.
    params : mapping, optional

    Returns
    -------
    numpy.ndarray
        ‖ξ̂_{k+1} − ξ_{k+1}‖∞ for each h; for a scheme of order p for this map, they fall like
        h^(p+1).

    Raises
    ------
    InvalidInputError
        Not a DiscreteSystem (and the errors of ``DiscreteSystem.step`` and :func:`zoh_step`).

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> e = fd.simulation.prediction_error(ex.scheme("euler"), ex.x0, [1.0, 2.0], [0.02, 0.01])
    >>> round(fd.simulation.observed_order(e, [0.02, 0.01]), 1)
    2.0
    """
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"prediction_error: expected a DiscreteSystem, got {type(dsys).__name__}")
    hs = np.atleast_1d(np.asarray(hs, dtype=float))
    return np.array([np.max(np.abs(dsys.step(xi, mu, h=float(h), params=params)
                                   - zoh_step(dsys.system, xi, mu, float(h), params))) for h in hs])


def _continuous(system, owner) -> ControlAffineSystem:
    if isinstance(system, DiscreteSystem):
        system = system.system
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"{owner}: expected a ControlAffineSystem or a DiscreteSystem, got "
                                f"{type(system).__name__}")
    return system


def _one_step_args(system, xi, mu, h, params, owner):
    x, u = np.array(xi, dtype=float), np.array(mu, dtype=float)
    if x.shape != (system.n,) or u.shape != (system.m,):
        raise DimensionError(f"{owner}: ξ of shape {x.shape} and μ of shape {u.shape}, expected "
                             f"({system.n},) and ({system.m},)")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        raise NonFiniteError(f"{owner}: ξ = {x.tolist()}, μ = {u.tolist()} is not finite")
    return x, u, step_value(h, owner), system.param_values(params, owner)


# --- the loop ----------------------------------------------------------------------------------

@dataclass
class DigitalContext(LoopContext):
    """The loop context of the digital loop: the plant, the integrator's substeps, whether the
    feedback acts at a base point (with Φ(y_k) = P z_k + PB v_k, ``base_parts`` = (P, PB)) and
    whether C's failed steps are taken in Python (``fallback``).

    Parameters
    ----------
    plant : Plant
    sub : int
    base : bool
    base_parts : tuple of numpy.ndarray
    fallback : bool
        The fields of :class:`~fldisc.simulation.driver.LoopContext` come first.

    Attributes
    ----------
    plant, sub, base, base_parts, fallback
        As given.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> run = fd.simulation.digital_loop(ex.scheme("euler"), ex.x0, ex.controller, T=0.1, substeps=3)
    >>> run.method
    'digital, compiled'
    """

    plant: Plant = None
    sub: int = 1
    base: bool = False
    base_parts: tuple = ()
    fallback: bool = True


def _base_parts(dsys, law: Law, h: float, n: int, m: int):
    """(with base point, P, PB): Φ(y_k) = P z_k + PB v_k for the scheme's feedback with θ ≠ 0."""
    if not uses_scheme_feedback(dsys, law):
        return False, (np.zeros((n, n)), np.zeros((n, m)))
    th = theta_of(dsys)
    lin = dsys.linearization
    P = np.linalg.inv(np.eye(n) - th * h * np.array(lin.A, float))
    return True, (P, th * h * (P @ np.array(lin.B, float)))


def _python_step(ctx: DigitalContext, k: int, xi: np.ndarray, r: int):
    """(ξ_{k+1} or None, μ_k or None, Failure or None): one step of row r in Python."""
    mu = None
    if ctx.law.kind == "callable":  # the user's own code: whatever it raises propagates unchanged
        mu, _ = honest_control(ctx, xi, r, k)
    try:
        if mu is None:
            mu, _ = honest_control(ctx, xi, r, k)
        if not np.all(np.isfinite(mu)):
            raise SingularPointError(f"the control μ_k = {mu.tolist()} is not finite")
    except InvalidInputError:
        raise
    except (ConvergenceError, SingularPointError, DomainError, ArithmeticError, ValueError,
            np.linalg.LinAlgError) as exc:
        if mu is not None and not np.all(np.isfinite(mu)):
            mu = None
        return None, mu, domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row(r),
                                        f"the controller has no value at ξ_k ({exc})", k)
    xn = _step_python(ctx.plant, xi, mu, ctx.h, ctx.sub, ctx.values)
    return xn, mu, state_check(ctx, k + 1, xn, r)


def kernel_of(lin) -> DigitalKernel:
    """The digital loop's C kernel of ``lin`` (built once, remembered on the linearization)."""
    return remembered_build(lin, ("digital kernel",), lambda: DigitalKernel(lin))


def _run_c(ctx: DigitalContext, X0):
    P, PB = (np.ascontiguousarray(a, dtype=float) for a in ctx.base_parts)
    law = ctx.law
    fields = dict(steps=ctx.K, every=ctx.stride, h=ctx.h, substeps=ctx.sub,
                  gain=np.ascontiguousarray(law.K, dtype=float),
                  offsets=None if law.offsets is None else np.ascontiguousarray(law.offsets, dtype=float),
                  with_base=ctx.base, base_p=P, base_pb=PB, params=param_array(ctx.values))
    return run_compiled(ctx, kernel_of(ctx.lin), "digital", fields, X0, _python_step, fallback=ctx.fallback)


def digital_loop(dsys, x0, controller, h=None, T=None, *, substeps: int | None = None, method: str = "auto",
                 on_failure: str = "raise", bound_factor: float = DIVERGENCE_FACTOR, params=None,
                 keep="all", fallback: bool = True) -> Trajectory:
    """The digital loop: the controller that ``simulate(dsys, x0, controller, h, T)`` runs on the
    scheme ``dsys``, run on the continuous plant instead (see the module docstring).

    Parameters
    ----------
    dsys : DiscreteSystem or ControlAffineSystem
        The scheme whose controller is run (a ``LinearLaw`` acts through its discrete
        linearizing feedback, at its base point for θ ≠ 0), or a system (then every law is
        evaluated at ξ_k in its continuous form).
    x0 : array-like, (n,) or (N, n)
        One initial state ξ_0 or a batch.
    controller : FeedbackLaw, LinearLaw, TrackingLaw or callable ξ ↦ μ
    h, T : float
        The sampling period and the horizon (a multiple of h); h defaults to the scheme's.
    substeps : int, optional
        Integrator substeps per held step (default ⌈h / MAX_SUBSTEP⌉).
    method : {"auto", "compiled", "step"}
        "compiled" is the generated C loop (gain and tracking laws); "step" the same loop in
        Python, step by step (any controller), as the method of the same name of
        :func:`~fldisc.simulation.simulate`; "auto" takes the first that applies. Where the C
        cannot be generated, compiled or loaded, a CompilationWarning says why and "step" runs.
    on_failure, bound_factor, params, keep
        As for :func:`~fldisc.simulation.simulate`.
    fallback : bool
        Where the C loop cannot take a step (the base point's Newton solve from ξ_k fails, or
        its root lies in another component of the regular set), take that step in Python, with
        the searches of ``simulate`` (default); with False, that step is a failure of the
        controller ("left the domain"): the controller is then a digital one that runs Newton's
        method from ξ_k and nothing else, and a batch never slows down to Python.

    Returns
    -------
    Trajectory
        ``x``: the sampled states ξ_k; ``u``: the inputs μ_k of the extended system.

    Raises
    ------
    StepSizeError, HorizonError, DimensionError, NonFiniteError, ParameterError, InvalidInputError
        Bad input, naming the value.
    SingularPointError, DomainError
        x0 on the singular set of Φ, or outside its domain.
    DivergenceError, LeftDomainError
        The loop failed (with ``on_failure="raise"``); ``.partial`` holds the trajectory so far.

    See Also
    --------
    fldisc.simulate : The closed loop of a scheme.
    fldisc.reference_trajectory : The reference solution of the closed loop.
    fldisc.global_error : The error of a trajectory against a reference.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> run = fd.simulation.digital_loop(ex.scheme("lifted forward"), ex.x0, ex.controller, T=ex.T)
    >>> ref = fd.reference_trajectory(ex.extended, ex.controller, ex.x0, run, loop="digital")
    >>> bool(fd.global_error(run, ref).max() < 1e-10)
    True
    """
    owner = "digital_loop"
    shimmed = isinstance(dsys, ControlAffineSystem)
    if shimmed:
        dsys = _shim(dsys)
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"{owner}: dsys must be a DiscreteSystem or a ControlAffineSystem, got "
                                f"{type(dsys).__name__}")
    if not (substeps is None or isinstance(substeps, (int, np.integer)) and not isinstance(substeps, bool)
            and substeps >= 1):
        raise InvalidInputError(f"{owner}: substeps must be a positive integer, got {substeps!r}")
    if not isinstance(fallback, bool):
        raise InvalidInputError(f"{owner}: fallback must be True or False, got {fallback!r}")
    ctx, X0, single = open_run(owner, dsys, x0, controller, h, T, method, DIGITAL_METHODS, on_failure,
                               bound_factor, params, keep)
    law = ctx.law
    if method == "compiled" and law.kind != "gain":
        raise InvalidInputError(f"{owner}: method 'compiled' needs a gain or tracking law; use method='step'")
    base, parts = _base_parts(dsys, law, ctx.h, dsys.n, dsys.m)
    label = (f"digital loop of {dsys.system.name}" if shimmed
             else f"digital loop of {dsys.system.name} under the controller of {dsys.name}")
    ctx = DigitalContext(**{f.name: getattr(ctx, f.name) for f in dataclass_fields(LoopContext)},
                         plant=plant_of(dsys.system), sub=substeps_for(ctx.h) if substeps is None else int(substeps),
                         base=base, base_parts=parts, fallback=fallback)
    ctx.label = label
    method = "compiled" if law.kind == "gain" and method != "step" else "step"
    if method == "compiled":
        try:
            X, U, failures = _run_c(ctx, X0)
        except CompilationError as exc:
            warnings.warn(f"{owner}: the compiled digital loop of {dsys.system.name} is not available, so the "
                          f"Python loop runs instead: {exc}", CompilationWarning, stacklevel=2)
            method = "step"
    if method == "step":
        X, U, failures = run_python(ctx, X0, _python_step)
    return finish(ctx, X, U, failures, single, f"digital, {method}", on_failure)


def _shim(system: ControlAffineSystem) -> DiscreteSystem:
    """A stand-in scheme for a bare system: its Euler scheme, whose controller is every law at ξ_k."""
    return memoized(system, ("digital shim",),
                            lambda: euler_discretization(system, sp.Symbol("h_digital", positive=True)))


__all__ = ["DIGITAL_METHODS", "MAX_SUBSTEP", "DigitalContext", "DigitalKernel", "digital_loop", "plant_callables",
           "prediction_error", "substeps_for", "tableau", "zoh_step"]
