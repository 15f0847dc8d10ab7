"""Discrete designs in z on a feedback-linearizable scheme, and how far they carry on the plant.

An FL scheme is, in z = Φ(ξ) and with its discrete linearizing feedback, the linear system
z_{k+1} = A_h z_k + B_h v_k (:meth:`~fldisc.schemes.FLScheme.linear_matrices`). Every design of
linear discrete control then applies to it exactly. :func:`design_law` makes four of them:

- ``"emulation"``: the continuous law μ = α(ξ) + β(ξ)K_cΦ(ξ) evaluated at ξ_k (a
  :class:`~fldisc.linearization.FeedbackLaw`; it needs no model, and on every scheme it is the same
  controller);
- ``"poles"``: v_k = K_d z_k with the eigenvalues of A_h + B_hK_d at e^{λh}, λ the eigenvalues of
  A + BK_c (the continuous poles mapped by z = e^{sh}), placed chain by chain;
- ``"deadbeat"``: every eigenvalue of A_h + B_hK_d at 0, so that z_k = 0 after max r_j steps;
- ``"lqr"``: the discrete LQR gain of (A_h, B_h) with the weights hQ and hR (the sampled cost
  Σ h(zᵀQz + vᵀRv), whose limit for h → 0 is the continuous LQR problem of (A, B, Q, R)), from
  ``scipy.linalg.solve_discrete_are``.

The last three are :class:`~fldisc.simulation.LinearLaw` s, applied through the scheme's own
discrete feedback (at the base point for θ ≠ 0). :func:`largest_converging_step` and
:func:`basin` measure what they do on a loop (the model, or the digital loop on the plant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from ..errors import DimensionError, InvalidInputError, NonFiniteError
from ..schemes import FLScheme, step_value
from .laws import LinearLaw, gain_array
from .trajectory import Trajectory

DESIGNS = ("emulation", "poles", "deadbeat", "lqr")

#: A loop *converges* when it has no failure and ‖ξ_K‖∞ ≤ CONVERGED_TOL at the horizon.
CONVERGED_TOL = 1e-3


def _chains(lin):
    out, start = [], 0
    for j, r in enumerate(lin.relative_degrees):
        out.append((j, start, r))
        start += r
    return out


def chain_gain(Ah, Bh, degrees, char_polys) -> np.ndarray:
    """The gain K with which A_h + B_hK has a given characteristic polynomial on each chain.

    By Ackermann's formula per chain: K_j = −e_rᵀ C_j⁻¹ p_j(A_j), C_j = [b_j, A_jb_j, …,
    A_j^{r−1}b_j]. Repeated poles, which ``scipy.signal.place_poles`` cannot place, are fine.

    Parameters
    ----------
    Ah, Bh : array-like, (n, n) and (n, m)
        The discrete pair, block diagonal by chains (true for every θ-scheme of a Brunovsky pair).
    degrees : sequence of int
        The chain lengths r_j (summing to n), in the order of the coordinates.
    char_polys : sequence of array-like
        For each chain, the coefficients of its monic polynomial, highest power first.

    Returns
    -------
    numpy.ndarray
        K, shape (m, n), zero outside the chains.

    Raises
    ------
    DimensionError
        Shapes, chains and polynomials that do not fit together.
    InvalidInputError
        A pair that is not block diagonal by chains, or a polynomial that is not real and monic
        of the chain's degree.

    Examples
    --------
    >>> import numpy as np
    >>> Ah, Bh = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [0.1]])
    >>> K = chain_gain(Ah, Bh, [2], [[1.0, 0.0, 0.0]])          # both poles at 0: deadbeat
    >>> np.round(K, 9).tolist(), bool(np.allclose(np.linalg.matrix_power(Ah + Bh @ K, 2), 0))
    ([[-100.0, -20.0]], True)
    """
    Ah, Bh = np.asarray(Ah, float), np.asarray(Bh, float)
    n, m = Bh.shape
    degrees = [int(r) for r in degrees]
    if Ah.shape != (n, n) or sum(degrees) != n or len(degrees) != m or len(char_polys) != m:
        raise DimensionError(f"chain_gain: A_h {Ah.shape}, B_h {Bh.shape}, chains {degrees} and "
                             f"{len(char_polys)} polynomials do not fit")
    K = np.zeros((m, n))
    start = 0
    for j, r in enumerate(degrees):
        blk = slice(start, start + r)
        outside = np.ones(n, bool)
        outside[blk] = False
        if np.any(Ah[blk][:, outside]) or np.any(Ah[outside][:, blk]) or np.any(Bh[outside, j]) \
                or np.any(np.delete(Bh[blk], j, axis=1)):
            raise InvalidInputError(f"chain_gain: (A_h, B_h) is not block diagonal on chain {j + 1}")
        A, b = Ah[blk, blk], Bh[blk, j]
        p = np.real_if_close(np.asarray(char_polys[j], dtype=complex), tol=1e6)
        if np.iscomplexobj(p) or p.shape != (r + 1,) or p[0] != 1:
            raise InvalidInputError(f"chain_gain: chain {j + 1} needs a real monic polynomial of degree {r}, "
                                    f"got {np.asarray(char_polys[j]).tolist()}")
        C = np.column_stack([np.linalg.matrix_power(A, i) @ b for i in range(r)])
        pA = sum(c * np.linalg.matrix_power(A, r - i) for i, c in enumerate(p.real))
        e = np.zeros(r)
        e[-1] = 1.0
        K[j, blk] = -np.linalg.solve(C.T, e) @ pA
        start += r
    return K


def _scheme(scheme, owner) -> FLScheme:
    if not isinstance(scheme, FLScheme):
        raise InvalidInputError(f"{owner}: a discrete design in z needs an FL scheme (fl_discretization), whose "
                                f"linear form (A_h, B_h) it is made on; got {scheme!r}")
    return scheme


def discrete_gain(scheme: FLScheme, design: str, h, *, gain=None, Q=None, R=None) -> np.ndarray:
    """The gain K_d of a discrete design on the linear form (A_h, B_h) of an FL scheme.

    Parameters
    ----------
    scheme : FLScheme
        The model (``fl_discretization``); its ``linear_matrices(h)`` are the pair designed on.
    design : {"poles", "deadbeat", "lqr"}
        See the module docstring.
    h : float
        The step the design is made for.
    gain : array-like, (m, n), optional
        The continuous gain K_c whose poles "poles" maps by e^{λh} (required for "poles").
    Q, R : array-like, optional
        The weights of "lqr": Q (n×n) symmetric positive semidefinite, R (m×m) symmetric positive
        definite; the discrete cost is Σ h(zᵀQz + vᵀRv).

    Returns
    -------
    numpy.ndarray
        K_d, shape (m, n).

    Raises
    ------
    InvalidInputError
        Not an FL scheme, an unknown design, or a missing or unfit gain or weight.
    StepSizeError
        A step that is not a positive number.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> K = discrete_gain(ex.scheme("lifted forward"), "deadbeat", 0.1)
    >>> M = fd.simulation.closed_loop_matrix(ex.scheme("lifted forward"), K, 0.1)
    >>> bool(np.allclose(np.linalg.matrix_power(M, 3), 0, atol=1e-9))
    True
    """
    scheme = _scheme(scheme, "discrete_gain")
    hv = step_value(h, "discrete_gain")
    lin = scheme.linearization
    n, m = lin.system.n, lin.system.m
    Ah, Bh = scheme.linear_matrices(hv)
    if design == "poles":
        if gain is None:
            raise InvalidInputError("discrete_gain: 'poles' needs the continuous gain K_c (gain=…)")
        Kc = gain_array(gain, m, n, "discrete_gain")
        Acl = np.array(lin.A, float) + np.array(lin.B, float) @ Kc
        polys = []
        for j, s, r in _chains(lin):
            lam = np.linalg.eigvals(Acl[s:s + r, s:s + r])
            polys.append(np.real_if_close(np.poly(np.exp(lam * hv)), tol=1e6).real)
        return chain_gain(Ah, Bh, lin.relative_degrees, polys)
    if design == "deadbeat":
        return chain_gain(Ah, Bh, lin.relative_degrees, [np.eye(1, r + 1)[0] for r in lin.relative_degrees])
    if design == "lqr":
        Qm, Rm = _weights(Q, R, n, m)
        Qd, Rd = hv * Qm, hv * Rm
        P = solve_discrete_are(Ah, Bh, Qd, Rd)
        return -np.linalg.solve(Rd + Bh.T @ P @ Bh, Bh.T @ P @ Ah)
    raise InvalidInputError(f"discrete_gain: design must be 'poles', 'deadbeat' or 'lqr', got {design!r}")


def lqr_gain(lin, Q, R) -> np.ndarray:
    """The continuous LQR gain of dz/dt = Az + Bv (``scipy.linalg.solve_continuous_are``): the
    limit of the "lqr" design as h → 0.

    Parameters
    ----------
    lin : Linearization
        Whose Brunovsky pair (A, B) is used.
    Q, R : array-like
        The weights: Q (n×n) symmetric positive semidefinite, R (m×m) symmetric positive definite.

    Returns
    -------
    numpy.ndarray
        K = −R⁻¹BᵀP, shape (m, n).

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> K = lqr_gain(fd.examples.paper_example().linearization, np.eye(5), 0.01 * np.eye(2))
    >>> np.round(K[1, 3:], 3).tolist()
    [-10.0, -10.954]
    """
    from scipy.linalg import solve_continuous_are

    n, m = lin.system.n, lin.system.m
    Qm, Rm = _weights(Q, R, n, m)
    A, B = np.array(lin.A, float), np.array(lin.B, float)
    return -np.linalg.solve(Rm, B.T @ solve_continuous_are(A, B, Qm, Rm))


def _weights(Q, R, n, m):
    Qm, Rm = _weight(Q, n, "Q"), _weight(R, m, "R")
    if np.any(np.linalg.eigvalsh(Rm) <= 0) or np.any(np.linalg.eigvalsh(Qm) < -1e-12):
        raise InvalidInputError("lqr: Q must be positive semidefinite and R positive definite")
    return Qm, Rm


def _weight(W, k, name) -> np.ndarray:
    if W is None:
        raise InvalidInputError(f"lqr: give the weight {name} ({k}×{k})")
    try:
        W = np.array(W, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"lqr: the weight {name} must be a numeric matrix, got {W!r}")
    if W.shape != (k, k):
        raise DimensionError(f"lqr: the weight {name} must be {k}×{k}, got shape {W.shape}")
    if not np.all(np.isfinite(W)):
        raise NonFiniteError(f"lqr: the weight {name} is not finite")
    if not np.allclose(W, W.T):
        raise InvalidInputError(f"lqr: the weight {name} is not symmetric")
    return W


def design_law(scheme, design: str, h=None, *, gain=None, Q=None, R=None):
    """The controller of a design for a scheme, ready for ``simulate`` and ``digital_loop``.

    Parameters
    ----------
    scheme : FLScheme
        The model the design is made on.
    design : {"emulation", "poles", "deadbeat", "lqr"}
        See the module docstring.
    h : float, optional
        The step (default: the scheme's); not used by "emulation".
    gain, Q, R
        As for :func:`discrete_gain`; "emulation" needs ``gain`` (K_c).

    Returns
    -------
    FeedbackLaw or LinearLaw
        For "emulation" the continuous law α + βK_cΦ as a FeedbackLaw (evaluated at ξ_k on every
        scheme); else ``LinearLaw(K_d, scheme.linearization)``, which acts through the scheme's
        own discrete feedback.

    Raises
    ------
    InvalidInputError
        Not an FL scheme, or a missing gain.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> law = design_law(ex.scheme("lifted midpoint"), "poles", 0.05, gain=ex.controller.gain)
    >>> run = fd.simulate(ex.scheme("lifted midpoint"), ex.x0, law, 0.05, 20.0)
    >>> bool(abs(run.x[-1]).max() < 1e-3)
    True
    """
    if design == "emulation":
        lin = getattr(scheme, "linearization", None)
        if lin is None:
            raise InvalidInputError("design_law: 'emulation' needs an FL scheme (or use lin.controller(K) directly)")
        if gain is None:
            raise InvalidInputError("design_law: 'emulation' needs the continuous gain K_c (gain=…)")
        K = gain_array(gain, lin.system.m, lin.system.n, "design_law")
        return LinearLaw(K, lin).continuous()
    scheme = _scheme(scheme, "design_law")
    hv = scheme._h(h)
    return LinearLaw(discrete_gain(scheme, design, hv, gain=gain, Q=Q, R=R), scheme.linearization)


# --- measuring a loop --------------------------------------------------------------------------

#: Outcomes of a run in :func:`outcomes` and :class:`Basin`.
OUTCOMES = ("converged", "not converged at T", "diverged", "left the domain")


def outcomes(traj: Trajectory, tol: float = CONVERGED_TOL) -> np.ndarray:
    """The outcome of each row of a (batch) trajectory, as an index into :data:`OUTCOMES`.

    Parameters
    ----------
    traj : Trajectory
        One run or a batch (e.g. with ``keep="final"`` and ``on_failure="return"``).
    tol : float
        The ball ‖ξ_K‖∞ ≤ tol that counts as converged.

    Returns
    -------
    numpy.ndarray of int
        Per row: 0 converged (no failure and ‖ξ_K‖∞ ≤ ``tol``), 1 finite but not within ``tol``
        at the horizon, 2 diverged, 3 left the domain of Φ (a state on or across the singular
        set, or a step with no solution there).

    Raises
    ------
    InvalidInputError
        Not a Trajectory.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> run = fd.simulate(ex.scheme("lifted forward"), [ex.x0, 3 * ex.x0], ex.controller, T=20.0)
    >>> outcomes(run).tolist()
    [0, 0]
    """
    if not isinstance(traj, Trajectory):
        raise InvalidInputError(f"outcomes: expected a Trajectory, got {type(traj).__name__}")
    X = traj.x if traj.batch else traj.x[None]
    out = np.where(np.max(np.abs(X[:, -1]), axis=1) <= tol, 0, 1)
    single_failed = not traj.batch and traj.failures
    if single_failed:
        out[0] = 2 if traj.failures[0].kind == "diverged" else 3
    else:
        for f in traj.failures:
            out[0 if f.row is None else f.row] = 2 if f.kind == "diverged" else 3
    return out


def horizon_for(h: float, T: float) -> float:
    """The first grid time at or after T: a horizon that is a multiple of h, as the loops need.

    Parameters
    ----------
    h, T : float
        The step and the wanted horizon.

    Returns
    -------
    float
        ⌈T/h⌉·h.

    Examples
    --------
    >>> horizon_for(0.03, 1.0), horizon_for(0.05, 1.0)
    (1.02, 1.0)
    """
    return math.ceil(T / h - 1e-9) * h


@dataclass(frozen=True)
class StepLimit:
    """The result of :func:`largest_converging_step`.

    Parameters
    ----------
    h, bracket, scan, converged, reconverges
        As the attributes.

    Attributes
    ----------
    h : float
        The largest step found to converge (the lower end of ``bracket``).
    bracket : tuple of float
        (a step that converges, the nearest above it found not to; inf when none failed).
    scan : numpy.ndarray
        The grid steps that were run, and ``converged`` their verdicts.
    converged : numpy.ndarray of bool
    reconverges : bool or None
        Whether a grid step above the first failure converges again (None when the scan stopped
        at the first failure).

    Examples
    --------
    >>> lim = largest_converging_step(lambda h: h < 0.05, h_max=0.1, grid_step=0.01, tol=1e-3)
    >>> lim.scan.round(2).tolist(), lim.converged.tolist()
    ([0.01, 0.02, 0.03, 0.04, 0.05], [True, True, True, True, False])
    """

    h: float
    bracket: tuple
    scan: np.ndarray
    converged: np.ndarray
    reconverges: bool | None


def largest_converging_step(converges, h_max: float = 0.5, grid_step: float = 0.005, tol: float = 1e-4,
                            full_scan: bool = False, grid=None) -> StepLimit:
    """The largest step h for which ``converges(h)`` holds, in two stages: the grid
    h = grid_step, 2·grid_step, …, h_max (or the increasing steps ``grid``, if given) is scanned
    up to its first failure (to its end with ``full_scan``, which shows whether larger steps
    converge again), then the bracket
    (last success, first failure) is bisected to the width ``tol``; the bisection assumes one
    change of verdict inside the bracket. ``converges`` is a predicate of h, for instance: the
    digital loop from ξ_0 has no failure and ‖ξ_K‖∞ ≤ :data:`CONVERGED_TOL` at the horizon.

    Parameters
    ----------
    converges : callable
        A predicate of h.
    h_max, grid_step : float
        The default grid: grid_step, 2·grid_step, …, h_max.
    tol : float
        The width to which the bracket is bisected.
    full_scan : bool
        Scan the whole grid, not only up to its first failure.
    grid : array-like, optional
        Increasing positive steps, instead of the default grid.

    Returns
    -------
    StepLimit
        h = 0 when the smallest grid step fails; the largest grid step, with bracket (it, inf),
        when no grid step fails.

    Raises
    ------
    StepSizeError
        h_max, grid_step or tol not a positive number.
    InvalidInputError
        A predicate that is not callable, or a grid that is empty or not increasing.

    Examples
    --------
    >>> lim = largest_converging_step(lambda h: h < 0.1234, h_max=0.2, grid_step=0.01, tol=1e-6)
    >>> round(lim.h, 5), lim.bracket[1] - lim.bracket[0] <= 1e-6, len(lim.scan)
    (0.1234, True, 13)
    """
    for name, v in (("h_max", h_max), ("grid_step", grid_step), ("tol", tol)):
        step_value(v, f"largest_converging_step ({name})")
    if not callable(converges):
        raise InvalidInputError(f"largest_converging_step: converges must be a predicate of h, got {converges!r}")
    if grid is None:
        grid = np.arange(1, int(math.floor(h_max / grid_step + 1e-9)) + 1) * grid_step
        if not grid.size:
            raise InvalidInputError(f"largest_converging_step: grid_step = {grid_step} exceeds h_max = {h_max}")
    else:
        grid = np.asarray(grid, dtype=float)
        if grid.ndim != 1 or not grid.size or not np.all(np.isfinite(grid)) or grid[0] <= 0 \
                or np.any(np.diff(grid) <= 0):
            raise InvalidInputError("largest_converging_step: grid must be increasing positive steps")
    verdicts = []
    for h in grid:
        verdicts.append(bool(converges(float(h))))
        if not verdicts[-1] and not full_scan:
            break
    ok = np.array(verdicts)
    scan = grid[:len(ok)]
    bad = np.flatnonzero(~ok)
    again = bool(ok[bad[0]:].any()) if full_scan and bad.size else (False if full_scan else None)
    if not ok[0]:
        return StepLimit(0.0, (0.0, float(scan[0])), scan, ok, again)
    if not bad.size:
        return StepLimit(float(scan[-1]), (float(scan[-1]), math.inf), scan, ok, again)
    lo, hi = float(scan[bad[0] - 1]), float(scan[bad[0]])
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if converges(mid):
            lo = mid
        else:
            hi = mid
    return StepLimit(lo, (lo, hi), scan, ok, again)


@dataclass(frozen=True, eq=False)
class Basin:
    """A slice of a basin of attraction, as :func:`basin` computes it.

    Parameters
    ----------
    xs, ys, axes, center, outcome, h, T, label
        As the attributes.

    Attributes
    ----------
    xs, ys : numpy.ndarray
        The grid of the two coordinates ``axes`` (indices into the state).
    axes : tuple of int
    center : numpy.ndarray
        The state whose other coordinates every initial state shares.
    outcome : numpy.ndarray of int, (len(ys), len(xs))
        ``outcome[i, j]``: the outcome (an index into :data:`OUTCOMES`) of the run from
        ``center`` with coordinate ``axes[0]`` at ``xs[j]`` and ``axes[1]`` at ``ys[i]``.
    h, T : float
        The step and the horizon of the runs.
    label : str

    Examples
    --------
    >>> import numpy as np
    >>> b = Basin(np.arange(2.0), np.arange(2.0), (0, 1), np.zeros(2), np.array([[0, 3], [0, 2]]), 0.1, 1.0)
    >>> b.area, b.fraction(3)
    (0.5, 0.25)
    """

    xs: np.ndarray
    ys: np.ndarray
    axes: tuple
    center: np.ndarray
    outcome: np.ndarray
    h: float
    T: float
    label: str = ""

    @property
    def area(self) -> float:
        """The fraction of the grid that converged."""
        return float(np.mean(self.outcome == 0))

    def fraction(self, kind: int) -> float:
        """The fraction of the grid with one outcome.

        Parameters
        ----------
        kind : int
            An index into :data:`OUTCOMES`.

        Returns
        -------
        float

        Examples
        --------
        >>> import numpy as np
        >>> Basin(np.arange(1.0), np.arange(1.0), (0, 1), np.zeros(2), np.array([[2]]), 0.1, 1.0).fraction(2)
        1.0
        """
        return float(np.mean(self.outcome == kind))


def basin(run_batch, center, axes, xs, ys, h: float, T: float, *, lin=None, params=None,
          tol: float = CONVERGED_TOL, label: str = "") -> Basin:
    """A slice of a basin of attraction: the outcomes of a batch of runs over a grid of two
    coordinates.

    Parameters
    ----------
    run_batch : callable
        Runs a batch of initial states (N, n) and returns its Trajectory, e.g.
        ``lambda X0: digital_loop(s, X0, law, h, T, keep="final", on_failure="return")``.
    center : array-like, (n,)
        The state whose other coordinates every initial state shares.
    axes : pair of int
        The two coordinates of the slice.
    xs, ys : array-like
        Their grids.
    h, T : float
        The step and horizon of the runs (recorded in the result).
    lin : Linearization, optional
        With it, initial states on its singular set or in another component of the regular set
        than ``center`` count as "left the domain" without a run.
    params : mapping, optional
        Parameter values for ``lin``.
    tol : float
        The convergence test of :func:`outcomes`.
    label : str

    Returns
    -------
    Basin

    Raises
    ------
    InvalidInputError
        ``axes`` not two distinct indices.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> s = ex.scheme("lifted forward")
    >>> b = basin(lambda X0: fd.simulate(s, X0, ex.controller, 0.05, 5.0, keep="final", on_failure="return"),
    ...           ex.x0, (2, 4), np.linspace(-0.5, 0.5, 3), np.linspace(-0.5, 0.5, 3), 0.05, 5.0,
    ...           lin=ex.linearization, tol=0.1)
    >>> b.outcome.shape, b.area
    ((3, 3), 1.0)
    """
    center = np.asarray(center, dtype=float)
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    if len(axes) != 2 or len(set(axes)) != 2:
        raise InvalidInputError(f"basin: axes must be two distinct coordinate indices, got {axes!r}")
    GX, GY = np.meshgrid(xs, ys)
    X0 = np.tile(center, (GX.size, 1))
    X0[:, axes[0]], X0[:, axes[1]] = GX.ravel(), GY.ravel()
    out = np.full(GX.size, 3)
    inside = _same_component_as(lin, params, X0, center)
    if inside.any():
        out[inside] = outcomes(run_batch(X0[inside]), tol)
    return Basin(xs, ys, tuple(axes), center, out.reshape(GX.shape), float(h), float(T), label)


def _same_component_as(lin, params, X0, center) -> np.ndarray:
    """Rows of X0 in the component of the regular set of ``lin`` that contains ``center`` (all
    rows without a linearization)."""
    if lin is None or not lin.singular_set:
        return np.ones(len(X0), bool)
    pv = lin.system.param_values(params, "basin")
    with np.errstate(all="ignore"):
        S = lin._factors_batch(X0, pv)[:, :len(lin.singular_set)]
        s0 = lin._factors_batch(center[None], pv)[0, :len(lin.singular_set)]
    scale = 1.0 + np.max(np.abs(X0), axis=1)
    return np.all(S * np.sign(s0)[None] > 1e-10 * scale[:, None], axis=1)


__all__ = ["Basin", "CONVERGED_TOL", "DESIGNS", "OUTCOMES", "StepLimit", "basin", "chain_gain", "design_law",
           "discrete_gain", "horizon_for", "largest_converging_step", "lqr_gain", "outcomes"]
