"""Closed loops, reference solutions and errors (paper: Simulation Results).

**Controllers.** ``simulate(dsys, x0, controller, h, T)`` accepts

- a :class:`~fldisc.linearization.FeedbackLaw` (``lin.controller(K)``, e.g.
  ``paper_example().controller``): the state feedback μ_k = α(ξ_k) + β(ξ_k)KΦ(ξ_k), evaluated at
  the current state, on whatever scheme it is given;
- a :class:`LinearLaw` ``LinearLaw(K)``: the linear law v_k = Kz_k, z_k = Φ(ξ_k), applied
  *through the scheme's own discrete linearizing feedback*. On an FL scheme that is
  :meth:`~fldisc.schemes.FLScheme.feedback` (μ_k = α(y_k) + β(y_k)v_k at the base point y_k,
  which is ξ_k for the forward map), so that z_{k+1} = (A_h + B_hK)z_k exactly; on any other
  scheme it is the continuous law α(ξ_k) + β(ξ_k)v_k;
- any callable ξ ↦ μ (evaluated point by point, by the honest loop).

For the forward map the two laws coincide.

**Methods.** Three implementations of the same loop, tested against each other:

- ``"step"``, the honest loop: μ_k from the controller, then ξ_{k+1} = ``dsys.step(ξ_k, μ_k)``
  (Newton on the scheme's residual where it is implicit). Any scheme, any controller; slow.
  Φ is not injective on the whole space, so the scheme's equations can have several roots; the
  loop keeps the one in the component of the regular set that contains ξ_0 (the step of the
  lifted map with Φ⁻¹ taken on that component) and, for an implicit scheme driven by its own
  feedback, the one whose base point is the feedback's; when Newton's default start finds
  another root, it is restarted from the state predicted in z, then from ξ_k.
- ``"compiled"``: for a scheme explicit in a chart (the Euler scheme; the FL scheme of the
  forward map, Φ(ξ_{k+1}) = Φ(ξ_k) + h DΦ(ξ_k)(F + Gμ_k)) and a law α + βKΦ. The closed-loop
  step is composed symbolically (the right-hand side with the law substituted and simplified by
  ``sympy.cancel``, then a closed-form branch of Φ⁻¹ — the one through ξ_0 — and one Newton
  correction on Φ, whose residual is checked) and generated as one Python loop over floats
  (:func:`fldisc.numeric.compile_program`), or as one numpy step over a batch. Where the check
  fails (the closed form loses accuracy, e.g. near the removable 0/0 of Example 1's w-component
  at z4 = 0) that step is redone by the honest step. The controls μ_k = μ(ξ_k) are evaluated on
  the whole trajectory at once afterwards.
- ``"linear"``: for an FL scheme and the linear law applied through its feedback
  (``LinearLaw``; or a ``FeedbackLaw`` when θ = 0). By the main theorem the loop is linear in z:
  z_{k+1} = (A_h + B_hK)z_k. The z-sequence is computed by matrix powers, then ξ_k = Φ⁻¹(z_k) on
  the branch through ξ_0 (vectorized, Newton-corrected and checked as above) and μ_k from the
  scheme's feedback. This rests on the theorem; ``tests/test_simulate.py`` checks it against
  the honest loop.

``"auto"`` (default) takes ``"compiled"`` for one trajectory and ``"linear"`` for a batch when
they apply, else the other, else ``"step"``. A batch of initial conditions, an array of shape
(N, n), gives x of shape (N, K+1, n).

**Failures** are detected, not plotted: a state that is not finite or exceeds
``bound_factor``·max(1, ‖ξ_0‖∞) in max-norm (default ``DIVERGENCE_FACTOR``; divergence,
:class:`~fldisc.errors.DivergenceError`), a state
where a factor of the singular set of Φ (e.g. 1 + x3 − w·x4 for Example 1) changes sign or
vanishes, or a step with no solution in the domain of Φ (no real preimage of Φ(ξ_{k+1}):
:class:`~fldisc.errors.LeftDomainError`). The exception names the time, the step and the state,
and carries ``.failure`` and the trajectory up to the last good state as ``.partial``; with
``on_failure="return"`` the (truncated, or for a batch NaN-filled) trajectory is returned with
its ``failures`` instead.

**References** (:func:`reference_trajectory`, ``scipy.integrate.solve_ivp``, DOP853 at rtol
``REF_RTOL``, atol ``REF_ATOL``) on the same grid t_k:

- ``loop="continuous"``: the continuous closed loop dξ/dt = F(ξ) + G(ξ)μ(ξ) under the same law
  (for a ``LinearLaw``, its continuous form α + βKΦ);
- ``loop="sampled"``: the sampled-data loop: μ_k computed from the exact state ξ(t_k), held on
  [t_k, t_{k+1}) while the exact plant flows;
- ``loop="replay"``: the exact plant driven open loop by the discrete controls μ_k of a run.

:func:`global_error` is ‖ξ(t_k) − ξ_k‖₂ on the grid; :func:`convergence_study` fits the order.
In z-coordinates, :func:`closed_loop_matrix`, :func:`closed_loop_eigenvalues` and
:func:`largest_stable_step` give the discrete loop's spectrum and its stability bound in h.
"""

from __future__ import annotations

import math
import sys as _sys
import types
import weakref
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from .errors import (ConvergenceError, DimensionError, DivergenceError, DomainError, FldiscError,
                     HorizonError, InvalidInputError, LeftDomainError, NonFiniteError,
                     SingularPointError, StepSizeError)
from .linearization import FeedbackLaw, Linearization
from .numeric import compile_batch, compile_matrix, compile_program, compile_scalar, exec_source, program_body
from .schemes import DiscreteSystem, FLScheme, check_step
from .systems import ControlAffineSystem

#: Tolerances of every reference solution (DOP853).
REF_RTOL, REF_ATOL = 1e-13, 1e-15
#: A state with ‖ξ_k‖∞ > DIVERGENCE_FACTOR · max(1, ‖ξ_0‖∞) counts as diverged.
DIVERGENCE_FACTOR = 1e6
#: A factor s of the singular set must keep its sign at ξ_0 with |s| > DET_TOL; else the loop left the domain.
DET_TOL = 1e-10
#: A Newton-corrected closed-form Φ⁻¹ is accepted when ‖Φ(y) − z‖₂ ≤ INVERSE_TOL·(1 + ‖z‖₂).
INVERSE_TOL = 1e-8
#: Points per block of the vectorized paths: arrays of 2**14 floats (128 KiB) stay below glibc's
#: mmap threshold and in cache, which is several times faster than one big array per operation.
BLOCK = 1 << 14
METHODS = ("auto", "compiled", "linear", "step")
LOOPS = ("continuous", "sampled", "replay")


@lru_cache(maxsize=64)
def _rhs(system: ControlAffineSystem):
    return compile_matrix(system.rhs, system.x, system.u, system.params)


def exact_step(system: ControlAffineSystem, x0, u, h: float, params=()) -> np.ndarray:
    """x(h) for dx/dt = f(x) + g(x)u with u held constant and x(0) = x0 (DOP853, tight tolerances)."""
    rhs = _rhs(system)
    u = np.asarray(u, float)
    sol = solve_ivp(lambda t, x: rhs(x, u, params)[:, 0], (0.0, h), np.asarray(x0, float),
                    method="DOP853", rtol=REF_RTOL, atol=REF_ATOL)
    if not sol.success:
        raise ConvergenceError(f"{system.name}: reference solution from {list(x0)} failed: {sol.message}")
    return sol.y[:, -1]


def local_error(dsys, x0, u, hs, params=()) -> np.ndarray:
    """‖x_1 − x(h)‖∞ for each h in ``hs``: one step of ``dsys`` against the exact flow with u held."""
    x0, u = np.asarray(x0, float), np.asarray(u, float)
    return np.array([np.max(np.abs(dsys.step(x0, u, h=h, params=params)
                                   - exact_step(dsys.system, x0, u, h, params))) for h in hs])


def observed_order(errors, hs) -> float:
    """The slope of log(error) against log(h), fitted by least squares.

    For local errors of a method of order p the slope is p + 1; for global errors it is p.
    """
    errors, hs = np.asarray(errors, float), np.asarray(hs, float)
    if errors.shape != hs.shape or errors.size < 2:
        raise InvalidInputError("observed_order: need at least two errors, one per step size")
    if np.any(errors <= 0) or not np.all(np.isfinite(errors)):
        raise InvalidInputError(f"observed_order: errors must be positive and finite, got {errors}")
    return float(np.polyfit(np.log(hs), np.log(errors), 1)[0])


# ==============================================================================================
# Controllers
# ==============================================================================================

