"""The linearizing state feedback μ(x) = α(x) + β(x)·K·Φ(x) with the linear law v = Kz."""

from __future__ import annotations

from functools import cached_property

import numpy as np
import sympy as sp

from .._frozen import Frozen
from .._sym import as_matrix
from ..errors import InvalidInputError, NonFiniteError
from ..numeric import compile_matrix
from .transform import Linearization


class FeedbackLaw(Frozen):
    """μ(x) = α(x) + β(x)·K·Φ(x): the linearizing feedback with the linear law v = Kz.

    Calling it with a state (array of length n) returns the input (array of length m). ``expr``
    is the symbolic law in x, ``gain`` the m×n gain as a read-only float array, ``params`` the
    parameter values it was built with. Usually built by :meth:`Linearization.controller`.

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
    K : sympy ImmutableMatrix
        The gain as given (exact).
    gain : numpy.ndarray, (m, n)
        The gain as read-only floats.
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

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> law = ex.controller
    >>> law.gain.tolist()
    [[-10.0, -10.0, -10.0, 0.0, 0.0], [0.0, 0.0, 0.0, -10.0, -10.0]]
    >>> law(ex.x0).round(3).tolist()
    [-7.236, -1.818]
    """

    def __init__(self, lin: Linearization, K, params=None):
        if not isinstance(lin, Linearization):
            raise InvalidInputError(f"FeedbackLaw: expected a Linearization, got {type(lin).__name__}")
        s = lin.system
        self.linearization = lin
        self.K = as_matrix(K, s.m, s.n, "K (gain)", "FeedbackLaw")
        gain = np.array(self.K.tolist(), dtype=float)
        if not np.all(np.isfinite(gain)):
            raise NonFiniteError(f"FeedbackLaw: the gain K = {gain.tolist()} is not finite")
        gain.flags.writeable = False
        self.gain = gain
        self.pv = s.param_values(params, "FeedbackLaw")
        self.params = dict(zip(s.params, self.pv))
        self._freeze()

    @cached_property
    def expr(self) -> sp.ImmutableMatrix:
        """The law α(x) + β(x)·K·Φ(x) as an m×1 expression in x (entries cancelled)."""
        lin = self.linearization
        return sp.ImmutableMatrix(lin.feedback.subs(dict(zip(lin.v, self.K * lin.phi))).applyfunc(sp.cancel))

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

    def __repr__(self) -> str:
        return f"FeedbackLaw(v = K z, K = {self.gain.tolist()})"
