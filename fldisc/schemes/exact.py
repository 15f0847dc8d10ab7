"""The exact discretization of the linear system in z, lifted back through Φ.

For dz/dt = Az + Bv with v held over a step, z_{k+1} = e^{Ah}z_k + Γ_h B v_k with
Γ_h = ∫₀ʰ e^{As} ds (the book writes A_h = e^{Ah}, B_h = Γ_h B). Written as a control system in
μ_k, with v_k = v̄(ξ_k, μ_k) the new input that μ_k is at ξ_k (the linearizing feedback
μ = α̃(ξ) + β̃(ξ)v at ξ_k, inverted; see :mod:`fldisc.schemes._linear_side`), the lifted scheme is

    Φ(ξ_{k+1}) = e^{Ah}Φ(ξ_k) + Γ_h B v̄(ξ_k, μ_k),

explicit in the chart Φ. Under μ_k = α̃(ξ_k) + β̃(ξ_k)v_k it is the exact flow of the closed loop
with *v* held over the step, i.e. with μ(t) = α̃(ξ(t)) + β̃(ξ(t))v_k varying inside it. A
zero-order hold holds μ instead: as a model of the plant with μ held, it is a scheme of order
one (``book/10_higher_order`` measures it). A is nilpotent (Brunovsky), so e^{Ah} and Γ_h are
polynomials in h.
"""

from __future__ import annotations


import numpy as np
import sympy as sp

from .._sym import as_count, residual_is_zero
from ..budget import Budget
from ..errors import DimensionError, DomainError, InvalidInputError, NonFiniteError, SingularPointError
from ..systems import ControlAffineSystem
from ..verdict import Verdict
from ._linear_side import CompiledLinearForm, identity_check, require_lifting, top_drift
from .discrete import DiscreteSystem, SchemeNumeric, check_step, step_value, suffixed

#: The numeric certificate accepts a relative residual up to this.
CERTIFICATE_TOL = 1e-12


