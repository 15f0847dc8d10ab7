"""How far a controller carries on a loop: the outcome of a run, the largest step for which a loop
still converges (scan and bisection), and slices of basins of attraction.

A loop *converges* here when it has no failure and ‖ξ_K‖∞ ≤ :data:`CONVERGED_TOL` at its horizon
(:func:`outcomes`). The functions take the loop as a callable, so the same measurement applies to
a model (``simulate`` on a scheme) and to the plant (``digital_loop``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from ..schemes import step_value
from .trajectory import Trajectory

#: A loop *converges* when it has no failure and ‖ξ_K‖∞ ≤ CONVERGED_TOL at the horizon.
CONVERGED_TOL = 1e-3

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
    num = lin.numeric(params)
    with np.errstate(all="ignore"):
        S = num.factors(X0)
        s0 = num.factors(center[None])[0]
    scale = 1.0 + np.max(np.abs(X0), axis=1)
    return np.all(S * np.sign(s0)[None] > 1e-10 * scale[:, None], axis=1)


__all__ = ["Basin", "CONVERGED_TOL", "OUTCOMES", "StepLimit", "basin", "horizon_for", "largest_converging_step",
           "outcomes"]
