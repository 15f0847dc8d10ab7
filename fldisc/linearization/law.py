"""The linearizing state feedback μ(x) = α(x) + β(x)·K·Φ(x) with the linear law v = Kz, and the
gains of linear laws as read-only float arrays (:func:`gain_array`)."""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from .._frozen import Frozen
from .._sym import as_matrix
from ..errors import DimensionError, InvalidInputError, NonFiniteError
from ..numeric import compile_matrix

if TYPE_CHECKING:  # annotations only: transform builds laws, so it imports this module
    from .transform import Linearization


def gain_array(K, m: int | None = None, n: int | None = None, owner="LinearLaw") -> np.ndarray:
    """K as a read-only float array of shape (m, n), or a named error.

    Parameters
    ----------
    K : array-like, FeedbackLaw or LinearLaw
        The gain (a law gives its own).
    m, n : int, optional
        The required shape (any 2-D shape when omitted).
    owner : str, optional
        Named in messages (default "LinearLaw").

    Returns
    -------
    numpy.ndarray
        A read-only float copy.

    Raises
    ------
    InvalidInputError
        When K is not numeric.
    DimensionError
        When K is not 2-D or not m×n.
    NonFiniteError
        When an entry is NaN or infinite (the message gives its index).

    Examples
    --------
    >>> import fldisc as fd
    >>> K = fd.simulation.gain_array([[1, 2, 3]], 1, 3)   # also fldisc.linearization.gain_array
    >>> K.tolist(), K.flags.writeable
    ([[1.0, 2.0, 3.0]], False)
    >>> fd.simulation.gain_array([[1, float("nan")]])
    Traceback (most recent call last):
    ...
    fldisc.errors.NonFiniteError: LinearLaw: the gain K[0, 1] = nan is not finite
    """
    if isinstance(K, FeedbackLaw):
        K = K.K
    elif isinstance(getattr(K, "K", None), np.ndarray):  # a LinearLaw or TrackingLaw: its gain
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
    arr.flags.writeable = False
    return arr


class FeedbackLaw(Frozen):
    """μ(x) = α(x) + β(x)·K·Φ(x): the linearizing feedback with the linear law v = Kz.

    Calling it with a state (array of length n) returns the input (array of length m). ``K``
    is the m×n gain as a read-only float array (as for every law of fldisc, e.g.
    :class:`~fldisc.simulation.LinearLaw`), ``K_expr`` the gain as given (exact sympy), ``expr``
    the symbolic law in x, ``params`` the parameter values it was built with. Usually built by
    :meth:`Linearization.controller`.

    Parameters
    ----------
    lin : Linearization
    K : array-like or sympy Matrix, (m, n)
        The gain of v = Kz.
    params : mapping, optional
        Values of the system's parameters (required when it has any).

    Attributes
    ----------
    linearization : Linearization
    K : numpy.ndarray, (m, n)
        The gain as read-only floats.
    K_expr : sympy ImmutableMatrix
        The gain as given (exact).
    pv : tuple of float
        The parameter values, in the order of ``system.params``.
    params : dict
        {symbol: value}.
    expr : sympy ImmutableMatrix
        The law in x.

    Raises
    ------
    InvalidInputError
        When ``lin`` is not a Linearization.
    DimensionError, NotSympyError, NonFiniteError
        When K is not a finite m×n matrix of numbers.
    ParameterError
        When ``params`` is missing a value or holds a bad one.

    See Also
    --------
    fldisc.LinearLaw : The linear law v = Kz applied through a scheme's feedback.
    fldisc.Linearization : The linearizing coordinates and feedback of a system.
    fldisc.simulate : The closed loop of a scheme.

    Notes
    -----
    Equality is structural, as for every law of fldisc (see
    :class:`~fldisc.simulation.LinearLaw`): two laws are equal when their gains ``K`` and
    parameter values are equal and their linearization is the same object.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> law = ex.controller
    >>> law.K.tolist()
    [[-10.0, -10.0, -10.0, 0.0, 0.0], [0.0, 0.0, 0.0, -10.0, -10.0]]
    >>> law(ex.x0).round(3).tolist()
    [-7.236, -1.818]
    """

    def __init__(self, lin: "Linearization", K, params=None):
        if not callable(getattr(lin, "numeric", None)) or not hasattr(lin, "phi"):
            raise InvalidInputError(f"FeedbackLaw: expected a Linearization, got {type(lin).__name__}")
        s = lin.system
        self.linearization = lin
        self.K_expr = as_matrix(K, s.m, s.n, "K (gain)", "FeedbackLaw")
        self.K = gain_array(self.K_expr, s.m, s.n, "FeedbackLaw")
        self.pv = s.param_values(params, "FeedbackLaw")
        self.params = dict(zip(s.params, self.pv))
        self._freeze()

    @cached_property
    def expr(self) -> sp.ImmutableMatrix:
        """The law α(x) + β(x)·K·Φ(x) as an m×1 expression in x (entries cancelled)."""
        lin = self.linearization
        return sp.ImmutableMatrix(lin.feedback.subs(dict(zip(lin.v, self.K_expr * lin.phi))).applyfunc(sp.cancel))

    @cached_property
    def _fun(self):
        s = self.linearization.system
        return compile_matrix(self.expr, s.x, s.params)

    def __call__(self, x) -> np.ndarray:
        """μ(x) at a regular state.

        Parameters
        ----------
        x : array-like, (n,)

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        DimensionError, NonFiniteError
            When x has the wrong shape or is not finite.
        SingularPointError, DomainError
            When x is on the singular set or outside the domain of Φ.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.controller([0.0, 0.0, 0.0, 0.0, 0.0]).tolist()
        [0.0, 0.0]
        """
        num = self.linearization.numeric(self.params)
        x = num.point(x)
        num.check_regular(x)
        return self._fun(x, self.pv)[:, 0]

    def __eq__(self, other) -> bool:
        return (isinstance(other, FeedbackLaw) and np.array_equal(self.K, other.K)
                and self.linearization is other.linearization and self.pv == other.pv)

    def __hash__(self) -> int:
        return hash((self.K.tobytes(), self.K.shape, id(self.linearization), self.pv))

    def __repr__(self) -> str:
        return f"FeedbackLaw(v = K z, K = {self.K.tolist()})"