def exact_linear_form(A, B, h) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(e^{Ah}, Γ_h B) with Γ_h = ∫₀ʰ e^{As} ds, for a nilpotent A (finite sums in h).

    Parameters
    ----------
    A : n×n matrix
        Nilpotent (a Brunovsky matrix).
    B : n×m matrix
    h : sympy expression or number
        The step.

    Returns
    -------
    (sympy ImmutableMatrix, sympy ImmutableMatrix)

    Raises
    ------
    InvalidInputError
        When A is not nilpotent.

    Examples
    --------
    >>> import sympy as sp, fldisc as fd
    >>> h = sp.Symbol("h", positive=True)
    >>> Ad, Bd = fd.schemes.exact_linear_form(*fd.brunovsky([2]), h)
    >>> Ad.tolist(), Bd.tolist()
    ([[1, h], [0, 1]], [[h**2/2], [h]])
    """
    A, B = sp.Matrix(A), sp.Matrix(B)
    n = A.rows
    if not (A ** n).is_zero_matrix:
        raise InvalidInputError("exact_linear_form: A must be nilpotent (a Brunovsky matrix)")
    E, G = sp.zeros(n), sp.zeros(n)
    P = sp.eye(n)
    for j in range(n):
        E += P * h ** j / sp.factorial(j)
        G += P * h ** (j + 1) / sp.factorial(j + 1)
        P = P * A
    return sp.ImmutableMatrix(E.applyfunc(sp.expand)), sp.ImmutableMatrix((G * B).applyfunc(sp.expand))


class ExactScheme(CompiledLinearForm, DiscreteSystem):
    """Φ(ξ_{k+1}) = e^{Ah}Φ(ξ_k) + Γ_h B v̄(ξ_k, μ_k) (see the module docstring). Built by
    :func:`lifted_exact`.

    Parameters
    ----------
    system : ControlAffineSystem
    lin : Linearization of ``system``
    hs : sympy Symbol
        The step symbol.
    hv : float or None
        The numeric step.
    name : str

    Attributes
    ----------
    linearization : Linearization
    linear_form : (sympy ImmutableMatrix, sympy ImmutableMatrix)
        (e^{Ah}, Γ_h B) in the step symbol.

    Notes
    -----
    The other attributes are those of :class:`~fldisc.schemes.DiscreteSystem`; ``image_form`` is
    the right-hand side, an expression in (ξ_k, μ_k). The discrete linearizing feedback is
    :meth:`feedback`, μ_k = α̃(ξ_k) + β̃(ξ_k)v_k.

    Examples
    --------
    >>> import fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> fd.schemes.lifted_exact(ex.extended, ex.linearization, 0.01).image_form.shape
    (5, 1)
    """

    def __init__(self, system, lin, hs, hv, name):
        self.linearization = lin
        self.linear_form = exact_linear_form(lin.A, lin.B, hs)
        Ad, Bd = (sp.Matrix(M) for M in self.linear_form)
        psi = sp.Matrix(lin.decoupling_matrix) * sp.Matrix(system.u) + top_drift(lin)
        self._target = sp.ImmutableMatrix(Ad * sp.Matrix(lin.phi) + Bd * psi)
        taken = system.symbol_names | {hs.name}
        xn = suffixed(system.x, "_next", taken)
        residual = sp.Matrix(lin.phi).subs(dict(zip(system.x, xn)), simultaneous=True) - self._target
        super().__init__(system, hs, residual=residual, x_next=xn, h_value=hv, name=name)

    @property
    def chart_form(self):
        """(Q, Φ) with Φ(ξ_{k+1}) = Q(ξ_k, μ_k)."""
        return self._target, self.linearization.phi

    @property
    def image_form(self) -> sp.ImmutableMatrix:
        """Φ(ξ_{k+1}) as an expression in (ξ_k, μ_k)."""
        return self._target

    def linear_matrices(self, h=None) -> tuple[np.ndarray, np.ndarray]:
        """(e^{Ah}, Γ_h B) as float arrays at the step ``h``.

        Parameters
        ----------
        h : float, optional
            The step (default: the scheme's numeric step).

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> s = fd.schemes.lifted_exact(ex.extended, ex.linearization, 0.01)
        >>> Ad, Bd = s.linear_matrices()
        >>> bool(np.isclose(Ad[0, 2], 0.01**2 / 2)), bool(np.isclose(Bd[0, 0], 0.01**3 / 6))
        (True, True)
        """
        return self._linear_matrices(h)

    def feedback(self, xi, v, h=None, params=None) -> np.ndarray:
        """μ_k = α̃(ξ_k) + β̃(ξ_k)v_k (the same at every h).

        Parameters
        ----------
        xi : array-like, (n,)
        v : array-like, (m,)
        h : float, optional
            Not used (the feedback does not depend on the step).
        params : mapping, optional
        progress : None, True, callable or Budget, optional
            Progress reports (see :class:`fldisc.budget.Budget`); a callable may raise to stop.
        timeout : float, optional
            Seconds allowed; TimeLimitError names the step reached.

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        DimensionError, NonFiniteError
            For ξ or v of the wrong shape or not finite.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> s = fd.schemes.lifted_exact(ex.extended, ex.linearization, 0.01)
        >>> bool(np.allclose(s.feedback(ex.x0, [0.0, 0.0]), 0))      # ξ_0 has w = 0, so μ = 0 there
        True
        """
        xi, v = np.asarray(xi, float), np.asarray(v, float)
        if xi.shape != (self.n,) or v.shape != (self.m,):
            raise DimensionError(f"{self.name}: ξ of shape {xi.shape} and v of shape {v.shape}, expected "
                                 f"({self.n},) and ({self.m},)")
        if not (np.all(np.isfinite(xi)) and np.all(np.isfinite(v))):
            raise NonFiniteError(f"{self.name}: ξ = {xi.tolist()}, v = {v.tolist()} is not finite")
        return self.numeric(params).feedback(xi, v)

    def verify(self, at=None, samples: int = 5, h_value: float | None = None, seed: int = 0,
               radius: float = 0.1, params=None, progress=None, timeout=None) -> Verdict:
        """Check that z_{k+1} = e^{Ah}z_k + Γ_h B v_k under μ_k = α̃(ξ_k) + β̃(ξ_k)v_k.

        Symbolic: v̄(ξ, α̃ + β̃v) − v ≡ 0 and V(ξ, μ) = AΦ + Bv̄(ξ, μ). Numeric: at ``samples``
        random regular points within ``radius`` of ``at`` and random v, one step (Newton on Φ)
        compared with e^{Ah}Φ(ξ_k) + Γ_h B v_k to 1e-12 (relative).

        Parameters
        ----------
        at : array-like, (n,), optional
            The centre of the samples (default: the origin).
        samples : int
        h_value : float, optional
            The step (default: the scheme's, else 0.01).
        seed : int
        radius : float
        params : mapping, optional

        Returns
        -------
        Verdict

        Raises
        ------
        InvalidInputError
            For a bad ``radius`` or ``samples``.
        DimensionError, NonFiniteError
            For a bad ``at``.
        SingularPointError
            When ``at`` is singular or too few regular sample points are found.

        Examples
        --------
        >>> import fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> bool(fd.schemes.lifted_exact(ex.extended, ex.linearization, 0.01).verify(at=ex.x0))
        True
        """
        with Budget(f"{self.name}: certificate", progress, timeout) as budget:
            return self._certificate(at, samples, h_value, seed, radius, params, budget)

    def _certificate(self, at, samples, h_value, seed, radius, params, budget) -> Verdict:
        samples = as_count(samples, "samples", f"{self.name}: certificate")
        hv = (self.h_value or 1e-2) if h_value is None else step_value(h_value, f"{self.name}: certificate")
        num = self.numeric(params, hv)
        if isinstance(radius, bool) or not (isinstance(radius, (int, float)) and 0 < radius < np.inf):
            raise InvalidInputError(f"{self.name}: certificate radius must be a positive number, got {radius!r}")
        lin, lnum = self.linearization, num.lin
        center = np.zeros(self.n) if at is None else np.asarray(at, dtype=float)
        if center.shape != (self.n,):
            raise DimensionError(f"{self.name}: certificate at has shape {center.shape}, expected ({self.n},)")
        if not np.all(np.isfinite(center)):
            raise NonFiniteError(f"{self.name}: certificate at = {center.tolist()} is not finite")
        lnum.check_regular(center)
        budget.step("the symbolic identities")
        ok1, r1 = identity_check(lin)
        psi = sp.Matrix(lin.decoupling_matrix) * sp.Matrix(lin.feedback) + top_drift(lin)
        ok2, r2 = residual_is_zero(psi - sp.Matrix(lin.v))
        steps = [("symbolic: V(ξ, μ) − (AΦ + B(Γμ + b))", r1), ("symbolic: v̄(ξ, α̃ + β̃v) − v", r2)]
        Ad, Bd = self.linear_matrices(hv)
        rng = np.random.default_rng(seed)
        worst, worst_point, done = 0.0, None, 0
        for _ in range(20 * samples):
            if done == samples:
                break
            budget.step(f"one step at sample {done + 1} of {samples}")
            xi = center + radius * rng.standard_normal(self.n)
            v = rng.standard_normal(self.m)
            try:
                mu = num.feedback(xi, v)
                xn = num.solve(xi, mu)[:self.n]
            except (SingularPointError, DomainError):
                continue
            z, zn = lnum.phi(xi), lnum.phi(xn)
            err = float(np.max(np.abs(zn - (Ad @ z + Bd @ v))) / (1 + np.max(np.abs(zn))))
            done += 1
            if err >= worst:
                worst, worst_point = err, {"xi": xi, "v": v, "h": hv}
        if done < samples:
            raise SingularPointError(f"{self.name}: too few regular sample points near {center.tolist()} "
                                     f"(radius {radius}); pass a smaller radius or another at=")
        steps.append(("numeric: max relative |Φ(ξ⁺) − (e^(Ah)z + Γ_h B v)|", worst))
        if ok1 and ok2 and worst <= CERTIFICATE_TOL:
            return Verdict(True, f"{self.name}: with μ = α̃(ξ_k) + β̃(ξ_k)v_k, z_(k+1) = e^(Ah)z_k + Γ_h B v_k "
                                 f"holds symbolically and numerically (max relative residual {worst:.1e} at "
                                 f"{samples} points near {np.round(center, 6).tolist()}, h = {hv:g})",
                           steps=tuple(steps))
        return Verdict(False, f"{self.name}: z_(k+1) ≠ e^(Ah)z_k + Γ_h B v_k (max relative residual {worst:.1e})",
                       witness=worst_point, steps=tuple(steps))

    @property
    def numeric_type(self) -> type:
        """:class:`ExactSchemeNumeric`: the step with the linearizing feedback."""
        return ExactSchemeNumeric

    def __repr__(self) -> str:
        return f"ExactScheme({self.system.name!r}, n={self.n}, m={self.m})"


def lifted_exact(system: ControlAffineSystem, lin, h) -> ExactScheme:
    """The exact discretization of dz/dt = Az + Bv (v held) lifted through Φ, as a control system
    in μ: Φ(ξ_{k+1}) = e^{Ah}Φ(ξ_k) + Γ_h B v̄(ξ_k, μ_k) (an :class:`ExactScheme`).

    Parameters
    ----------
    system : ControlAffineSystem
    lin : Linearization of ``system``
    h : positive sympy Symbol or positive number

    Returns
    -------
    ExactScheme

    Raises
    ------
    InvalidInputError
        When ``system`` or ``lin`` is not of the right kind or ``lin`` is of another system.
    StepSizeError, SymbolClashError
        For a bad step.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> s = fd.schemes.lifted_exact(ex.extended, ex.linearization, 0.01)
    >>> xi1 = s.step(ex.x0, s.feedback(ex.x0, [0.0, 0.0]))
    >>> Ad, Bd = s.linear_matrices()
    >>> bool(np.allclose(ex.linearization.phi_numeric(xi1), Ad @ ex.linearization.phi_numeric(ex.x0)))
    True
    """
    system, lin = require_lifting(system, lin, "lifted_exact")
    hs, hv = check_step(h, "lifted_exact", system.symbol_names | {s.name for s in lin.v + lin.z})
    return ExactScheme(system, lin, hs, hv, f"lifted exact scheme of {system.name}")


class ExactSchemeNumeric(SchemeNumeric):
    """A lifted exact scheme bound to parameter values and a step: the step, and the feedback
    μ_k = α̃(ξ_k) + β̃(ξ_k)v_k under which it is linear in z.

    Get it from :meth:`ExactScheme.numeric <DiscreteSystem.numeric>`; the arguments are float
    arrays of the right shape, not checked.

    Parameters
    ----------
    scheme : ExactScheme
    values : tuple of float
    h : float or None

    Attributes
    ----------
    lin : LinearizationNumeric
        The scheme's linearization bound to the same parameter values.

    Examples
    --------
    >>> import numpy as np, fldisc as fd
    >>> ex = fd.examples.paper_example()
    >>> num = fd.schemes.lifted_exact(ex.extended, ex.linearization, 0.01).numeric()
    >>> num.feedback(ex.x0, np.zeros(2)).tolist()
    [0.0, 0.0]
    """

    def __init__(self, scheme: ExactScheme, values, h):
        self.lin = scheme.linearization.numeric(values.as_dict())
        super().__init__(scheme, values, h)

    def feedback(self, xi, v) -> np.ndarray:
        """μ_k = α̃(ξ_k) + β̃(ξ_k)v_k at a regular ξ_k.

        Parameters
        ----------
        xi : numpy.ndarray, (n,)
            ξ_k.
        v : numpy.ndarray, (m,)
            v_k.

        Returns
        -------
        numpy.ndarray, (m,)

        Raises
        ------
        SingularPointError, DomainError
            When ξ_k is not a regular point.

        Examples
        --------
        >>> import numpy as np, fldisc as fd
        >>> ex = fd.examples.paper_example()
        >>> num = fd.schemes.lifted_exact(ex.extended, ex.linearization, 0.01).numeric()
        >>> num.feedback(ex.x0, np.array([1.0, 0.0])).round(3).tolist()
        [1.0, 0.0]
        """
        self.lin.check_regular(xi)
        return self.lin.feedback(xi, v)


__all__ = ["ExactScheme", "ExactSchemeNumeric", "exact_linear_form", "lifted_exact"]
