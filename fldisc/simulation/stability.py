"""Stability of the discrete loop in z-coordinates: z_{k+1} = (A_h + B_hK)z_k for an FL scheme
under v = Kz (A_h, B_h from ``scipy.signal.cont2discrete``)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidInputError
from ..schemes import FLScheme, step_value
from ..linearization import gain_array


def _gain_for(scheme, K):
    lin = scheme.linearization
    return gain_array(K, lin.system.m, lin.system.n, "closed_loop_matrix")


def closed_loop_matrix(scheme: FLScheme, K, h: float) -> np.ndarray:
    """A_h + B_hK: the discrete closed loop z_{k+1} = (A_h + B_hK)z_k of an FL scheme under v = Kz.

    Parameters
    ----------
    scheme : FLScheme
    K : array-like, (m, n)
    h : float
        The step.

    Returns
    -------
    numpy.ndarray, (n, n)

    Raises
    ------
    InvalidInputError
        When ``scheme`` is not an FLScheme or K is not numeric.
    DimensionError, NonFiniteError
        When K is not a finite m×n matrix.
    StepSizeError
        When h is not positive and finite.

    Examples
    --------
    On the second chain of Example 1 (v2 = −10(z4 + z5)) with the forward map:

    >>> import fldisc as fd
    >>> from fldisc.simulation import closed_loop_matrix
    >>> ex = fd.examples.paper_example()
    >>> closed_loop_matrix(ex.scheme(), ex.controller.K, 0.01)[3:, 3:].round(4).tolist()
    [[1.0, 0.01], [-0.1, 0.9]]
    """
    if not isinstance(scheme, FLScheme):
        raise InvalidInputError("closed_loop_matrix: needs an FL scheme (fl_discretization)")
    Ah, Bh = scheme.linear_matrices(step_value(h, "closed_loop_matrix"))
    return Ah + Bh @ _gain_for(scheme, K)


def closed_loop_eigenvalues(scheme: FLScheme, K, hs) -> np.ndarray:
    """Eigenvalues of A_h + B_hK for each h in ``hs``: shape (len(hs), n), sorted by modulus.

    Parameters
    ----------
    scheme : FLScheme
    K : array-like, (m, n)
    hs : float or array-like
        Step sizes.

    Returns
    -------
    numpy.ndarray of complex, (len(hs), n)
        Each row ordered by decreasing modulus (stable sort).

    Raises
    ------
    InvalidInputError, DimensionError, NonFiniteError, StepSizeError
        As :func:`closed_loop_matrix`.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> from fldisc.simulation import closed_loop_eigenvalues
    >>> ex = fd.examples.paper_example()
    >>> ev = closed_loop_eigenvalues(ex.scheme(), ex.controller.K, [0.01, 0.1])
    >>> ev.shape, np.abs(ev[:, 0]).round(3).tolist()
    ((2, 5), [0.995, 0.955])
    """
    out = []
    for h in np.atleast_1d(np.asarray(hs, dtype=float)):
        ev = np.linalg.eigvals(closed_loop_matrix(scheme, K, float(h)))
        out.append(ev[np.argsort(-np.abs(ev), kind="stable")])
    return np.array(out)


def spectral_radius(scheme: FLScheme, K, h: float) -> float:
    """max ``|λ(A_h + B_hK)|``.

    Parameters
    ----------
    scheme : FLScheme
    K : array-like, (m, n)
    h : float

    Returns
    -------
    float
        Below 1 iff the discrete loop in z is asymptotically stable.

    Raises
    ------
    InvalidInputError, DimensionError, NonFiniteError, StepSizeError
        As :func:`closed_loop_matrix`.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation import spectral_radius
    >>> ex = fd.examples.paper_example()
    >>> round(spectral_radius(ex.scheme(), ex.controller.K, 0.01), 4)
    0.9951
    """
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(scheme, K, h)))))


def largest_stable_step(scheme: FLScheme, K, h_max: float = 10.0, samples: int = 400) -> float:
    """The end h* of the stability interval (0, h*): the smallest h at which the spectral radius of
    A_h + B_hK reaches 1, found on a log grid in [1e-6, h_max] and refined by bisection to 1e-12
    (relative). Returns inf if the loop is stable on the whole grid, 0.0 if it is unstable at 1e-6.

    Parameters
    ----------
    scheme : FLScheme
    K : array-like, (m, n)
    h_max : float, optional
        The end of the grid (default 10).
    samples : int, optional
        Grid points (default 400).

    Returns
    -------
    float
        h* (the first crossing found on the grid; a loop that becomes stable again beyond it
        is not looked at).

    Raises
    ------
    InvalidInputError, DimensionError, NonFiniteError
        As :func:`closed_loop_matrix`.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation import largest_stable_step
    >>> ex = fd.examples.paper_example()
    >>> round(largest_stable_step(ex.scheme(), ex.controller.K), 6)
    0.221886
    >>> largest_stable_step(ex.scheme(), ex.controller.K, h_max=0.1, samples=20)
    inf
    """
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


def stability_message(scheme: FLScheme, K, h: float) -> str | None:
    """None when the closed loop in z, z_{k+1} = (A_h + B_hK)z_k, is stable at the step ``h``
    (spectral radius < 1), else a sentence giving the spectral radius and the largest stable
    step (the text of :class:`~fldisc.errors.StabilityWarning`).

    Parameters
    ----------
    scheme : FLScheme
    K : array-like, (m, n)
    h : float

    Returns
    -------
    str or None

    Raises
    ------
    InvalidInputError, DimensionError, NonFiniteError, StepSizeError
        As :func:`closed_loop_matrix`.

    Examples
    --------
    >>> import fldisc as fd
    >>> from fldisc.simulation.stability import stability_message
    >>> ex = fd.examples.paper_example()
    >>> stability_message(ex.scheme(), ex.controller.K, 0.01) is None
    True
    >>> print(stability_message(ex.scheme(), ex.controller.K, 1e6))
    h = 1e+06 exceeds the largest stable step h* = 0.2219 of the closed loop in z with this gain (spectral radius of A_h + B_hK = ... ≥ 1): the loop diverges however accurate each step is
    """
    gain = _gain_for(scheme, K)
    rho = float(np.max(np.abs(np.linalg.eigvals(theta_closed_loop(scheme, gain, h)))))
    if rho < 1:
        return None
    star = largest_stable_step(scheme, gain, h_max=min(float(h), 10.0), samples=60)
    where = (f"exceeds the largest stable step h* = {star:.4g}" if 0 < star < h else
             "is not in a stability interval")
    return (f"h = {h:g} {where} of the closed loop in z with this gain (spectral radius of "
            f"A_h + B_hK = {rho:.4g} ≥ 1): the loop diverges however accurate each step is")


def theta_closed_loop(scheme: FLScheme, K, h: float) -> np.ndarray:
    """A_h + B_hK in numpy alone for a scheme of the θ-family, (I − θhA)⁻¹(I + (1 − θ)hA + hBK)
    (the generalized bilinear transform of :meth:`FLScheme.linear_matrices`, without importing
    scipy.signal, which costs a second on the first call of a process); other FL schemes (exact,
    multistep) through their own ``linear_matrices``.

    Parameters
    ----------
    scheme : FLScheme
    K : numpy.ndarray, (m, n)
        A checked gain.
    h : float

    Returns
    -------
    numpy.ndarray, (n, n)

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> from fldisc.simulation import closed_loop_matrix
    >>> from fldisc.simulation.stability import theta_closed_loop
    >>> ex = fd.examples.paper_example()
    >>> K = ex.controller.K
    >>> all(np.allclose(theta_closed_loop(ex.scheme(k), K, 0.3), closed_loop_matrix(ex.scheme(k), K, 0.3))
    ...     for k in ("lifted forward", "lifted midpoint"))
    True
    """
    if type(scheme).linear_matrices is not FLScheme.linear_matrices:
        Ah, Bh = scheme.linear_matrices(h)
        return Ah + Bh @ K
    lin = scheme.linearization
    A, B = np.array(lin.A, dtype=float), np.array(lin.B, dtype=float)
    th, eye = float(scheme.theta), np.eye(len(A))
    return np.linalg.solve(eye - th * h * A, eye + (1 - th) * h * A + h * B @ K)