def _gain_array(K, m: int | None = None, n: int | None = None, owner="LinearLaw") -> np.ndarray:
    if isinstance(K, (FeedbackLaw, LinearLaw)):
        K = K.K
    try:
        arr = np.array(np.asarray(K, dtype=object).tolist(), dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: the gain K must be a numeric m×n matrix, got {K!r}")
    if arr.ndim != 2 or (m is not None and arr.shape != (m, n)):
        want = "an m×n matrix" if m is None else f"{m}×{n}"
        raise DimensionError(f"{owner}: the gain K must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        i, j = np.argwhere(~np.isfinite(arr))[0]
        raise NonFiniteError(f"{owner}: the gain K[{i}, {j}] = {arr[i, j]} is not finite")
    return arr


class LinearLaw:
    """The linear law v = Kz in the linear coordinates z = Φ(ξ), applied through a scheme's own
    discrete linearizing feedback (see the module docstring).

    ``K`` is m×n (numbers); ``linearization`` may be omitted when the law is used on an FL
    scheme (it then takes the scheme's). Called with a state, it returns the continuous law
    μ = α(ξ) + β(ξ)KΦ(ξ) (needs the linearization).
    """

    def __init__(self, K, linearization: Linearization | None = None):
        if linearization is not None and not isinstance(linearization, Linearization):
            raise InvalidInputError(f"LinearLaw: linearization must be a Linearization, got {linearization!r}")
        shape = (None, None) if linearization is None else (linearization.system.m, linearization.system.n)
        self.K = _gain_array(K, *shape)
        self.linearization = linearization

    @classmethod
    def of(cls, law: FeedbackLaw) -> "LinearLaw":
        """The LinearLaw with the gain and linearization of a FeedbackLaw."""
        return cls(law.K, law.linearization)

    def bind(self, linearization: Linearization) -> "LinearLaw":
        """The same gain with a linearization attached."""
        return LinearLaw(self.K, linearization)

    def continuous(self) -> FeedbackLaw:
        """The continuous-time law μ(ξ) = α(ξ) + β(ξ)KΦ(ξ) as a FeedbackLaw."""
        if self.linearization is None:
            raise InvalidInputError("LinearLaw.continuous: no linearization attached (use bind(lin))")
        return self.linearization.controller(sp.Matrix(self.K.tolist()).applyfunc(sp.nsimplify))

    def __call__(self, xi) -> np.ndarray:
        lin = self.linearization
        if lin is None:
            raise InvalidInputError("LinearLaw: no linearization attached (use bind(lin)) to evaluate μ(ξ)")
        xi = np.asarray(xi, float)
        lin.check_regular(xi)
        return _feedback_fun(lin)(xi, self.K @ lin.phi_numeric(xi), ())[:, 0]

    def __eq__(self, other):
        return (isinstance(other, LinearLaw) and np.array_equal(self.K, other.K)
                and self.linearization is other.linearization)

    def __hash__(self):
        return hash((self.K.tobytes(), self.K.shape, id(self.linearization)))

    def __repr__(self) -> str:
        return f"LinearLaw(v = K z, K = {self.K.tolist()})"


@lru_cache(maxsize=32)
def _feedback_fun(lin: Linearization):
    return compile_matrix(lin.feedback, lin.system.x, lin.v, lin.system.params)


@lru_cache(maxsize=32)
def _feedback_batch(lin: Linearization):
    return compile_batch(lin.feedback, lin.system.x, lin.v, lin.system.params)


@lru_cache(maxsize=32)
def _gain_symbols(m: int, n: int) -> tuple[sp.Symbol, ...]:
    return tuple(sp.Symbol(f"k_{i + 1}_{j + 1}", real=True) for i in range(m) for j in range(n))


@dataclass(frozen=True)
class _Law:
    """A controller, normalised: kind "gain" (μ = α + βKΦ, with K numeric) or "callable"."""

    kind: str
    lin: Linearization | None = None
    K: np.ndarray | None = None
    fn: object = None
    through_scheme: bool = False  # LinearLaw on an FL scheme: μ from the scheme's feedback

    @property
    def kv(self) -> tuple:
        return tuple(float(k) for k in self.K.ravel())

    def key(self):
        return (self.kind, id(self.lin), self.through_scheme)


def _resolve(dsys: DiscreteSystem, controller) -> _Law:
    scheme_lin = dsys.linearization if isinstance(dsys, FLScheme) else None
    if isinstance(controller, LinearLaw):
        lin = controller.linearization or scheme_lin
        if lin is None:
            raise InvalidInputError(f"simulate: {controller!r} needs a linearization on {dsys.name} "
                                    f"(LinearLaw(K, lin) or law.bind(lin))")
        if lin.system != dsys.system:
            raise InvalidInputError(f"simulate: the law's linearization is of {lin.system.name}, the "
                                    f"scheme discretizes {dsys.system.name}")
        K = _gain_array(controller.K, lin.system.m, lin.system.n)
        return _Law("gain", lin, K, through_scheme=scheme_lin is lin)
    if isinstance(controller, FeedbackLaw):
        lin = controller.linearization
        if lin.system != dsys.system:
            raise InvalidInputError(f"simulate: the feedback law is for {lin.system.name}, the scheme "
                                    f"discretizes {dsys.system.name}")
        return _Law("gain", lin, _law_gain(controller))
    if callable(controller):
        lin = getattr(controller, "linearization", None)
        return _Law("callable", lin if isinstance(lin, Linearization) else None, fn=controller)
    raise InvalidInputError(f"simulate: the controller must be a FeedbackLaw, a LinearLaw or a "
                            f"callable ξ ↦ μ, got {controller!r}")


_GAINS: "weakref.WeakKeyDictionary[FeedbackLaw, np.ndarray]" = weakref.WeakKeyDictionary()


def _law_gain(law: FeedbackLaw) -> np.ndarray:
    """The gain of a FeedbackLaw as a float array (cached: converting the sympy matrix is slow)."""
    if law not in _GAINS:
        lin = law.linearization
        _GAINS[law] = _gain_array(law.K, lin.system.m, lin.system.n, "FeedbackLaw")
    return _GAINS[law]


def _theta(dsys) -> float:
    return float(dsys.theta) if isinstance(dsys, FLScheme) else 0.0


def _uses_scheme_feedback(dsys, law: _Law) -> bool:
    """Whether μ_k is the scheme's feedback at a base point other than ξ_k (θ ≠ 0)."""
    return law.through_scheme and _theta(dsys) != 0


def _honest_control(dsys, law: _Law, xi: np.ndarray, h: float, params, signs=None):
    """(μ_k, base point or None) by the controller itself: the callable, α(ξ_k) + β(ξ_k)KΦ(ξ_k),
    or the FL scheme's ``feedback`` (its base point found by Newton from ξ_k; if that root lies in
    another component of the regular set than ξ_0 — ``signs`` are the singular-set factor signs
    at ξ_0 — the base point is taken on ξ_0's closed-form branch instead)."""
    if law.kind == "callable":
        mu = np.asarray(law.fn(xi), dtype=float).reshape(-1)
        if mu.shape != (dsys.m,):
            raise DimensionError(f"simulate: the controller returned shape {mu.shape}, expected ({dsys.m},)")
        return mu, None
    lin = law.lin
    v = law.K @ lin.phi_numeric(xi, params)
    if not _uses_scheme_feedback(dsys, law):
        lin.check_regular(xi, params)
        return _feedback_fun(lin)(xi, v, params)[:, 0], None
    try:
        y = dsys.base_point(xi, v, h=h, params=params)
    except (ConvergenceError, SingularPointError):
        y = None
    factors, ffun = _factors(lin)
    if signs is not None and factors and _branches(lin) and (
            y is None or not np.all(ffun(y[None, :], params)[0] * signs > DET_TOL)):
        _, _, _, P, th, B = _linear_parts(dsys, law.K, h)
        zeta = P @ (lin.phi_numeric(xi, params) + th * h * (B @ v))
        b = int(_pick_branch(lin, xi[None, :], params)[0])
        Y, ok = _inverse_rows(lin, zeta[None, :], b, xi[None, :], params)
        if ok[0]:
            y = Y[0]
    if y is None:
        raise SingularPointError(f"{dsys.name}: the base point of the discrete feedback at ξ = "
                                 f"{xi.tolist()} does not exist")
    lin.check_regular(y, params)
    return _feedback_fun(lin)(y, v, params)[:, 0], y


@lru_cache(maxsize=32)
def _gain_mu(lin: Linearization):
    """(gain symbols, μ = α + β·K·Φ with K symbolic): one compiled form for every gain."""
    s = lin.system
    ks = _gain_symbols(s.m, s.n)
    mu = lin.alpha + lin.beta * sp.Matrix(s.m, s.n, ks) * lin.phi
    return ks, sp.ImmutableMatrix(mu)


@lru_cache(maxsize=32)
def _gain_mu_batch(lin: Linearization):
    ks, mu = _gain_mu(lin)
    return compile_batch(mu, lin.system.x, ks, lin.system.params)


@lru_cache(maxsize=32)
def _gain_mu_scalar(lin: Linearization):
    ks, mu = _gain_mu(lin)
    return compile_scalar(mu, lin.system.x, ks, lin.system.params)


# ==============================================================================================
# Trajectories and failures
# ==============================================================================================

@dataclass(frozen=True)
class Failure:
    """Where and how a loop failed.

    ``kind``: "diverged" (a state not finite or over the bound) or "left the domain" (a state on
    or across the singular set of Φ, or a step with no solution in the domain). ``k`` and ``t``:
    the step index and time of the offending state, or of the state the failing step started
    from; ``state``: that state; ``last_good``: the index of the last state kept; ``row``: the
    batch row (None for one trajectory); ``message``: a readable sentence naming all of it.
    """

    kind: str
    k: int
    t: float
    state: tuple
    row: int | None
    message: str
    last_good: int

    def error(self) -> FldiscError:
        cls = DivergenceError if self.kind == "diverged" else LeftDomainError
        err = cls(self.message)
        err.failure, err.t, err.k, err.state, err.row = self, self.t, self.k, np.array(self.state), self.row
        return err


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A discrete (or reference) trajectory on the grid t_k = k·h.

    ``t``: (K+1,); ``x``: (K+1, n), or (N, K+1, n) for a batch; ``u``: (K, m) or (N, K, m), the
    control applied on [t_k, t_{k+1}). ``failures`` lists what went wrong (empty if nothing);
    a failed single trajectory is truncated at its last good state, a failed batch row is NaN
    after its last good state. ``label`` and ``method`` say what produced it.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    h: float | None = None
    label: str = ""
    method: str = ""
    failures: tuple = field(default=())

    @property
    def batch(self) -> bool:
        return self.x.ndim == 3

    @property
    def ok(self) -> bool:
        return not self.failures

    @property
    def failure(self) -> Failure | None:
        return self.failures[0] if self.failures else None

    @property
    def steps(self) -> int:
        return len(self.t) - 1

    def z(self, lin: Linearization) -> np.ndarray:
        """Φ(ξ_k) along the trajectory (same leading shape as x)."""
        flat = self.x.reshape(-1, self.x.shape[-1])
        with np.errstate(all="ignore"):
            return _phi_batch(lin)(flat, ()).reshape(self.x.shape)

    def __repr__(self) -> str:
        shape = "×".join(map(str, self.x.shape))
        status = "ok" if self.ok else f"{len(self.failures)} failure(s)"
        return f"Trajectory({self.label!r}, x: {shape}, method={self.method!r}, {status})"


def _fmt(v) -> str:
    return "[" + ", ".join(f"{float(a):.6g}" for a in np.ravel(v)) + "]"


def _divergence_failure(name, k, t, state, bound, row, what_state="ξ_k"):
    state = np.asarray(state, dtype=float)
    size = float(np.max(np.abs(state))) if np.all(np.isfinite(state)) else math.inf
    what = "is not finite" if not math.isfinite(size) else f"has max-norm {size:.3g} > {bound:.3g}"
    where = "" if row is None else f" (batch row {row})"
    return Failure("diverged", k, float(t), tuple(map(float, state)), row,
                   f"{name}: the closed loop diverged at t = {t:.6g} (step k = {k}){where}: the state "
                   f"{what}; {what_state} = {_fmt(state)}", k - 1)


def _domain_failure(name, k, t, state, row, why, last_good):
    where = "" if row is None else f" (batch row {row})"
    return Failure("left the domain", k, float(t), tuple(map(float, np.asarray(state, float))), row,
                   f"{name}: the closed loop left the domain of Φ at t = {t:.6g} (step k = {k}){where}: "
                   f"{why}; ξ_k = {_fmt(state)}", last_good)


# ==============================================================================================
# Input checks
# ==============================================================================================

def _grid(h, T, owner="simulate") -> tuple[float, int, np.ndarray]:
    _, hv = check_step(h, owner)
    if isinstance(T, bool) or not isinstance(T, (int, float, np.floating, np.integer)):
        raise HorizonError(f"{owner}: the horizon T must be a positive number, got {T!r}")
    T = float(T)
    if not math.isfinite(T) or T <= 0:
        raise HorizonError(f"{owner}: the horizon T = {T} is not a positive finite number")
    K = int(round(T / hv))
    if K < 1 or abs(K * hv - T) > 1e-9 * max(T, hv):
        lo, hi = math.floor(T / hv), math.ceil(T / hv)
        raise HorizonError(f"{owner}: T = {T:g} is not a multiple of h = {hv:g} (T/h = {T / hv:.12g}); "
                           f"use T = {lo * hv:g} or {hi * hv:g}, or h = T/{max(lo, 1)}")
    return hv, K, np.arange(K + 1) * hv


def _initial(x0, n, owner="simulate") -> np.ndarray:
    try:
        arr = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{owner}: the initial condition must be numbers, got {x0!r}")
    if arr.ndim not in (1, 2) or arr.shape[-1] != n or arr.size == 0:
        raise DimensionError(f"{owner}: the initial condition has shape {arr.shape}; expected ({n},) "
                             f"or (N, {n})")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        idx = tuple(int(i) for i in bad[0])
        where = f"x0[{idx[0]}]" if arr.ndim == 1 else f"x0[{idx[0]}, {idx[1]}]"
        raise NonFiniteError(f"{owner}: {where} = {arr[idx]} is not finite (initial condition {arr.tolist() if arr.ndim == 1 else 'batch'})")
    return arr


@lru_cache(maxsize=32)
def _phi_batch(lin: Linearization):
    return compile_batch(lin.phi, lin.system.x, lin.system.params)


@lru_cache(maxsize=32)
def _factors(lin: Linearization):
    """The factors of the singular set (expressions) and their batch evaluator."""
    factors = tuple(lin.singular_set)
    fun = compile_batch(sp.Matrix(factors), lin.system.x, lin.system.params) if factors else None
    return factors, fun


def _singular_text(lin):
    return " ∪ ".join(f"{{{sp.sstr(f)} = 0}}" for f in lin.singular_set) or "(none)"


def _check_initial(lin: Linearization | None, X0: np.ndarray, owner, params=()) -> np.ndarray | None:
    """Check Φ(x0) finite (DomainError) and x0 off the singular set (SingularPointError).
    Returns the signs of the singular-set factors at each row (N, f), or None."""
    if lin is None:
        return None
    with np.errstate(all="ignore"):
        Z = _phi_batch(lin)(X0, params)
    bad = ~np.all(np.isfinite(Z), axis=1)
    if bad.any():
        r = int(np.flatnonzero(bad)[0])
        raise DomainError(f"{owner}: the initial condition {X0[r].tolist()} is outside the domain of Φ "
                          f"(Φ(x0) = {Z[r].tolist()})")
    factors, fun = _factors(lin)
    if fun is None:
        return np.ones((len(X0), 0))
    S = fun(X0, params)
    scale = 1.0 + np.max(np.abs(X0), axis=1)
    near = np.abs(S) <= DET_TOL * scale[:, None]
    if near.any():
        r, j = (int(i) for i in np.argwhere(near)[0])
        row = "" if len(X0) == 1 else f" (batch row {r})"
        raise SingularPointError(
            f"{owner}: the initial condition x0 = {X0[r].tolist()}{row} lies on the singular set of Φ: "
            f"{sp.sstr(factors[j])} = {S[r, j]:.3g} there (singular set {_singular_text(lin)})")
    return np.sign(S)


# ==============================================================================================
# Φ⁻¹: closed-form branches with a Newton correction
# ==============================================================================================

@lru_cache(maxsize=32)
def _branches(lin: Linearization) -> tuple:
    """The closed-form solutions x = b(z) of Φ(x) = z that sympy finds (possibly none)."""
    s = lin.system
    try:
        sols = sp.solve([sp.Eq(p, zi) for p, zi in zip(lin.phi, lin.z)], list(s.x), dict=True)
    except (NotImplementedError, ValueError, TypeError):
        return ()
    out = []
    for sol in sols:
        if set(sol) == set(s.x):
            expr = tuple(sol[xi] for xi in s.x)
            if not any(e.has(sp.I) for e in expr):
                out.append(expr)
    return tuple(out)


@lru_cache(maxsize=32)
def _newton_parts(lin: Linearization):
    """Symbols y (a point), r (a residual) and the Newton update y − DΦ(y)⁻¹ r."""
    s = lin.system
    y = sp.symbols(f"yN1:{s.n + 1}", real=True)
    sub = dict(zip(s.x, y))
    Jinv = lin.jacobian.inv(method="ADJ").applyfunc(sp.cancel)
    return y, Jinv.xreplace(sub), lin.phi.xreplace(sub)


def _inverse_stages(lin, z_syms, branch, tag):
    """Stages computing y1 = b(z) corrected by one Newton step on Φ, and the squared residual
    ‖Φ(b(z)) − z‖², from the symbols z_syms. A residual component that vanishes structurally once
    b is substituted (e.g. z2 − z2 when b_2 = z2) is left out: it only carries benign rounding."""
    n = lin.system.n
    y0 = sp.symbols(f"{tag}y0_1:{n + 1}", real=True)
    r = sp.symbols(f"{tag}r1:{n + 1}", real=True)
    y1 = sp.symbols(f"{tag}y1_1:{n + 1}", real=True)
    ysym, Jinv, phi_y = _newton_parts(lin)
    sub_z = dict(zip(lin.z, z_syms))
    b = [sp.sympify(e).xreplace(sub_z) for e in branch]
    stages = [(y0, b)]
    sub_y = dict(zip(ysym, y0))
    sub_b = dict(zip(ysym, b))
    res = []
    for i in range(n):
        if (phi_y[i].xreplace(sub_b) - z_syms[i]) == 0:
            res.append(sp.S.Zero)
        else:
            res.append((phi_y[i] - z_syms[i]).xreplace(sub_y))
    stages.append((r, res))
    rr = sp.Matrix([0 if e == 0 else ri for ri, e in zip(r, res)])
    upd = sp.Matrix(y0) - Jinv.xreplace(sub_y) * rr
    stages.append((y1, list(upd)))
    rn2 = sum(ri**2 for ri in rr)
    return stages, y1, rn2


@lru_cache(maxsize=32)
def _inverse_program(lin: Linearization, index: int):
    """numpy program z ↦ (y1..., ‖Φ(b(z)) − z‖²) for branch ``index``."""
    n, s = lin.system.n, lin.system
    zs = sp.symbols(f"zI1:{n + 1}", real=True)
    stages, y1, rn2 = _inverse_stages(lin, zs, _branches(lin)[index], "I")
    return compile_program([zs, s.params], stages, list(y1) + [rn2], module="numpy", name="inverse")


_PICKED: dict = {}


def _pick_branch(lin: Linearization, X0: np.ndarray, params=()) -> np.ndarray:
    """For each row of X0, the index of the closed-form branch through it (−1 if none); cached for
    single points."""
    if len(X0) == 1:
        key = (id(lin), X0.tobytes(), tuple(params))
        hit = _PICKED.get(key)
        if hit is None or hit[0] is not lin:
            if len(_PICKED) > 256:
                _PICKED.clear()
            _PICKED[key] = hit = (lin, _pick_branch_rows(lin, X0, params))
        return hit[1]
    return _pick_branch_rows(lin, X0, params)


def _pick_branch_rows(lin: Linearization, X0: np.ndarray, params=()) -> np.ndarray:
    """For each row of X0, the index of the closed-form branch through it (−1 if none). A branch
    component that is 0/0 at the point (NaN) is ignored in the comparison."""
    branches = _branches(lin)
    n = lin.system.n
    Z0 = _phi_batch(lin)(X0, params)
    best = np.full(len(X0), -1)
    best_d = np.full(len(X0), np.inf)
    tol = 1e-7 * (1.0 + np.max(np.abs(X0), axis=1))
    for i in range(len(branches)):
        with np.errstate(all="ignore"):
            out = _inverse_program(lin, i)(Z0.T, params)
            Y = np.column_stack([np.broadcast_to(np.asarray(o, float), (len(X0),)) for o in out[:n]])
            raw = _branch_program(lin, i)(Z0.T, params)
            Y0 = np.column_stack([np.broadcast_to(np.asarray(o, float), (len(X0),)) for o in raw])
        D = np.abs(np.where(np.isfinite(Y), Y, Y0) - X0)
        d = np.where(np.all(np.isnan(D), axis=1), np.inf, np.nanmax(np.where(np.isnan(D), -1.0, D), axis=1))
        d = np.where(np.isfinite(d) & (d >= 0), d, np.inf)
        take = (d < best_d) & (d <= tol)
        best[take], best_d[take] = i, d[take]
    return best


@lru_cache(maxsize=32)
def _branch_program(lin: Linearization, index: int):
    """numpy program z ↦ b(z), the closed-form branch alone (no correction)."""
    return compile_program([lin.z, lin.system.params], (), list(_branches(lin)[index]), module="numpy",
                           name="branch")


def _columns(P: np.ndarray) -> np.ndarray:
    """The columns of a (P, n) array as a contiguous (n, P) array (fast numpy programs)."""
    return np.ascontiguousarray(P.T)


def _inverse_cols(lin, Zc, branch_idx, guess, params=(), run=None):
    """Φ⁻¹ of the columns of Zc (n, P) on a closed-form branch, Newton-corrected and checked.

    Points failing the check, and all points when there is no branch (``branch_idx`` = −1), are
    solved by Newton (``Linearization.inverse``): from ``guess[p]`` (one guess per point), or,
    with ``run`` = L, along runs of L consecutive points (the steps of one trajectory), each from
    the previous point's solution and the first of run i from ``guess[i]``; after a failure the
    rest of its run is not attempted. Non-finite points are not attempted. Returns (Yc (n, P), ok).
    """
    n, P = Zc.shape
    with np.errstate(all="ignore"):
        zz = (Zc * Zc).sum(axis=0)
        finite = np.isfinite(zz)  # also false for a z so large that ‖z‖² overflows
        Zs = Zc if finite.all() else np.where(finite[None, :], Zc, 0.0)
        if branch_idx >= 0:
            out = _inverse_program(lin, branch_idx)(Zs, params)
            Yc = np.empty((n, P))
            for j in range(n):
                Yc[j] = out[j]
            lim = INVERSE_TOL**2 * (1.0 + zz)
            need = finite & ~np.broadcast_to(np.asarray(out[n] <= lim), (P,))
        else:
            Yc = np.full((n, P), np.nan)
            need = finite.copy()
    ok = finite.copy()
    if not finite.all():
        Yc[:, ~finite] = np.nan
    dead_run = -1
    for p in np.flatnonzero(need):
        if run is not None:
            i, j = divmod(int(p), run)
            if i == dead_run:
                continue
            prev = Yc[:, p - 1] if j > 0 and ok[p - 1] else guess[i]
        else:
            prev = guess[p]
        starts = ([Yc[:, p].copy()] if np.all(np.isfinite(Yc[:, p])) else []) + [prev]
        for start in starts:
            try:
                Yc[:, p] = lin.inverse(Zc[:, p], guess=start, params=params)
                break
            except (ConvergenceError, SingularPointError):
                continue
        else:
            ok[p] = False
            Yc[:, p] = np.nan
            if run is not None:
                dead_run = i
    if run is not None and not ok.all():  # nothing after a failure in its run counts
        okr = ok.reshape(-1, run)
        first = np.where(okr.all(axis=1), run, np.argmin(okr, axis=1))
        okr &= np.arange(run)[None, :] < first[:, None]
    return Yc, ok


def _inverse_rows(lin, Z, branch_idx, guess, params=(), run=None):
    """Φ⁻¹ of the rows of Z (P, n); see :func:`_inverse_cols`. Returns (Y (P, n), ok)."""
    Yc, ok = _inverse_cols(lin, _columns(Z), branch_idx, guess, params, run)
    return Yc.T, ok


def initial_state(lin: Linearization, z0, near, params=()) -> np.ndarray:
    """ξ_0 = Φ⁻¹(z0) on the branch of Φ⁻¹ through ``near``; DomainError if z0 has no preimage there
    (outside the domain of Φ⁻¹, e.g. (z3 + 1)² < 4·z4·z5 for Example 1)."""
    n = lin.system.n
    z0 = _initial(z0, n, "initial_state")
    near = _initial(near, n, "initial_state")
    if z0.ndim != 1 or near.ndim != 1:
        raise DimensionError("initial_state: give one point z0 and one point near")
    lin.check_regular(near, params)
    idx = _pick_branch(lin, near[None, :], params)[0] if _branches(lin) else -1
    Y, ok = _inverse_rows(lin, z0[None, :], int(idx), near[None, :], params)
    if not ok[0]:
        raise DomainError(f"initial_state: z0 = {z0.tolist()} is outside the domain of Φ⁻¹ on the branch "
                          f"through {near.tolist()}: Φ(ξ) = z0 has no solution there")
    return Y[0]


# ==============================================================================================
# The compiled closed loop
# ==============================================================================================

_CHARTS: "weakref.WeakKeyDictionary[DiscreteSystem, tuple | None]" = weakref.WeakKeyDictionary()


def _chart_step(dsys):
    """("explicit", F) or ("chart", Φ-image) for schemes explicit in a chart, else None (cached)."""
    if dsys not in _CHARTS:
        if dsys.F is not None:
            _CHARTS[dsys] = "explicit", sp.Matrix(dsys.F)
        elif isinstance(dsys, FLScheme) and dsys.image_form is not None:
            _CHARTS[dsys] = "chart", sp.Matrix(dsys.image_form)
        else:
            _CHARTS[dsys] = None
    return _CHARTS[dsys]


def _simplified(expr: sp.Matrix) -> list:
    out = []
    for e in expr:
        try:
            c = sp.cancel(e)
            out.append(c if sp.count_ops(c) <= sp.count_ops(e) else e)
        except (sp.PolynomialError, NotImplementedError):
            out.append(e)
    return out


class _CompiledLoop:
    """The closed loop of an explicit-in-a-chart scheme and a gain law, compiled."""

    def __init__(self, dsys, lin: Linearization, branch: int):
        s = dsys.system
        self.dsys, self.lin, self.branch = dsys, lin, branch
        n, m = s.n, s.m
        self.n, self.m = n, m
        kind, rhs = _chart_step(dsys)
        ks, mu = _gain_mu(lin)
        self.mu_batch = _gain_mu_batch(lin)
        closed = rhs.xreplace(dict(zip(s.u, mu)))
        target = _simplified(closed)
        hsym = dsys.h
        inputs = [s.x, (hsym,), ks, s.params]
        factors = tuple(lin.singular_set)
        if kind == "explicit":
            xn = sp.symbols(f"xN1:{n + 1}", real=True)
            stages = [(xn, target)]
            sub = dict(zip(s.x, xn))
            outputs = list(xn) + [0] + [f.xreplace(sub) for f in factors]
        else:
            zt = sp.symbols(f"zT1:{n + 1}", real=True)
            if branch >= 0:
                inv, y1, rn2 = _inverse_stages(lin, zt, _branches(lin)[branch], "S")
            else:  # no closed form: Euler predictor and three Newton steps
                ysym, Jinv, phi_y = _newton_parts(lin)
                pred = sp.Matrix(s.x) + hsym * s.rhs.xreplace(dict(zip(s.u, mu)))
                inv, prev = [], None
                for it in range(4):
                    y = sp.symbols(f"P{it}y1:{n + 1}", real=True)
                    if prev is None:
                        inv.append((y, list(pred)))
                    else:
                        sub_y = dict(zip(ysym, prev))
                        r = sp.symbols(f"P{it}r1:{n + 1}", real=True)
                        inv.append((r, [(phi_y[i] - zt[i]).xreplace(sub_y) for i in range(n)]))
                        inv.append((y, list(sp.Matrix(prev) - Jinv.xreplace(sub_y) * sp.Matrix(r))))
                    prev = y
                y1 = prev
                rn2 = sum(((phi_y[i] - zt[i]).xreplace(dict(zip(ysym, y1))))**2 for i in range(n))
            stages = [(zt, target)] + inv
            sub = dict(zip(s.x, y1))
            outputs = list(y1) + [rn2] + [f.xreplace(sub) for f in factors]
        self.nf = len(factors)
        self.explicit = kind == "explicit"
        self.step_batch = compile_program(inputs, stages, outputs, module="numpy", name="closed_loop_step")
        #: One closed-loop step on floats, (ξ_k, (h,), gains, params) ↦ (ξ_{k+1}…, check, factors…):
        #: the body of the generated loop as a function (for comparisons and benchmarks).
        self.step_scalar = compile_program(inputs, stages, outputs, module="math", name="closed_loop_step")
        self.loop = self._generate_loop(inputs, stages, outputs)

    def _generate_loop(self, inputs, stages, outputs):
        groups, body, outs, _ = program_body(inputs, stages, outputs, "math")
        n, nf = self.n, self.nf
        state = groups[0]
        src = ["def closed_loop(x0, hv, kv, pv, nsteps, signs, dtol, rlim):",
               f"    [{', '.join(state)}] = x0" if n > 1 else f"    [{state[0]}] = x0",
               f"    [{groups[1][0]}] = (hv,)"]
        if groups[2]:
            src.append(f"    [{', '.join(groups[2])}] = kv")
        if groups[3]:
            src.append(f"    [{', '.join(groups[3])}] = pv")
        if nf:
            src.append(f"    [{', '.join(f'_s{j}' for j in range(nf))}] = signs")
        src += ["    states = [tuple(x0)]", "    append = states.append", "    for k in range(nsteps):",
                "        try:"]
        src += ["            " + line for line in body]
        ynames, rn2 = outs[:n], outs[n]
        dets = outs[n + 1:]
        if not self.explicit:  # the closed-form Φ⁻¹ with its Newton correction passed its check?
            src.append(f"            if not ({rn2} <= rlim):")
            src.append("                return states, k, 2")
        for j, d in enumerate(dets):
            src.append(f"            if not ({d} * _s{j} > dtol):")
            src.append(f"                append(({', '.join(ynames)},))")
            src.append("                return states, k + 1, 3")
        src.append("        except (ArithmeticError, ValueError, TypeError):")
        src.append("            return states, k, 1")
        src.append(f"        {', '.join(state)}{',' if n == 1 else ''} = {', '.join(ynames)}")
        src.append(f"        append(({', '.join(state)},))")
        src.append("    return states, nsteps, 0")
        return exec_source("\n".join(src) + "\n", "closed_loop")


_LOOPS: "weakref.WeakKeyDictionary[DiscreteSystem, dict]" = weakref.WeakKeyDictionary()


def _compiled_loop(dsys, lin, branch) -> _CompiledLoop:
    cache = _LOOPS.setdefault(dsys, {})
    key = (id(lin), branch)
    if key not in cache:
        cache[key] = _CompiledLoop(dsys, lin, branch)
    return cache[key]


def _applicable(dsys, law: _Law) -> tuple[str, ...]:
    out = []
    if law.kind == "gain" and _chart_step(dsys) is not None and not _uses_scheme_feedback(dsys, law):
        if _chart_step(dsys)[0] == "explicit" or law.lin is getattr(dsys, "linearization", None):
            out.append("compiled")
    if law.kind == "gain" and isinstance(dsys, FLScheme) and law.lin is dsys.linearization and (
            law.through_scheme or _theta(dsys) == 0):
        out.append("linear")
    out.append("step")
    return tuple(out)


def methods_for(dsys: DiscreteSystem, controller) -> tuple[str, ...]:
    """The methods ``simulate`` can use for this scheme and controller, fastest first; the last
    is always "step", the honest loop."""
    return _applicable(dsys, _resolve(dsys, controller))


# ==============================================================================================
# simulate
# ==============================================================================================

def simulate(dsys: DiscreteSystem, x0, controller, h=None, T=None, *, method: str = "auto",
             on_failure: str = "raise", bound_factor: float = DIVERGENCE_FACTOR, params=()) -> Trajectory:
    """Run the closed loop ξ_{k+1} = step(ξ_k, μ_k), k = 0..K−1, K = T/h; returns a Trajectory.

    ``x0``: one point (n,) or a batch (N, n). ``controller``: a FeedbackLaw, a LinearLaw or a
    callable (see the module docstring). ``h`` defaults to the scheme's numeric step. ``method``:
    "auto", "compiled", "linear" or "step"; "auto" takes "compiled" for one trajectory and
    "linear" for a batch when they apply (the linear path vectorizes over the steps as well as
    the rows), falling back to the other and then to "step". ``on_failure``: "raise"
    (DivergenceError / LeftDomainError naming time, step and state, with the trajectory so far
    as ``.partial``) or "return" (the trajectory, with ``failures``). A state with
    ‖ξ_k‖∞ > ``bound_factor``·max(1, ‖ξ_0‖∞) counts as diverged.

    Bad input raises, naming the offending value: StepSizeError (h ≤ 0 or not finite),
    HorizonError (T not a positive multiple of h within rounding), DimensionError, NonFiniteError
    (NaN or inf in x0), DomainError (Φ(x0) undefined) and SingularPointError (x0 on the singular
    set of Φ, e.g. 1 + x3 − w·x4 = 0 for Example 1).
    """
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"simulate: dsys must be a DiscreteSystem, got {dsys!r}")
    if method not in METHODS:
        raise InvalidInputError(f"simulate: method must be one of {METHODS}, got {method!r}")
    if on_failure not in ("raise", "return"):
        raise InvalidInputError(f"simulate: on_failure must be 'raise' or 'return', got {on_failure!r}")
    if h is None:
        if dsys.h_value is None:
            raise StepSizeError(f"simulate: {dsys.name} has a symbolic step; pass h")
        h = dsys.h_value
    if T is None:
        raise HorizonError("simulate: give the horizon T")
    hv, K, t = _grid(h, T)
    X0 = _initial(x0, dsys.n)
    single = X0.ndim == 1
    X0 = np.atleast_2d(X0)
    law = _resolve(dsys, controller)
    lin = law.lin if law.lin is not None else getattr(dsys, "linearization", None)
    signs = _check_initial(lin, X0, "simulate", params)
    available = _applicable(dsys, law)
    if method == "auto":
        prefer = ("compiled", "linear") if single else ("linear", "compiled")
        method = next(m for m in prefer + ("step",) if m in available)
    elif method not in available:
        raise InvalidInputError(f"simulate: method {method!r} does not apply to {dsys.name} with "
                                f"{controller!r}; available: {available}")
    if not (isinstance(bound_factor, (int, float)) and bound_factor > 1 and math.isfinite(bound_factor)):
        raise InvalidInputError(f"simulate: bound_factor must be a finite number > 1, got {bound_factor!r}")
    bound = bound_factor * np.maximum(1.0, np.max(np.abs(X0), axis=1))
    ctx = _Ctx(dsys, law, lin, hv, K, t, tuple(params), signs, bound)
    runner = {"step": _run_step, "compiled": _run_compiled, "linear": _run_linear}[method]
    X, U, failures = runner(ctx, X0)
    failures = sorted(failures, key=lambda f: (f.k, -1 if f.row is None else f.row))
    _finish(X, U, failures)
    label = f"{dsys.name}, h = {hv:g}"
    if single:
        keep = failures[0].last_good if failures else K
        traj = Trajectory(t[: keep + 1], X[0, : keep + 1], U[0, :keep], hv, label, method, tuple(failures))
    else:
        traj = Trajectory(t, X, U, hv, label, method, tuple(failures))
    if failures and on_failure == "raise":
        err = failures[0].error()
        err.partial = traj
        raise err
    return traj


@dataclass
class _Ctx:
    dsys: DiscreteSystem
    law: _Law
    lin: Linearization | None
    h: float
    K: int
    t: np.ndarray
    params: tuple
    signs: np.ndarray | None
    bound: np.ndarray

    @property
    def name(self):
        return self.dsys.name

    def row_name(self, r):
        return None if len(self.bound) == 1 else int(r)

    def arrays(self, N, fill=False):
        """X (N, K+1, n) and U (N, K, m); every entry is written by the runners, or NaN-filled
        by _finish after a failure (``fill`` for the honest loop, which stops early)."""
        n, m = self.dsys.n, self.dsys.m
        make = (lambda shape: np.full(shape, np.nan)) if fill else np.empty
        return make((N, self.K + 1, n)), make((N, self.K, m))


def _finish(X, U, failures):
    """NaN after the last good state of each failed row, and from its control on."""
    for f in failures:
        r = 0 if f.row is None else f.row
        X[r, f.last_good + 1:] = np.nan
        U[r, max(f.last_good, 0):] = np.nan


def _state_check(ctx: _Ctx, k: int, xi, r: int) -> Failure | None:
    """Divergence and singular-set check of the state ξ_k of row ``r``."""
    xi = np.asarray(xi, dtype=float)
    if not np.all(np.isfinite(xi)) or np.max(np.abs(xi)) > ctx.bound[r]:
        return _divergence_failure(ctx.name, k, ctx.t[k], xi, ctx.bound[r], ctx.row_name(r))
    if ctx.lin is not None and ctx.signs is not None and ctx.signs.shape[1]:
        factors, fun = _factors(ctx.lin)
        S = fun(xi[None, :], ctx.params)[0]
        for j, f in enumerate(factors):
            if not S[j] * ctx.signs[r, j] > DET_TOL:
                what = "vanishes" if abs(S[j]) <= DET_TOL else "changed sign"
                return _domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row_name(r),
                                       f"the factor {sp.sstr(f)} of the singular set {what} (= {S[j]:.3g})",
                                       k - 1)
    return None


