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
the explicit 8th-order Runge–Kutta method of Dormand and Prince (the tableau of scipy's DOP853)
with a fixed number of substeps (each at most :data:`MAX_SUBSTEP`); the tests check it against
the ``solve_ivp`` reference. Where C cannot take a step (a base point's Newton solve fails or
lands in another component of the regular set) that step is taken in Python, as in ``simulate``.

:func:`zoh_step` is the exact one-step map of this loop (the plant's zero-order-hold map with the
compensator's recursion) and :func:`prediction_error` a scheme's one-step error against it.
"""

from __future__ import annotations

import ctypes
import math
import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from functools import lru_cache
from importlib.resources import files

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from .._singular import SINGULAR_TOL
from ..errors import (CompilationError, CompilationWarning, ConvergenceError, DomainError, InvalidInputError,
                      SingularPointError)
from ..numeric.ccode import c_function, generating
from ..numeric.toolchain import build
from ..schemes import DiscreteSystem, step_value
from ..systems import ControlAffineSystem, ExtendedSystem
from .kernel import _LONG, STATUS, _ptr, factor_exprs, kernel_signs, remembered_build
from .laws import Law, loop_params, resolve, theta_of, uses_scheme_feedback
from .inputs import check_initial, initial, run_options, step_and_horizon, stride_of
from .loops import DIVERGENCE_FACTOR, Ctx, _trajectory, honest_control, state_check
from .references import REF_ATOL, REF_RTOL
from .trajectory import Trajectory, domain_failure

#: The longest substep of the plant's integrator within one held step: a step h is split into
#: ⌈h / MAX_SUBSTEP⌉ substeps.
MAX_SUBSTEP = 0.01
DIGITAL_METHODS = ("auto", "compiled", "python")


# --- the plant and its integrator --------------------------------------------------------------

@lru_cache(maxsize=1)
def tableau() -> tuple[np.ndarray, np.ndarray]:
    """(A, b) of the explicit 8th-order Runge–Kutta method of Dormand and Prince (12 stages),
    from scipy's DOP853: y_{n+1} = y_n + Δ Σ b_i k_i, k_i = f(y_n + Δ Σ_{j<i} A_ij k_j)."""
    from scipy.integrate._ivp import dop853_coefficients as dop

    s = dop.N_STAGES
    A, b = np.array(dop.A[:s, :s], dtype=float), np.array(dop.B, dtype=float)
    A.flags.writeable = b.flags.writeable = False
    return A, b


def substeps_for(h: float, max_substep: float = MAX_SUBSTEP) -> int:
    """⌈h / max_substep⌉: the number of integrator substeps in a held step of length h."""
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
    return system._memoized(("digital plant",), make)


def _python_parts(p: Plant):
    def make():
        from ..numeric import compile_scalar

        s = p.system
        u_fun = compile_scalar(p.u_expr, s.x, s.u, s.params)
        rate = None if p.rate is None else compile_scalar(p.rate, s.x, s.u, s.params)
        return u_fun, rate
    return p.system._memoized(("digital python parts",), make)


def _flow_python(p: Plant, x, u, h, sub, pv) -> np.ndarray:
    """The plant over one held step by the same Runge–Kutta method as the C loop (numpy)."""
    rhs = p.plant._rhs_scalar
    A, b = tableau()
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
    u_fun, rate = _python_parts(p)
    nx = p.nx
    out = np.array(xi, dtype=float)
    with np.errstate(all="ignore"):
        u = u_fun(xi.tolist(), list(map(float, mu)), pv)
        out[:nx] = _flow_python(p, xi[:nx], u, h, sub, pv)
        if rate is not None:
            out[nx:] = xi[nx:] + h * np.asarray(rate(xi.tolist(), list(map(float, mu)), pv), float)
    return out


# --- the generated C ---------------------------------------------------------------------------

class DigitalKernel:
    """The digital loop of a system with the linearization ``lin`` in generated C (see
    ``digital.c``): Φ, DΦ, the factors of the singular set and the feedback of ``lin``, the plant's
    right-hand side, the plant input and the compensator's rate. Built once per linearization."""

    def __init__(self, lin):
        s = lin.system
        with generating(f"the digital loop of {s.name}"):
            source = DigitalKernel._source_of(lin)
        self.lib = lib = build(source, "digital")
        P, L, D, I = ctypes.c_void_p, ctypes.c_long, ctypes.c_double, ctypes.c_int
        lib.digital_loop.restype = L
        lib.digital_loop.argtypes = [P, L, L, L, D, L, P, P, I, P, P, P, P, D, D, P, P, P]
        lib.digital_batch.restype = None
        lib.digital_batch.argtypes = [L, P, L, L, D, L, P, P, I, P, P, P, P, P, D, P, P, P, P]
        lib.digital_step.restype = I
        lib.digital_step.argtypes = [P, P, D, L, P, P]
        self.n, self.m, self.nd = s.n, s.m, len(s.domain)

    @staticmethod
    def _source_of(lin) -> str:
        s = lin.system
        p = plant_of(s)
        A, b = tableau()
        x, mu, par = s.x, s.u, s.params
        rows = ",\n".join("    {" + ", ".join(repr(float(a)) for a in row) + "}" for row in A)
        parts = [
            f"#define N {s.n}\n#define NX {p.nx}\n#define M {s.m}\n#define MP {p.plant.m}\n"
            f"#define NF {len(factor_exprs(lin))}\n#define RK_S {len(b)}",
            f"static const double RK_A[RK_S][RK_S] = {{\n{rows}}};",
            "static const double RK_B[RK_S] = {" + ", ".join(repr(float(v)) for v in b) + "};",
            c_function("phi", [("x", x), ("p", par)], list(lin.phi)),
            c_function("dphi", [("x", x), ("p", par)], list(lin.jacobian)),
            c_function("factors", [("x", x), ("p", par)], factor_exprs(lin) or [0]),
            c_function("feedback", [("x", x), ("v", lin.v), ("p", par)], list(lin.feedback)),
            c_function("plant_input", [("x", x), ("u", mu), ("p", par)], list(p.u_expr)),
            c_function("plant_rhs", [("x", p.plant.x), ("u", p.plant.u), ("p", p.plant.params)], list(p.plant.rhs)),
        ]
        if p.rate is not None:
            parts.append(c_function("comp_rate", [("x", x), ("u", mu), ("p", par)], list(p.rate)))
        parts += [files("fldisc.simulation").joinpath(f).read_text() for f in ("common.c", "digital.c")]
        return "\n\n".join(parts)

    @staticmethod
    def _f(a) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=float)

    def step(self, xi, mu, h, sub, pv) -> np.ndarray:
        """One held step ξ_k ↦ ξ_{k+1} under μ_k (for tests)."""
        xn = np.empty(self.n)
        pv = self._f(pv if len(pv) else [0.0])
        self.lib.digital_step(_ptr(self._f(xi)), _ptr(self._f(mu)), float(h), int(sub), _ptr(pv), _ptr(xn))
        return xn

    def _common(self, ctx):
        kv = self._f(ctx.law.kv)
        C = None if ctx.law.offsets is None else self._f(ctx.law.offsets)
        P, PB = (self._f(a) for a in ctx.base_parts)
        pv = self._f(ctx.pv if len(ctx.pv) else [0.0])
        return kv, C, P, PB, pv

    def loop(self, ctx, xc, k0, X, U, r):
        kv, C, P, PB, pv = self._common(ctx)
        st = np.zeros(1, dtype=np.intc)
        sg = kernel_signs(ctx.signs[r], self.nd)
        k = self.lib.digital_loop(_ptr(xc), k0, ctx.K, ctx.stride, ctx.h, ctx.sub, _ptr(kv),
                                  None if C is None else _ptr(C), int(ctx.base), _ptr(P), _ptr(PB), _ptr(pv),
                                  _ptr(sg), float(ctx.bound[r]), SINGULAR_TOL, _ptr(X), _ptr(U), _ptr(st))
        return int(k), int(st[0])

    def batch(self, ctx, XC, X, U, rows=slice(None)):
        """Rows ``rows`` of the batch (XC, X, U are those rows, contiguous); returns (status, kend)."""
        kv, C, P, PB, pv = self._common(ctx)
        R = len(XC)
        status = np.zeros(R, dtype=np.intc)
        kend = np.zeros(R, dtype=_LONG)
        sg = kernel_signs(ctx.signs[rows], self.nd)
        bounds = self._f(ctx.bound[rows])
        self.lib.digital_batch(R, _ptr(XC), ctx.K, ctx.stride, ctx.h, ctx.sub, _ptr(kv),
                               None if C is None else _ptr(C), int(ctx.base), _ptr(P), _ptr(PB), _ptr(pv),
                               _ptr(sg), _ptr(bounds), SINGULAR_TOL, _ptr(X), _ptr(U), _ptr(status), _ptr(kend))
        return status, kend


def kernel_of(lin) -> DigitalKernel:
    """The digital loop's C kernel of ``lin`` (built once, remembered on the linearization)."""
    return remembered_build(lin, ("digital kernel",), lambda: DigitalKernel(lin))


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
    u_fun, rate = _python_parts(p)
    nx = p.nx
    uk = tuple(map(float, u_fun(x.tolist(), u.tolist(), pv)))
    rhs = p.plant._rhs_scalar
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
    from ..errors import DimensionError, NonFiniteError

    x, u = np.array(xi, dtype=float), np.array(mu, dtype=float)
    if x.shape != (system.n,) or u.shape != (system.m,):
        raise DimensionError(f"{owner}: ξ of shape {x.shape} and μ of shape {u.shape}, expected "
                             f"({system.n},) and ({system.m},)")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        raise NonFiniteError(f"{owner}: ξ = {x.tolist()}, μ = {u.tolist()} is not finite")
    return x, u, step_value(h, owner), system.param_values(params, owner)


# --- the loop ----------------------------------------------------------------------------------

@dataclass
class DigitalCtx(Ctx):
    plant: Plant = None
    sub: int = 1
    base: bool = False
    base_parts: tuple = ()
    label: str = ""
    fallback: bool = True

    @property
    def name(self):
        return self.label


def _base_parts(dsys, law: Law, h: float, n: int, m: int):
    """(with base point, P, PB): Φ(y_k) = P z_k + PB v_k for the scheme's feedback with θ ≠ 0."""
    if not uses_scheme_feedback(dsys, law):
        return False, (np.zeros((n, n)), np.zeros((n, m)))
    th = theta_of(dsys)
    lin = dsys.linearization
    P = np.linalg.inv(np.eye(n) - th * h * np.array(lin.A, float))
    return True, (P, th * h * (P @ np.array(lin.B, float)))


def _python_step(ctx: DigitalCtx, k: int, xi: np.ndarray, r: int):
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
    xn = _step_python(ctx.plant, xi, mu, ctx.h, ctx.sub, ctx.pv)
    return xn, mu, state_check(ctx, k + 1, xn, r)


def _run_python(ctx: DigitalCtx, X0):
    N = len(X0)
    X, U = ctx.arrays(N)
    failures = []
    for r in range(N):
        fail = _continue_python(ctx, X0[r].copy(), 0, X[r], U[r], r)
        if fail is not None:
            failures.append(fail)
    return X, U, failures


def _continue_python(ctx, xi, k0, X, U, r, kernel=None):
    """Row r from step k0 in Python; with a kernel, back to C after each step Python took."""
    if k0 == 0:
        ctx.store(X, U, 0, x=xi)
    for k in range(k0, ctx.K):
        xn, mu, fail = _python_step(ctx, k, xi, r)
        if mu is not None:
            ctx.store(X, U, k, u=mu)
        if fail is not None:
            return fail
        ctx.store(X, U, k + 1, x=xn)
        xi = xn
        if kernel is not None and k + 1 < ctx.K:
            return _continue_c(ctx, kernel, xi, k + 1, X, U, r)
    return None


def _continue_c(ctx, kernel, xc, k0, X, U, r):
    """Row r from step k0 in C; the steps C stops at are decided (or taken) in Python."""
    k, status = kernel.loop(ctx, xc, k0, X, U, r)
    return _after_c(ctx, kernel, xc, k, status, X, U, r)


def _after_c(ctx, kernel, xc, k, status, X, U, r):
    if status == 0:
        return None
    if status in (4, 5):  # the state k is bad: the Python check names it (and may accept it)
        fail = state_check(ctx, k, xc, r)
        if fail is not None:
            return fail
        ctx.store(X, U, k, x=xc)
        return None if k >= ctx.K else _continue_c(ctx, kernel, xc, k, X, U, r)
    if not ctx.fallback:
        return domain_failure(ctx.name, k, ctx.t[k], xc, ctx.row(r),
                              f"the controller has no value at ξ_k: {STATUS.get(status, status)} "
                              f"(from ξ_k, in C; fallback=False)", k)
    return _continue_python(ctx, xc.copy(), k, X, U, r, kernel)


#: A batch of at least this many rows per worker is split over the machine's cores (the C loop
#: releases the GIL; rows are independent, so the result does not depend on the split).
ROWS_PER_WORKER = 512


def _run_c(ctx: DigitalCtx, X0):
    kernel = kernel_of(ctx.lin)
    N = len(X0)
    X, U = ctx.arrays(N)
    XC = np.ascontiguousarray(X0, dtype=float).copy()
    workers = max(1, min(os.cpu_count() or 1, N // ROWS_PER_WORKER))
    if workers == 1:
        status, kend = kernel.batch(ctx, XC, X, U)
    else:
        cuts = np.linspace(0, N, workers + 1).astype(int)
        parts = [(a, b) for a, b in zip(cuts[:-1], cuts[1:])]
        with ThreadPoolExecutor(workers) as pool:
            done = list(pool.map(lambda ab: kernel.batch(ctx, XC[ab[0]:ab[1]], X[ab[0]:ab[1]], U[ab[0]:ab[1]],
                                                         rows=slice(*ab)), parts))
        status = np.concatenate([d[0] for d in done])
        kend = np.concatenate([d[1] for d in done])
    failures = []
    for r in np.flatnonzero(status):
        fail = _after_c(ctx, kernel, XC[r], int(kend[r]), int(status[r]), X[r], U[r], r)
        if fail is not None:
            failures.append(fail)
    return X, U, failures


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
    method : {"auto", "compiled", "python"}
        "compiled" is the generated C loop (gain and tracking laws); "python" the same loop in
        Python (any controller); "auto" takes the first that applies. Where the C cannot be
        generated, compiled or loaded, a CompilationWarning says why and "python" runs.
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
    if isinstance(dsys, ControlAffineSystem):
        dsys = _shim(dsys)
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"{owner}: dsys must be a DiscreteSystem or a ControlAffineSystem, got "
                                f"{type(dsys).__name__}")
    run_options(owner, method, DIGITAL_METHODS, on_failure, bound_factor)
    hv, K, t = step_and_horizon(dsys, h, T, owner)
    if substeps is None:
        sub = substeps_for(hv)
    elif isinstance(substeps, (int, np.integer)) and not isinstance(substeps, bool) and substeps >= 1:
        sub = int(substeps)
    else:
        raise InvalidInputError(f"{owner}: substeps must be a positive integer, got {substeps!r}")
    X0 = initial(x0, dsys.n, owner)
    single = X0.ndim == 1
    X0 = np.atleast_2d(X0)
    law = resolve(dsys, controller, owner)
    if law.tracking is not None:
        law = replace(law, offsets=law.tracking.offsets(law.lin, t[:-1], dsys, hv))
    pv = loop_params(dsys.system, law, params, owner)
    lin = law.lin if law.lin is not None else getattr(dsys, "linearization", None)
    signs = check_initial(dsys.system, lin, X0, pv, owner)
    can_c = law.kind == "gain"
    if method == "compiled" and not can_c:
        raise InvalidInputError(f"{owner}: method 'compiled' needs a gain or tracking law; use method='python'")
    use_c = can_c and method != "python"
    base, parts = _base_parts(dsys, law, hv, dsys.n, dsys.m)
    bound = bound_factor * np.maximum(1.0, np.max(np.abs(X0), axis=1))
    label = (f"digital loop of {dsys.system.name} under the controller of {dsys.name}"
             if not getattr(dsys, "_digital_shim", False) else f"digital loop of {dsys.system.name}")
    if not isinstance(fallback, bool):
        raise InvalidInputError(f"{owner}: fallback must be True or False, got {fallback!r}")
    ctx = DigitalCtx(dsys, law, lin, hv, K, t, pv, signs, bound, stride_of(keep, K), plant=plant_of(dsys.system),
                     sub=sub, base=base, base_parts=parts, label=label, fallback=fallback)
    if use_c:
        try:
            X, U, failures = _run_c(ctx, X0)
        except CompilationError as exc:
            warnings.warn(f"{owner}: the compiled digital loop of {dsys.system.name} is not available, so the "
                          f"Python loop runs instead: {exc}", CompilationWarning, stacklevel=2)
            use_c = False
    if not use_c:
        X, U, failures = _run_python(ctx, X0)
    used = "digital, compiled" if use_c else "digital, python"
    traj = _trajectory(ctx, X, U, failures, single, used, on_failure)
    return traj


def _shim(system: ControlAffineSystem) -> DiscreteSystem:
    """A stand-in scheme for a bare system: its Euler scheme, whose controller is every law at ξ_k."""
    from ..schemes import euler_discretization

    def make():
        s = euler_discretization(system, sp.Symbol("h_digital", positive=True))
        object.__setattr__(s, "_digital_shim", True)
        return s
    return system._memoized(("digital shim",), make)


__all__ = ["DIGITAL_METHODS", "MAX_SUBSTEP", "DigitalKernel", "digital_loop", "prediction_error",
           "substeps_for", "tableau", "zoh_step"]
