"""Tracking of a reference for the linearizing outputs (flat outputs): v = w(t) + K(z − r(t))."""

from __future__ import annotations


import numpy as np
import sympy as sp

from .._frozen import Frozen
from ..errors import DimensionError, InvalidInputError
from ..linearization import Linearization
from ..schemes import FLScheme

from ..linearization import gain_array


class TrackingLaw(Frozen):
    """Tracking of a reference for the linearizing outputs: v = w(t) + K(z − r(t)), through the
    scheme's own discrete linearizing feedback (as :class:`LinearLaw`).

    ``reference`` gives, for each linearizing output y_j, its desired path y_j*(t) as a sympy
    expression in the time symbol ``t``; with the relative degrees r_j, the reference in z is
    r(t) = (y_j*, ẏ_j*, …, y_j*^{(r_j − 1)})_j and the feedforward w(t) = (y_j*^{(r_j)})_j (the
    flat parametrization). Sampled at t_k, the law gives v_k = Kz_k + c_k with
    c_k = w(t_k) − K r(t_k); on an FL scheme the tracking error e_k = z_k − r(t_k) then obeys the
    exactly linear recursion e_{k+1} = (A_h + B_hK)e_k + d_k, d_k = A_h r(t_k) + B_h w(t_k) −
    r(t_{k+1}), an O(h²) forcing known in closed form. With ``feedforward="discrete"`` the
    feedforward is instead w_k = B_h⁺(r(t_{k+1}) − A_h r(t_k)) (B_h⁺ the pseudo-inverse), which
    removes the part of d_k in the range of B_h.

    Parameters
    ----------
    K : array-like, (m, n)
        The gain of the error feedback.
    reference : sequence of sympy expressions
        y_j*(t), one per linearizing output, in the symbol ``t`` only.
    t : sympy Symbol
        The time symbol.
    linearization : Linearization, optional
        May be omitted when the law is used on an FL scheme (it then takes the scheme's).
    params : mapping, optional
        Parameter values.
    feedforward : {"continuous", "discrete"}, optional
        w(t_k) from the flat parametrization (default), or the discrete w_k above.

    Attributes
    ----------
    K : numpy.ndarray
    reference : tuple of sympy expressions
    t : sympy Symbol
    linearization, params, feedforward
        As given.

    Raises
    ------
    InvalidInputError
        When t is not a Symbol, ``feedforward`` is unknown, ``reference`` is not a sequence or
        contains other symbols than t, or K is not numeric.
    DimensionError, NonFiniteError
        When K is not a finite 2-D matrix.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> ex = fd.examples.unicycle()
    >>> t = sp.Symbol("t", real=True)
    >>> law = fd.simulation.TrackingLaw(ex.controller.K, [sp.sin(t), sp.sin(2 * t) / 2], t)
    >>> law.z_reference(ex.linearization, [0.0]).round(3).tolist()
    [[0.0, 1.0, 0.0, 1.0]]
    """

    def __init__(self, K, reference, t, linearization: Linearization | None = None, params=None,
                 feedforward: str = "continuous"):
        if not isinstance(t, sp.Symbol):
            raise InvalidInputError(f"TrackingLaw: t must be a sympy Symbol, got {t!r}")
        if feedforward not in ("continuous", "discrete"):
            raise InvalidInputError(f"TrackingLaw: feedforward must be 'continuous' or 'discrete', got {feedforward!r}")
        if isinstance(reference, (str, bytes)) or not hasattr(reference, "__len__"):
            raise InvalidInputError(f"TrackingLaw: reference must be a sequence of expressions in {t}")
        self.reference = tuple(sp.sympify(r) for r in reference)
        for r in self.reference:
            if r.free_symbols - {t}:
                raise InvalidInputError(f"TrackingLaw: the reference {r} may contain only {t}")
        self.t = t
        self.K = gain_array(K, None, None, "TrackingLaw")
        self.linearization = linearization
        self.params = params
        self.feedforward = feedforward
        self._freeze()

    def _derivatives(self, lin):
        if len(self.reference) != lin.system.m:
            raise DimensionError(f"TrackingLaw: {len(self.reference)} references for {lin.system.m} outputs")
        key = ("tracking derivatives", id(lin))
        return self._memoized(key, lambda: self._compile(lin))

    def _compile(self, lin):
        rs, ws = [], []
        for y, r in zip(self.reference, lin.relative_degrees):
            d = [y]
            for _ in range(r):
                d.append(sp.diff(d[-1], self.t))
            rs += d[:r]
            ws.append(d[r])
        return sp.lambdify([self.t], rs, "numpy"), sp.lambdify([self.t], ws, "numpy")

    def z_reference(self, lin, t) -> np.ndarray:
        """r(t) at the times ``t``: shape (len(t), n).

        Parameters
        ----------
        lin : Linearization
            Gives the relative degrees.
        t : float or array-like
            Times.

        Returns
        -------
        numpy.ndarray, (len(t), n)
            (y_j*, ẏ_j*, …, y_j*^{(r_j − 1)})_j at each time.

        Raises
        ------
        DimensionError
            When there is not one reference per output of ``lin``.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> ex = fd.examples.unicycle()
        >>> t = sp.Symbol("t", real=True)
        >>> law = fd.simulation.TrackingLaw(ex.controller.K, [sp.cos(t), sp.sin(t)], t)
        >>> law.z_reference(ex.linearization, [0.0, 3.14159]).round(3).tolist()
        [[1.0, -0.0, 0.0, 1.0], [-1.0, -0.0, 0.0, -1.0]]
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        rf, _ = self._derivatives(lin)
        return np.column_stack([np.broadcast_to(np.asarray(c, float), t.shape) for c in rf(t)])

    def feedforward_values(self, lin, t) -> np.ndarray:
        """w(t) at the times ``t``: shape (len(t), m).

        Parameters
        ----------
        lin : Linearization
            Gives the relative degrees.
        t : float or array-like
            Times.

        Returns
        -------
        numpy.ndarray, (len(t), m)
            (y_j*^{(r_j)})_j at each time.

        Raises
        ------
        DimensionError
            When there is not one reference per output of ``lin``.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> ex = fd.examples.unicycle()
        >>> t = sp.Symbol("t", real=True)
        >>> law = fd.simulation.TrackingLaw(ex.controller.K, [sp.cos(t), sp.sin(t)], t)
        >>> law.feedforward_values(ex.linearization, [0.0]).round(3).tolist()
        [[-1.0, -0.0]]
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        _, wf = self._derivatives(lin)
        return np.column_stack([np.broadcast_to(np.asarray(c, float), t.shape) for c in wf(t)])

    def offsets(self, lin, t, scheme=None, h=None) -> np.ndarray:
        """c_k = w_k − K r(t_k) for the times t_k (shape (len(t), m)); with the discrete
        feedforward, w_k = B_h⁺(r(t_k + h) − A_h r(t_k)) on the FL ``scheme``.

        Parameters
        ----------
        lin : Linearization
        t : array-like
            The times t_k.
        scheme : FLScheme, optional
            Needed for the discrete feedforward.
        h : float, optional
            The step of the discrete feedforward.

        Returns
        -------
        numpy.ndarray, (len(t), m)

        Raises
        ------
        InvalidInputError
            When the discrete feedforward is asked for without an FL scheme.
        DimensionError
            When K is not m×n or there is not one reference per output.

        Examples
        --------
        >>> import sympy as sp, fldisc as fd
        >>> ex = fd.examples.unicycle()
        >>> t = sp.Symbol("t", real=True)
        >>> law = fd.simulation.TrackingLaw(ex.controller.K, [sp.sin(t), sp.sin(2 * t) / 2], t)
        >>> law.offsets(ex.linearization, [0.0]).round(3).tolist()   # −K r(0), r(0) = (0, 1, 0, 1)
        [[2.5, 2.5]]
        """
        K = gain_array(self.K, lin.system.m, lin.system.n, "TrackingLaw")
        R = self.z_reference(lin, t)
        if self.feedforward == "discrete":
            if not isinstance(scheme, FLScheme):
                raise InvalidInputError("TrackingLaw: the discrete feedforward needs an FL scheme")
            Ah, Bh = scheme.linear_matrices(h)
            Rn = self.z_reference(lin, np.asarray(t, float) + h)
            W = (np.linalg.pinv(Bh) @ (Rn - R @ Ah.T).T).T
        else:
            W = self.feedforward_values(lin, t)
        return W - R @ K.T

    def __repr__(self) -> str:
        return f"TrackingLaw(y* = {list(self.reference)}, K = {self.K.tolist()})"