def _solve_from(dsys: DiscreteSystem, xi, mu, h, params, start) -> np.ndarray | None:
    """Newton on the scheme's residual from the given start of the unknowns (None if it fails)."""
    try:
        with np.errstate(all="ignore"):
            return dsys.solve_step(xi, mu, h=h, params=params, start=start)
    except (ConvergenceError, SingularPointError):
        return None


def _restarts(ctx: _Ctx, xi: np.ndarray, r: int, base=None):
    """Starts for Newton on an FL scheme's residual when the default start found another root
    (in another component, or — for an implicit scheme driven by its own feedback — with another
    base point than the feedback's y_k; with μ_k fixed the implicit equations can have several
    roots when h is large): the state predicted in z (z⁺ = A_hz_k + B_hv_k, base point y_k or
    ζ = (1 − θ)z_k + θz⁺, mapped back by the closed-form branch of Φ⁻¹ through ξ_0), then ξ_k."""
    dsys, n = ctx.dsys, ctx.dsys.n
    parts = len(dsys.unknowns) // n
    starts = []
    lin = getattr(dsys, "linearization", None)
    if isinstance(dsys, FLScheme) and ctx.law.kind == "gain" and _branches(lin):
        Ah, Bh, M, _, th, _ = _linear_parts(dsys, ctx.law.K, ctx.h)
        z = lin.phi_numeric(xi, ctx.params)
        zn = M @ z
        b = int(_pick_branch(lin, xi[None, :], ctx.params)[0])
        if b >= 0:
            pts = [zn] + ([(1 - th) * z + th * zn] if parts > 1 else [])
            Y, ok = _inverse_rows(lin, np.array(pts), b, np.array([xi] * len(pts)), ctx.params)
            if ok.all():
                if base is not None and parts > 1:
                    Y[1] = base
                starts.append(np.concatenate(list(Y)))
    starts.append(np.concatenate([xi] * parts))
    return starts


