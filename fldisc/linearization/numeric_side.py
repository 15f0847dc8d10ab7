"""The numeric side of a linearization: Φ, DΦ, Φ⁻¹ by Newton's method, the feedback, the factors
of the singular set and the regularity check, as float callables bound to parameter values.

:class:`CompiledLinearization` compiles the expressions once per linearization, for every value
of the parameters; :class:`LinearizationNumeric` binds them to one set of values. Get the latter
from :meth:`Linearization.numeric <fldisc.linearization.Linearization.numeric>`, which keeps one
per set of values.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import sympy as sp

from .. import _singular
from .._branches import closed_form_branches
from .._frozen import Frozen
from ..errors import DimensionError, DomainError, NonFiniteError
from ..numeric import compile_batch, compile_matrix, compile_scalar, newton


class CompiledLinearization(Frozen):
    """The compiled functions of a linearization, each taking the parameter values last.

    Every function is compiled on first use and kept. The arguments are float arrays; the
    parameter values are a tuple in the order of ``system.params``.

    Parameters
    ----------
    lin : Linearization
    det_jacobian, det_gamma : sympy expressions
        det DΦ and det Γ (for the regularity check).

    Attributes
    ----------
    linearization : Linearization
    phi : callable
        (x, values) ↦ Φ(x), (n, 1).
    dphi : callable
        (x, values) ↦ DΦ(x), (n, n).
    phi_batch : callable
        (X, values) ↦ Φ on the rows of X, (P, n).
    factors : callable
        (X, values) ↦ the factors of the singular set on the rows of X, (P, max(f, 1)).
    feedback : callable
        (x, v, values) ↦ α(x) + β(x)v, (m, 1).
    gain_law : callable
        (x, gains, values) ↦ α(x) + β(x)KΦ(x), (m, 1), with the m×n gain K flattened.
    closed_rhs : callable
        (x, gains, values) ↦ f + g(α + βKΦ) as a list of floats (pure Python).
    regularity : callable
        (x, values) ↦ (Φ, det DΦ, det Γ, the factors, the parameter factors), a column.
    branches : tuple of callable
        The closed-form branches of Φ⁻¹ where they are cheap, each (z, values) ↦ x, (n, 1).

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> c = ex.linearization.numeric().compiled
    >>> c.phi(ex.x0, ()).ravel().round(3).tolist()
    [0.46, 0.2, 0.1, 0.2, 0.0]
    """

    def __init__(self, lin, det_jacobian, det_gamma):
        self.linearization = lin
        self._dets = (det_jacobian, det_gamma)
        self._freeze()

    @property
    def _x(self):
        return self.linearization.system.x

    @property
    def _params(self):
        return self.linearization.system.params

    @cached_property
    def phi(self):
        """(x, values) ↦ Φ(x), an (n, 1) array."""
        return compile_matrix(self.linearization.phi, self._x, self._params)

    @cached_property
    def dphi(self):
        """(x, values) ↦ DΦ(x), an (n, n) array."""
        return compile_matrix(self.linearization.jacobian, self._x, self._params)

    @cached_property
    def phi_batch(self):
        """(X, values) ↦ Φ on the rows of X: (P, n) → (P, n)."""
        return compile_batch(self.linearization.phi, self._x, self._params)

    @cached_property
    def factors(self):
        """(X, values) ↦ the factors of the singular set on the rows of X, (P, max(f, 1)) (a
        column of ones when the set is empty)."""
        facs = sp.Matrix(list(self.linearization.singular_set) or [1])
        return compile_batch(facs, self._x, self._params)

    @cached_property
    def feedback(self):
        """(x, v, values) ↦ α(x) + β(x)v, an (m, 1) array."""
        lin = self.linearization
        return compile_matrix(lin.feedback, self._x, lin.v, self._params)

    @cached_property
    def _gain_parts(self):
        s = self.linearization.system
        ks = [sp.Dummy(f"k{i}") for i in range(s.m * s.n)]
        lin = self.linearization
        return ks, lin.alpha + lin.beta * sp.Matrix(s.m, s.n, ks) * lin.phi

    @cached_property
    def gain_law(self):
        """(x, gains, values) ↦ α(x) + β(x)KΦ(x), (m, 1), the m×n gain K flattened row by row:
        one compiled law for every gain."""
        ks, law = self._gain_parts
        return compile_matrix(law, self._x, ks, self._params)

    @cached_property
    def closed_rhs(self):
        """(x, gains, values) ↦ f + g(α + βKΦ) as a list of floats (pure Python: the continuous
        closed loop of a reference solution, for every gain)."""
        ks, law = self._gain_parts
        s = self.linearization.system
        closed = s.rhs.xreplace(dict(zip(s.u, law)))
        return compile_scalar(sp.Matrix(closed), self._x, ks, self._params)

    @cached_property
    def regularity(self):
        """(x, values) ↦ (Φ, det DΦ, det Γ, the factors, the parameter factors), a column."""
        lin = self.linearization
        parts = list(lin.phi) + list(self._dets)
        parts += list(lin.singular_set) + list(lin.singular_parameters)
        return compile_matrix(sp.Matrix(parts), self._x, self._params)

    @cached_property
    def branches(self) -> tuple:
        """The compiled closed-form branches of Φ⁻¹ where they are cheap (see
        :mod:`fldisc._branches`), each (z, values) ↦ x; empty when there are none."""
        lin = self.linearization
        found = closed_form_branches(lin.phi, lin.system.x, lin.z) or []
        return tuple(compile_matrix(sp.Matrix(b), lin.z, self._params) for b in found)


class LinearizationNumeric(Frozen):
    """A linearization's numeric side bound to parameter values: float callables for Φ, DΦ,
    Φ⁻¹, the feedback and the singular set.

    Get it from :meth:`Linearization.numeric <fldisc.linearization.Linearization.numeric>`.
    The evaluation methods (:meth:`phi`, :meth:`dphi`, :meth:`phi_batch`, :meth:`factors`,
    :meth:`feedback`, :meth:`gain_law`, :meth:`closed_rhs`) take float arrays of the right shape
    and do not check them: they are the inner loop of simulations. Check a point from outside with
    :meth:`point`, and its regularity with :meth:`check_regular`. Immutable.

    Parameters
    ----------
    lin : Linearization
    values : tuple of float
        The parameter values, checked.
    compiled : fldisc.linearization.numeric_side.CompiledLinearization
        The linearization's compiled functions.

    Attributes
    ----------
    linearization : Linearization
    system : ControlAffineSystem
    values : tuple of float
        The parameter values (a named tuple of floats in the order of ``system.params``).
    compiled : fldisc.linearization.numeric_side.CompiledLinearization
        The functions before binding.
    n, m : int
        Numbers of states and inputs.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.kinematic_car()
    >>> num = ex.linearization.numeric(ex.params)
    >>> num.values
    ParameterValues(L=1.0)
    >>> x = num.point(ex.x0)
    >>> bool(np.allclose(num.inverse(num.phi(x), x + 0.01), x))
    True
    """

    def __init__(self, lin, values, compiled: CompiledLinearization):
        self.linearization = lin
        self.system = lin.system
        self.values = values
        self.compiled = compiled
        self.n, self.m = lin.system.n, lin.system.m
        self._freeze()

    def point(self, x, what: str = "x") -> np.ndarray:
        """``x`` as a float array of shape (n,), checked.

        Parameters
        ----------
        x : array-like, (n,)
        what : str, optional
            The name of the point in messages (default "x").

        Returns
        -------
        numpy.ndarray, (n,)

        Raises
        ------
        DimensionError
            When x has not n entries.
        NonFiniteError
            When x is not finite.

        Examples
        --------
        >>> import fldisc as fd
        >>> num = fd.examples.paper_example().linearization.numeric()
        >>> num.point([0, 0, 0, 0, float("nan")], "z")
        Traceback (most recent call last):
        ...
        fldisc.errors.NonFiniteError: Example 1 extended by one integrator on u2: the point z = [0.0, 0.0, 0.0, 0.0, nan] is not finite
        """
        x = np.asarray(x, dtype=float) if not isinstance(x, np.ndarray) else x.astype(float)
        if x.shape != (self.n,):
            raise DimensionError(f"{self.system.name}: {what} has shape {x.shape}, expected ({self.n},)")
        if not np.all(np.isfinite(x)):
            raise NonFiniteError(f"{self.system.name}: the point {what} = {x.tolist()} is not finite")
        return x

    def phi(self, x) -> np.ndarray:
        """Φ(x) (not checked for regularity; NaN outside the domain).

        Parameters
        ----------
        x : numpy.ndarray, (n,)
            A state (floats; not checked: see :meth:`point`).

        Returns
        -------
        numpy.ndarray, (n,)

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.linearization.numeric().phi(ex.x0).round(3).tolist()
        [0.46, 0.2, 0.1, 0.2, 0.0]
        """
        return self.compiled.phi(x, self.values)[:, 0]

    def dphi(self, x) -> np.ndarray:
        """DΦ(x).

        Parameters
        ----------
        x : numpy.ndarray, (n,)
            A state (floats; not checked).

        Returns
        -------
        numpy.ndarray, (n, n)

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.linearization.numeric().dphi(ex.x0)[0].tolist()
        [1.0, -0.4, 0.0, 0.0, 0.0]
        """
        return self.compiled.dphi(x, self.values)

    def phi_batch(self, X) -> np.ndarray:
        """Φ on each row of X.

        Parameters
        ----------
        X : numpy.ndarray, (P, n)
            States, one a row (floats; not checked).

        Returns
        -------
        numpy.ndarray, (P, n)

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.linearization.numeric().phi_batch(np.stack([ex.x0, ex.x0])).shape
        (2, 5)
        """
        return self.compiled.phi_batch(X, self.values)

    def factors(self, X) -> np.ndarray:
        """The factors of the singular set (``linearization.singular_set``) on each row of X.

        Parameters
        ----------
        X : numpy.ndarray, (P, n)
            States, one a row (floats; not checked).

        Returns
        -------
        numpy.ndarray, (P, f)
            One column per factor (f = 0 when the singular set is empty).

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.linearization.numeric().factors(ex.x0[None, :]).tolist()   # 1 + x3 − w·x4
        [[1.1]]
        """
        X = np.asarray(X, dtype=float)
        f = len(self.linearization.singular_set)
        if not f:
            return np.ones((X.shape[0], 0))
        return self.compiled.factors(X, self.values)[:, :f]

    def check_regular(self, x, what: str = "x") -> None:
        """Raise unless ``x`` is a regular point: inside the system's declared domain, Φ and DΦ
        real and finite, no factor of the singular set zero there (within 10⁻¹⁰ relative) and no
        parameter factor zero.

        Parameters
        ----------
        x : numpy.ndarray, (n,)
            A state (floats; check its shape first with :meth:`point`).
        what : str, optional
            The name of the point in messages (default "x").

        Returns
        -------
        None

        Raises
        ------
        DomainError
            When x breaks the system's declared domain, or Φ or DΦ is not real and finite at x.
        SingularPointError
            When a factor of the singular set (or a parameter factor) vanishes at x.

        Examples
        --------
        >>> import fldisc as fd
        >>> num = fd.examples.paper_example().linearization.numeric()
        >>> num.check_regular(num.point([0.0, 0.0, -1.0, 0.0, 0.0]))
        Traceback (most recent call last):
        ...
        fldisc.errors.SingularPointError: Example 1 extended by one integrator on u2: -w*x4 + x3 + 1 = 0 at x = [0.0, 0.0, -1.0, 0.0, 0.0]: the point lies on the singular set {-w*x4 + x3 + 1 = 0}
        """
        outside = self.system.domain_message(x, self.values)
        if outside is not None:
            raise DomainError(f"{self.system.name}: {what} = {[float(v) for v in x]} lies outside "
                              f"the system's declared domain: {outside}")
        _singular.check_point(self.linearization, x, self.values, self.compiled.regularity)

    def inverse(self, z, near, tol: float = 1e-13, maxiter: int = 50, admissible=None) -> np.ndarray:
        """Φ⁻¹(z) by Newton's method from ``near``: the branch of the inverse through ``near``.

        Parameters
        ----------
        z : numpy.ndarray, (n,)
            Linear coordinates (floats; not checked).
        near : numpy.ndarray, (n,)
            A regular state near the wanted preimage (checked for regularity).
        tol : float, optional
            Converged when max|Φ(x) − z| ≤ tol·(1 + max|z|) (default 1e-13).
        maxiter : int, optional
            Newton updates allowed (default 50; four times more when ``admissible`` is given).
        admissible : callable, optional
            x ↦ bool: the iteration is damped to stay where it holds.

        Returns
        -------
        numpy.ndarray, (n,)
            x with Φ(x) = z.

        Raises
        ------
        SingularPointError, DomainError
            When ``near`` is not a regular point, or DΦ is singular along the iteration.
        ConvergenceError
            When Newton's method does not converge.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = ex.linearization.numeric()
        >>> bool(np.allclose(num.inverse(num.phi(ex.x0), ex.x0 + 0.01), ex.x0))
        True
        """
        self.check_regular(near, "the start of Φ⁻¹")
        c, pv = self.compiled, self.values
        return newton(lambda y: c.phi(y, pv)[:, 0] - z, lambda y: c.dphi(y, pv), near,
                      tol=tol, maxiter=maxiter if admissible is None else 4 * maxiter,
                      scale=1.0 + float(np.max(np.abs(z))), admissible=admissible,
                      what=f"{self.system.name}: Φ⁻¹(z) at z = {z.tolist()} from {near.tolist()}")

    def inverse_along(self, z0, z1, start, pieces: int = 8) -> np.ndarray:
        """Φ⁻¹(z1) continued from ``start`` (a preimage of z0) along the segment from z0 to z1,
        in ``pieces`` Newton solves: the branch of Φ⁻¹ followed continuously.

        Parameters
        ----------
        z0, z1 : numpy.ndarray, (n,)
            The ends of the segment in z.
        start : numpy.ndarray, (n,)
            A regular state with Φ(start) = z0.
        pieces : int, optional
            Number of Newton solves along the segment (default 8).

        Returns
        -------
        numpy.ndarray, (n,)
            x with Φ(x) = z1.

        Raises
        ------
        SingularPointError, DomainError, ConvergenceError
            As :meth:`inverse`, at some point of the segment.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = ex.linearization.numeric()
        >>> z0 = num.phi(ex.x0)
        >>> x = num.inverse_along(z0, z0 + 0.1, ex.x0)
        >>> bool(np.allclose(num.phi(x), z0 + 0.1))
        True
        """
        y = start
        for s in np.linspace(0.0, 1.0, pieces + 1)[1:]:
            y = self.inverse(z0 + s * (z1 - z0), y)
        return y

    @property
    def has_branches(self) -> bool:
        """Whether closed-form branches of Φ⁻¹ are known (see :meth:`branch_candidates`)."""
        return bool(self.compiled.branches)

    def branch_candidates(self, z) -> list[np.ndarray]:
        """The closed-form branches of Φ⁻¹ at z, one candidate state each (NaN where a branch is
        not defined); empty when sympy found no cheap closed form.

        Parameters
        ----------
        z : numpy.ndarray, (n,)
            Linear coordinates (floats; not checked).

        Returns
        -------
        list of numpy.ndarray, (n,)

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = ex.linearization.numeric()
        >>> any(np.allclose(c, ex.x0) for c in num.branch_candidates(num.phi(ex.x0)))
        True
        """
        with np.errstate(all="ignore"):
            return [f(z, self.values)[:, 0] for f in self.compiled.branches]

    def feedback(self, x, v) -> np.ndarray:
        """u = α(x) + β(x)v (not checked for regularity: see :meth:`check_regular`).

        Parameters
        ----------
        x : numpy.ndarray, (n,)
            A state (floats; not checked).
        v : numpy.ndarray, (m,)
            The new input.

        Returns
        -------
        numpy.ndarray, (m,)

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.linearization.numeric().feedback(ex.x0, [0.0, 0.0]).tolist()
        [0.0, 0.0]
        """
        return self.compiled.feedback(x, v, self.values)[:, 0]

    def gain_law(self, x, gains) -> np.ndarray:
        """u = α(x) + β(x)KΦ(x), the linear law v = Kz applied through the feedback.

        Parameters
        ----------
        x : numpy.ndarray, (n,)
            A state (floats; not checked).
        gains : sequence of float, (m·n,)
            K (m×n) flattened row by row.

        Returns
        -------
        numpy.ndarray, (m,)

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = ex.linearization.numeric()
        >>> K = ex.linearization.pole_placement(-1)
        >>> u = num.gain_law(ex.x0, K.ravel())
        >>> bool(np.allclose(u, num.feedback(ex.x0, K @ num.phi(ex.x0))))
        True
        """
        return self.compiled.gain_law(x, gains, self.values)[:, 0]

    def closed_rhs(self, x, gains) -> list[float]:
        """f + g(α + βKΦ) at x: the continuous closed loop under v = Kz (pure Python floats,
        for ODE solvers that call it once per stage).

        Parameters
        ----------
        x : sequence of float, (n,)
            A state.
        gains : sequence of float, (m·n,)
            K flattened row by row.

        Returns
        -------
        list of float, (n,)

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = ex.linearization.numeric()
        >>> K = ex.linearization.pole_placement(-1).ravel()
        >>> len(num.closed_rhs(list(ex.x0), list(K)))
        5
        """
        return self.compiled.closed_rhs(x, gains, self.values)

    def __repr__(self) -> str:
        return f"LinearizationNumeric({self.system.name!r}, {self.values!r})"
