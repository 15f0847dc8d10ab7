"""Static feedback linearization in continuous time (paper: ``def: static FL``, the dynamic
feedback linearization definition and Example 1).

- :func:`static_fl_test`: the Jakubczyk–Respondek / Hunt–Su–Meyer conditions on the
  distributions G_i = span{ad_f^j g_k : 0 ≤ j ≤ i, 1 ≤ k ≤ m}.
- :func:`linearize_by_outputs`: from linearizing outputs y_1..y_m with vector relative degree
  (r_1, …, r_m), Σ r_j = n, build z = Φ(x) = (y_j, L_f y_j, …, L_f^{r_j−1} y_j)_j and the feedback
  u = α(x) + β(x)v, α = −Γ⁻¹ (L_f^{r_j} y_j)_j, β = Γ⁻¹, with Γ = [L_{g_k} L_f^{r_j−1} y_j] the
  decoupling matrix, so that DΦ(f + g(α + βv)) = AΦ + Bv with (A, B) in Brunovsky form.

The numeric side of a :class:`Linearization` (Φ, its inverse by Newton's method, the regularity
check) takes the system's parameter values as ``params={symbol or name: value}``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

import numpy as np
import sympy as sp

from . import _singular
from ._frozen import Frozen
from ._params import param_point
from ._sym import (GENERIC_POINTS, as_count, as_matrix, as_point, check_symbols, fresh_symbols,
                   generic_rank, rank_at, residual_is_zero)
from .errors import (DimensionError, InvalidInputError, NonFiniteError, RelativeDegreeError,
                     SingularDecouplingError)
from .geometry import Distribution, ad, jacobian, lie_derivative
from .numeric import compile_batch, compile_matrix, newton
from .systems import ControlAffineSystem
from .verdict import Verdict


def require_system(system, owner: str) -> ControlAffineSystem:
    """``system`` if it is a ControlAffineSystem, else InvalidInputError naming ``owner``.

    Parameters
    ----------
    system : object
        What a caller was given as the system.
    owner : str
        The caller's name, for the message.

    Returns
    -------
    ControlAffineSystem
        ``system`` itself.

    Raises
    ------
    InvalidInputError
        When ``system`` is not a ControlAffineSystem.

    Examples
    --------
    >>> from fldisc.linearization import require_system
    >>> require_system("pendulum", "static_fl_test")
    Traceback (most recent call last):
    ...
    fldisc.errors.InvalidInputError: static_fl_test: expected a ControlAffineSystem as the system, got str 'pendulum'
    """
    if not isinstance(system, ControlAffineSystem):
        raise InvalidInputError(f"{owner}: expected a ControlAffineSystem as the system, got "
                                f"{type(system).__name__} {system!r:.80}")
    return system


def _substituted(system, params, owner):
    """(f, g, rational parameter point) with the given parameter values substituted."""
    pp = param_point(system.params, params, owner)
    return sp.Matrix(system.f).xreplace(pp), sp.Matrix(system.g).xreplace(pp), pp


def static_fl_test(system: ControlAffineSystem, at=None, params=None) -> Verdict:
    """Whether ``system`` is locally static feedback linearizable (generically, or near ``at``).

    Conditions (Jakubczyk & Respondek 1980; Hunt, Su & Meyer 1983): each G_i has constant rank,
    G_{n−1} has rank n, and G_i is involutive for i ≤ n − 2.

    Parameters
    ----------
    system : ControlAffineSystem
    at : sequence of n numbers, optional
        An operating point: generic ranks are then decided at random points near it (inside the
        domain of the fields), and the rank of every G_i must equal its generic rank at ``at``
        itself, which makes the ranks constant near ``at``.
    params : mapping, optional
        Values of the system's parameters; without them the parameters stay generic.

    Returns
    -------
    Verdict
        ``steps`` holds, for each i, the fields spanning G_i, its rank and the involutivity
        verdict; a failure's witness is the first bracket that leaves its G_i (a dict with i, a,
        b, bracket), or a rank drop.

    Raises
    ------
    InvalidInputError
        When ``system`` is not a ControlAffineSystem, or ``at`` holds a non-number.
    DimensionError
        When ``at`` does not have n coordinates.
    NonFiniteError
        When ``at`` is not finite.
    ParameterError
        When ``params`` is missing a value, names an unknown parameter or holds a bad value.
    DomainError
        When the fields are not real and finite at ``at``.
    UndecidedError
        When no sampled point lies in the domain of the fields (give ``at``).

    Examples
    --------
    Example 1 of the paper is not static feedback linearizable (G_0 = span{g_1, g_2} is not
    involutive); its extension by one integrator on u2 is:

    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> v = fd.static_fl_test(ex.system)
    >>> bool(v), v.witness["i"]
    (False, 0)
    >>> bool(fd.static_fl_test(ex.extended))
    True
    """
    system = require_system(system, "static_fl_test")
    x, n = system.x, system.n
    f, g, pp = _substituted(system, params, "static_fl_test")
    point = None if at is None else as_point(x, at, "at", "static_fl_test")
    near = None if point is None else {**point, **pp}
    generic = [p for p in system.params if p not in pp]
    where = "generically" if point is None else f"near {tuple(point.values())}"
    last = [sp.ImmutableMatrix(g[:, k]) for k in range(system.m)]  # ad_f^i g_k
    fields = list(last)
    steps = []
    for i in range(n):
        if i > 0:
            last = [sp.ImmutableMatrix(ad(f, gk, x)) for gk in last]
            fields += last
        G = Distribution(fields, x, generic, near=near)
        rank = G.rank()
        step = {"i": i, "fields": tuple(fields), "rank": rank}
        steps.append(step)
        if point is not None:
            at_point = G.matrix.xreplace(point)
            r_op = generic_rank(at_point, generic, what=f"G_{i} at the operating point") if generic \
                else rank_at(at_point, {}, f"G_{i} at the operating point")
            if r_op != rank:
                return Verdict(False, f"G_{i} has generic rank {rank} but rank {r_op} at "
                                      f"{tuple(point.values())}: its rank is not constant there",
                               witness=("rank drop", i, point), steps=tuple(steps))
        if i <= n - 2:
            inv = G.is_involutive()
            step["involutive"] = inv
            if not inv:
                w = inv.witness
                return Verdict(False, f"G_{i} is not involutive: the bracket of two of its fields "
                                      f"leaves it (generic rank, {GENERIC_POINTS} random rational points)",
                               witness={"i": i, "a": w.a, "b": w.b, "bracket": w.bracket},
                               steps=tuple(steps))
    if steps[-1]["rank"] < n:
        return Verdict(False, f"G_{n - 1} has rank {steps[-1]['rank']} < n = {n}: not controllable "
                              f"in the sense of the test", witness=("rank", n - 1), steps=tuple(steps))
    return Verdict(True, f"G_0..G_{n - 2} involutive, G_{n - 1} of rank {n} ({where}; generic ranks "
                         f"at {GENERIC_POINTS} random rational points)", steps=tuple(steps))


def brunovsky(degrees: Sequence[int]) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(A, B) of the Brunovsky form with chains of the given lengths, in the order of Φ.

    Chain j of length r_j contributes ż_i = z_{i+1} within the chain and ż_last = v_j.

    Parameters
    ----------
    degrees : sequence of int
        The chain lengths (relative degrees) r_1, …, r_m, each ≥ 1.

    Returns
    -------
    A, B : sympy ImmutableMatrix
        n×n and n×m, n = Σ r_j.

    Raises
    ------
    InvalidInputError
        When ``degrees`` is empty, not a sequence, or holds a non-positive or non-integer entry.

    Examples
    --------
    >>> import fldisc as fd
    >>> A, B = fd.brunovsky([2, 1])
    >>> A.tolist(), B.tolist()
    ([[0, 1, 0], [0, 0, 0], [0, 0, 0]], [[0, 0], [1, 0], [0, 1]])
    """
    if isinstance(degrees, (str, bytes)) or not isinstance(degrees, Sequence) or not degrees:
        raise InvalidInputError(f"brunovsky: degrees must be a non-empty sequence of positive integers, "
                                f"got {degrees!r}")
    degrees = [as_count(r, "each chain length", "brunovsky") for r in degrees]
    n, m = sum(degrees), len(degrees)
    A, B = sp.zeros(n, n), sp.zeros(n, m)
    row = 0
    for j, r in enumerate(degrees):
        for k in range(r - 1):
            A[row + k, row + k + 1] = 1
        B[row + r - 1, j] = 1
        row += r
    return sp.ImmutableMatrix(A), sp.ImmutableMatrix(B)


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
        return _singular.singular_set(self._det_jacobian, self.decoupling_matrix.det(method="berkowitz"),
                                      self.system)

    @cached_property
    def _det_jacobian(self) -> sp.Expr:
        """det DΦ (division-free Berkowitz expansion, then cancelled)."""
        return sp.cancel(self.jacobian.det(method="berkowitz"))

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

    def verify(self) -> Verdict:
        """DΦ(f + g(α + βv)) − (AΦ + Bv), simplified entry by entry; holds iff it is zero.

        Returns
        -------
        Verdict
            ``steps`` holds ``("residual", matrix)``; on failure the witness is the simplified
            residual.

        Examples
        --------
        >>> import fldisc as fd
        >>> bool(fd.examples.paper_example().linearization.verify())
        True
        """
        s = self.system
        lhs = self.jacobian * (s.f + s.g * self.feedback)
        rhs = self.A * self.phi + self.B * sp.Matrix(self.v)
        zero, res = residual_is_zero(lhs - rhs)
        if zero:
            return Verdict(True, "DΦ(f + g(α + βv)) − (AΦ + Bv) simplifies to zero (symbolic)",
                           steps=(("residual", sp.ImmutableMatrix(res)),))
        return Verdict(False, "the residual DΦ(f + g(α + βv)) − (AΦ + Bv) does not simplify to zero",
                       witness=sp.ImmutableMatrix(res), steps=(("residual", sp.ImmutableMatrix(res)),))

    # --- numeric side: public methods take params={...}; the _-methods a tuple of floats -------
    @cached_property
    def _phi_fun(self):
        return compile_matrix(self.phi, self.system.x, self.system.params)

    @cached_property
    def _dphi_fun(self):
        return compile_matrix(self.jacobian, self.system.x, self.system.params)

    @cached_property
    def _phi_batch(self):
        """Φ on a batch of points: (P, n) → (P, n)."""
        return compile_batch(self.phi, self.system.x, self.system.params)

    @cached_property
    def _factors_batch(self):
        """The factors of the singular set on a batch of points: (P, n) → (P, f)."""
        return compile_batch(sp.Matrix(list(self.singular_set) or [1]), self.system.x, self.system.params)

    @cached_property
    def _gain_law(self):
        """(x, gains, params) ↦ α(x) + β(x)KΦ(x) with the m×n gain flattened: one compiled law
        for every gain."""
        s = self.system
        ks = [sp.Dummy(f"k{i}") for i in range(s.m * s.n)]
        law = self.alpha + self.beta * sp.Matrix(s.m, s.n, ks) * self.phi
        return compile_matrix(law, s.x, ks, s.params)

    @cached_property
    def _closed_rhs(self):
        """(x, gains, params) ↦ f + g(α + βKΦ), as a list of floats (pure Python: the continuous
        closed loop of a reference solution, for every gain)."""
        from .numeric import compile_scalar

        s = self.system
        ks = [sp.Dummy(f"k{i}") for i in range(s.m * s.n)]
        law = self.alpha + self.beta * sp.Matrix(s.m, s.n, ks) * self.phi
        closed = s.rhs.xreplace(dict(zip(s.u, law)))
        return compile_scalar(sp.Matrix(closed), s.x, ks, s.params)

    @cached_property
    def _feedback_fun(self):
        """(x, v, params) ↦ α(x) + β(x)v."""
        return compile_matrix(self.feedback, self.system.x, self.v, self.system.params)

    @cached_property
    def _regularity_fun(self):
        """(Φ, det DΦ, det Γ, the factors, the parameter factors) at a point."""
        s = self.system
        parts = list(self.phi) + [self._det_jacobian, self.decoupling_matrix.det(method="berkowitz")]
        parts += list(self.singular_set) + list(self.singular_parameters)
        return compile_matrix(sp.Matrix(parts), s.x, s.params)

    def _point(self, x, what="x") -> np.ndarray:
        x = np.asarray(x, dtype=float) if not isinstance(x, np.ndarray) else x.astype(float)
        if x.shape != (self.system.n,):
            raise DimensionError(f"{self.system.name}: {what} has shape {x.shape}, expected ({self.system.n},)")
        if not np.all(np.isfinite(x)):
            raise NonFiniteError(f"{self.system.name}: the point {what} = {x.tolist()} is not finite")
        return x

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
        return self._phi(self._point(x), self.system.param_values(params))

    def _phi(self, x, pv) -> np.ndarray:
        return self._phi_fun(x, pv)[:, 0]

    def check_regular(self, x, params=None) -> None:
        """Raise if ``x`` is not a regular point: DomainError when Φ or its Jacobian is not real
        and finite there (outside the domain), SingularPointError when a factor of the singular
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
            When Φ or DΦ is not real and finite at x.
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
        self._check_regular(self._point(x), self.system.param_values(params))

    def _check_regular(self, x, pv) -> None:
        _singular.check_point(self, x, pv, self._regularity_fun)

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
        z = self._point(z, "z")
        return self._inverse(z, self._point(guess, "guess"), self.system.param_values(params), tol, maxiter)

    def _inverse(self, z, guess, pv, tol=1e-13, maxiter=50, admissible=None) -> np.ndarray:
        """Φ⁻¹(z) by Newton from ``guess`` (damped and kept where ``admissible`` holds, if given)."""
        self._check_regular(guess, pv)
        return newton(lambda y: self._phi_fun(y, pv)[:, 0] - z, lambda y: self._dphi_fun(y, pv), guess,
                      tol=tol, maxiter=maxiter if admissible is None else 4 * maxiter,
                      scale=1.0 + float(np.max(np.abs(z))), admissible=admissible,
                      what=f"{self.system.name}: Φ⁻¹(z) at z = {z.tolist()} from {guess.tolist()}")

    def _inverse_along(self, z0, z1, start, pv, pieces: int = 8) -> np.ndarray:
        """Φ⁻¹(z1) continued from ``start`` (a preimage of z0) along the segment from z0 to z1,
        in ``pieces`` Newton solves: the branch of Φ⁻¹ followed continuously."""
        y = start
        for s in np.linspace(0.0, 1.0, pieces + 1)[1:]:
            y = self._inverse(z0 + s * (z1 - z0), y, pv)
        return y

    @cached_property
    def _branch_funs(self):
        """Compiled closed-form branches of Φ⁻¹ where they are cheap (see :mod:`fldisc._branches`),
        each (z, params) ↦ x; empty when there are none."""
        from ._branches import closed_form_branches

        branches = closed_form_branches(self.phi, self.system.x, self.z) or []
        return [compile_matrix(sp.Matrix(b), self.z, self.system.params) for b in branches]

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
        from ._branches import branch_through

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
        x = self.linearization._point(x)
        self.linearization._check_regular(x, self.pv)
        return self._fun(x, self.pv)[:, 0]

    def __repr__(self) -> str:
        return f"FeedbackLaw(v = K z, K = {self.gain.tolist()})"


def relative_degree(system: ControlAffineSystem, y, near: dict | None = None) -> tuple[int, list]:
    """The relative degree r of a scalar output y and the chain y, L_f y, …, L_f^{r} y.

    r is the smallest k ≥ 1 such that the row L_g L_f^{k−1} y is not identically zero
    (generically, near ``near`` when given). Raises RelativeDegreeError if there is none up to n.

    Parameters
    ----------
    system : ControlAffineSystem
    y : sympy expression
        The output, in the states (and parameters).
    near : dict, optional
        An operating point {symbol: number}: the rank tests sample near it.

    Returns
    -------
    r : int
    chain : list of sympy expressions
        y, L_f y, …, L_f^r y (r + 1 entries, expanded).

    Raises
    ------
    RelativeDegreeError
        When L_g L_f^k y vanishes identically for every k < n.
    InvalidInputError
        When ``system`` is not a ControlAffineSystem.
    NotSympyError
        When y is not sympy.
    ForeignSymbolError
        When y contains a symbol that is neither a state nor a parameter.
    UndecidedError
        When no sampled point lies in the domain.

    Examples
    --------
    >>> import fldisc as fd
    >>> plant = fd.examples.paper_example().system
    >>> x1, x2, x3, x4 = plant.x
    >>> fd.relative_degree(plant, x1 - x2**2)
    (2, [x1 - x2**2, x2, x3])
    """
    system = require_system(system, "relative_degree")
    x = system.x
    y = as_matrix([y], 1, 1, "the output", system.name)[0]
    check_symbols(y, set(x) | set(system.params), "the output", system.name)
    chain = [sp.expand(y)]
    for r in range(1, system.n + 1):
        row = sp.Matrix([[lie_derivative(chain[-1], system.g_column(k), x) for k in range(system.m)]])
        chain.append(lie_derivative(chain[-1], system.f, x))
        if generic_rank(row, x + system.params, near=near, what=f"L_g L_f^{r - 1} of {y}") > 0:
            return r, chain
    raise RelativeDegreeError(f"{system.name}: the output {y} has no relative degree ≤ n = {system.n}: "
                              f"L_g L_f^k y vanishes identically for k < n")


def linearize_by_outputs(system: ControlAffineSystem, outputs: Sequence, at=None, params=None) -> Linearization:
    """The static feedback linearization of ``system`` with the given linearizing outputs.

    Parameters
    ----------
    system : ControlAffineSystem
    outputs : sequence of m sympy expressions in the states (and parameters)
    at : sequence of n numbers, optional
        An operating point: relative degrees are decided near it, and it must be regular.
    params : mapping, optional
        Parameter values for the check at ``at``.

    Returns
    -------
    Linearization
        Computed once per system and outputs (remembered on the system).

    Raises
    ------
    RelativeDegreeError
        When the outputs have no vector relative degree, or the degrees do not add up to n (the
        message gives the degrees and says what to try).
    SingularDecouplingError
        When the decoupling matrix Γ is singular everywhere.
    SingularPointError, DomainError
        When ``at`` lies on the singular set or outside the domain of Φ.
    InvalidInputError
        When ``system`` is not a ControlAffineSystem or ``outputs`` is not a list.
    DimensionError
        When there is not one output per input, or ``at`` has the wrong length.
    ForeignSymbolError
        When an output contains symbols that are neither states nor parameters.
    ParameterError
        When ``params`` is missing a value or holds a bad one.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> x1, x2, u = sp.symbols("x1 x2 u", real=True)
    >>> pend = fd.ControlAffineSystem([x1, x2], [x2, -sp.sin(x1)], [[0], [1]], [u])
    >>> lin = fd.linearize_by_outputs(pend, [x1])
    >>> lin.phi.T, lin.feedback.T
    (Matrix([[x1, x2]]), Matrix([[v1 + sin(x1)]]))

    The plant of Example 1 needs its compensator: its outputs do not reach n = 4.

    >>> ex = fd.examples.paper_example()
    >>> fd.linearize_by_outputs(ex.system, list(ex.outputs))
    Traceback (most recent call last):
    ...
    fldisc.errors.RelativeDegreeError: Example 1: the outputs [x1 - x2**2, x4] have relative degrees [2, 1], ...
    """
    system = require_system(system, "linearize_by_outputs")
    if isinstance(outputs, sp.MatrixBase):
        outputs = list(outputs)
    if isinstance(outputs, sp.Expr) and system.m == 1:
        outputs = [outputs]
    if not isinstance(outputs, (list, tuple)):
        raise InvalidInputError(f"linearize_by_outputs: outputs must be a list of {system.m} expressions "
                                f"in the states of {system.name}, got {type(outputs).__name__}")
    ys = as_matrix(list(outputs), len(outputs), 1, "outputs", system.name)
    if len(ys) != system.m:
        raise DimensionError(f"{system.name}: {len(ys)} outputs given for m = {system.m} inputs; "
                             f"linearizing outputs come one per input")
    check_symbols(ys, set(system.x) | set(system.params), "outputs", system.name)
    point = None if at is None else as_point(system.x, at, "at", "linearize_by_outputs")
    pp = param_point(system.params, params, "linearize_by_outputs")
    near = None if point is None else {**point, **pp}
    lin = system._memoized(("linearization", tuple(ys)), lambda: _linearize(system, tuple(ys), near))
    if point is not None:
        if pp or not system.params:
            lin.check_regular(at, params)
        else:  # parameters generic: the point must be regular for generic parameter values
            _singular.check_point_generic(lin, point)
    return lin


def _linearize(system: ControlAffineSystem, ys: tuple, near) -> Linearization:
    x = system.x
    degrees, chains = [], []
    for y in ys:
        r, chain = relative_degree(system, y, near)
        degrees.append(r)
        chains.append(chain)
    if sum(degrees) != system.n:
        raise RelativeDegreeError(
            f"{system.name}: the outputs {list(ys)} have relative degrees {degrees}, which add up to "
            f"{sum(degrees)} ≠ n = {system.n}: they do not linearize the whole state. Try outputs of "
            f"higher relative degree (static_fl_test tells whether any exist), or a dynamic compensator "
            f"(integrators on the inputs) and linearize the extended system")
    gamma = sp.Matrix([[lie_derivative(chain[r - 1], system.g_column(k), x) for k in range(system.m)]
                       for chain, r in zip(chains, degrees)])
    if generic_rank(gamma, x + system.params, near=near, what="the decoupling matrix") < system.m:
        raise SingularDecouplingError(
            f"{system.name}: the decoupling matrix Γ = {gamma.tolist()} of the outputs {list(ys)} "
            f"is singular everywhere (det Γ ≡ 0): no vector relative degree; a dynamic compensator "
            f"(an integrator on an input) may help")
    phi = sp.Matrix([c for chain, r in zip(chains, degrees) for c in chain[:r]])
    drift = sp.Matrix([chain[r] for chain, r in zip(chains, degrees)])
    # Γ⁻¹ = adj Γ / det Γ, with Γ known to be invertible (generic rank m): sympy's inv() would
    # first try to prove det Γ ≠ 0 by simplification, which is slow on trigonometric entries.
    det_gamma = sp.cancel(gamma.det(method="berkowitz"))
    beta = (gamma.adjugate(method="berkowitz") / det_gamma).applyfunc(sp.cancel)
    alpha = (-beta * drift).applyfunc(sp.cancel)
    return Linearization(system, ys, degrees, phi, gamma, alpha, beta)