def _aux_in_component(ctx: _Ctx, w: np.ndarray, r: int) -> bool:
    """Whether the auxiliary unknowns (base points) of an implicit step lie in ξ_0's component."""
    n = ctx.dsys.n
    if len(w) == n or ctx.lin is None or ctx.signs is None or not ctx.signs.shape[1]:
        return True
    pts = w[n:].reshape(-1, n)
    S = _factors(ctx.lin)[1](pts, ctx.params)
    return bool(np.all(S * ctx.signs[r][None, :] > DET_TOL))


def _honest_step(ctx: _Ctx, k: int, xi: np.ndarray, r: int):
    """(ξ_{k+1} or None, μ_k or None, failure or None) by the honest loop, from the good state ξ_k.

    ξ_{k+1} from ``dsys.step`` (``solve_step`` for an implicit scheme: Newton on the scheme's own
    residual). Where the scheme's equations have several roots (Φ is not injective on the whole
    space) and the one found lies — with its base points — in another component of the regular
    set than ξ_0, Newton is restarted (from the state predicted in z, then from ξ_k); the root in
    ξ_0's component is the step of the lifted map with Φ⁻¹ taken on that component. If there is
    none, the loop left the domain."""
    dsys = ctx.dsys
    xn, w, err = None, None, None
    mu = base = None
    try:
        mu, base = _honest_control(dsys, ctx.law, xi, ctx.h, ctx.params,
                                   None if ctx.signs is None else ctx.signs[r])
        if not np.all(np.isfinite(mu)):
            raise SingularPointError(f"the control μ_k = {mu.tolist()} is not finite")
        with np.errstate(all="ignore"):
            if dsys.is_explicit:
                xn = dsys.step(xi, mu, h=ctx.h, params=ctx.params)
            else:
                w = dsys.solve_step(xi, mu, h=ctx.h, params=ctx.params)
                xn = w[: dsys.n]
    except InvalidInputError:  # a controller of the wrong shape, a bad h: the caller's error
        raise
    except (ConvergenceError, SingularPointError, DomainError, ArithmeticError, ValueError,
            np.linalg.LinAlgError) as exc:
        xn, err = None, exc
        if mu is not None and not np.all(np.isfinite(mu)):
            mu = None
    fail = None if xn is None else _state_check(ctx, k + 1, xn, r)
    wrong_root = (xn is None or (fail is not None and fail.kind != "diverged")
                  or (w is not None and not _aux_in_component(ctx, w, r))
                  or (w is not None and base is not None and len(w) > dsys.n
                      and not np.allclose(w[dsys.n:2 * dsys.n], base, rtol=1e-8, atol=1e-8)))
    if wrong_root and mu is not None and not dsys.is_explicit:
        for start in _restarts(ctx, xi, r, base):
            w2 = _solve_from(dsys, xi, np.asarray(mu, float), ctx.h, ctx.params, start)
            if w2 is None or not _aux_in_component(ctx, w2, r):
                continue
            cand = w2[: dsys.n]
            cand_fail = _state_check(ctx, k + 1, cand, r)
            if cand_fail is None or cand_fail.kind == "diverged":
                return cand, mu, cand_fail
    if xn is None:
        return None, mu, _domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row_name(r),
                                         f"the step from ξ_k has no solution in the domain ({err})", k)
    if w is not None and not _aux_in_component(ctx, w, r) and fail is None:
        fail = _domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row_name(r),
                               "the step's base point lies outside the component of ξ_0", k)
        return None, mu, fail
    return xn, mu, fail


