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
discrete feedback (at the base point for θ ≠ 0). :mod:`fldisc.simulation.basins` measures what
they do on a loop (the model, or the digital loop on the plant).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are, solve_discrete_are

from ..errors import DimensionError, InvalidInputError, NonFiniteError
from ..schemes import FLScheme, step_value
from .laws import LinearLaw, gain_array

DESIGNS = ("emulation", "poles", "deadbeat", "lqr")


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
    >>> law = design_law(ex.scheme("lifted midpoint"), "poles", 0.05, gain=ex.controller.K)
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
    hv = scheme.step_size(h)
    return LinearLaw(discrete_gain(scheme, design, hv, gain=gain, Q=Q, R=R), scheme.linearization)


__all__ = ["DESIGNS", "chain_gain", "design_law", "discrete_gain", "lqr_gain"]
