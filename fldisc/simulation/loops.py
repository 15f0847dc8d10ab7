"""``simulate``: the closed loop ξ_{k+1} = step(ξ_k, μ_k), in three implementations tested
against each other.

- ``"step"``, the honest loop: μ_k from the controller, then ξ_{k+1} from the scheme's own
  equations (``DiscreteSystem.step``; Newton on the residual where it is implicit). Any scheme,
  any controller; slow.
- ``"compiled"``: for a scheme explicit in a chart (the Euler scheme; the FL scheme of the
  forward map, Φ(ξ_{k+1}) = Φ(ξ_k) + h DΦ(ξ_k)(F + Gμ_k)) and a gain law α + βKΦ: the same
  loop in generated C (Φ⁻¹ by Newton's method continued from the previous state).
- ``"linear"``: for an FL scheme and the linear law applied through its feedback: by the main
  theorem the loop is linear in z, z_{k+1} = (A_h + B_hK)z_k; the z-sequence is computed by that
  recursion and ξ_k = Φ⁻¹(z_k) by Newton continued from ξ_{k−1}, in generated C. This rests on
  the theorem; the tests check it against the honest loop.

Φ⁻¹ is followed continuously (Newton from the previous state), so an angle never jumps by 2π
and all methods give the same trajectory. Where the C loop fails at a step (Newton does not
converge there), that step is redone by the honest loop, which then decides. Where the C cannot
be generated, compiled or loaded (no compiler, a failing or hanging one, an unusable cache, a
function C lacks), ``simulate`` warns with :class:`~fldisc.errors.CompilationWarning`, saying
why, and runs ``"step"``: the fast path never fails a call the honest loop can do.

**Failures** are detected, not plotted: a state that is not finite or exceeds
``bound_factor``·max(1, ‖ξ_0‖∞) in max-norm (:class:`~fldisc.errors.DivergenceError`), a state
where a factor of the singular set changes sign or vanishes, or a step with no solution in the
domain (:class:`~fldisc.errors.LeftDomainError`). The exception names the time, the step and
the state, and carries the trajectory up to the last good state as ``.partial``; with
``on_failure="return"`` the trajectory is returned with its ``failures`` instead.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from .._singular import SINGULAR_TOL
from ..errors import (CompilationError, CompilationWarning, ConvergenceError, DimensionError, DomainError,
                      InvalidInputError, NotEvaluableError, SingularPointError, StabilityWarning)
from ..schemes import DiscreteSystem, FLScheme
from .inputs import check_initial, initial, kept_steps, run_options, step_and_horizon, stride_of
from .kernel import STATUS, Kernel, chart_kind, remembered_build
from .stability import stability_message
from .laws import Law, loop_params, resolve, theta_of, uses_scheme_feedback
from .trajectory import Trajectory, divergence_failure, domain_failure

#: A state with ‖ξ_k‖∞ > DIVERGENCE_FACTOR · max(1, ‖ξ_0‖∞) counts as diverged.
DIVERGENCE_FACTOR = 1e6
METHODS = ("auto", "compiled", "linear", "step")


# --- the loop context --------------------------------------------------------------------------

@dataclass
class Ctx:
    dsys: DiscreteSystem
    law: Law
    lin: object
    h: float
    K: int
    t: np.ndarray
    pv: tuple
    signs: np.ndarray
    bound: np.ndarray
    stride: int

    @property
    def name(self):
        return self.dsys.name

    def row(self, r):
        return None if len(self.bound) == 1 else int(r)

    def arrays(self, N):
        L = len(kept_steps(self.K, self.stride))
        return np.full((N, L, self.dsys.n), np.nan), np.full((N, L - 1, self.dsys.m), np.nan)

    def store(self, X, U, k, x=None, u=None):
        """Store x_k and/or u_k of one row (X: (L, n), U: (L−1, m)) where the stride keeps them."""
        s, K = self.stride, self.K
        if x is not None:
            if k % s == 0:
                X[k // s] = x
            elif k == K:
                X[-1] = x
        if u is not None and k % s == 0 and k < K:
            U[k // s] = u


def state_check(ctx: Ctx, k: int, xi, r: int):
    """Divergence, declared-domain and singular-set check of the state ξ_k of row r (a Failure
    or None)."""
    xi = np.asarray(xi, dtype=float)
    if not np.all(np.isfinite(xi)) or np.max(np.abs(xi)) > ctx.bound[r]:
        return divergence_failure(ctx.name, k, ctx.t[k], xi, ctx.bound[r], ctx.row(r))
    left = ctx.dsys.system.domain_message(xi, ctx.pv)
    if left is not None:
        return domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row(r),
                              f"the state left the declared domain of {ctx.dsys.system.name}: {left}", k - 1)
    lin = ctx.lin
    if lin is not None and ctx.signs.shape[1]:
        with np.errstate(all="ignore"):
            S = lin._factors_batch(xi[None, :], ctx.pv)[0]
        tol = SINGULAR_TOL * (1.0 + float(np.max(np.abs(xi))))
        for j, f in enumerate(lin.singular_set):
            if not S[j] * ctx.signs[r, j] > tol:
                what = "vanishes" if abs(S[j]) <= tol else "changed sign"
                return domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row(r),
                                      f"the factor {f} of the singular set {what} (= {S[j]:.3g})", k - 1)
    return None


# --- the honest loop ---------------------------------------------------------------------------

def law_input(ctx: Ctx, z: np.ndarray, k: int) -> np.ndarray:
    """v_k = Kz_k (+ c_k for a tracking law)."""
    v = ctx.law.K @ z
    return v if ctx.law.offsets is None else v + ctx.law.offsets[k]


def honest_control(ctx: Ctx, xi: np.ndarray, r: int, k: int):
    """(μ_k, base point or None) from the controller itself (for the scheme's own feedback, its
    base point in the component of the regular set that contains ξ_0 of row r)."""
    law, dsys = ctx.law, ctx.dsys
    if law.kind == "callable":
        mu = np.asarray(law.fn(xi), dtype=float).reshape(-1)
        if mu.shape != (dsys.m,):
            raise DimensionError(f"simulate: the controller returned shape {mu.shape}, expected ({dsys.m},)")
        return mu, None
    lin = law.lin
    lin._check_regular(xi, ctx.pv)
    if not uses_scheme_feedback(dsys, law):
        if law.offsets is None:
            return lin._gain_law(xi, law.kv, ctx.pv)[:, 0], None
        return lin._feedback_fun(xi, law_input(ctx, lin._phi(xi, ctx.pv), k), ctx.pv)[:, 0], None
    z = lin._phi(xi, ctx.pv)
    v = law_input(ctx, z, k)
    zeta = dsys._base_z(z, v, (ctx.h,))[:, 0]
    y = preimage_in_component(ctx, lin, zeta, xi, r)
    lin._check_regular(y, ctx.pv)
    return lin._feedback_fun(y, v, ctx.pv)[:, 0], y


def preimage_in_component(ctx: Ctx, lin, z, near, r) -> np.ndarray:
    """Φ⁻¹(z) in the component of the regular set that contains ξ_0 of row r: Newton from
    ``near`` (for small steps, the branch continued from it); else the closed-form branch (where
    there is a cheap one) that lands in that component nearest to ``near``, polished by Newton;
    else Newton damped and kept inside the component. ConvergenceError when none is found."""
    inside = lambda y: _same_component(ctx, y[None, :], r)  # noqa: E731
    try:
        y = lin._inverse(z, near, ctx.pv)
        if inside(y):
            return y
    except (ConvergenceError, SingularPointError):
        pass
    with np.errstate(all="ignore"):
        cands = [f(z, ctx.pv)[:, 0] for f in lin._branch_funs]
    cands = [c for c in cands if np.all(np.isfinite(c)) and inside(c)]
    for c in sorted(cands, key=lambda c: float(np.max(np.abs(c - near)))):
        try:
            y = lin._inverse(z, c, ctx.pv, admissible=inside)
            return y
        except (ConvergenceError, SingularPointError):
            continue
    return lin._inverse(z, near, ctx.pv, admissible=inside)


def _same_component(ctx: Ctx, pts: np.ndarray, r: int) -> bool:
    if ctx.lin is None or not ctx.signs.shape[1]:
        return True
    with np.errstate(all="ignore"):
        S = ctx.lin._factors_batch(pts, ctx.pv)[:, :ctx.signs.shape[1]]
    return bool(np.all(S * ctx.signs[r][None, :] > 0))


def _implicit_step(ctx: Ctx, xi, mu, base, r, k):
    """ξ_{k+1} of an implicit scheme: the root of its equations in the component of the regular
    set that contains ξ_0 (with base points there too, and equal to the feedback's base point
    when the control came from the scheme's feedback). Newton from the default start first —
    for small steps that is the root continued from ξ_k; when its root lies in another
    component, damped Newton kept inside ξ_0's component, from the predicted state (the
    z_{k+1} of the main theorem mapped back, for FL schemes under a gain law) and from ξ_k."""
    dsys, n = ctx.dsys, ctx.dsys.n
    parts = len(dsys.unknowns) // n
    law = ctx.law

    def good(w) -> bool:
        ok = _same_component(ctx, w.reshape(-1, n), r)
        if ok and base is not None and len(w) > n:
            ok = np.allclose(w[n:2 * n], base, rtol=1e-8, atol=1e-8)
        return ok

    def inside(w) -> bool:
        return _same_component(ctx, w.reshape(-1, n), r)

    tries = [(None, None), (np.concatenate([xi] * parts), inside)]
    if isinstance(dsys, FLScheme) and law.kind == "gain" and law.lin is dsys.linearization:
        tries.insert(1, ("predicted", inside))
    last = None
    for start, admissible in tries:
        try:
            if isinstance(start, str):
                lin = law.lin
                Ah, Bh = dsys.linear_matrices(ctx.h)
                z = lin._phi(xi, ctx.pv)
                pred = preimage_in_component(ctx, lin, Ah @ z + Bh @ law_input(ctx, z, k), xi, r)
                start = np.concatenate([pred] + [xi if base is None else base] * (parts - 1))
            w = dsys._solve(xi, mu, ctx.h, ctx.pv, start, admissible)
        except (ConvergenceError, SingularPointError, DomainError) as exc:
            last = exc
            continue
        if good(w):
            return w[:n]
        last = ConvergenceError("every root found lies in another component of the regular set than ξ_0")
    raise last


def honest_step(ctx: Ctx, k: int, xi: np.ndarray, r: int):
    """(ξ_{k+1} or None, μ_k or None, Failure or None) from the good state ξ_k of row r."""
    dsys = ctx.dsys
    mu = base = None
    if ctx.law.kind == "callable":  # the user's own code: whatever it raises propagates unchanged
        mu, base = honest_control(ctx, xi, r, k)
    try:
        if mu is None:
            mu, base = honest_control(ctx, xi, r, k)
        if not np.all(np.isfinite(mu)):
            raise SingularPointError(f"the control μ_k = {mu.tolist()} is not finite")
        with np.errstate(all="ignore"):
            xn = dsys._step(xi, mu, ctx.h, ctx.pv) if dsys.is_explicit else _implicit_step(ctx, xi, mu, base, r, k)
    except InvalidInputError:
        raise
    except (ConvergenceError, SingularPointError, DomainError, ArithmeticError, ValueError,
            np.linalg.LinAlgError) as exc:
        if mu is not None and not np.all(np.isfinite(mu)):
            mu = None
        return None, mu, domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row(r),
                                        f"no solution of the step from ξ_k was found in the component "
                                        f"of the regular set that contains ξ_0 ({exc})", k)
    return xn, mu, state_check(ctx, k + 1, xn, r)


def run_step(ctx: Ctx, X0):
    N = len(X0)
    X, U = ctx.arrays(N)
    failures = []
    for r in range(N):
        xi = X0[r]
        ctx.store(X[r], U[r], 0, x=xi)
        for k in range(ctx.K):
            xn, mu, fail = honest_step(ctx, k, xi, r)
            if mu is not None:
                ctx.store(X[r], U[r], k, u=mu)
            if fail is not None:
                failures.append(fail)
                break
            ctx.store(X[r], U[r], k + 1, x=xn)
            xi = xn
    return X, U, failures


# --- the C loops -------------------------------------------------------------------------------

def kernel_for(dsys, lin) -> Kernel:
    """The C kernel of (dsys, lin), built once and remembered on the scheme (CompilationError
    when it cannot be built, see :func:`~fldisc.simulation.kernel.remembered_build`)."""
    return remembered_build(dsys, ("kernel", lin), lambda: Kernel(dsys, lin))


def _linear_parts(ctx: Ctx):
    dsys, law = ctx.dsys, ctx.law
    lin = dsys.linearization
    Ah, Bh = dsys.linear_matrices(ctx.h)
    th = theta_of(dsys)
    n = Ah.shape[0]
    P = np.linalg.inv(np.eye(n) - th * ctx.h * np.array(lin.A, float))
    PB = th * ctx.h * (P @ np.array(lin.B, float))
    return Ah + Bh @ law.K, Ah, Bh, P, PB, th != 0


def _c_run(ctx: Ctx, kernel: Kernel, kind: str, xc, k0, X, U, r, zc=None, parts=None, stopped=None):
    """Run row r in C from step k0 (or, with ``stopped`` = (k, status), from where a batch call
    stopped) and redo in Python each step C cannot take. Returns a Failure or None."""
    bound, signs = ctx.bound[r], ctx.signs[r]
    while True:
        if stopped is not None:
            (k, status), stopped = stopped, None
        elif kind == "compiled":
            k, status = kernel.closed_loop(xc, k0, ctx.K, ctx.stride, ctx.h, ctx.law.kv, ctx.law.offsets, ctx.pv,
                                           signs, bound, SINGULAR_TOL, X, U)
        else:
            k, status = kernel.linear_loop(xc, zc, k0, ctx.K, ctx.stride, parts, ctx.law.K, ctx.law.offsets, ctx.pv,
                                           signs, bound, SINGULAR_TOL, X, U)
        if status == 0:
            return None
        if status in (4, 5):  # the state k is bad: the Python check names it (and may accept it)
            fail = state_check(ctx, k, xc, r)
            if fail is not None:
                return fail
            ctx.store(X, U, k, x=xc)
        else:  # C could not take the step from ξ_k: the honest step decides
            xn, mu, fail = honest_step(ctx, k, xc.copy(), r)
            if mu is not None:
                ctx.store(X, U, k, u=mu)
            if fail is not None:
                return fail
            k += 1
            ctx.store(X, U, k, x=xn)
            xc[:] = xn
        if zc is not None:
            zc[:] = ctx.lin._phi(xc, ctx.pv)
        k0 = k
        if k0 >= ctx.K:
            return None


def run_c(ctx: Ctx, X0, kind: str):
    """The "compiled" or "linear" method: every row in C (a batch in one call), fallbacks in Python."""
    lin = ctx.lin if kind == "compiled" else ctx.dsys.linearization
    kernel = kernel_for(ctx.dsys, lin)
    N = len(X0)
    X, U = ctx.arrays(N)
    XC = np.ascontiguousarray(X0, dtype=float).copy()
    parts = _linear_parts(ctx) if kind == "linear" else None
    ZC = lin._phi_batch(X0, ctx.pv) if kind == "linear" else None
    if N == 1:
        X[0, 0] = X0[0]
        fail = _c_run(ctx, kernel, kind, XC[0], 0, X[0], U[0], 0, None if ZC is None else ZC[0], parts)
        return X, U, [fail] if fail else []
    status, kend = kernel.batch(kind, XC, ctx.K, ctx.stride, ctx.h, ctx.law.kv, ctx.law.offsets, ctx.pv, ctx.signs,
                                ctx.bound, SINGULAR_TOL, X, U, ZC, parts)
    failures = []
    for r in np.flatnonzero(status):
        fail = _c_run(ctx, kernel, kind, XC[r], None, X[r], U[r], r, None if ZC is None else ZC[r], parts,
                      stopped=(int(kend[r]), int(status[r])))
        if fail is not None:
            failures.append(fail)
    return X, U, failures


def initial_state(lin, z0, near, params=None, pieces: int = 16) -> np.ndarray:
    """ξ_0 = Φ⁻¹(z0) on the branch of Φ⁻¹ through ``near``: Newton continued along the segment
    from Φ(near) to z0 in ``pieces`` steps. DomainError if the continuation fails (z0 has no
    preimage on that branch, e.g. (z3 + 1)² < 4·z4·z5 for Example 1).

    Parameters
    ----------
    lin : Linearization
    z0 : array-like, (n,)
        The wanted Φ(ξ_0).
    near : array-like, (n,)
        A regular state on the wanted branch.
    params : mapping, optional
        Values of the system's parameters (required when it has any).
    pieces : int, optional
        Newton solves along the segment (default 16).

    Returns
    -------
    numpy.ndarray, (n,)
        ξ_0 with Φ(ξ_0) = z0.

    Raises
    ------
    DomainError
        When the continuation fails, or ``near`` is outside the domain of Φ.
    SingularPointError
        When ``near`` is on the singular set.
    DimensionError, NonFiniteError, InvalidInputError
        When z0 or ``near`` is not one finite point of length n.
    ParameterError
        When ``params`` is missing a value or holds a bad one.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation import initial_state
    >>> ex = fd.examples.paper_example()
    >>> initial_state(ex.linearization, [0.1, 0.0, 0.0, 0.0, 0.0], near=ex.x0).round(6).tolist()
    [0.1, 0.0, 0.0, 0.0, 0.0]
    >>> initial_state(ex.linearization, [0.0, 0.0, 0.0, 1.0, 1.0], near=ex.x0)
    Traceback (most recent call last):
    ...
    fldisc.errors.DomainError: initial_state: z0 = [0.0, 0.0, 0.0, 1.0, 1.0] is outside the domain of Φ⁻¹ on the branch through ...
    """
    n = lin.system.n
    z0, near = initial(z0, n, "initial_state"), initial(near, n, "initial_state")
    if z0.ndim != 1 or near.ndim != 1:
        raise DimensionError("initial_state: give one point z0 and one point near")
    pv = lin.system.param_values(params, "initial_state")
    lin._check_regular(near, pv)
    try:
        return lin._inverse_along(lin._phi(near, pv), z0, near, pv, pieces)
    except (ConvergenceError, SingularPointError, DomainError):
        raise DomainError(f"initial_state: z0 = {z0.tolist()} is outside the domain of Φ⁻¹ on the branch "
                          f"through {near.tolist()}: Newton's continuation from Φ(near) fails") from None


# --- simulate ----------------------------------------------------------------------------------

def applicable(dsys, law: Law) -> tuple[str, ...]:
    """The methods that apply to this scheme and law, fastest first; "step" is always last."""
    out = []
    if law.kind == "gain":
        kind = chart_kind(dsys)
        if kind is not None and not uses_scheme_feedback(dsys, law) and (
                kind == "explicit" or law.lin is getattr(dsys, "linearization", None)):
            out.append("compiled")
        if isinstance(dsys, FLScheme) and law.lin is dsys.linearization and (
                law.through_scheme or theta_of(dsys) == 0):
            out.append("linear")
    out.append("step")
    return tuple(out)


def methods_for(dsys: DiscreteSystem, controller) -> tuple[str, ...]:
    """The methods ``simulate`` can use for this scheme and controller, fastest first; the last
    is always "step", the honest loop.

    "compiled" needs a gain law and a scheme explicit in a chart (Euler; the lifted forward
    scheme) not using a base-point feedback; "linear" needs an FL scheme and the linear law on
    its own linearization, applied through its feedback (or θ = 0). Both run generated C: where
    it cannot be generated, compiled or loaded, ``simulate`` warns
    (:class:`~fldisc.errors.CompilationWarning`, saying why) and runs "step".

    Parameters
    ----------
    dsys : DiscreteSystem
    controller : FeedbackLaw, LinearLaw, TrackingLaw or callable

    Returns
    -------
    tuple of str

    Raises
    ------
    InvalidInputError
        When the controller does not fit the scheme (see :func:`~fldisc.simulation.laws.resolve`).

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation import methods_for
    >>> ex = fd.examples.paper_example()
    >>> methods_for(ex.scheme("lifted forward"), ex.controller)
    ('compiled', 'linear', 'step')
    >>> methods_for(ex.scheme("lifted midpoint"), fd.LinearLaw(ex.controller.K))
    ('linear', 'step')
    >>> methods_for(ex.scheme("lifted midpoint"), ex.controller)
    ('step',)
    """
    return applicable(dsys, resolve(dsys, controller, "methods_for"))


def simulate(dsys: DiscreteSystem, x0, controller, h=None, T=None, *, method: str = "auto",
             on_failure: str = "raise", bound_factor: float = DIVERGENCE_FACTOR, params=None,
             keep="all") -> Trajectory:
    """Run the closed loop ξ_{k+1} = step(ξ_k, μ_k), k = 0..K−1, K = T/h.

    Parameters
    ----------
    dsys : DiscreteSystem
        The scheme (an Euler scheme, an FL scheme, any induced scheme).
    x0 : array-like, (n,) or (N, n)
        One initial state or a batch.
    controller : FeedbackLaw, LinearLaw or callable ξ ↦ μ
        See :mod:`fldisc.simulation.laws`.
    h : float, optional
        The step (default: the scheme's numeric step).
    T : float
        The horizon, a multiple of h (required).
    method : {"auto", "compiled", "linear", "step"}
        "auto" takes "compiled" for one trajectory and "linear" for a batch when they apply,
        then the other, then "step".
    on_failure : {"raise", "return"}
        Raise the failure (default), or return the trajectory with its ``failures``.
    bound_factor : float
        A state with ‖ξ_k‖∞ > bound_factor·max(1, ‖ξ_0‖∞) counts as diverged.
    params : mapping, optional
        Values of the system's parameters (default: the law's own, if it has them).
    keep : "all", "final" or int
        Which states to keep: all, the initial and final ones, or every s-th (and the last);
        a batch of 10 000 × 1000 steps keeps 400 MB with "all", 800 kB with "final".

    Returns
    -------
    Trajectory
        ``x`` of shape (L, n) or (N, L, n), ``u`` of shape (L − 1, m) or (N, L − 1, m).

    Raises
    ------
    StepSizeError
        h missing for a symbolic scheme, or not a positive finite number.
    HorizonError
        T missing, not positive and finite, or not a multiple of h.
    DimensionError, NonFiniteError
        x0 not of shape (n,) or (N, n), or not finite.
    ParameterError
        Missing or bad parameter values, or ``params`` differing from the law's own.
    InvalidInputError
        A bad ``dsys``, ``method``, ``on_failure``, ``bound_factor`` or ``keep``, a controller
        that does not fit the scheme, or a ``method`` that does not apply (the message lists
        those that do).
    SingularPointError, DomainError
        x0 on the singular set of Φ, or outside its domain.
    NotEvaluableError
        A function of the scheme, the linearization or the law has no numeric value (DiracDelta
        from differentiating sign); the message names it.
    DivergenceError, LeftDomainError
        The loop failed (with ``on_failure="raise"``); ``.partial`` holds the trajectory so far.

    Warns
    -----
    StabilityWarning
        When h exceeds the largest stable step of the closed loop in z with the law's gain (an FL
        scheme under its own linear law).
    CompilationWarning
        When the generated C is not available (the message says why): "step" runs instead.

    See Also
    --------
    fldisc.reference_trajectory : The reference solution of the closed loop.
    fldisc.global_error : The error of a trajectory against a reference.
    fldisc.simulation.digital_loop : The sampled-data loop: the scheme's controller on the plant.
    fldisc.LinearLaw : The linear law v = Kz applied through a scheme's feedback.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> scheme = fd.fl_discretization(ex.extended, ex.linearization, fd.forward_euler_map(), ex.h)
    >>> traj = fd.simulate(scheme, ex.x0, ex.controller, T=ex.T)
    >>> traj.x.shape, bool(abs(traj.x[-1]).max() < 1e-2)
    ((1001, 5), True)

    A batch of three initial states, keeping only the initial and final ones; every method
    gives the same trajectory as the honest loop:

    >>> import numpy as np
    >>> X0 = ex.x0 + 0.01 * np.arange(3)[:, None]
    >>> batch = fd.simulate(scheme, X0, ex.controller, T=1.0, keep="final")
    >>> batch.x.shape, batch.t.tolist()
    ((3, 2, 5), [0.0, 1.0])
    >>> honest = fd.simulate(scheme, X0[2], ex.controller, T=1.0, method="step")
    >>> bool(np.allclose(batch.x[2, -1], honest.x[-1], rtol=0, atol=1e-12))
    True
    """
    if not isinstance(dsys, DiscreteSystem):
        raise InvalidInputError(f"simulate: dsys must be a DiscreteSystem, got {type(dsys).__name__}")
    try:
        return _simulate(dsys, x0, controller, h, T, method, on_failure, bound_factor, params, keep)
    except NotEvaluableError as exc:
        raise NotEvaluableError(f"simulate: {dsys.name}: {exc}") from None


def _simulate(dsys, x0, controller, h, T, method, on_failure, bound_factor, params, keep) -> Trajectory:
    run_options("simulate", method, METHODS, on_failure, bound_factor)
    hv, K, t = step_and_horizon(dsys, h, T)
    X0 = initial(x0, dsys.n)
    single = X0.ndim == 1
    X0 = np.atleast_2d(X0)
    law = resolve(dsys, controller)
    if law.tracking is not None:
        law = replace(law, offsets=law.tracking.offsets(law.lin, t[:-1], dsys, hv))
    pv = loop_params(dsys.system, law, params, "simulate")
    lin = law.lin if law.lin is not None else getattr(dsys, "linearization", None)
    signs = check_initial(dsys.system, lin, X0, pv, "simulate")
    available = applicable(dsys, law)
    if method == "auto":
        prefer = ("compiled", "linear") if single else ("linear", "compiled")
        method = next(m for m in prefer + ("step",) if m in available)
    elif method not in available:
        raise InvalidInputError(f"simulate: method {method!r} does not apply to {dsys.name} with "
                                f"{controller!r}; available: {available}")
    if "linear" in available:  # the loop is z_{k+1} = (A_h + B_hK)z_k (+ B_hc_k)
        unstable = dsys._memoized(("stability", hv, law.K.tobytes()), lambda: stability_message(dsys, law.K, hv))
        if unstable is not None:
            warnings.warn(f"simulate: {dsys.name}: {unstable}", StabilityWarning, stacklevel=3)
    bound = bound_factor * np.maximum(1.0, np.max(np.abs(X0), axis=1))
    ctx = Ctx(dsys, law, lin, hv, K, t, pv, signs, bound, stride_of(keep, K))
    if method != "step":
        try:
            X, U, failures = run_c(ctx, X0, method)
        except CompilationError as exc:
            warnings.warn(f"simulate: the compiled loop of {dsys.name} is not available, so the Python "
                          f"loop runs instead: {exc}", CompilationWarning, stacklevel=3)
            method = "step"
    if method == "step":
        X, U, failures = run_step(ctx, X0)
    return _trajectory(ctx, X, U, failures, single, method, on_failure)


def _trajectory(ctx: Ctx, X, U, failures, single, method, on_failure) -> Trajectory:
    failures = sorted(failures, key=lambda f: (f.k, -1 if f.row is None else f.row))
    steps = kept_steps(ctx.K, ctx.stride)
    t = ctx.t[steps]
    for f in failures:  # NaN after the last good state of a failed row
        r = 0 if f.row is None else f.row
        X[r, steps > f.last_good] = np.nan
        U[r, steps[:-1] >= max(f.last_good, 0)] = np.nan
    label = f"{ctx.name}, h = {ctx.h:g}"
    if single:
        keep = int(np.sum(steps <= failures[0].last_good)) if failures else len(steps)
        traj = Trajectory(t[:keep], X[0, :keep], U[0, :max(keep - 1, 0)], ctx.h, label, method,
                          tuple(failures), ctx.pv, ctx.stride)
    else:
        traj = Trajectory(t, X, U, ctx.h, label, method, tuple(failures), ctx.pv, ctx.stride)
    if failures and on_failure == "raise":
        err = failures[0].error()
        err.partial = traj
        raise err
    return traj


__all__ = ["DIVERGENCE_FACTOR", "METHODS", "STATUS", "simulate", "methods_for"]
