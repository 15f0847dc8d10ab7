"""The linearization z = Φ(x), u = α(x) + β(x)v of a system by linearizing outputs: its
symbolic objects, its singular set and its numeric side (Φ, Φ⁻¹ by Newton's method, the
regularity check, pole placement in z)."""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from .. import _singular
from .._branches import branch_through
from .._frozen import Frozen, Memo
from .._params import ParameterValues, param_point
from .._sym import as_count, as_point, fresh_symbols, residual_is_zero
from ..budget import Budget
from ..errors import InvalidInputError
from ..geometry import jacobian
from ..verdict import Verdict
from .formulas import (FLOAT_CAVEAT, Degree, bound_text, check_at_points, closed_loop_degree,
                       determinant, field_residual, grid_size, is_rational_data, mat_add, mat_mul,
                       numeric_matrix, schwartz_zippel)
from .law import FeedbackLaw
from .numeric_side import CompiledLinearization, LinearizationNumeric
from .static import brunovsky

if TYPE_CHECKING:  # the law module imports this one
    from .law import FeedbackLaw

#: How many parameter values :meth:`Linearization.numeric` keeps a bound object for.
NUMERIC_CACHE_SIZE = 32


class Linearization(Frozen):
    """z = Φ(x) and u = α(x) + β(x)v that turn ``system`` into dz/dt = Az + Bv.

    Built by :func:`linearize_by_outputs`, which checks what the constructor takes on trust.
    The symbols ``v`` and ``z`` are named v1.., z1.. unless the system uses those names, in
    which case they get underscores. Immutable.

    Parameters
    ----------
    system : ControlAffineSystem
    outputs : sequence of sympy expressions
        The linearizing outputs y_1, …, y_m.
    degrees : sequence of int
        Their relative degrees r_1, …, r_m (Σ r_j = n).
    phi : sympy Matrix
        Φ = (y_j, L_f y_j, …, L_f^{r_j−1} y_j)_j, n×1.
    gamma : sympy Matrix
        The decoupling matrix Γ = [L_{g_k} L_f^{r_j−1} y_j], m×m.
    alpha, beta : sympy Matrix
        α = −Γ⁻¹(L_f^{r_j} y_j)_j (m×1) and β = Γ⁻¹ (m×m).

    Attributes
    ----------
    system : ControlAffineSystem
    outputs : tuple
    relative_degrees : tuple of int
    phi, decoupling_matrix, alpha, beta : sympy ImmutableMatrix
        Φ, Γ, α, β.
    A, B : sympy ImmutableMatrix
        The Brunovsky pair of :func:`brunovsky`.
    v, z : tuple of sympy Symbol
        The new inputs and the linear coordinates.
    jacobian : sympy ImmutableMatrix
        DΦ.
    feedback : sympy ImmutableMatrix
        u = α + βv in (x, v).
    singular_set : tuple of sympy expressions
        The factors of det DΦ · det Γ that can vanish: their zeros are the singular points.
    singular_parameters : tuple of sympy expressions
        The factors in the parameters alone.

    See Also
    --------
    fldisc.linearize_by_outputs : The linearization Φ, α, β from linearizing outputs.
    fldisc.FeedbackLaw : The linearizing feedback with a linear law v = Kz.
    fldisc.lift_map : The lift of a discretization map through Φ.

    Notes
    -----
    Equality is identity: a linearization holds work derived from its inputs (compiled
    callables, caches), and two built separately are different objects even from equal inputs.

    Examples
    --------
    >>> import fldisc as fd
    >>> lin = fd.examples.paper_example().linearization
    >>> lin.relative_degrees, lin.phi.T
    ((3, 2), Matrix([[x1 - x2**2, x2, w*x4 + x3, x4, w*x3 + w]]))
    >>> lin.singular_set, lin.z
    ((-w*x4 + x3 + 1,), (z1, z2, z3, z4, z5))
    """

    def __init__(self, system, outputs, degrees, phi, gamma, alpha, beta):
        self.system = system
        self.outputs = tuple(outputs)
        self.relative_degrees = tuple(degrees)
        self.phi = sp.ImmutableMatrix(phi)
        self.decoupling_matrix = sp.ImmutableMatrix(gamma)
        self.alpha = sp.ImmutableMatrix(alpha)
        self.beta = sp.ImmutableMatrix(beta)
        self.A, self.B = brunovsky(degrees)
        taken = system.symbol_names
        self.v = fresh_symbols("v", system.m, taken, real=True)
        self.z = fresh_symbols("z", system.n, taken | {s.name for s in self.v}, real=True)
        self._numeric_memo = Memo(maxsize=NUMERIC_CACHE_SIZE)
        self._freeze()

    @cached_property
    def jacobian(self) -> sp.ImmutableMatrix:
        """DΦ."""
        return sp.ImmutableMatrix(jacobian(self.phi, self.system.x))

    @cached_property
    def feedback(self) -> sp.ImmutableMatrix:
        """u = α(x) + β(x)v as an expression in (x, v)."""
        return sp.ImmutableMatrix((self.alpha + self.beta * sp.Matrix(self.v)).applyfunc(sp.cancel))

    @cached_property
    def _singular(self) -> _singular.SingularSet:
        return _singular.singular_set(self._det_jacobian, self._det_gamma, self.system)

    @cached_property
    def _det_jacobian(self) -> sp.Expr:
        """det DΦ (see :func:`~fldisc.linearization.formulas.determinant`)."""
        return determinant(self.jacobian, self.system.x + self.system.params)

    @cached_property
    def _det_gamma(self) -> sp.Expr:
        """det Γ."""
        return determinant(self.decoupling_matrix, self.system.x + self.system.params)

    @property
    def singular_set(self) -> tuple[sp.Expr, ...]:
        """Factors of det DΦ and det Γ that can vanish at some state: the singular set is the
        union of their zero sets (factors that never vanish — exp(x), 1 + x², sin² + cos² — and
        factors in the parameters alone are left out)."""
        return self._singular.factors

    @property
    def singular_parameters(self) -> tuple[sp.Expr, ...]:
        """Factors of det DΦ · det Γ in the parameters alone: parameter values where they vanish
        make Φ or the feedback singular at every state."""
        return self._singular.parameter_factors

    def verify(self, method: str = "numeric", points: int = 3, params=None, seed: int = 0,
               progress=None, timeout=None) -> Verdict:
        """Check DΦ(f + g(α + βv)) = AΦ + Bv: at random points (default) or symbolically.

        ``method="numeric"`` evaluates both sides at ``points`` random points of the states, the
        new inputs v and the parameters (their values when ``params`` is given, random values
        otherwise). For rational data the values are exact rationals: a failure is then exact,
        and a success is wrong with probability at most the Schwartz–Zippel bound the reason
        states (see :mod:`fldisc.linearization.formulas`). Other data are evaluated at 30
        digits, and the reason says that no bound is claimed. ``method="symbolic"`` proves the
        identity: in the field of rational functions for rational data, else by cancelling and
        simplifying each entry of the residual (which can take long).

        Parameters
        ----------
        method : {"numeric", "symbolic"}, optional
            How to check (default "numeric").
        points : int, optional
            Number of random points (numeric; default 3).
        params : mapping, optional
            Parameter values (numeric; default: random values at each point).
        seed : int, optional
            Seed of the points.
        progress : None, True, callable or Budget, optional
            Progress reports (see :class:`fldisc.budget.Budget`); a callable may raise to stop.
        timeout : float, optional
            Seconds allowed; TimeLimitError names the step reached.

        Returns
        -------
        Verdict
            ``steps`` holds the worst residual (numeric) or ``("residual", matrix)``
            (symbolic); on failure the witness is the failing point (numeric) or the residual
            (symbolic).

        Raises
        ------
        InvalidInputError
            When ``method`` is unknown or ``points`` is not an integer ≥ 1.
        ParameterError
            When ``params`` names an unknown parameter or holds a bad value.
        UndecidedError
            When too few random points lie in the domain.
        TimeLimitError
            When ``timeout`` runs out.

        Examples
        --------
        >>> import fldisc as fd
        >>> lin = fd.examples.paper_example().linearization
        >>> v = lin.verify()
        >>> bool(v), "Schwartz–Zippel" in v.reason
        (True, True)
        >>> bool(lin.verify(method="symbolic"))
        True
        """
        owner = f"verify ({self.system.name})"
        if method not in ("numeric", "symbolic"):
            raise InvalidInputError(f"{owner}: method must be 'numeric' or 'symbolic', got {method!r}")
        points = as_count(points, "points", owner)
        pp = param_point(self.system.params, params, owner)
        with Budget(owner, progress, timeout, total=points if method == "numeric" else 2) as budget:
            if method == "symbolic":
                return self._verify_symbolic(budget)
            return self._verify_numeric(points, pp, seed, budget)

    @cached_property
    def _closed_parts(self):
        """(DΦ, f, g, α, β, Φ): what the identity of :meth:`verify` is made of."""
        s = self.system
        return self.jacobian, s.f, s.g, self.alpha, self.beta, self.phi

    @cached_property
    def _residual_degree(self) -> Degree:
        return closed_loop_degree(self)

    def _verify_numeric(self, points, pp, seed, budget) -> Verdict:
        s = self.system
        free = tuple(s.x) + tuple(p for p in s.params if p not in pp) + tuple(self.v)
        parts = self._closed_parts
        A, B = self.A, self.B
        v_syms = self.v

        def evaluate(point):
            full = {**pp, **point}
            vals = [numeric_matrix(M, full) for M in parts]
            if any(x is None for x in vals):
                return None
            J, f, g, alpha, beta, phi = vals
            v = [[full[q]] for q in v_syms]
            u = mat_add(alpha, mat_mul(beta, v))
            lhs = mat_mul(J, mat_add(f, mat_mul(g, u)))
            rhs = mat_add(mat_mul(A.tolist(), phi), mat_mul(B.tolist(), v))
            return [r[0] for r in lhs], [r[0] for r in rhs]

        budget.step("the residual at random points")
        rational = is_rational_data([e for M in parts for e in M], tuple(s.x) + tuple(s.params))
        check = check_at_points(evaluate, free, points, seed, budget,
                                "DΦ(f + g(α + βv)) − (AΦ + Bv)", small=not rational)
        where = "at the given parameter values" if pp else "with random parameter values" \
            if s.params else ""
        steps = (("numeric: max relative residual", check.worst),)
        if check.holds:
            if check.exact and rational:
                d = self._residual_degree
                tail = bound_text(schwartz_zippel(d.num, d.den, check.points, grid_size(free)),
                                  d.num, check.points)
            else:
                tail = FLOAT_CAVEAT
            return Verdict(True, f"DΦ(f + g(α + βv)) − (AΦ + Bv) vanishes at {check.points} random "
                                 f"points {where}".rstrip() + f"; {tail}", steps=steps)
        how = "exactly (rational arithmetic)" if check.exact else "in 30-digit floating point"
        return Verdict(False, f"DΦ(f + g(α + βv)) − (AΦ + Bv) is not zero at a random point, "
                              f"computed {how}: relative residual {check.worst:.1e}",
                       witness=check.witness, steps=steps)

    def _verify_symbolic(self, budget) -> Verdict:
        s = self.system
        budget.step("the residual in the field of rational functions")
        res = field_residual(self)
        if res is None:
            budget.step("the residual, simplified entry by entry")
            lhs = self.jacobian * (s.f + s.g * self.feedback)
            rhs = self.A * self.phi + self.B * sp.Matrix(self.v)
            zero, res = residual_is_zero(lhs - rhs)
            how = "simplifies to zero (symbolic)"
        else:
            zero = all(e == 0 for e in res)
            how = "is zero in the field of rational functions (exact)"
        res = sp.ImmutableMatrix(res)
        if zero:
            return Verdict(True, f"DΦ(f + g(α + βv)) − (AΦ + Bv) {how}", steps=(("residual", res),))
        return Verdict(False, "the residual DΦ(f + g(α + βv)) − (AΦ + Bv) does not simplify to zero",
                       witness=res, steps=(("residual", res),))

    # --- numeric side -----------------------------------------------------------------------
    @cached_property
    def _compiled(self) -> CompiledLinearization:
        return CompiledLinearization(self, self._det_jacobian, self._det_gamma)

    def numeric(self, params=None) -> LinearizationNumeric:
        """The numeric side bound to parameter values: Φ, DΦ, Φ⁻¹ by Newton's method, the
        feedback and the singular set as float callables (see :class:`LinearizationNumeric`).

        The compiled functions are shared by every set of values; the bound object is kept per
        set of values (the last NUMERIC_CACHE_SIZE sets), so repeated calls are cheap. Thread-safe.

        Parameters
        ----------
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        LinearizationNumeric

        Raises
        ------
        ParameterError
            When ``params`` is missing a value or holds a bad one.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.kinematic_car()
        >>> num = ex.linearization.numeric({"L": 2.5})
        >>> num.values, num is ex.linearization.numeric({"L": 2.5})
        (ParameterValues(L=2.5), True)
        >>> num.phi(ex.x0).round(3).tolist()
        [-1.0, 1.0, 0.0, 1.0, 0.0, 0.0]
        """
        values = ParameterValues(self.system.params, self.system.param_values(params))
        return self._numeric_memo.get(values, lambda: LinearizationNumeric(self, values, self._compiled))

    def phi_numeric(self, x, params=None) -> np.ndarray:
        """Φ(x) as a float array.

        Parameters
        ----------
        x : array-like, (n,)
            A state.
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        numpy.ndarray, (n,)
            z = Φ(x) (not checked for regularity; NaN outside the domain).

        Raises
        ------
        DimensionError, NonFiniteError
            When x has the wrong shape or is not finite.
        ParameterError
            When ``params`` is missing a value or holds a bad one.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> ex.linearization.phi_numeric(ex.x0).round(3).tolist()
        [0.46, 0.2, 0.1, 0.2, 0.0]
        """
        num = self.numeric(params)
        return num.phi(num.point(x))

    def check_regular(self, x, params=None) -> None:
        """Raise if ``x`` is not a regular point: DomainError when x breaks the system's declared
        domain or Φ or its Jacobian is not real and finite there, SingularPointError when a factor of the singular
        set vanishes there (within 10⁻¹⁰ relative) or a parameter factor vanishes.

        Parameters
        ----------
        x : array-like, (n,)
            A state.
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        None

        Raises
        ------
        SingularPointError
            When a factor of the singular set (or a parameter factor) vanishes at x.
        DomainError
            When x breaks the system's declared domain (a state's sign assumption, an even
            root's or a logarithm's argument), or Φ or DΦ is not real and finite at x.
        DimensionError, NonFiniteError, ParameterError
            When x or ``params`` is malformed.

        Examples
        --------
        The singular set of Example 1 is 1 + x3 − w·x4 = 0:

        >>> import fldisc as fd
        >>> lin = fd.examples.paper_example().linearization
        >>> lin.check_regular([0.5, 0.2, 0.1, 0.2, 0.0])
        >>> lin.check_regular([0.0, 0.0, -1.0, 0.0, 0.0])
        Traceback (most recent call last):
        ...
        fldisc.errors.SingularPointError: Example 1 extended by one integrator on u2: -w*x4 + x3 + 1 = 0 at x = [0.0, 0.0, -1.0, 0.0, 0.0]: the point lies on the singular set {-w*x4 + x3 + 1 = 0}
        """
        num = self.numeric(params)
        num.check_regular(num.point(x))

    def inverse(self, z, guess, params=None, tol: float = 1e-13, maxiter: int = 50) -> np.ndarray:
        """Φ⁻¹(z) by Newton's method from ``guess``: the branch of the inverse through ``guess``
        (continued from it). Raises SingularPointError if DΦ is singular along the way and
        ConvergenceError if the iteration does not reach ``tol`` (relative) within ``maxiter``.

        Parameters
        ----------
        z : array-like, (n,)
            Linear coordinates.
        guess : array-like, (n,)
            A regular state near the wanted preimage.
        params : mapping, optional
            Values of the system's parameters (required when it has any).
        tol : float, optional
            Converged when max|Φ(x) − z| ≤ tol·(1 + max|z|) (default 1e-13).
        maxiter : int, optional
            Newton updates allowed (default 50).

        Returns
        -------
        numpy.ndarray, (n,)
            x with Φ(x) = z.

        Raises
        ------
        NonFiniteError
            When z or ``guess`` is not finite.
        DimensionError
            When z or ``guess`` has not n entries.
        SingularPointError, DomainError
            When ``guess`` is not a regular point, or DΦ is singular along the iteration.
        ConvergenceError
            When Newton's method does not converge.
        ParameterError
            When ``params`` is missing a value or holds a bad one.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> lin = ex.linearization
        >>> x = lin.inverse(lin.phi_numeric(ex.x0), guess=ex.x0 + 0.01)
        >>> bool(np.allclose(x, ex.x0))
        True
        """
        num = self.numeric(params)
        return num.inverse(num.point(z, "z"), num.point(guess, "guess"), tol, maxiter)

    def inverse_expr(self, at) -> sp.ImmutableMatrix | None:
        """The closed-form Φ⁻¹(z) (in the symbols ``self.z``) on the branch through ``at``, or
        None when sympy finds no closed form. The branch is the solution that maps Φ(at) back to
        ``at``. This is for reading; simulations follow Φ⁻¹ by Newton's method.

        Parameters
        ----------
        at : sequence of n numbers
            A state on the wanted branch.

        Returns
        -------
        sympy ImmutableMatrix or None
            Φ⁻¹(z), n×1 in ``self.z``; remembered per ``at``.

        Raises
        ------
        SingularPointError
            When closed forms exist but none of them passes through ``at``.
        DimensionError, NonFiniteError, InvalidInputError
            When ``at`` has the wrong length, is not finite, or holds a non-number.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> inv = ex.linearization.inverse_expr(ex.x0)
        >>> inv[:2, 0].T
        Matrix([[z1 + z2**2, z2]])
        """
        point = as_point(self.system.x, at, "at", "inverse_expr")
        key = ("inverse_expr", tuple(point.values()))
        return self._memoized(key, lambda: branch_through(self, tuple(point.values())))

    def pole_placement(self, poles) -> np.ndarray:
        """The gain K (m×n floats) of v = Kz that gives dz/dt = (A + BK)z the ``poles``: a
        sequence of n numbers assigned chain by chain in the order of Φ (complex ones in
        conjugate pairs within a chain), or one number for all. On a chain of length r with
        poles p_1..p_r, v_j = −(c_0 z_1 + … + c_{r−1} z_r) with Π(s − p_i) = s^r + c_{r−1}s^{r−1}
        + … + c_0.

        Parameters
        ----------
        poles : number or sequence of n numbers
            The closed-loop poles, chain by chain; one number is used for every pole.

        Returns
        -------
        numpy.ndarray, (m, n)
            The gain K (zero outside each chain's block).

        Raises
        ------
        InvalidInputError
            When there are not n finite poles, or a chain's poles are not closed under
            conjugation.

        Examples
        --------
        >>> import fldisc as fd
        >>> lin = fd.examples.paper_example().linearization
        >>> lin.pole_placement(-1).tolist()
        [[-1.0, -3.0, -3.0, 0.0, 0.0], [0.0, 0.0, 0.0, -1.0, -2.0]]
        >>> lin.pole_placement([-1, -2, -3, -1 + 1j, -1 - 1j]).tolist()   # s² + 2s + 2 on chain 2
        [[-6.0, -11.0, -6.0, 0.0, 0.0], [0.0, 0.0, 0.0, -2.0, -2.0]]
        """
        n, m = self.system.n, self.system.m
        if isinstance(poles, (int, float, complex, np.number)) and not isinstance(poles, bool):
            poles = [poles] * n
        poles = np.asarray(poles, dtype=complex).ravel()
        if poles.shape != (n,) or not np.all(np.isfinite(poles)):
            raise InvalidInputError(f"pole_placement: give {n} finite poles (or one), got {poles.tolist()}")
        K = np.zeros((m, n))
        start = 0
        for j, r in enumerate(self.relative_degrees):
            coeffs = np.poly(poles[start:start + r])  # s^r + c_{r−1}s^{r−1} + … + c_0
            if np.max(np.abs(coeffs.imag)) > 1e-9 * (1 + np.max(np.abs(coeffs))):
                raise InvalidInputError(f"pole_placement: the poles of chain {j + 1} "
                                        f"{poles[start:start + r].tolist()} are not closed under conjugation")
            K[j, start:start + r] = -coeffs.real[::-1][:r]
            start += r
        return K

    def controller(self, K, params=None) -> "FeedbackLaw":
        """The state feedback μ(x) = α(x) + β(x)·K·Φ(x) (v = Kz) as a :class:`FeedbackLaw`;
        ``params`` are the values of the system's parameters, if it has any.

        Parameters
        ----------
        K : array-like or sympy Matrix, (m, n)
            The gain of v = Kz.
        params : mapping, optional
            Values of the system's parameters (required when it has any).

        Returns
        -------
        FeedbackLaw

        Raises
        ------
        DimensionError, NotSympyError, NonFiniteError
            When K is not a finite m×n matrix of numbers.
        ParameterError
            When ``params`` is missing a value or holds a bad one.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> law = ex.linearization.controller(ex.linearization.pole_placement(-1))
        >>> law(ex.x0).round(4).tolist()
        [-1.3236, -0.1818]
        """
        return FeedbackLaw(self, K, params)

    def __repr__(self) -> str:
        return (f"Linearization({self.system.name!r}, outputs={list(self.outputs)}, "
                f"relative degrees={self.relative_degrees})")