def _run_step(ctx: _Ctx, X0):
    N = len(X0)
    X, U = ctx.arrays(N, fill=True)
    failures = []
    for r in range(N):
        xi = X[r, 0] = X0[r]
        for k in range(ctx.K):
            xn, mu, fail = _honest_step(ctx, k, xi, r)
            if mu is not None:
                U[r, k] = mu
            if xn is not None:
                X[r, k + 1] = xn
            if fail is not None:
                failures.append(fail)
                break
            xi = xn
    return X, U, failures


@lru_cache(maxsize=32)
def _feedback_program(lin: Linearization):
    """numpy program (x columns, v columns) ↦ columns of α(x) + β(x)v."""
    s = lin.system
    return compile_program([s.x, lin.v, s.params], (), list(lin.feedback), module="numpy", name="feedback")


@lru_cache(maxsize=32)
def _phi_program(lin: Linearization):
    s = lin.system
    return compile_program([s.x, s.params], (), list(lin.phi), module="numpy", name="phi")


@lru_cache(maxsize=32)
def _factor_program(lin: Linearization):
    s = lin.system
    return compile_program([s.x, s.params], (), list(lin.singular_set), module="numpy", name="factors")


def _stack(outs, P) -> np.ndarray:
    """The outputs of a numpy program as a (k, P) array (constants broadcast)."""
    res = np.empty((len(outs), P))
    for j, o in enumerate(outs):
        res[j] = o
    return res


