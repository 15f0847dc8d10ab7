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
why, and runs ``"step"``: the fast path never fails a call the honest loop can do. The
opening, the "C, then Python where C stops" logic and the ending belong to the loop driver
(:mod:`fldisc.simulation.driver`), which :func:`~fldisc.simulation.digital_loop` shares; a
large batch runs on all cores (one C call per core, the C loops release the GIL).

**Failures** are detected, not plotted: a state that is not finite or exceeds
``bound_factor``·max(1, ‖ξ_0‖∞) in max-norm (:class:`~fldisc.errors.DivergenceError`), a state
where a factor of the singular set changes sign or vanishes, or a step with no solution in the
domain (:class:`~fldisc.errors.LeftDomainError`). The exception names the time, the step and
the state, and carries the trajectory up to the last good state as ``.partial``; with
``on_failure="return"`` the trajectory is returned with its ``failures`` instead.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._frozen import memoized
from ..errors import (CompilationError, CompilationWarning, ConvergenceError, DimensionError, DomainError,
                      InvalidInputError, NotEvaluableError, SingularPointError, StabilityWarning)
from ..schemes import DiscreteSystem, FLScheme
from .driver import DIVERGENCE_FACTOR, LoopContext, finish, open_run, run_compiled, run_python, state_check
from .inputs import initial
from .kernel import Kernel, chart_kind, param_array, remembered_build
from .laws import Law, resolve, theta_of, uses_scheme_feedback
from .stability import stability_message
from .trajectory import Trajectory, domain_failure

METHODS = ("auto", "compiled", "linear", "step")


# --- the honest loop ---------------------------------------------------------------------------

def law_input(ctx: LoopContext, z: np.ndarray, k: int) -> np.ndarray:
    """v_k = Kz_k (+ c_k for a tracking law)."""
    v = ctx.law.K @ z
    return v if ctx.law.offsets is None else v + ctx.law.offsets[k]


def honest_control(ctx: LoopContext, xi: np.ndarray, r: int, k: int):
    """(μ_k, base point or None) from the controller itself (for the scheme's own feedback, its
    base point in the component of the regular set that contains ξ_0 of row r)."""
    law, dsys = ctx.law, ctx.dsys
    if law.kind == "callable":
        mu = np.asarray(law.fn(xi), dtype=float).reshape(-1)
        if mu.shape != (dsys.m,):
            raise DimensionError(f"simulate: the controller returned shape {mu.shape}, expected ({dsys.m},)")
        return mu, None
    num = ctx.num
    num.check_regular(xi)
    if not uses_scheme_feedback(dsys, law):
        if law.offsets is None:
            return num.gain_law(xi, law.kv), None
        return num.feedback(xi, law_input(ctx, num.phi(xi), k)), None
    z = num.phi(xi)
    v = law_input(ctx, z, k)
    y = preimage_in_component(ctx, ctx.step_num.base_z(z, v), xi, r)
    num.check_regular(y)
    return num.feedback(y, v), y


def preimage_in_component(ctx: LoopContext, z, near, r) -> np.ndarray:
    """Φ⁻¹(z) in the component of the regular set that contains ξ_0 of row r: Newton from
    ``near`` (for small steps, the branch continued from it); else the closed-form branch (where
    there is a cheap one) that lands in that component nearest to ``near``, polished by Newton;
    else Newton damped and kept inside the component. ConvergenceError when none is found."""
    num = ctx.num
    inside = lambda y: _same_component(ctx, y[None, :], r)  # noqa: E731
    try:
        y = num.inverse(z, near)
        if inside(y):
            return y
    except (ConvergenceError, SingularPointError):
        pass
    cands = [c for c in num.branch_candidates(z) if np.all(np.isfinite(c)) and inside(c)]
    for c in sorted(cands, key=lambda c: float(np.max(np.abs(c - near)))):
        try:
            return num.inverse(z, c, admissible=inside)
        except (ConvergenceError, SingularPointError):
            continue
    return num.inverse(z, near, admissible=inside)


def _same_component(ctx: LoopContext, pts: np.ndarray, r: int) -> bool:
    if ctx.num is None or not ctx.signs.shape[1]:
        return True
    with np.errstate(all="ignore"):
        S = ctx.num.factors(pts)[:, :ctx.signs.shape[1]]
    return bool(np.all(S * ctx.signs[r][None, :] > 0))


def _implicit_step(ctx: LoopContext, xi, mu, base, r, k):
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
                Ah, Bh = dsys.linear_matrices(ctx.h)
                z = ctx.num.phi(xi)
                pred = preimage_in_component(ctx, Ah @ z + Bh @ law_input(ctx, z, k), xi, r)
                start = np.concatenate([pred] + [xi if base is None else base] * (parts - 1))
            w = ctx.step_num.solve(xi, mu, start, admissible)
        except (ConvergenceError, SingularPointError, DomainError) as exc:
            last = exc
            continue
        if good(w):
            return w[:n]
        last = ConvergenceError("every root found lies in another component of the regular set than ξ_0")
    raise last


def honest_step(ctx: LoopContext, k: int, xi: np.ndarray, r: int):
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
            xn = ctx.step_num.step(xi, mu) if dsys.is_explicit else _implicit_step(ctx, xi, mu, base, r, k)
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


def kernel_for(dsys, lin) -> Kernel:
    """The C kernel of (dsys, lin), built once and remembered on the scheme (CompilationError
    when it cannot be built, see :func:`~fldisc.simulation.kernel.remembered_build`)."""
    return remembered_build(dsys, ("kernel", lin), lambda: Kernel(dsys, lin))


def _loop_fields(ctx: LoopContext, kind: str) -> dict:
    """The arguments of the C loop ``kind`` that every row shares."""
    law = ctx.law
    fields = dict(steps=ctx.K, every=ctx.stride, h=ctx.h, gain=_c_array(law.K),
                  offsets=None if law.offsets is None else _c_array(law.offsets), params=param_array(ctx.values))
    if kind == "linear":
        dsys = ctx.dsys
        lin = dsys.linearization
        Ah, Bh = dsys.linear_matrices(ctx.h)
        th = theta_of(dsys)
        P = np.linalg.inv(np.eye(dsys.n) - th * ctx.h * np.array(lin.A, float))
        PB = th * ctx.h * (P @ np.array(lin.B, float))
        fields.update(closed=_c_array(Ah + Bh @ law.K), ah=_c_array(Ah), bh=_c_array(Bh), base_p=_c_array(P),
                      base_pb=_c_array(PB), with_base=th != 0)
    return fields


def _c_array(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def run_c(ctx: LoopContext, X0, kind: str):
    """The "compiled" or "linear" method: every row in C, the steps C cannot take in Python."""
    lin = ctx.lin if kind == "compiled" else ctx.dsys.linearization
    kernel = kernel_for(ctx.dsys, lin)
    fields = _loop_fields(ctx, kind)
    if kind == "compiled":
        return run_compiled(ctx, kernel, kind, fields, X0, honest_step)
    return run_compiled(ctx, kernel, kind, fields, X0, honest_step, zc=ctx.num.phi_batch(X0), phi=ctx.num.phi)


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
    num = lin.numeric(params)
    num.check_regular(near)
    try:
        return num.inverse_along(num.phi(near), z0, near, pieces)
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
    >>> scheme = fd.fl_discretization(ex.linearization, fd.forward_euler_map(), ex.h)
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
    ctx, X0, single = open_run("simulate", dsys, x0, controller, h, T, method, METHODS, on_failure, bound_factor,
                               params, keep)
    law = ctx.law
    available = applicable(dsys, law)
    if method == "auto":
        prefer = ("compiled", "linear") if single else ("linear", "compiled")
        method = next(m for m in prefer + ("step",) if m in available)
    elif method not in available:
        raise InvalidInputError(f"simulate: method {method!r} does not apply to {dsys.name} with "
                                f"{controller!r}; available: {available}")
    if "linear" in available:  # the loop is z_{k+1} = (A_h + B_hK)z_k (+ B_hc_k)
        unstable = memoized(dsys, ("stability", ctx.h, law.K.tobytes()),
                                  lambda: stability_message(dsys, law.K, ctx.h))
        if unstable is not None:
            warnings.warn(f"simulate: {dsys.name}: {unstable}", StabilityWarning, stacklevel=3)
    if method != "step":
        try:
            X, U, failures = run_c(ctx, X0, method)
        except CompilationError as exc:
            warnings.warn(f"simulate: the compiled loop of {dsys.name} is not available, so the Python "
                          f"loop runs instead: {exc}", CompilationWarning, stacklevel=3)
            method = "step"
    if method == "step":
        X, U, failures = run_python(ctx, X0, honest_step)
    return finish(ctx, X, U, failures, single, method, on_failure)


__all__ = ["DIVERGENCE_FACTOR", "METHODS", "simulate", "methods_for"]
