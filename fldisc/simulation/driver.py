"""The one loop driver behind :func:`~fldisc.simulate` and :func:`~fldisc.simulation.digital_loop`.

Both loops open the same way (:func:`open_run`: the options, the grid, the initial states, the
law and its parameters, the signs of the singular-set factors at ξ_0, the divergence bounds),
run the same way — every row in generated C (:func:`run_compiled`, the batch split over the
machine's cores), then, for each row that C stopped, :func:`resume_row`: a bad state is named
by the Python check (:func:`state_check`), a step C cannot take is taken by the loop's Python
step, and C takes over again — and end the same way (:func:`finish`: the trajectory, its
failures, raised or returned). The slow path of both is called ``"step"``: every step in
Python (:func:`run_python`).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from .._singular import SINGULAR_TOL
from .cabi import BAD_STATE, Status
from .inputs import check_initial, initial, kept_steps, run_options, step_and_horizon, stride_of
from .laws import Law, loop_params, resolve
from .trajectory import Trajectory, divergence_failure, domain_failure

#: A state with ‖ξ_k‖∞ > DIVERGENCE_FACTOR · max(1, ‖ξ_0‖∞) counts as diverged.
DIVERGENCE_FACTOR = 1e6
#: A batch of at least this many rows per worker is split over the machine's cores (the C loops
#: release the GIL; rows are independent, so the result does not depend on the split).
ROWS_PER_WORKER = 512


@dataclass
class LoopContext:
    """What every step of a run needs: the scheme, the law, the linearization whose singular
    set is watched, the grid, the parameter values, the signs of the factors at each row's ξ_0,
    the divergence bounds and the storage stride; ``label`` names the loop in messages."""

    dsys: object
    law: Law
    lin: object
    h: float
    K: int
    t: np.ndarray
    pv: tuple
    signs: np.ndarray
    bound: np.ndarray
    stride: int
    label: str = ""

    @property
    def name(self) -> str:
        """The loop's name in messages (the scheme's, unless a label is given)."""
        return self.label or self.dsys.name

    def row(self, r):
        """The row index a failure reports (None for a single trajectory)."""
        return None if len(self.bound) == 1 else int(r)

    def arrays(self, N):
        """(X, U) of N rows, filled with NaN: (N, L, n) and (N, L − 1, m)."""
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


def open_run(owner, dsys, x0, controller, h, T, method, methods, on_failure, bound_factor, params, keep):
    """The checked opening of a loop: (context, initial states (N, n), single?).

    Checks the options, the grid, the initial states (finite, in the declared domain, regular),
    resolves the controller (with its tracking offsets) and its parameter values.
    """
    run_options(owner, method, methods, on_failure, bound_factor)
    hv, K, t = step_and_horizon(dsys, h, T, owner)
    X0 = initial(x0, dsys.n, owner)
    single = X0.ndim == 1
    X0 = np.atleast_2d(X0)
    law = resolve(dsys, controller, owner)
    if law.tracking is not None:
        law = replace(law, offsets=law.tracking.offsets(law.lin, t[:-1], dsys, hv))
    pv = loop_params(dsys.system, law, params, owner)
    lin = law.lin if law.lin is not None else getattr(dsys, "linearization", None)
    signs = check_initial(dsys.system, lin, X0, pv, owner)
    bound = bound_factor * np.maximum(1.0, np.max(np.abs(X0), axis=1))
    ctx = LoopContext(dsys, law, lin, hv, K, t, pv, signs, bound, stride_of(keep, K))
    return ctx, X0, single


def state_check(ctx: LoopContext, k: int, xi, r: int):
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


def run_python(ctx: LoopContext, X0, step):
    """Every row in Python: ``step(ctx, k, ξ_k, r)`` → (ξ_{k+1} or None, μ_k or None, Failure or
    None). Returns (X, U, failures)."""
    X, U = ctx.arrays(len(X0))
    failures = []
    for r in range(len(X0)):
        fail = python_from(ctx, step, X0[r].copy(), 0, X[r], U[r], r)
        if fail is not None:
            failures.append(fail)
    return X, U, failures


def python_from(ctx, step, xi, k0, X, U, r, until=None):
    """Row r from step k0 in Python, to the end or (with ``until``) to step ``until``; returns a
    Failure or None, and leaves the last state in ``xi``."""
    if k0 == 0:
        ctx.store(X, U, 0, x=xi)
    for k in range(k0, ctx.K if until is None else until):
        xn, mu, fail = step(ctx, k, xi.copy(), r)
        if mu is not None:
            ctx.store(X, U, k, u=mu)
        if fail is not None:
            return fail
        ctx.store(X, U, k + 1, x=xn)
        xi[:] = xn
    return None


def run_compiled(ctx: LoopContext, kernel, kind: str, fields: dict, X0, step, *, zc=None, phi=None,
                 fallback: bool = True):
    """Every row in C (the loop ``kind`` of ``kernel``, a batch split over the cores), then
    :func:`resume_row` for each row C stopped. ``fields`` are the loop's arguments shared by
    all rows (see :class:`~fldisc.simulation.cabi.LoopArgs`); ``zc`` the z_0 of each row and
    ``phi`` (x ↦ Φ(x)) for a loop that carries z. Returns (X, U, failures)."""
    N = len(X0)
    X, U = ctx.arrays(N)
    XC = np.array(X0, dtype=float, order="C")
    fields = dict(fields, stol=SINGULAR_TOL)

    def rows(a, b, k0=0):
        return kernel.arguments(kind, xc=XC[a:b], x_out=X[a:b], u_out=U[a:b], k0=k0, signs=ctx.signs[a:b],
                                bounds=ctx.bound[a:b], zc=None if zc is None else zc[a:b], **fields)

    status, kend = _run_rows(kernel, rows, N)

    def resume(r, k0):
        if zc is not None:
            zc[r] = phi(XC[r])
        args = rows(r, r + 1, k0)
        kernel.run(args)
        return int(args.arrays["kend"][0]), Status(int(args.arrays["status"][0]))

    failures = []
    for r in np.flatnonzero(status):
        fail = resume_row(ctx, step, lambda k0, r=r: resume(r, k0), XC[r], int(kend[r]), Status(int(status[r])),
                          X[r], U[r], r, fallback)
        if fail is not None:
            failures.append(fail)
    return X, U, failures


def _run_rows(kernel, rows, N):
    """Every row in C, split into one chunk per worker thread for a large batch; returns the
    status and the step reached of each row."""
    workers = max(1, min(os.cpu_count() or 1, N // ROWS_PER_WORKER))
    if workers == 1:
        args = rows(0, N)
        kernel.run(args)
        return args.arrays["status"], args.arrays["kend"]
    cuts = np.linspace(0, N, workers + 1).astype(int)
    chunks = [rows(a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(kernel.run, chunks))
    return (np.concatenate([c.arrays["status"] for c in chunks]),
            np.concatenate([c.arrays["kend"] for c in chunks]))


def resume_row(ctx, step, resume, xc, k, status, X, U, r, fallback=True):
    """Row r after C stopped at step k with ``status``: a bad state (diverged, a factor) is named
    by :func:`state_check` (and, if the check accepts it, C goes on); a step C could not take
    is taken by ``step`` in Python (a failure of the controller without ``fallback``), then C
    goes on from the next step (``resume(k0)`` → (k, status)). Returns a Failure or None."""
    while status != Status.DONE:
        if status in BAD_STATE:
            fail = state_check(ctx, k, xc, r)
            if fail is not None:
                return fail
            ctx.store(X, U, k, x=xc)
        elif not fallback:
            return domain_failure(ctx.name, k, ctx.t[k], xc, ctx.row(r),
                                  f"the controller has no value at ξ_k: {status.meaning} "
                                  f"(from ξ_k, in C; fallback=False)", k)
        else:
            fail = python_from(ctx, step, xc, k, X, U, r, until=k + 1)
            if fail is not None:
                return fail
            k += 1
        if k >= ctx.K:
            return None
        k, status = resume(k)
    return None


def finish(ctx: LoopContext, X, U, failures, single, method, on_failure) -> Trajectory:
    """The trajectory of a run (NaN after each failed row's last good state), or its first
    failure raised (``on_failure="raise"``) with the trajectory as ``.partial``."""
    failures = sorted(failures, key=lambda f: (f.k, -1 if f.row is None else f.row))
    steps = kept_steps(ctx.K, ctx.stride)
    t = ctx.t[steps]
    for f in failures:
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


__all__ = ["DIVERGENCE_FACTOR", "ROWS_PER_WORKER", "LoopContext", "finish", "open_run", "python_from",
           "resume_row", "run_compiled", "run_python", "state_check"]