def _mu_cols(lin, Xc, Vc, params) -> np.ndarray:
    """α(x) + β(x)v on columns: Xc (n, P), Vc (m, P) → (m, P)."""
    with np.errstate(all="ignore"):
        return _stack(_feedback_program(lin)(Xc, Vc, params), Xc.shape[1])


def _controls(ctx: _Ctx, X: np.ndarray, U: np.ndarray):
    """U[r, k] = α(ξ_k) + β(ξ_k)KΦ(ξ_k) for the states X[r, :K], in blocks of about BLOCK points."""
    lin, Kg = ctx.lin, ctx.law.K
    N, K, m = U.shape
    n = X.shape[2]
    rows = max(1, BLOCK // max(1, K))
    with np.errstate(all="ignore"):
        for r0 in range(0, N, rows):
            r1 = min(N, r0 + rows)
            Xc = _columns(X[r0:r1, :K].reshape(-1, n))
            Vc = Kg @ _stack(_phi_program(lin)(Xc, ctx.params), Xc.shape[1])
            U[r0:r1] = _mu_cols(lin, Xc, Vc, ctx.params).T.reshape(r1 - r0, K, m)


def _run_compiled(ctx: _Ctx, X0):
    dsys, lin = ctx.dsys, ctx.lin
    N = len(X0)
    explicit = _chart_step(dsys)[0] == "explicit"
    branch_of = np.full(N, -1) if explicit or not _branches(lin) else _pick_branch(lin, X0, ctx.params)
    X, U = ctx.arrays(N)
    failures = []
    for b in np.unique(branch_of):
        rows = np.flatnonzero(branch_of == b)
        loop = _compiled_loop(dsys, lin, int(b))
        if N == 1:
            failures += _scalar_compiled(ctx, loop, X0[0], X, U)
        else:
            failures += _batch_compiled(ctx, loop, X0, rows, X)
    if N > 1:
        _controls(ctx, X, U)
    return X, U, failures


def _scalar_compiled(ctx, loop: "_CompiledLoop", x0, X, U):
    kv, pv = ctx.law.kv, tuple(ctx.params)
    signs = tuple(float(s) for s in ctx.signs[0]) if ctx.signs is not None else ()
    states = [tuple(map(float, x0))]
    rlim = INVERSE_TOL**2 * (1.0 + float(np.sum(ctx.lin.phi_numeric(x0, ctx.params)**2)))
    k, K, failure = 0, ctx.K, None
    while k < K:
        out, done, code = loop.loop(states[-1], ctx.h, kv, pv, K - k, signs, DET_TOL, rlim)
        states.extend(out[1:])
        k += done
        if code == 0:
            break
        if code == 3:  # the state k reached or crossed the singular set
            failure = _state_check(ctx, k, states[-1], 0)
            if failure is None:  # within rounding of the threshold: go on
                continue
            break
        # code 1 (an arithmetic exception) or 2 (the closed-form Φ⁻¹ failed its check): honest step
        xn, _, failure = _honest_step(ctx, k, np.array(states[-1]), 0)
        if xn is not None:
            states.append(tuple(map(float, xn)))
            k += 1
        if failure is not None:
            break
    try:
        Xs = np.array(states, dtype=float)
    except TypeError:  # a complex value (a real root lost): keep the real states only
        good = [s for s in states if all(isinstance(v, float) for v in s)]
        Xs = np.array(good, dtype=float)
        failure = failure or _domain_failure(ctx.name, len(good) - 1, ctx.t[len(good) - 1], Xs[-1], None,
                                             "the next state is not real", len(good) - 1)
    with np.errstate(invalid="ignore"):
        over = ~np.all(np.isfinite(Xs), axis=1) | (np.max(np.abs(Xs), axis=1) > ctx.bound[0])
    failures = [failure] if failure is not None else []
    if over.any():
        kd = int(np.argmax(over))
        if failure is None or kd <= failure.k:
            failures = [_divergence_failure(ctx.name, kd, ctx.t[kd], Xs[kd], ctx.bound[0], None)]
    X[0, : len(Xs)] = Xs
    good = failures[0].last_good if failures else K
    if good > 0:
        _controls(ctx, X[:, :good + 1], U[:, :good])
    return failures


def _batch_compiled(ctx, loop: "_CompiledLoop", X0, rows, X):
    n, K, N = ctx.dsys.n, ctx.K, len(rows)
    sel = slice(None) if N == len(X0) else rows
    kv = ctx.law.kv
    nf = loop.nf
    X[sel, 0] = X0[rows]
    alive = np.ones(N, bool)
    failures = []
    signs = ctx.signs[rows].T if ctx.signs is not None else np.ones((0, N))
    bound = ctx.bound[rows]
    hv = (ctx.h,)
    cols = _columns(X0[rows])
    rlim = INVERSE_TOL**2 * (1.0 + (_stack(_phi_program(ctx.lin)(cols, ctx.params), N)**2).sum(axis=0))
    for k in range(K):
        with np.errstate(all="ignore"):
            out = loop.step_batch(cols, hv, kv, ctx.params)
            nxt = _stack(out[:n], N)
            need = alive & ~np.broadcast_to(np.asarray(out[n] <= rlim), (N,))
            okS = np.ones(N, bool)
            for j in range(nf):
                okS &= out[n + 1 + j] * signs[j] > DET_TOL
            bad_sign = alive & ~need & ~okS
            over = alive & ~need & okS & ~(np.abs(nxt).max(axis=0) <= bound)
        if need.any() or bad_sign.any() or over.any():
            for i in np.flatnonzero(need):
                xn, _, fail = _honest_step(ctx, k, X[rows[i], k], rows[i])
                nxt[:, i] = np.nan if xn is None else xn
                if fail is not None:
                    failures.append(fail)
                    alive[i] = False
            for i in np.flatnonzero(bad_sign | over):
                fail = _state_check(ctx, k + 1, nxt[:, i], rows[i])
                if fail is not None:
                    failures.append(fail)
                    alive[i] = False
            nxt[:, ~alive] = np.nan
        X[sel, k + 1] = nxt.T
        cols = nxt
    return failures


# ==============================================================================================
# The linear path (z-coordinates)
# ==============================================================================================

def _linear_parts(dsys: FLScheme, Kg: np.ndarray, h: float):
    """(A_h, B_h, M = A_h + B_hK, P = (I − θhA)⁻¹, θ, B) numerically."""
    lin = dsys.linearization
    A, B = np.array(lin.A, float), np.array(lin.B, float)
    th = _theta(dsys)
    n = A.shape[0]
    P = np.linalg.inv(np.eye(n) - th * h * A)
    Ah = P @ (np.eye(n) + (1 - th) * h * A)
    Bh = P @ (h * B)
    return Ah, Bh, Ah + Bh @ Kg, P, th, B


def _matrix_powers(M: np.ndarray, K: int) -> np.ndarray:
    """M^0, …, M^K (shape (K+1, n, n)), by doubling."""
    n = M.shape[0]
    out = np.empty((K + 1, n, n))
    out[0] = np.eye(n)
    filled, Mp = 1, M.copy()
    with np.errstate(all="ignore"):
        while filled <= K:
            take = min(filled, K + 1 - filled)
            out[filled: filled + take] = Mp @ out[:take]
            filled += take
            Mp = Mp @ Mp
    return out


def _powers(Mpow: np.ndarray, Z0: np.ndarray) -> np.ndarray:
    """Z[r, k] = M^k Z0[r] (shape (N, K+1, n)) from the powers of M: one matrix product."""
    L, n, _ = Mpow.shape
    with np.errstate(all="ignore"):
        return (Z0 @ Mpow.transpose(2, 0, 1).reshape(n, L * n)).reshape(len(Z0), L, n)


def _run_linear(ctx: _Ctx, X0):
    """z_k = (A_h + B_hK)^k Φ(ξ_0); ξ_k = Φ⁻¹(z_k); μ_k from the scheme's feedback. Blocks of
    rows are processed whole (all their steps at once) to stay in cache."""
    dsys, law, lin = ctx.dsys, ctx.law, ctx.lin
    N, n, K, m = len(X0), dsys.n, ctx.K, dsys.m
    _, _, M, P, th, B = _linear_parts(dsys, law.K, ctx.h)
    Z0 = _phi_batch(lin)(X0, ctx.params)
    Mpow = _matrix_powers(M, K)
    branch_of = _pick_branch(lin, X0, ctx.params) if _branches(lin) else np.full(N, -1)
    X, U = ctx.arrays(N)
    failures = []
    per = max(1, BLOCK // (K + 1))
    nf = len(lin.singular_set)
    PB = th * ctx.h * (P @ B)
    for r0 in range(0, N, per):
        r1 = min(N, r0 + per)
        for b in np.unique(branch_of[r0:r1]):
            idx = r0 + np.flatnonzero(branch_of[r0:r1] == b)
            rows = slice(r0, r1) if len(idx) == r1 - r0 else idx
            R, L = len(idx), K + 1
            Zb = _powers(Mpow, Z0[rows])                      # (R, K+1, n)
            Zc = _columns(Zb.reshape(-1, n))                  # (n, R(K+1))
            Yc, ok = _inverse_cols(lin, Zc, int(b), X0[rows], ctx.params, run=L)
            allok = bool(ok.all())
            with np.errstate(invalid="ignore"):
                size = np.abs(Yc).max(axis=0)
                over = ~(size <= np.repeat(ctx.bound[rows], L))
                if not allok:
                    over &= ok
                sing = np.zeros(R * L, bool)
                if nf and ctx.signs is not None:
                    S = _factor_program(lin)(Yc if allok else np.where(np.isfinite(Yc), Yc, 0.0), ctx.params)
                    for j in range(nf):
                        sing |= ~(S[j] * np.repeat(ctx.signs[rows, j], L) > DET_TOL)
                    sing &= ~over
                    if not allok:
                        sing &= ok
            if isinstance(rows, slice):
                X[rows].reshape(-1, n)[...] = Yc.T
            else:
                X[rows] = Yc.T.reshape(R, L, n)
            # controls: v_k = K z_k; μ_k = α(y_k) + β(y_k)v_k, y_k = ξ_k (θ = 0) or Φ⁻¹(ζ_k)
            with np.errstate(all="ignore"):
                Vc = law.K @ Zc
            okb = ok
            if th == 0:
                base = Yc
            else:
                zeta = P @ Zc + PB @ Vc
                base, okb = _inverse_cols(lin, zeta, int(b), Yc.T, ctx.params)
            U[rows] = _mu_cols(lin, base, Vc, ctx.params).reshape(m, R, L)[:, :, :K].transpose(1, 2, 0)
            bad = ~ok | over | sing
            if not bad.any() and (th == 0 or okb.all()):
                continue
            bad = bad.reshape(R, L)
            badb = (~okb & ok).reshape(R, L)[:, :K]
            for i in np.flatnonzero(bad.any(axis=1) | badb.any(axis=1)):
                r = int(idx[i])
                k = int(np.argmax(bad[i])) if bad[i].any() else L
                kb = int(np.argmax(badb[i])) if badb[i].any() else L
                if kb < k:
                    failures.append(_domain_failure(ctx.name, kb, ctx.t[kb], X[r, kb], ctx.row_name(r),
                                                    "the base point Φ⁻¹(ζ_k) of the discrete feedback "
                                                    "does not exist", kb))
                else:
                    failures.append(_linear_failure(ctx, r, k, Zb[i], X[r], over.reshape(R, L)[i, k],
                                                    sing.reshape(R, L)[i, k]))
    return X, U, failures


def _linear_failure(ctx, r, k, Zr, Xr, over, sing) -> Failure:
    """The failure of row r at its first bad step k of the linear path."""
    if over:
        return _divergence_failure(ctx.name, k, ctx.t[k], Xr[k], ctx.bound[r], ctx.row_name(r))
    if sing:
        return _state_check(ctx, k, Xr[k], r) or _domain_failure(
            ctx.name, k, ctx.t[k], Xr[k], ctx.row_name(r), "the state reached the singular set", k - 1)
    zbound = DIVERGENCE_FACTOR * max(1.0, float(np.max(np.abs(Zr[0]))))
    if not np.all(np.isfinite(Zr[k])) or np.max(np.abs(Zr[k])) > zbound:
        return _divergence_failure(ctx.name, k, ctx.t[k], Zr[k], zbound, ctx.row_name(r),
                                   what_state="z_k = Φ(ξ_k)")
    return _domain_failure(ctx.name, k - 1, ctx.t[k - 1], Xr[k - 1], ctx.row_name(r),
                           f"z_(k+1) = {_fmt(Zr[k])} has no preimage under Φ on this branch", k - 1)


# ==============================================================================================
# References
# ==============================================================================================

@lru_cache(maxsize=64)
def _open_rhs(system: ControlAffineSystem):
    return compile_scalar(system.rhs, system.x, system.u, system.params)


@lru_cache(maxsize=32)
def _closed_rhs_gain(lin: Linearization):
    """dξ/dt = F + G(α + βKΦ) with K symbolic, compiled (math) once per linearization."""
    s = lin.system
    ks, mu = _gain_mu(lin)
    closed = s.rhs.xreplace(dict(zip(s.u, mu)))
    return compile_scalar(sp.Matrix(closed), s.x, ks, s.params)


@dataclass(frozen=True)
class _RefLaw:
    """The continuous-time law of a reference loop: gain form (lin, K) or a callable."""

    lin: Linearization | None
    K: np.ndarray | None = None
    fn: object = None

    @property
    def kv(self):
        return tuple(float(k) for k in self.K.ravel())

    def __call__(self, xi, params=()):
        if self.fn is not None:
            return np.asarray(self.fn(xi), dtype=float).reshape(-1)
        return np.array(_gain_mu_scalar(self.lin)(np.asarray(xi, float).tolist(), self.kv, tuple(params)))

    def batch(self, X, params=()):
        if self.fn is not None:
            return np.array([self(x) for x in X])
        with np.errstate(all="ignore"):
            return _gain_mu_batch(self.lin)(X, self.kv, params)


def _ref_law(system, controller) -> _RefLaw:
    if isinstance(controller, LinearLaw):
        if controller.linearization is None:
            raise InvalidInputError("reference_trajectory: a LinearLaw needs its linearization "
                                    "(LinearLaw(K, lin) or law.bind(lin)) for its continuous form α + βKΦ")
        lin = controller.linearization
        K = controller.K
    elif isinstance(controller, FeedbackLaw):
        lin = controller.linearization
        K = _law_gain(controller)
    elif callable(controller):
        lin = getattr(controller, "linearization", None)
        return _RefLaw(lin if isinstance(lin, Linearization) else None, fn=controller)
    else:
        raise InvalidInputError(f"reference_trajectory: the controller must be a FeedbackLaw, a LinearLaw "
                                f"or a callable, got {controller!r}")
    if lin.system != system:
        raise InvalidInputError(f"reference_trajectory: the law is for {lin.system.name}, not {system.name}")
    return _RefLaw(lin, K)


def reference_trajectory(sys: ControlAffineSystem, controller, x0, t, loop: str = "continuous", *,
                         controls=None, rtol: float = REF_RTOL, atol: float = REF_ATOL,
                         params=()) -> Trajectory:
    """A reference solution on the grid ``t`` by ``scipy.integrate.solve_ivp`` (DOP853, rtol
    ``REF_RTOL``, atol ``REF_ATOL`` unless given).

    ``loop``:

    - "continuous": the continuous closed loop dξ/dt = F + Gμ(ξ) under the same law (a
      LinearLaw's continuous form α + βKΦ); one integration, evaluated at the t_k;
    - "sampled": the sampled-data loop: μ_k = μ(ξ(t_k)) from the exact state, held on
      [t_k, t_{k+1}) while the plant flows exactly (one integration per interval);
    - "replay": the plant driven open loop by the discrete controls ``controls`` (e.g. ``traj.u``).

    ``t`` may be a Trajectory: its grid is used and, for "replay", its controls. ``sys`` may be a
    DiscreteSystem (its continuous system is used). A batch x0 (N, n) gives a batch trajectory
    (then ``controls`` is (N, K, m)). Reaching the singular set or blowing up raises
    LeftDomainError / DivergenceError with the time and the state.
    """
    if isinstance(sys, DiscreteSystem):
        sys = sys.system
    if not isinstance(sys, ControlAffineSystem):
        raise InvalidInputError(f"reference_trajectory: sys must be a ControlAffineSystem, got {sys!r}")
    if loop not in LOOPS:
        raise InvalidInputError(f"reference_trajectory: loop must be one of {LOOPS}, got {loop!r}")
    if isinstance(t, Trajectory):
        if loop == "replay" and controls is None:
            controls = t.u
        t = t.t
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InvalidInputError("reference_trajectory: t must be an increasing 1-D grid of at least two "
                                "finite times")
    X0 = _initial(x0, sys.n, "reference_trajectory")
    if X0.ndim == 2:
        cs = [None] * len(X0) if controls is None else list(np.asarray(controls, float))
        refs = [reference_trajectory(sys, controller, X0[i], t, loop, controls=cs[i], rtol=rtol,
                                     atol=atol, params=params) for i in range(len(X0))]
        return Trajectory(t, np.stack([r.x for r in refs]), np.stack([r.u for r in refs]), None,
                          refs[0].label, refs[0].method)
    law, signs = None, None
    if loop != "replay":
        law = _ref_law(sys, controller)
        signs = _check_initial(law.lin, X0[None, :], "reference_trajectory", params)
    else:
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
    method = f"solve_ivp DOP853, rtol={rtol:g}, atol={atol:g}"
    label = f"reference: {loop} loop"
    if loop == "continuous":
        x, u = _ref_continuous(sys, law, signs, X0, t, rtol, atol, tuple(params))
    else:
        x, u = _ref_piecewise(sys, law, signs, X0, t, loop, controls, rtol, atol, tuple(params))
    return Trajectory(t, x, u, None, label, method)


def _ref_fail(sys, kind, k, t, state, why):
    name = f"reference ({sys.name})"
    if kind == "diverged":
        f = _divergence_failure(name, k, t, state, DIVERGENCE_FACTOR, None)
    else:
        f = _domain_failure(name, k, t, state, None, why, k - 1)
    raise f.error()


def _ref_continuous(sys, law: _RefLaw, signs, x0, t, rtol, atol, pv):
    if law.fn is None:
        rhs, kv = _closed_rhs_gain(law.lin), law.kv

        def fun(_, y):
            return rhs(y.tolist(), kv, pv)
    else:
        open_rhs = _open_rhs(sys)

        def fun(_, y):
            return open_rhs(y.tolist(), tuple(map(float, law(y))), pv)
    events = []
    bound = DIVERGENCE_FACTOR * max(1.0, float(np.max(np.abs(x0))))
    lin = law.lin
    if lin is not None and signs is not None and signs.shape[1]:
        ffun = _factors(lin)[1]
        for j in range(signs.shape[1]):
            def ev(_, y, j=j):
                return float(ffun(y[None, :], pv)[0, j] * signs[0, j]) - DET_TOL
            ev.terminal = True
            events.append(ev)

    def blow(_, y):
        return bound - float(np.max(np.abs(y)))
    blow.terminal = True
    events.append(blow)
    with np.errstate(all="ignore"):
        sol = solve_ivp(fun, (t[0], t[-1]), x0, method="DOP853", t_eval=t, rtol=rtol, atol=atol,
                        events=events)
    if sol.status != 0:
        te, ye, kind = (sol.t[-1], sol.y[:, -1], "diverged") if sol.y.size else (t[0], x0, "diverged")
        for j, (tt, yy) in enumerate(zip(sol.t_events, sol.y_events)):
            if len(tt):
                te, ye = tt[0], yy[0]
                kind = "diverged" if j == len(events) - 1 else "domain"
                break
        k = int(np.searchsorted(t, te))
        _ref_fail(sys, kind, k, te, ye, "the continuous loop reached the singular set "
                  f"{_singular_text(lin) if lin is not None else ''} ({sol.message})")
    x = sol.y.T
    return x, law.batch(x[:-1], pv)


def _ref_piecewise(sys, law: _RefLaw | None, signs, x0, t, loop, controls, rtol, atol, pv):
    open_rhs = _open_rhs(sys)
    K = len(t) - 1
    x = np.empty((K + 1, sys.n))
    u = np.empty((K, sys.m))
    x[0] = x0
    bound = DIVERGENCE_FACTOR * max(1.0, float(np.max(np.abs(x0))))
    check = loop == "sampled" and law.lin is not None and signs is not None and signs.shape[1]
    ffun = _factors(law.lin)[1] if check else None
    for k in range(K):
        xi = x[k]
        if loop == "sampled":
            with np.errstate(all="ignore"):
                mu = law(xi, pv)
            if not np.all(np.isfinite(mu)):
                _ref_fail(sys, "domain", k, t[k], xi, f"the sampled law is not finite there (μ = {mu.tolist()})")
        else:
            mu = controls[k]
        u[k] = mu
        mt = tuple(map(float, mu))
        with np.errstate(all="ignore"):
            sol = solve_ivp(lambda _, y: open_rhs(y.tolist(), mt, pv), (t[k], t[k + 1]), xi,
                            method="DOP853", rtol=rtol, atol=atol)
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            _ref_fail(sys, "diverged", k + 1, t[k + 1], sol.y[:, -1], sol.message)
        x[k + 1] = sol.y[:, -1]
        if np.max(np.abs(x[k + 1])) > bound:
            _ref_fail(sys, "diverged", k + 1, t[k + 1], x[k + 1], "")
        if check:
            S = ffun(x[k + 1][None, :], pv)[0]
            if not np.all(S * signs[0] > DET_TOL):
                _ref_fail(sys, "domain", k + 1, t[k + 1], x[k + 1],
                          f"the sampled loop reached the singular set {_singular_text(law.lin)}")
    return x, u


def global_error(traj: Trajectory, ref: Trajectory, ord=2) -> np.ndarray:
    """‖ξ(t_k) − ξ_k‖ (2-norm by default) on the common grid: shape (K+1,), or (N, K+1) for a batch."""
    if not isinstance(traj, Trajectory) or not isinstance(ref, Trajectory):
        raise InvalidInputError("global_error: pass two Trajectory objects")
    if traj.t.shape != ref.t.shape or not np.allclose(traj.t, ref.t, rtol=1e-12, atol=1e-12):
        raise InvalidInputError(f"global_error: the grids differ ({len(traj.t)} and {len(ref.t)} points"
                                f"{'' if traj.t.shape != ref.t.shape else ', different times'})")
    if traj.x.shape != ref.x.shape:
        raise DimensionError(f"global_error: states of shapes {traj.x.shape} and {ref.x.shape}")
    return np.linalg.norm(traj.x - ref.x, ord=ord, axis=-1)


@dataclass(frozen=True, eq=False)
class ConvergenceStudy:
    """Global errors max_k ‖ξ(t_k) − ξ_k‖ for each h, against the reference ``loop``, and the
    fitted order (slope of log error against log h)."""

    hs: np.ndarray
    errors: np.ndarray
    order: float
    loop: str
    T: float
    trajectories: tuple = ()

    def __repr__(self):
        return f"ConvergenceStudy(loop={self.loop!r}, order={self.order:.3f}, hs={self.hs.tolist()})"


def convergence_study(dsys, x0, controller, hs, T, loop: str = "continuous", *, method="auto",
                      rtol: float = REF_RTOL, atol: float = REF_ATOL) -> ConvergenceStudy:
    """The maximum global error over [0, T] for each h in ``hs`` against the reference ``loop``, and
    :func:`observed_order` of it."""
    hs = np.asarray(hs, dtype=float)
    if hs.ndim != 1 or hs.size < 2:
        raise InvalidInputError("convergence_study: give at least two step sizes")
    errors, trajs = [], []
    for h in hs:
        traj = simulate(dsys, x0, controller, float(h), T, method=method)
        ref = reference_trajectory(dsys.system, controller_for_reference(dsys, controller), x0,
                                   traj if loop == "replay" else traj.t, loop=loop, rtol=rtol, atol=atol)
        errors.append(float(np.max(global_error(traj, ref))))
        trajs.append(traj)
    errors = np.array(errors)
    return ConvergenceStudy(hs, errors, observed_order(errors, hs), loop, float(T), tuple(trajs))


def controller_for_reference(dsys, controller):
    """The law a reference loop uses for ``controller`` on ``dsys``: a LinearLaw gets the scheme's
    linearization attached (its continuous form is α + βKΦ)."""
    if isinstance(controller, LinearLaw) and controller.linearization is None:
        lin = getattr(dsys, "linearization", None)
        if lin is None:
            raise InvalidInputError("controller_for_reference: the LinearLaw has no linearization")
        return controller.bind(lin)
    return controller


# ==============================================================================================
# Stability in z-coordinates
# ==============================================================================================

def _gain_for(scheme, K):
    lin = scheme.linearization
    return _gain_array(K, lin.system.m, lin.system.n, "closed_loop_matrix")


def closed_loop_matrix(scheme: FLScheme, K, h: float) -> np.ndarray:
    """A_h + B_hK: the discrete closed loop z_{k+1} = (A_h + B_hK)z_k of an FL scheme under v = Kz."""
    if not isinstance(scheme, FLScheme):
        raise InvalidInputError("closed_loop_matrix: needs an FL scheme (fl_discretization)")
    _, hv = check_step(h, "closed_loop_matrix")
    return _linear_parts(scheme, _gain_for(scheme, K), hv)[2]


def closed_loop_eigenvalues(scheme: FLScheme, K, hs) -> np.ndarray:
    """Eigenvalues of A_h + B_hK for each h in ``hs``: shape (len(hs), n), sorted by modulus."""
    out = []
    for h in np.atleast_1d(np.asarray(hs, dtype=float)):
        ev = np.linalg.eigvals(closed_loop_matrix(scheme, K, float(h)))
        out.append(ev[np.argsort(-np.abs(ev), kind="stable")])
    return np.array(out)


def spectral_radius(scheme: FLScheme, K, h: float) -> float:
    """max |λ(A_h + B_hK)|."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(scheme, K, h)))))


def largest_stable_step(scheme: FLScheme, K, h_max: float = 10.0, samples: int = 400) -> float:
    """The end h* of the stability interval (0, h*): the smallest h at which the spectral radius of
    A_h + B_hK reaches 1, found on a log grid in [1e-6, h_max] and refined by bisection to 1e-12
    (relative). Returns inf if the loop is stable on the whole grid, 0.0 if it is unstable at 1e-6."""
    grid = np.geomspace(1e-6, h_max, samples)
    rho = np.array([spectral_radius(scheme, K, h) for h in grid])
    if rho[0] >= 1:
        return 0.0
    above = np.flatnonzero(rho >= 1)
    if not above.size:
        return math.inf
    lo, hi = grid[above[0] - 1], grid[above[0]]
    while hi - lo > 1e-12 * hi:
        mid = 0.5 * (lo + hi)
        if spectral_radius(scheme, K, mid) < 1:
            lo = mid
        else:
            hi = mid
    return float(0.5 * (lo + hi))


# ==============================================================================================
# ``fd.simulate(...)`` calls the function; ``fd.simulate.<name>`` is this module.
# ==============================================================================================

class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        return simulate(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule
