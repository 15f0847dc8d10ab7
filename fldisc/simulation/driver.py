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
    set is watched, the grid, the signs of the factors at each row's ξ_0, the divergence bounds
    and the storage stride; the numeric sides of the scheme (``step_num``, bound to the
    parameter values and the step) and of the linearization (``num``, or None); ``label``
    names the loop in messages.

    Parameters
    ----------
    dsys : DiscreteSystem
    law : Law
    lin : Linearization or None
    h : float
    K : int
        The number of steps.
    t : numpy.ndarray, (K + 1,)
        The grid.
    signs : numpy.ndarray, (N, f)
        The signs of the singular-set factors at each row's ξ_0.
    bound : numpy.ndarray, (N,)
        The divergence bound of each row.
    stride : int
        The storage stride.
    step_num : SchemeNumeric
    num : LinearizationNumeric, optional
    label : str, optional

    Attributes
    ----------
    dsys, law, lin, h, K, t, signs, bound, stride, step_num, num, label
        As given.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.driver import open_run
    >>> ex = fd.examples.paper_example()
    >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
    ...                            "auto", ("auto",), "raise", 1e6, None, "all")
    >>> ctx.K, ctx.values, ctx.name, single
    (10, ParameterValues(), 'Euler scheme of Example 1 extended by one integrator on u2', True)
    """

    dsys: object
    law: Law
    lin: object
    h: float
    K: int
    t: np.ndarray
    signs: np.ndarray
    bound: np.ndarray
    stride: int
    step_num: object
    num: object = None
    label: str = ""

    @property
    def values(self):
        """The parameter values (a named tuple in the order of the system's parameters)."""
        return self.step_num.values

    @property
    def name(self) -> str:
        """The loop's name in messages (the scheme's, unless a label is given)."""
        return self.label or self.dsys.name

    def row(self, r):
        """The row index a failure reports (None for a single trajectory).

        Parameters
        ----------
        r : int

        Returns
        -------
        int or None

        Examples
        --------
        >>> import fldisc as fd
        >>> from fldisc.simulation.driver import open_run
        >>> ex = fd.examples.paper_example()
        >>> ctx = open_run("demo", ex.scheme("euler"), [ex.x0, ex.x0], ex.controller, None, 0.1,
        ...                "auto", ("auto",), "raise", 1e6, None, "all")[0]
        >>> ctx.row(1)
        1
        """
        return None if len(self.bound) == 1 else int(r)

    def arrays(self, N):
        """(X, U) of N rows, filled with NaN: (N, L, n) and (N, L − 1, m).

        Parameters
        ----------
        N : int

        Returns
        -------
        X, U : numpy.ndarray

        Examples
        --------
        >>> import fldisc as fd
        >>> from fldisc.simulation.driver import open_run
        >>> ex = fd.examples.paper_example()
        >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
        ...                            "auto", ("auto",), "raise", 1e6, None, "all")
        >>> [a.shape for a in ctx.arrays(3)]
        [(3, 11, 5), (3, 10, 2)]
        """
        L = len(kept_steps(self.K, self.stride))
        return np.full((N, L, self.dsys.n), np.nan), np.full((N, L - 1, self.dsys.m), np.nan)

    def store(self, X, U, k, x=None, u=None):
        """Store x_k and/or u_k of one row (X: (L, n), U: (L−1, m)) where the stride keeps them.

        Parameters
        ----------
        X, U : numpy.ndarray
            One row's kept states and controls.
        k : int
            The step.
        x, u : numpy.ndarray, optional
            ξ_k and μ_k.

        Examples
        --------
        >>> import fldisc as fd
        >>> from fldisc.simulation.driver import open_run
        >>> ex = fd.examples.paper_example()
        >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
        ...                            "auto", ("auto",), "raise", 1e6, None, "all")
        >>> X, U = ctx.arrays(1)
        >>> ctx.store(X[0], U[0], 10, x=ex.x0)
        >>> X[0, -1].tolist() == ex.x0.tolist()
        True
        """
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
    resolves the controller (with its tracking offsets) and its parameter values, and binds the
    numeric sides of the scheme and the linearization to them.

    Parameters
    ----------
    owner : str
        The loop's name in messages ("simulate", "digital_loop").
    dsys : DiscreteSystem
    x0, controller, h, T, method, on_failure, bound_factor, params, keep
        As for :func:`~fldisc.simulation.simulate`.
    methods : tuple of str
        The loop's methods.

    Returns
    -------
    ctx : LoopContext
    X0 : numpy.ndarray, (N, n)
    single : bool
        Whether x0 was one state.

    Raises
    ------
    InvalidInputError, StepSizeError, HorizonError, DimensionError, NonFiniteError, ParameterError
        Bad input, naming the value.
    SingularPointError, DomainError
        An initial state on the singular set or outside the domain.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.driver import open_run
    >>> ex = fd.examples.paper_example()
    >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
    ...                            "auto", ("auto",), "raise", 1e6, None, "all")
    >>> X0.shape, ctx.t[-1]
    ((1, 5), np.float64(0.1))
    """
    run_options(owner, method, methods, on_failure, bound_factor)
    hv, K, t = step_and_horizon(dsys, h, T, owner)
    X0 = initial(x0, dsys.n, owner)
    single = X0.ndim == 1
    X0 = np.atleast_2d(X0)
    law = resolve(dsys, controller, owner)
    if law.tracking is not None:
        law = replace(law, offsets=law.tracking.offsets(law.lin, t[:-1], dsys, hv))
    values = dict(zip(dsys.system.params, loop_params(dsys.system, law, params, owner)))
    lin = law.lin if law.lin is not None else getattr(dsys, "linearization", None)
    step_num = dsys.numeric(values, hv)
    signs = check_initial(dsys.system, lin, X0, step_num.values, owner)
    bound = bound_factor * np.maximum(1.0, np.max(np.abs(X0), axis=1))
    ctx = LoopContext(dsys, law, lin, hv, K, t, signs, bound, stride_of(keep, K), step_num,
                      None if lin is None else lin.numeric(values))
    return ctx, X0, single


def state_check(ctx: LoopContext, k: int, xi, r: int):
    """Divergence, declared-domain and singular-set check of the state ξ_k of row r.

    Parameters
    ----------
    ctx : LoopContext
    k : int
    xi : array-like, (n,)
    r : int

    Returns
    -------
    Failure or None

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.driver import open_run
    >>> ex = fd.examples.paper_example()
    >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
    ...                            "auto", ("auto",), "raise", 1e6, None, "all")
    >>> state_check(ctx, 1, ex.x0, 0) is None
    True
    >>> state_check(ctx, 1, 1e7 * ex.x0, 0).kind
    'diverged'
    """
    xi = np.asarray(xi, dtype=float)
    if not np.all(np.isfinite(xi)) or np.max(np.abs(xi)) > ctx.bound[r]:
        return divergence_failure(ctx.name, k, ctx.t[k], xi, ctx.bound[r], ctx.row(r))
    left = ctx.dsys.system.domain_message(xi, ctx.values)
    if left is not None:
        return domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row(r),
                              f"the state left the declared domain of {ctx.dsys.system.name}: {left}", k - 1)
    if ctx.num is not None and ctx.signs.shape[1]:
        with np.errstate(all="ignore"):
            S = ctx.num.factors(xi[None, :])[0]
        tol = SINGULAR_TOL * (1.0 + float(np.max(np.abs(xi))))
        for j, f in enumerate(ctx.lin.singular_set):
            if not S[j] * ctx.signs[r, j] > tol:
                what = "vanishes" if abs(S[j]) <= tol else "changed sign"
                return domain_failure(ctx.name, k, ctx.t[k], xi, ctx.row(r),
                                      f"the factor {f} of the singular set {what} (= {S[j]:.3g})", k - 1)
    return None


def run_python(ctx: LoopContext, X0, step):
    """Every row in Python.

    Parameters
    ----------
    ctx : LoopContext
    X0 : numpy.ndarray, (N, n)
    step : callable
        ``step(ctx, k, ξ_k, r)`` → (ξ_{k+1} or None, μ_k or None, Failure or None).

    Returns
    -------
    X, U : numpy.ndarray
    failures : list of Failure

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.driver import open_run
    >>> ex = fd.examples.paper_example()
    >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
    ...                            "auto", ("auto",), "raise", 1e6, None, "all")
    >>> from fldisc.simulation.loops import honest_step
    >>> X, U, failures = run_python(ctx, X0, honest_step)
    >>> X.shape, failures
    ((1, 11, 5), [])
    """
    X, U = ctx.arrays(len(X0))
    failures = []
    for r in range(len(X0)):
        fail = python_from(ctx, step, X0[r].copy(), 0, X[r], U[r], r)
        if fail is not None:
            failures.append(fail)
    return X, U, failures


def python_from(ctx, step, xi, k0, X, U, r, until=None):
    """Row r from step k0 in Python, to the end or (with ``until``) to step ``until``.

    Parameters
    ----------
    ctx : LoopContext
    step : callable
        As for :func:`run_python`.
    xi : numpy.ndarray, (n,)
        ξ_k0; on return the last state reached.
    k0 : int
    X, U : numpy.ndarray
        The row's kept states and controls.
    r : int
    until : int, optional

    Returns
    -------
    Failure or None

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.driver import open_run
    >>> ex = fd.examples.paper_example()
    >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
    ...                            "auto", ("auto",), "raise", 1e6, None, "all")
    >>> from fldisc.simulation.loops import honest_step
    >>> X, U = ctx.arrays(1)
    >>> xi = ex.x0.copy()
    >>> python_from(ctx, honest_step, xi, 0, X[0], U[0], 0, until=3), bool((xi == X[0, 3]).all())
    (None, True)
    """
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
    :func:`resume_row` for each row C stopped.

    Parameters
    ----------
    ctx : LoopContext
    kernel : LoopLibrary
    kind : str
        A loop of ``kernel``.
    fields : dict
        The loop's arguments shared by all rows (see :class:`~fldisc.simulation.cabi.LoopArgs`).
    X0 : numpy.ndarray, (N, n)
    step : callable
        The loop's Python step (as for :func:`run_python`).
    zc : numpy.ndarray, (N, n), optional
        z_0 of each row, for a loop that carries z.
    phi : callable, optional
        x ↦ Φ(x), with ``zc``.
    fallback : bool, optional
        Whether steps C cannot take are taken in Python (default True).

    Returns
    -------
    X, U : numpy.ndarray
    failures : list of Failure

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.driver import open_run
    >>> from fldisc.simulation.loops import honest_step, kernel_for
    >>> ex = fd.examples.paper_example()
    >>> scheme = ex.scheme("lifted forward")
    >>> ctx, X0, _ = open_run("demo", scheme, ex.x0, ex.controller, None, 0.1, "auto", ("auto",),
    ...                       "raise", 1e6, None, "all")
    >>> fields = dict(steps=ctx.K, every=1, h=ctx.h, gain=ex.controller.K, params=np.zeros(1))
    >>> X, U, failures = run_compiled(ctx, kernel_for(scheme, ex.linearization), "compiled", fields,
    ...                               X0, honest_step)
    >>> bool(np.allclose(X[0], fd.simulate(scheme, ex.x0, ex.controller, T=0.1, method="step").x))
    True
    """
    N = len(X0)
    X, U = ctx.arrays(N)
    XC = np.array(X0, dtype=float, order="C")
    fields = dict(fields, stol=SINGULAR_TOL)

    def rows(a, b, k0=0):
        return kernel.arguments(kind, xc=XC[a:b], x_out=X[a:b], u_out=U[a:b], k0=k0, signs=ctx.signs[a:b],
                                bounds=ctx.bound[a:b], zc=None if zc is None else zc[a:b], **fields)

    status, kend, failed = _run_rows(kernel, rows, N)
    if not failed:
        return X, U, []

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
    status and the step reached of each row, and the number of rows that stopped early."""
    workers = max(1, min(os.cpu_count() or 1, N // ROWS_PER_WORKER))
    if workers == 1:
        args = rows(0, N)
        failed = kernel.run(args)
        return args.arrays["status"], args.arrays["kend"], failed
    cuts = np.linspace(0, N, workers + 1).astype(int)
    chunks = [rows(a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    with ThreadPoolExecutor(workers) as pool:
        failed = sum(pool.map(kernel.run, chunks))
    return (np.concatenate([c.arrays["status"] for c in chunks]),
            np.concatenate([c.arrays["kend"] for c in chunks]), failed)


def resume_row(ctx, step, resume, xc, k, status, X, U, r, fallback=True):
    """Row r after C stopped at step k with ``status``: a bad state (diverged, a factor) is named
    by :func:`state_check` (and, if the check accepts it, C goes on); a step C could not take
    is taken by ``step`` in Python (a failure of the controller without ``fallback``), then C
    goes on from the next step.

    Parameters
    ----------
    ctx : LoopContext
    step : callable
        The loop's Python step (as for :func:`run_python`).
    resume : callable
        ``resume(k0)`` runs the row in C from step k0 → (k, Status).
    xc : numpy.ndarray, (n,)
        The state C stopped at (or before); updated in place.
    k : int
    status : Status
    X, U : numpy.ndarray
        The row's kept states and controls.
    r : int
    fallback : bool, optional

    Returns
    -------
    Failure or None

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.driver import open_run
    >>> ex = fd.examples.paper_example()
    >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
    ...                            "auto", ("auto",), "raise", 1e6, None, "all")
    >>> from fldisc.simulation.cabi import Status
    >>> from fldisc.simulation.loops import honest_step
    >>> X, U = ctx.arrays(1)
    >>> resume_row(ctx, honest_step, None, 1e7 * ex.x0, 4, Status.DIVERGED, X[0], U[0], 0).kind
    'diverged'
    """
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
    failure raised (``on_failure="raise"``) with the trajectory as ``.partial``.

    Parameters
    ----------
    ctx : LoopContext
    X, U : numpy.ndarray
        (N, L, n) and (N, L − 1, m).
    failures : list of Failure
    single : bool
        Whether to return one trajectory (row 0).
    method : str
        The method's name on the trajectory.
    on_failure : {"raise", "return"}

    Returns
    -------
    Trajectory

    Raises
    ------
    DivergenceError, LeftDomainError
        The first failure, with ``on_failure="raise"``.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.driver import open_run
    >>> ex = fd.examples.paper_example()
    >>> ctx, X0, single = open_run("demo", ex.scheme("euler"), ex.x0, ex.controller, None, 0.1,
    ...                            "auto", ("auto",), "raise", 1e6, None, "all")
    >>> from fldisc.simulation.loops import honest_step
    >>> traj = finish(ctx, *run_python(ctx, X0, honest_step), True, "step", "raise")
    >>> traj.x.shape, traj.method
    ((11, 5), 'step')
    """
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
                          tuple(failures), tuple(ctx.values), ctx.stride)
    else:
        traj = Trajectory(t, X, U, ctx.h, label, method, tuple(failures), tuple(ctx.values), ctx.stride)
    if failures and on_failure == "raise":
        err = failures[0].error()
        err.partial = traj
        raise err
    return traj


__all__ = ["DIVERGENCE_FACTOR", "ROWS_PER_WORKER", "LoopContext", "finish", "open_run", "python_from",
           "resume_row", "run_compiled", "run_python", "state_check"]
